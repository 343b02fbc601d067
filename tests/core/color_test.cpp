#include <fathom/core/color.h>

#include <gtest/gtest.h>

#include <cmath>

namespace fathom {
namespace {

// Published CIELUV values for the sRGB primaries under D65 (e.g. Lindbloom's calculator),
// checked by hand with the CIE formulas; 0.05 covers their rounding to two decimals.
constexpr double k_luv_tol = 0.05;

void expect_near3(const Vec3d& got, const Vec3d& want, double tol) {
    EXPECT_NEAR(got.x, want.x, tol);
    EXPECT_NEAR(got.y, want.y, tol);
    EXPECT_NEAR(got.z, want.z, tol);
}

TEST(Color, SrgbCurveReferenceValues) {
    EXPECT_NEAR(srgb_to_linear(0.5), 0.21404, 1e-5);  // IEC 61966-2-1
    EXPECT_DOUBLE_EQ(srgb_to_linear(0.0), 0.0);
    EXPECT_DOUBLE_EQ(srgb_to_linear(1.0), 1.0);
    EXPECT_NEAR(srgb_to_linear(0.04045), 0.04045 / 12.92, 1e-12);  // linear toe
    EXPECT_NEAR(linear_to_srgb(0.21404), 0.5, 1e-5);
    EXPECT_NEAR(linear_to_srgb(1.0), 1.0, 1e-12);
}

TEST(Color, SrgbRoundTrip) {
    for (int i = 0; i <= 1000; ++i) {
        const double s = i / 1000.0;
        EXPECT_NEAR(linear_to_srgb(srgb_to_linear(s)), s, 1e-9) << s;
        EXPECT_NEAR(srgb_to_linear(linear_to_srgb(s)), s, 1e-9) << s;
    }
    const Vec3d v{0.1, 0.5, 0.9};
    expect_near3(linear_to_srgb(srgb_to_linear(v)), v, 1e-9);
}

TEST(Color, XyzOfPrimaries) {
    expect_near3(linear_rgb_to_xyz({1, 0, 0}), {0.4124, 0.2126, 0.0193}, 1e-4);
    expect_near3(linear_rgb_to_xyz({0, 1, 0}), {0.3576, 0.7152, 0.1192}, 1e-4);
    expect_near3(linear_rgb_to_xyz({0, 0, 1}), {0.1805, 0.0722, 0.9505}, 2e-4);
    expect_near3(linear_rgb_to_xyz({1, 1, 1}), {0.95047, 1.0, 1.08883}, 1e-6);  // D65 white
}

TEST(Color, LuvOfPrimaries) {
    expect_near3(linear_rgb_to_luv({1, 0, 0}), {53.24, 175.01, 37.76}, k_luv_tol);
    expect_near3(linear_rgb_to_luv({0, 1, 0}), {87.74, -83.08, 107.40}, k_luv_tol);
    expect_near3(linear_rgb_to_luv({0, 0, 1}), {32.30, -9.40, -130.35}, k_luv_tol);
    expect_near3(linear_rgb_to_luv({1, 1, 1}), {100, 0, 0}, 1e-3);
}

TEST(Color, BlackHasNoNaN) {
    const Vec3d luv = linear_rgb_to_luv({0, 0, 0});
    EXPECT_FALSE(std::isnan(luv.x) || std::isnan(luv.y) || std::isnan(luv.z));
    expect_near3(luv, {0, 0, 0}, 0.0);
    const Vec3d xyz = luv_to_xyz({0, 0, 0});
    expect_near3(xyz, {0, 0, 0}, 0.0);
}

TEST(Color, GreyHasZeroChroma) {
    for (double g : {0.001, 0.01, 0.2, 0.7}) {
        const Vec3d luv = linear_rgb_to_luv({g, g, g});
        EXPECT_NEAR(luv.y, 0.0, 1e-4) << g;
        EXPECT_NEAR(luv.z, 0.0, 1e-4) << g;
        // L* is 116·Y^(1/3) − 16 above the CIE break, κ·Y below it.
        const double y = linear_rgb_to_xyz({g, g, g}).y;
        const double l = y > 216.0 / 24389.0 ? 116.0 * std::cbrt(y) - 16.0 : 24389.0 / 27.0 * y;
        EXPECT_NEAR(luv.x, l, 1e-9) << g;
    }
    EXPECT_NEAR(linear_rgb_to_luv({0.18, 0.18, 0.18}).x, 49.5, 0.1);  // 18 % grey ≈ L* 49.5
}

TEST(Color, RgbXyzLuvRoundTrips) {
    const int n = 8;
    for (int r = 0; r <= n; ++r)
        for (int g = 0; g <= n; ++g)
            for (int b = 0; b <= n; ++b) {
                const Vec3d rgb{double(r) / n, double(g) / n, double(b) / n};
                const Vec3d xyz = linear_rgb_to_xyz(rgb);
                expect_near3(xyz_to_linear_rgb(xyz), rgb, 1e-9);
                expect_near3(luv_to_xyz(xyz_to_luv(xyz)), xyz, 1e-9);
            }
    // Also below the L* break, where L* is linear in Y.
    const Vec3d dark = linear_rgb_to_xyz({0.001, 0.002, 0.0005});
    expect_near3(luv_to_xyz(xyz_to_luv(dark)), dark, 1e-12);
}

TEST(Color, DeltaE) {
    const Vec3d a = linear_rgb_to_luv({0.2, 0.4, 0.6});
    const Vec3d b = linear_rgb_to_luv({0.6, 0.1, 0.3});
    EXPECT_EQ(delta_e(a, a), 0.0);
    EXPECT_DOUBLE_EQ(delta_e(a, b), delta_e(b, a));
    EXPECT_GT(delta_e(a, b), 0.0);
    // Euclidean in L*u*v*: a 3-4-0 difference is 5.
    EXPECT_NEAR(delta_e({50, 10, 20}, {53, 14, 20}), 5.0, 1e-12);
    // Black to white is 100 lightness units.
    EXPECT_NEAR(delta_e(linear_rgb_to_luv({0, 0, 0}), linear_rgb_to_luv({1, 1, 1})), 100.0, 1e-3);
}

}  // namespace
}  // namespace fathom
