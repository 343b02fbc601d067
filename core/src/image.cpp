#include <fathom/core/color.h>
#include <fathom/core/error.h>
#include <fathom/core/image.h>
#include <fathom/core/temp_files.h>
#include <fathom/core/text_file.h>

#include "image_oiio_module.h"
#include "modules_local.h"

#include <png.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <random>
#include <type_traits>

namespace fathom {

namespace {

enum class FileKind { Png, Exr, Tiff };

constexpr const char* k_accepted =
    ".png (8-bit sRGB), .exr (float linear), .tif/.tiff (16-bit sRGB)";

// Files whose header promises more pixels than this are refused rather than allocated.
constexpr size_t k_max_pixels = size_t(1) << 28;

std::string lower_extension(const std::string& path) {
    std::string ext = std::filesystem::path(path).extension().string();
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
    return ext;
}

FileKind kind_of(const std::string& path, std::string* canonical_ext) {
    const std::string ext = lower_extension(path);
    FileKind kind;
    if (ext == ".png") {
        kind = FileKind::Png;
    } else if (ext == ".exr") {
        kind = FileKind::Exr;
    } else if (ext == ".tif" || ext == ".tiff") {
        kind = FileKind::Tiff;
    } else {
        throw Error(ErrorCode::InvalidArgument,
                    detail::format("cannot write image '%s': unknown extension '%s'; use %s",
                                   path.c_str(), ext.c_str(), k_accepted));
    }
    *canonical_ext = ext;
    return kind;
}

// NaN becomes 0 so that no encoder sees it.
double unit(double v) {
    return v > 0.0 ? (v < 1.0 ? v : 1.0) : 0.0;
}

// The 8-bit sRGB code of a linear value, lround(unit(linear_to_srgb(unit(v))) · 255), from a
// table instead of a pow per channel (6× faster on a 1024² frame). threshold[k] is the smallest
// float whose code is k or more, found once by bisection over the floats of [0, 1] with the
// formula itself, so the codes are the formula's for every float (checked for all of them).
// The bucket's code, of the value floor(v · 4096)/4096 ≤ v (exact: a power of two), is at
// most v's, and the thresholds above it say how far v's lies beyond.
class SrgbEncoder8 {
  public:
    SrgbEncoder8() {
        const auto code = [](float v) {
            return int(std::lround(unit(linear_to_srgb(unit(double(v)))) * 255.0));
        };
        m_threshold[0] = -1.0f;
        for (int k = 1; k <= 255; ++k) {
            uint32_t lo = 0, hi = 0x3f800000u;  // the bits of 0.0f and 1.0f, in order
            while (lo < hi) {
                const uint32_t mid = lo + (hi - lo) / 2;
                float f;
                std::memcpy(&f, &mid, sizeof f);
                if (code(f) >= k)
                    hi = mid;
                else
                    lo = mid + 1;
            }
            std::memcpy(&m_threshold[k], &lo, sizeof lo);
        }
        m_threshold[256] = 2.0f;  // above every clamped value
        for (int b = 0; b <= kBuckets; ++b) m_bucket[b] = uint8_t(code(float(b) / kBuckets));
    }
    uint8_t operator()(float v) const {
        v = v > 0.0f ? (v < 1.0f ? v : 1.0f) : 0.0f;  // NaN to 0, as unit()
        int k = m_bucket[int(v * float(kBuckets))];
        while (v >= m_threshold[k + 1]) ++k;
        return uint8_t(k);
    }

  private:
    static constexpr int kBuckets = 4096;
    float m_threshold[257];
    uint8_t m_bucket[kBuckets + 1];
};

// A name beside `path` that keeps the real extension last, since OIIO picks the format from it.
std::string temp_name(const std::string& path, const std::string& ext) {
    static std::atomic<unsigned> counter{0};
    static const unsigned salt = std::random_device{}();
    return detail::format("%s.tmp-%ld-%08x-%u%s", path.c_str(), long(::getpid()), salt,
                          counter.fetch_add(1), ext.c_str());
}

// Removes the temporary file unless the write completed and was renamed into place.
struct TempFileGuard {
    std::string path;
    bool armed = true;
    TempFileRegistration on_signal{path};  // removed if the process is stopped
    ~TempFileGuard() {
        if (armed) {
            std::error_code ec;
            std::filesystem::remove(path, ec);
        }
    }
};

[[noreturn]] void throw_io(const std::string& path, const std::string& what) {
    throw Error(ErrorCode::Io, detail::format("cannot write image '%s': %s", path.c_str(),
                                              what.empty() ? "unknown error" : what.c_str()));
}

// A truncated file is the common corrupt PNG: walk the chunk structure first, so that the
// message says where the file ends. False for files that are not PNG (they go to OIIO).
bool check_png_structure(const std::string& path) {
    static const unsigned char signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    std::ifstream f(path, std::ios::binary);
    unsigned char head[8];
    if (!f.read(reinterpret_cast<char*>(head), 8) || std::memcmp(head, signature, 8) != 0) return false;
    f.seekg(0, std::ios::end);
    const std::uint64_t size = std::uint64_t(f.tellg());
    std::uint64_t pos = 8;
    for (;;) {
        unsigned char chunk[8];
        f.seekg(std::streamoff(pos));
        FATHOM_THROW_IF(!f.read(reinterpret_cast<char*>(chunk), 8), CorruptData,
                        "cannot decode image '%s': truncated PNG, no IEND chunk before the end "
                        "of the file at byte %llu",
                        path.c_str(), static_cast<unsigned long long>(size));
        const std::uint64_t length = (std::uint64_t(chunk[0]) << 24) |
                                     (std::uint64_t(chunk[1]) << 16) |
                                     (std::uint64_t(chunk[2]) << 8) | std::uint64_t(chunk[3]);
        const std::string type(reinterpret_cast<const char*>(chunk + 4), 4);
        // PNG limits chunk lengths to 2^31 - 1; the data is followed by a 4-byte CRC.
        FATHOM_THROW_IF(length > 0x7fffffffu || pos + 12 + length > size, CorruptData,
                        "cannot decode image '%s': truncated PNG, chunk at byte %llu claims "
                        "%llu bytes but the file ends at byte %llu",
                        path.c_str(), static_cast<unsigned long long>(pos),
                        static_cast<unsigned long long>(length),
                        static_cast<unsigned long long>(size));
        if (type == "IEND") return true;
        pos += 12 + length;
    }
}


// ---------------------------------------------------------------------------------------
// The OpenImageIO module (image_oiio_module.cpp), loaded on first use.

struct OiioModule {
    FathomOiioWrite write = nullptr;
    FathomOiioRead read = nullptr;
    FathomOiioFree free = nullptr;
};

// Throws Error(Unsupported) naming where it looked (detail::open_module).
const OiioModule& oiio_module(const char* action, const std::string& path) {
    static std::mutex mutex;
    static OiioModule module;
    std::lock_guard<std::mutex> lock(mutex);
    if (module.write) return module;
    static const char* const kSymbols[] = {"fathom_oiio_write", "fathom_oiio_read",
                                           "fathom_oiio_free", nullptr};
    void* at[3] = {};
    std::string tried, failure;
    if (detail::open_module(FATHOM_OIIO_MODULE, kSymbols, at, tried, failure)) {
        module.write = reinterpret_cast<FathomOiioWrite>(at[0]);
        module.read = reinterpret_cast<FathomOiioRead>(at[1]);
        module.free = reinterpret_cast<FathomOiioFree>(at[2]);
        return module;
    }
    throw Error(
        ErrorCode::Unsupported,
        detail::format("cannot %s image '%s': formats other than PNG need fathom's OpenImageIO "
                       "module %s, which could not be loaded from %s%s; set FATHOM_MODULE_DIR "
                       "to the folder that holds it, or use .png",
                       action, path.c_str(), FATHOM_OIIO_MODULE,
                       tried.empty() ? "(nowhere)" : tried.c_str(), failure.c_str()));
}

// ---------------------------------------------------------------------------------------
// PNG through libpng's simplified API (it catches libpng's errors itself).

struct PngImage {
    png_image image;
    PngImage() {
        std::memset(&image, 0, sizeof image);
        image.version = PNG_IMAGE_VERSION;
    }
    ~PngImage() { png_image_free(&image); }
};

constexpr size_t kPngMessage = 256;  // the bytes of write_png_rows's message buffer

// libpng's error callback: keep the message, then return to write_png_rows's setjmp.
[[noreturn]] void on_png_error(png_structp png, png_const_charp message) {
    char* out = static_cast<char*>(png_get_error_ptr(png));
    std::snprintf(out, kPngMessage, "%s", message ? message : "libpng failed");
    png_longjmp(png, 1);
}

void on_png_warning(png_structp, png_const_charp) {}

// Writes 8-bit RGB rows to f with an sRGB chunk (what libpng's simplified API writes), with
// zlib level 3 and the Up filter instead of its defaults (level 6, every filter tried per
// row): 2.8-3.9× faster on 512² and 1024² renders, with files 4 % smaller to 16 % larger
// (BENCHMARKS.md, "Session 35: image output"). libpng reports errors by longjmp, so nothing
// here has a destructor to skip; returns false with the message in `message` (kPngMessage
// bytes).
bool write_png_rows(FILE* f, int width, int height, const unsigned char* rgb, char* message) {
    png_structp png =
        png_create_write_struct(PNG_LIBPNG_VER_STRING, message, on_png_error, on_png_warning);
    if (!png) {
        std::snprintf(message, kPngMessage, "libpng could not start (out of memory)");
        return false;
    }
    png_infop info = png_create_info_struct(png);
    if (!info) {
        png_destroy_write_struct(&png, nullptr);
        std::snprintf(message, kPngMessage, "libpng could not start (out of memory)");
        return false;
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return false;
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8, PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_sRGB(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
    png_set_compression_level(png, 3);
    png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_UP);
    png_write_info(png, info);
    for (int y = 0; y < height; ++y) png_write_row(png, rgb + size_t(y) * size_t(width) * 3);
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    return true;
}

void write_png(const std::string& path, const std::string& tmp, int width, int height,
               const std::vector<unsigned char>& rgb) {
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f)
        throw_io(path, detail::format("cannot create '%s': %s", tmp.c_str(), std::strerror(errno)));
    char message[kPngMessage] = "";
    const bool written = write_png_rows(f, width, height, rgb.data(), message);
    const bool closed = std::fclose(f) == 0;
    if (!written) throw_io(path, message);
    if (!closed)
        throw_io(path,
                 detail::format("closing '%s' failed: %s", tmp.c_str(), std::strerror(errno)));
}

std::optional<Image> read_png(const std::string& path) {
    PngImage png;
    auto corrupt = [&] {
        return Error(ErrorCode::CorruptData,
                     detail::format("cannot decode image '%s': %s", path.c_str(),
                                    png.image.message[0] ? png.image.message : "libpng refused it"));
    };
    if (!png_image_begin_read_from_file(&png.image, path.c_str())) throw corrupt();
    const size_t n = size_t(png.image.width) * size_t(png.image.height);
    FATHOM_THROW_IF(png.image.width == 0 || png.image.height == 0, CorruptData,
                    "cannot decode image '%s': bad size %ux%u", path.c_str(), png.image.width,
                    png.image.height);
    FATHOM_THROW_IF(n > k_max_pixels, Unsupported,
                    "cannot read image '%s': %ux%u exceeds the limit of %zu pixels", path.c_str(),
                    png.image.width, png.image.height, k_max_pixels);
    // 16-bit files go to OpenImageIO: libpng's simplified API would decode them with a
    // power-law gamma, where fathom takes 8- and 16-bit files alike to be sRGB-coded.
    if (png.image.format & PNG_FORMAT_FLAG_LINEAR) return std::nullopt;
    // 8-bit files hold sRGB-encoded colour, alpha not premultiplied.
    Image img(int(png.image.width), int(png.image.height));
    png.image.format = PNG_FORMAT_RGBA;
    std::vector<png_byte> buf(PNG_IMAGE_SIZE(png.image));
    if (!png_image_finish_read(&png.image, nullptr, buf.data(), 0, nullptr)) throw corrupt();
    float decode[256];
    for (int v = 0; v < 256; ++v) decode[v] = float(srgb_to_linear(double(v) / 255.0));
    for (size_t i = 0; i < n; ++i) {
        for (size_t c = 0; c < 3; ++c) img.rgba[i * 4 + c] = decode[buf[i * 4 + c]];
        img.rgba[i * 4 + 3] = float(buf[i * 4 + 3]) / 255.0f;
    }
    return img;
}

}  // namespace

void write_image(const std::string& path, const Image& image) {
    std::string ext;
    const FileKind kind = kind_of(path, &ext);
    FATHOM_THROW_IF(image.width <= 0 || image.height <= 0, InvalidArgument,
                    "cannot write image '%s': size %dx%d is empty", path.c_str(), image.width,
                    image.height);
    const size_t n = size_t(image.width) * size_t(image.height);
    FATHOM_THROW_IF(image.rgba.size() != n * 4, InvalidArgument,
                    "cannot write image '%s': %zu floats for a %dx%d RGBA image", path.c_str(),
                    image.rgba.size(), image.width, image.height);

    TempFileGuard tmp{temp_name(path, ext)};
    if (kind == FileKind::Exr) {
        char err[512] = "";
        if (oiio_module("write", path).write(tmp.path.c_str(), image.width, image.height, 4, 32,
                                             image.rgba.data(), 1, err, sizeof err) != 0)
            throw_io(path, err);
    } else {
        // 8- and 16-bit files hold sRGB-encoded RGB; the colour is already composited.
        auto encode = [&](auto& out, double scale) {
            using Code = typename std::remove_reference_t<decltype(out)>::value_type;
            out.resize(n * 3);
            for (size_t i = 0; i < n; ++i)
                for (size_t c = 0; c < 3; ++c)
                    out[i * 3 + c] = static_cast<Code>(
                        std::lround(unit(linear_to_srgb(unit(image.rgba[i * 4 + c]))) * scale));
        };
        if (kind == FileKind::Png) {
            static const SrgbEncoder8 srgb8;
            std::vector<unsigned char> encoded(n * 3);
            for (size_t i = 0; i < n; ++i)
                for (size_t c = 0; c < 3; ++c) encoded[i * 3 + c] = srgb8(image.rgba[i * 4 + c]);
            write_png(path, tmp.path, image.width, image.height, encoded);
        } else {
            std::vector<unsigned short> encoded;
            encode(encoded, 65535.0);
            char err[512] = "";
            if (oiio_module("write", path).write(tmp.path.c_str(), image.width, image.height, 3, 16,
                                                 encoded.data(), 0, err, sizeof err) != 0)
                throw_io(path, err);
        }
    }
    if (std::rename(tmp.path.c_str(), path.c_str()) != 0)
        throw_io(path, detail::format("renaming '%s' into place failed: %s", tmp.path.c_str(),
                                      std::strerror(errno)));
    tmp.armed = false;
}

void check_image_path(const std::string& path) {
    std::string ext;
    (void)kind_of(path, &ext);
    check_output_path(path);
}

Image read_image(const std::string& path) {
    std::error_code ec;
    const auto status = std::filesystem::status(path, ec);
    FATHOM_THROW_IF(!std::filesystem::exists(status), Io, "cannot read image '%s': no such file",
                    path.c_str());
    FATHOM_THROW_IF(std::filesystem::is_directory(status), Io,
                    "cannot read image '%s': it is a directory", path.c_str());
    FATHOM_THROW_IF(!std::filesystem::is_regular_file(status), Unsupported,
                    "cannot read image '%s': not a regular file (a pipe, socket or device)",
                    path.c_str());
    FATHOM_THROW_IF(!std::ifstream(path, std::ios::binary).good(), Io, "cannot read image '%s': %s",
                    path.c_str(), std::strerror(errno));

    if (check_png_structure(path))
        if (std::optional<Image> png = read_png(path)) return std::move(*png);

    FathomOiioPixels px{};
    char err[512] = "";
    const OiioModule& oiio = oiio_module("read", path);
    const int rc = oiio.read(path.c_str(), k_max_pixels, &px, err, sizeof err);
    if (rc != 0)
        throw Error(rc == FATHOM_OIIO_TOO_LARGE ? ErrorCode::Unsupported : ErrorCode::CorruptData,
                    detail::format("cannot %s image '%s': %s", rc == FATHOM_OIIO_TOO_LARGE ? "read" : "decode",
                                   path.c_str(), err));
    struct Release {
        const OiioModule& m;
        float* p;
        ~Release() { m.free(p); }
    } release{oiio, px.pixels};
    const int nch = px.channels;
    const size_t n = size_t(px.width) * size_t(px.height);
    const float* buf = px.pixels;
    const bool srgb = !px.is_float;
    auto decode = [srgb](float v) { return srgb ? float(srgb_to_linear(double(v))) : v; };
    Image img(px.width, px.height);
    for (size_t i = 0; i < n; ++i) {
        const float* s = &buf[i * size_t(nch)];
        float* d = &img.rgba[i * 4];
        if (nch <= 2) {
            d[0] = d[1] = d[2] = decode(s[0]);
            d[3] = nch == 2 ? s[1] : 1.0f;
        } else {
            for (int c = 0; c < 3; ++c) d[c] = decode(s[c]);
            d[3] = nch >= 4 ? s[3] : 1.0f;
        }
    }
    return img;
}

}  // namespace fathom
