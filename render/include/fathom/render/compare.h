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

/// A heat map of per-pixel ΔE: black at 0, through red and yellow, white at `max_de` and above.
Image delta_e_heatmap(const ImageDiff& diff, double max_de = 12.0);

}  // namespace fathom
