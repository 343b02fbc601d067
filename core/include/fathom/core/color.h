#pragma once
/// Colour science: sRGB ↔ linear RGB ↔ CIE XYZ (D65) ↔ CIELUV, and ΔE.
/// Linear RGB uses the sRGB (Rec. 709) primaries; XYZ is scaled so that white has Y = 1.
#include <fathom/core/math.h>

namespace fathom {

/// The CIE constants of the conversions below, for code that converts many colours at once.
namespace cie {
/// The sRGB primaries under D65, white (1,1,1) → (0.95047, 1, 1.08883).
constexpr Mat3 k_rgb_to_xyz{{0.4124564, 0.3575761, 0.1804375,  //
                             0.2126729, 0.7151522, 0.0721750,  //
                             0.0193339, 0.1191920, 0.9503041}};
/// D65 reference white, Y normalised to 1, and its chromaticity u′n, v′n.
constexpr double k_xn = 0.95047;
constexpr double k_yn = 1.0;
constexpr double k_zn = 1.08883;
constexpr double k_white_denominator = k_xn + 15.0 * k_yn + 3.0 * k_zn;
constexpr double k_un = 4.0 * k_xn / k_white_denominator;
constexpr double k_vn = 9.0 * k_yn / k_white_denominator;
/// CIE's exact constants for the L* curve: ε = 216/24389, κ = 24389/27.
constexpr double k_epsilon = 216.0 / 24389.0;
constexpr double k_kappa = 24389.0 / 27.0;
}  // namespace cie

/// sRGB transfer function, one channel, [0,1] → [0,1] (IEC 61966-2-1).
double srgb_to_linear(double c);
/// Inverse sRGB transfer function, one channel, [0,1] → [0,1].
double linear_to_srgb(double c);
Vec3d srgb_to_linear(const Vec3d& srgb);
Vec3d linear_to_srgb(const Vec3d& linear);

/// Linear sRGB-primaries RGB → XYZ under D65 (white (1,1,1) → (0.95047, 1, 1.08883)).
Vec3d linear_rgb_to_xyz(const Vec3d& rgb);
/// XYZ → linear RGB (inverse of the above).
Vec3d xyz_to_linear_rgb(const Vec3d& xyz);
/// XYZ → CIELUV (L*, u*, v*) with the D65 white point.
Vec3d xyz_to_luv(const Vec3d& xyz);
/// CIELUV → XYZ with the D65 white point.
Vec3d luv_to_xyz(const Vec3d& luv);
/// Convenience: linear RGB → CIELUV.
Vec3d linear_rgb_to_luv(const Vec3d& rgb);
/// ΔE: Euclidean distance in CIELUV (thesis §3.1.3).
double delta_e(const Vec3d& luv_a, const Vec3d& luv_b);

}  // namespace fathom
