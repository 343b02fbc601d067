#include <fathom/core/color.h>
#include <fathom/core/error.h>
#include <fathom/core/image.h>

#include <OpenImageIO/imageio.h>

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
#include <random>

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

// OIIO 2.4's PNG reader leaks when libpng longjmps out of a short read, and a truncated file
// is the common corrupt PNG; so walk the chunk structure first and refuse it before OIIO
// sees it. Files that are not PNG pass through.
void check_png_structure(const std::string& path) {
    static const unsigned char signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    std::ifstream f(path, std::ios::binary);
    unsigned char head[8];
    if (!f.read(reinterpret_cast<char*>(head), 8) || std::memcmp(head, signature, 8) != 0) return;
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
        if (type == "IEND") return;
        pos += 12 + length;
    }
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

    OIIO::TypeDesc type = OIIO::TypeDesc::FLOAT;
    int channels = 4;
    std::vector<unsigned char> bytes8;
    std::vector<unsigned short> bytes16;
    const void* data = image.rgba.data();
    if (kind == FileKind::Png || kind == FileKind::Tiff) {
        // 8- and 16-bit files hold sRGB-encoded RGB; the colour is already composited.
        channels = 3;
        const double scale = kind == FileKind::Png ? 255.0 : 65535.0;
        std::vector<double> encoded(n * 3);
        for (size_t i = 0; i < n; ++i)
            for (size_t c = 0; c < 3; ++c)
                encoded[i * 3 + c] =
                    std::lround(unit(linear_to_srgb(unit(image.rgba[i * 4 + c]))) * scale);
        if (kind == FileKind::Png) {
            type = OIIO::TypeDesc::UINT8;
            bytes8.assign(encoded.begin(), encoded.end());
            data = bytes8.data();
        } else {
            type = OIIO::TypeDesc::UINT16;
            bytes16.assign(encoded.begin(), encoded.end());
            data = bytes16.data();
        }
    }

    TempFileGuard tmp{temp_name(path, ext)};
    auto out = OIIO::ImageOutput::create(tmp.path);
    if (!out) throw_io(path, OIIO::geterror());
    OIIO::ImageSpec spec(image.width, image.height, channels, type);
    spec.attribute("oiio:ColorSpace", kind == FileKind::Exr ? "Linear" : "sRGB");
    if (kind == FileKind::Exr) spec.alpha_channel = 3;
    if (!out->open(tmp.path, spec)) throw_io(path, out->geterror());
    if (!out->write_image(type, data)) {
        const std::string err = out->geterror();
        out->close();
        throw_io(path, err);
    }
    if (!out->close()) throw_io(path, out->geterror());
    out.reset();
    if (std::rename(tmp.path.c_str(), path.c_str()) != 0)
        throw_io(path, detail::format("renaming '%s' into place failed: %s", tmp.path.c_str(),
                                      std::strerror(errno)));
    tmp.armed = false;
}

Image read_image(const std::string& path) {
    std::error_code ec;
    const auto status = std::filesystem::status(path, ec);
    FATHOM_THROW_IF(!std::filesystem::exists(status), Io, "cannot read image '%s': no such file",
                    path.c_str());
    FATHOM_THROW_IF(std::filesystem::is_directory(status), Io,
                    "cannot read image '%s': it is a directory", path.c_str());
    FATHOM_THROW_IF(!std::ifstream(path, std::ios::binary).good(), Io, "cannot read image '%s': %s",
                    path.c_str(), std::strerror(errno));

    check_png_structure(path);

    // Keep PNG/TIFF alpha as stored: Image holds colour that is not premultiplied.
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);
    auto in = OIIO::ImageInput::open(path, &config);
    if (!in) {
        const std::string err = OIIO::geterror();
        throw Error(ErrorCode::CorruptData,
                    detail::format("cannot decode image '%s': %s", path.c_str(),
                                   err.empty() ? "not a recognised image file" : err.c_str()));
    }
    const OIIO::ImageSpec spec = in->spec();
    const int nch = spec.nchannels;
    FATHOM_THROW_IF(spec.width <= 0 || spec.height <= 0 || nch <= 0 || spec.depth != 1, CorruptData,
                    "cannot decode image '%s': bad size %dx%dx%d with %d channels", path.c_str(),
                    spec.width, spec.height, spec.depth, nch);
    const size_t n = size_t(spec.width) * size_t(spec.height);
    FATHOM_THROW_IF(n > k_max_pixels, Unsupported,
                    "cannot read image '%s': %dx%d exceeds the limit of %zu pixels", path.c_str(),
                    spec.width, spec.height, k_max_pixels);

    std::vector<float> buf(n * size_t(nch));
    if (!in->read_image(0, 0, 0, nch, OIIO::TypeDesc::FLOAT, buf.data())) {
        const std::string err = in->geterror();
        throw Error(ErrorCode::CorruptData,
                    detail::format("cannot decode image '%s': %s", path.c_str(),
                                   err.empty() ? "read failed" : err.c_str()));
    }
    in->close();

    const bool srgb = !spec.format.is_floating_point();
    auto decode = [srgb](float v) { return srgb ? float(srgb_to_linear(double(v))) : v; };
    Image img(spec.width, spec.height);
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
