#pragma once
/// RGBA float images and their files (OpenImageIO).
#include <fathom/core/huge_pages.h>
#include <fathom/core/math.h>

#include <string>
#include <vector>

namespace fathom {

/// A width × height image of linear RGB plus alpha, row 0 at the top.
/// Renderers store the colour already composited over the background.
struct Image {
    int width = 0;
    int height = 0;
    /// 4 floats per pixel, linear (huge pages: a 1024² frame is 16 MiB of fresh memory)
    HugeVector<float> rgba;

    Image() = default;
    Image(int w, int h) : width(w), height(h), rgba(size_t(w) * size_t(h) * 4, 0.0f) {}
    float* pixel(int x, int y) { return &rgba[(size_t(y) * size_t(width) + size_t(x)) * 4]; }
    const float* pixel(int x, int y) const {
        return &rgba[(size_t(y) * size_t(width) + size_t(x)) * 4];
    }
};

/// Writes by extension: .png (8-bit sRGB RGB), .exr (float linear RGBA), .tif/.tiff (16-bit
/// sRGB RGB). Writes a temporary file beside `path`, then renames it, so a failed write
/// never leaves a partial file. Throws Error(Io) or Error(InvalidArgument) (bad extension).
void write_image(const std::string& path, const Image& image);

/// Throws what write_image would for `path` before any pixels exist: Error(InvalidArgument)
/// for an extension it cannot write, Error(Io) where no file can be created
/// (check_output_path).
void check_image_path(const std::string& path);

/// Reads any image OpenImageIO knows into linear RGB (alpha = 1 when absent).
/// 8- and 16-bit files are taken to be sRGB-encoded; float files linear.
/// Throws Error(Io) when missing, Error(CorruptData) when unreadable.
Image read_image(const std::string& path);

}  // namespace fathom
