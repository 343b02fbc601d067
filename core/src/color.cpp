#include <fathom/core/color.h>

#include <cmath>

namespace fathom {

using namespace cie;

namespace {

// IEC 61966-2-1. The standard's decoding break (0.04045) and encoding break (0.0031308) do
// not quite describe the same point; encoding breaks at 0.04045 / 12.92 instead, so the two
// directions are exact inverses of each other (the two thresholds differ by 5e-9).
constexpr double k_srgb_break = 0.04045;
constexpr double k_linear_break = k_srgb_break / 12.92;

const Mat3& xyz_to_rgb_matrix() {
    // The exact inverse, not a rounded published one, so RGB → XYZ → RGB round-trips.
    static const Mat3 inv = k_rgb_to_xyz.inverse();
    return inv;
}

}  // namespace

double srgb_to_linear(double c) {
    return c <= k_srgb_break ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

double linear_to_srgb(double c) {
    return c <= k_linear_break ? c * 12.92 : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
}

Vec3d srgb_to_linear(const Vec3d& srgb) {
    return {srgb_to_linear(srgb.x), srgb_to_linear(srgb.y), srgb_to_linear(srgb.z)};
}

Vec3d linear_to_srgb(const Vec3d& linear) {
    return {linear_to_srgb(linear.x), linear_to_srgb(linear.y), linear_to_srgb(linear.z)};
}

Vec3d linear_rgb_to_xyz(const Vec3d& rgb) {
    return k_rgb_to_xyz * rgb;
}

Vec3d xyz_to_linear_rgb(const Vec3d& xyz) {
    return xyz_to_rgb_matrix() * xyz;
}

Vec3d xyz_to_luv(const Vec3d& xyz) {
    const double yr = xyz.y / k_yn;
    const double l = yr > k_epsilon ? 116.0 * std::cbrt(yr) - 16.0 : k_kappa * yr;
    const double d = xyz.x + 15.0 * xyz.y + 3.0 * xyz.z;
    // Black (d = 0) has no chromaticity; u* = v* = 0 there since L* = 13·0·(…) anyway.
    if (d == 0.0) return {l, 0.0, 0.0};
    const double u = 4.0 * xyz.x / d;
    const double v = 9.0 * xyz.y / d;
    return {l, 13.0 * l * (u - k_un), 13.0 * l * (v - k_vn)};
}

Vec3d luv_to_xyz(const Vec3d& luv) {
    const double l = luv.x;
    if (l == 0.0) return {0.0, 0.0, 0.0};
    const double y =
        k_yn * (l > k_kappa * k_epsilon ? std::pow((l + 16.0) / 116.0, 3.0) : l / k_kappa);
    const double u = luv.y / (13.0 * l) + k_un;
    const double v = luv.z / (13.0 * l) + k_vn;
    // v' = 0 is not reachable from a real colour; return the grey of that lightness.
    if (v == 0.0) return Vec3d{k_xn, k_yn, k_zn} * y;
    const double x = y * 9.0 * u / (4.0 * v);
    const double z = y * (12.0 - 3.0 * u - 20.0 * v) / (4.0 * v);
    return {x, y, z};
}

Vec3d linear_rgb_to_luv(const Vec3d& rgb) {
    return xyz_to_luv(linear_rgb_to_xyz(rgb));
}

double delta_e(const Vec3d& luv_a, const Vec3d& luv_b) {
    return length(luv_a - luv_b);
}

}  // namespace fathom
