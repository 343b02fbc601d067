#pragma once
/// Perceptual image comparison (thesis §3.1.3): per-pixel ΔE in CIELUV.
#include <fathom/core/image.h>

#include <vector>

namespace fathom {

/// Distortion of image `a` against reference `b`, both already composited over the same
/// background.
struct ImageDiff {
    double delta_e_rms = 0;  ///< sqrt(mean ΔE²)
    double delta_e6 = 0;     ///< fraction of pixels with ΔE > 6, in [0, 1]
    double delta_e_max = 0;
    std::vector<float> per_pixel;  ///< ΔE per pixel, row-major
    int width = 0, height = 0;
};

/// Compares RGB (alpha ignored). Throws InvalidArgument when the sizes differ.
ImageDiff compare_images(const Image& a, const Image& b);

/// Structural similarity (Wang et al. 2004) of `a` against `b` on display luma: each pixel's
/// clamped linear RGB is sRGB-encoded and weighted by Rec. 709 (Y' in [0, 1]). Local means,
/// variances and covariance use the paper's 11×11 Gaussian window (σ = 1.5, truncated at the
/// image edge and renormalised), with K1 = 0.01, K2 = 0.03 and L = 1. Returns the mean SSIM
/// over all pixels: 1 for identical images, lower as structure differs. Throws
/// InvalidArgument when the sizes differ.
double ssim(const Image& a, const Image& b);

/// A heat map of per-pixel ΔE: black at 0, through red and yellow, white at `max_de` and above.
Image delta_e_heatmap(const ImageDiff& diff, double max_de = 12.0);

}  // namespace fathom
