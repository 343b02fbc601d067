#pragma once
/// Colour science: sRGB ↔ linear RGB ↔ CIE XYZ (D65) ↔ CIELUV, and ΔE.
/// Linear RGB uses the sRGB (Rec. 709) primaries; XYZ is scaled so that white has Y = 1.
#include <fathom/core/math.h>

namespace fathom {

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
