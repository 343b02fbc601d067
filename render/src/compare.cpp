#include <fathom/core/color.h>
#include <fathom/core/error.h>
#include <fathom/core/parallel.h>
#include <fathom/render/compare.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace fathom {

namespace {

// Out-of-gamut and non-finite values are clamped to the displayable range: ΔE compares what
// a display would show. NaN maps to 0.
double displayable(double v) {
    return v > 0.0 ? (v < 1.0 ? v : 1.0) : 0.0;
}

Vec3d pixel_luv(const Image& img, size_t i) {
    const float* p = &img.rgba[i * 4];
    return linear_rgb_to_luv({displayable(p[0]), displayable(p[1]), displayable(p[2])});
}

void check_image(const Image& img, const char* which) {
    FATHOM_THROW_IF(img.width < 0 || img.height < 0 ||
                        img.rgba.size() != size_t(img.width) * size_t(img.height) * 4,
                    InvalidArgument, "compare_images: image %s is %dx%d but holds %zu floats",
                    which, img.width, img.height, img.rgba.size());
}

/// Display luma Y' of every pixel.
std::vector<float> display_luma(const Image& img) {
    const size_t n = size_t(img.width) * size_t(img.height);
    std::vector<float> y(n);
    for (size_t i = 0; i < n; ++i) {
        const float* p = &img.rgba[i * 4];
        y[i] = float(0.2126 * linear_to_srgb(displayable(p[0])) +
                     0.7152 * linear_to_srgb(displayable(p[1])) +
                     0.0722 * linear_to_srgb(displayable(p[2])));
    }
    return y;
}

/// Separable Gaussian blur (radius 5, σ = 1.5), renormalised where the window leaves the image.
std::vector<double> gaussian_blur(const std::vector<double>& in, int w, int h) {
    constexpr int r = 5;
    double k[2 * r + 1];
    for (int i = -r; i <= r; ++i) k[i + r] = std::exp(-0.5 * i * i / (1.5 * 1.5));
    std::vector<double> tmp(in.size()), out(in.size());
    // Rows (then columns) are independent: each output pixel is its own sum, so the result
    // does not depend on the split.
    parallel_for(0, size_t(h), 16, [&](size_t y0, size_t y1) {
        for (int y = int(y0); y < int(y1); ++y)
            for (int x = 0; x < w; ++x) {
                double s = 0, ws = 0;
                for (int i = std::max(-r, -x); i <= std::min(r, w - 1 - x); ++i) {
                    s += k[i + r] * in[size_t(y) * size_t(w) + size_t(x + i)];
                    ws += k[i + r];
                }
                tmp[size_t(y) * size_t(w) + size_t(x)] = s / ws;
            }
    });
    parallel_for(0, size_t(h), 16, [&](size_t y0, size_t y1) {
        for (int y = int(y0); y < int(y1); ++y)
            for (int x = 0; x < w; ++x) {
                double s = 0, ws = 0;
                for (int i = std::max(-r, -y); i <= std::min(r, h - 1 - y); ++i) {
                    s += k[i + r] * tmp[size_t(y + i) * size_t(w) + size_t(x)];
                    ws += k[i + r];
                }
                out[size_t(y) * size_t(w) + size_t(x)] = s / ws;
            }
    });
    return out;
}

}  // namespace

double ssim(const Image& a, const Image& b) {
    check_image(a, "a");
    check_image(b, "b");
    FATHOM_THROW_IF(a.width != b.width || a.height != b.height, InvalidArgument,
                    "ssim: sizes differ (%dx%d vs %dx%d); render both at one size", a.width,
                    a.height, b.width, b.height);
    const size_t n = size_t(a.width) * size_t(a.height);
    if (n == 0) return 1.0;
    const std::vector<float> ya = display_luma(a), yb = display_luma(b);
    std::vector<double> xa(n), xb(n), xaa(n), xbb(n), xab(n);
    for (size_t i = 0; i < n; ++i) {
        xa[i] = ya[i];
        xb[i] = yb[i];
        xaa[i] = double(ya[i]) * ya[i];
        xbb[i] = double(yb[i]) * yb[i];
        xab[i] = double(ya[i]) * yb[i];
    }
    const int w = a.width, h = a.height;
    const auto ma = gaussian_blur(xa, w, h), mb = gaussian_blur(xb, w, h);
    const auto saa = gaussian_blur(xaa, w, h), sbb = gaussian_blur(xbb, w, h),
               sab = gaussian_blur(xab, w, h);
    constexpr double c1 = 0.01 * 0.01, c2 = 0.03 * 0.03;
    double sum = 0;
    for (size_t i = 0; i < n; ++i) {
        const double va = saa[i] - ma[i] * ma[i], vb = sbb[i] - mb[i] * mb[i],
                     cov = sab[i] - ma[i] * mb[i];
        sum += ((2 * ma[i] * mb[i] + c1) * (2 * cov + c2)) /
               ((ma[i] * ma[i] + mb[i] * mb[i] + c1) * (va + vb + c2));
    }
    return sum / double(n);
}

// thesis §3.1.3: per-pixel ΔE in CIELUV, summarised as ΔE_RMS and ΔE6.
ImageDiff compare_images(const Image& a, const Image& b) {
    check_image(a, "a");
    check_image(b, "b");
    FATHOM_THROW_IF(a.width != b.width || a.height != b.height, InvalidArgument,
                    "compare_images: sizes differ (%dx%d vs %dx%d); render both at one size",
                    a.width, a.height, b.width, b.height);
    ImageDiff d;
    d.width = a.width;
    d.height = a.height;
    const size_t n = size_t(a.width) * size_t(a.height);
    d.per_pixel.resize(n);
    double sum_sq = 0;
    size_t above6 = 0;
    for (size_t i = 0; i < n; ++i) {
        const double de = delta_e(pixel_luv(a, i), pixel_luv(b, i));
        d.per_pixel[i] = float(de);
        sum_sq += de * de;
        if (de > 6.0) ++above6;
        d.delta_e_max = std::max(d.delta_e_max, de);
    }
    if (n > 0) {
        d.delta_e_rms = std::sqrt(sum_sq / double(n));
        d.delta_e6 = double(above6) / double(n);
    }
    return d;
}

Image delta_e_heatmap(const ImageDiff& diff, double max_de) {
    FATHOM_THROW_IF(!(std::isfinite(max_de) && max_de > 0), InvalidArgument,
                    "delta_e_heatmap: max_de %g must be a positive number", max_de);
    FATHOM_THROW_IF(diff.width < 0 || diff.height < 0 ||
                        diff.per_pixel.size() != size_t(diff.width) * size_t(diff.height),
                    InvalidArgument, "delta_e_heatmap: %dx%d diff holds %zu values", diff.width,
                    diff.height, diff.per_pixel.size());
    Image img(diff.width, diff.height);
    for (size_t i = 0; i < diff.per_pixel.size(); ++i) {
        // Black → red → yellow → white in thirds, linear RGB.
        const double t = 3.0 * displayable(double(diff.per_pixel[i]) / max_de);
        float* p = &img.rgba[i * 4];
        p[0] = float(std::clamp(t, 0.0, 1.0));
        p[1] = float(std::clamp(t - 1.0, 0.0, 1.0));
        p[2] = float(std::clamp(t - 2.0, 0.0, 1.0));
        p[3] = 1.0f;
    }
    return img;
}

}  // namespace fathom
