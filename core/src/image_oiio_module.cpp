// The OpenImageIO side of fathom/core/image.h, built as a module that core loads with
// dlopen the first time a file needs it (EXR, TIFF and the formats fathom only reads).
// Debian 12's OpenImageIO pulls in about 260 shared libraries (OpenVDB, GDAL, OpenCV,
// FFmpeg, ...), whose loading costs every process about 0.4 s and 110 MB resident before
// any work; linking it into core would charge that to every render, PNG-only or not.
//
// The interface is plain C (image_oiio_module.h), so nothing of OIIO's or of the C++
// library's types crosses it. Validation, sRGB coding and the temporary-file protocol stay
// in image.cpp; this file only moves pixels in and out of files.
#include "image_oiio_module.h"

#include <OpenImageIO/imageio.h>

#include <cstdio>
#include <cstdlib>
#include <string>

namespace {

void put_error(char* err, size_t err_size, const std::string& what) {
    if (err && err_size)
        std::snprintf(err, err_size, "%s", what.empty() ? "unknown error" : what.c_str());
}

OIIO::TypeDesc type_of(int bits) {
    return bits == 8 ? OIIO::TypeDesc::UINT8
                     : (bits == 16 ? OIIO::TypeDesc::UINT16 : OIIO::TypeDesc::FLOAT);
}

}  // namespace

extern "C" {

int fathom_oiio_write(const char* path, int width, int height, int channels, int bits,
                      const void* data, int linear, char* err, size_t err_size) {
    auto out = OIIO::ImageOutput::create(path);
    if (!out) {
        put_error(err, err_size, OIIO::geterror());
        return 1;
    }
    const OIIO::TypeDesc type = type_of(bits);
    OIIO::ImageSpec spec(width, height, channels, type);
    spec.attribute("oiio:ColorSpace", linear ? "Linear" : "sRGB");
    if (channels == 4) spec.alpha_channel = 3;
    if (!out->open(path, spec)) {
        put_error(err, err_size, out->geterror());
        return 1;
    }
    if (!out->write_image(type, data)) {
        put_error(err, err_size, out->geterror());
        out->close();
        return 1;
    }
    if (!out->close()) {
        put_error(err, err_size, out->geterror());
        return 1;
    }
    return 0;
}

int fathom_oiio_read(const char* path, size_t max_pixels, FathomOiioPixels* result, char* err,
                     size_t err_size) {
    // Keep alpha as stored: fathom's Image holds colour that is not premultiplied.
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);
    auto in = OIIO::ImageInput::open(path, &config);
    if (!in) {
        const std::string e = OIIO::geterror();
        put_error(err, err_size, e.empty() ? "not a recognised image file" : e);
        return FATHOM_OIIO_CORRUPT;
    }
    const OIIO::ImageSpec spec = in->spec();
    if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0 || spec.depth != 1) {
        put_error(err, err_size,
                  "bad size " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                      "x" + std::to_string(spec.depth) + " with " + std::to_string(spec.nchannels) +
                      " channels");
        return FATHOM_OIIO_CORRUPT;
    }
    const size_t n = size_t(spec.width) * size_t(spec.height);
    if (n > max_pixels) {
        put_error(err, err_size,
                  std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                      " exceeds the limit of " + std::to_string(max_pixels) + " pixels");
        return FATHOM_OIIO_TOO_LARGE;
    }
    auto* pixels = static_cast<float*>(std::malloc(n * size_t(spec.nchannels) * sizeof(float)));
    if (!pixels) {
        put_error(err, err_size, "out of memory");
        return FATHOM_OIIO_TOO_LARGE;
    }
    if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, pixels)) {
        const std::string e = in->geterror();
        std::free(pixels);
        put_error(err, err_size, e.empty() ? "read failed" : e);
        return FATHOM_OIIO_CORRUPT;
    }
    in->close();
    result->pixels = pixels;
    result->width = spec.width;
    result->height = spec.height;
    result->channels = spec.nchannels;
    result->is_float = spec.format.is_floating_point() ? 1 : 0;
    return 0;
}

void fathom_oiio_free(float* pixels) {
    std::free(pixels);
}

}  // extern "C"
