#include <fathom/core/color.h>
#include <fathom/core/error.h>
#include <fathom/core/image.h>

#include "test_util.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <string>
#include <vector>

namespace fathom {
namespace {

namespace fs = std::filesystem;

// A fresh scratch directory per test, so that directory listings are meaningful.
class ImageFiles : public ::testing::Test {
  protected:
    void SetUp() override { m_dir = test::scratch_dir("image"); }
    void TearDown() override {
        std::error_code ec;
        fs::remove_all(m_dir, ec);
    }
    std::string path(const std::string& name) const { return (m_dir / name).string(); }
    std::set<std::string> listing() const {
        std::set<std::string> names;
        for (const auto& e : fs::directory_iterator(m_dir))
            names.insert(e.path().filename().string());
        return names;
    }
    fs::path m_dir;
};

// A test pattern with every channel distinct, including values outside [0, 1] for EXR.
Image pattern(int w, int h) {
    Image img(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = img.pixel(x, y);
            p[0] = float(x) / float(w - 1);
            p[1] = float(y) / float(h - 1);
            p[2] = float((x * 7 + y * 13) % 17) / 16.0f;
            p[3] = float((x + y) % 5) / 4.0f;
        }
    return img;
}

ErrorCode code_of(const std::function<void()>& f) {
    try {
        f();
    } catch (const Error& e) {
        return e.code();
    }
    ADD_FAILURE() << "no fathom::Error thrown";
    return ErrorCode::Unsupported;
}

TEST_F(ImageFiles, PngRoundTripWithinOneSrgbStep) {
    const Image img = pattern(37, 21);
    write_image(path("a.png"), img);
    const Image back = read_image(path("a.png"));
    ASSERT_EQ(back.width, img.width);
    ASSERT_EQ(back.height, img.height);
    for (size_t i = 0; i < img.rgba.size(); i += 4) {
        for (size_t c = 0; c < 3; ++c)
            EXPECT_NEAR(linear_to_srgb(back.rgba[i + c]), linear_to_srgb(img.rgba[i + c]),
                        0.5 / 255 + 1e-6);
        EXPECT_EQ(back.rgba[i + 3], 1.0f);  // PNG stores RGB only
    }
    EXPECT_EQ(listing(), std::set<std::string>{"a.png"});
}

// The 8-bit codes a PNG holds are lround(linear_to_srgb(v) · 255) of each value clamped to
// [0, 1] (NaN as 0), also for the floats on either side of every code boundary, where a table
// that approximated the formula would go wrong.
TEST_F(ImageFiles, PngCodesAreTheSrgbFormulaAtEveryBoundary) {
    std::vector<float> values = {0.0f, 1.0f, -0.5f, 2.0f, std::nanf(""), 1e-30f, 0.9999999f};
    for (int k = 0; k < 255; ++k) {
        // The boundary between codes k and k + 1 in linear terms, and its float neighbours.
        const float b = float(srgb_to_linear((k + 0.5) / 255.0));
        float f = b;
        for (int i = 0; i < 3; ++i) f = std::nextafter(f, -1.0f);
        for (int i = 0; i < 7; ++i, f = std::nextafter(f, 2.0f)) values.push_back(f);
    }
    const int w = 64, h = int((values.size() + w - 1) / w);
    Image img(w, h);
    for (size_t i = 0; i < size_t(w) * size_t(h); ++i)
        for (int c = 0; c < 3; ++c) img.rgba[i * 4 + c] = values[(i * 3 + c) % values.size()];
    write_image(path("codes.png"), img);
    const Image back = read_image(path("codes.png"));
    ASSERT_EQ(back.width, w);
    const auto code = [](double v) {
        const double u = v > 0.0 ? (v < 1.0 ? v : 1.0) : 0.0;
        return std::lround(std::clamp(linear_to_srgb(u), 0.0, 1.0) * 255.0);
    };
    for (size_t i = 0; i < size_t(w) * size_t(h); ++i)
        for (int c = 0; c < 3; ++c)
            ASSERT_EQ(code(back.rgba[i * 4 + c]), code(img.rgba[i * 4 + c]))
                << "value " << img.rgba[i * 4 + c] << " (pixel " << i << ", channel " << c << ")";
}

TEST_F(ImageFiles, ExrRoundTripIsExact) {
    Image img = pattern(16, 9);
    img.pixel(3, 4)[0] = 7.25f;  // HDR and tiny values survive
    img.pixel(5, 1)[2] = 1e-6f;
    write_image(path("a.exr"), img);
    const Image back = read_image(path("a.exr"));
    ASSERT_EQ(back.width, img.width);
    ASSERT_EQ(back.height, img.height);
    EXPECT_EQ(back.rgba, img.rgba);
}

TEST_F(ImageFiles, TiffRoundTripWithinOneSixteenBitStep) {
    const Image img = pattern(19, 23);
    for (const char* name : {"a.tif", "b.TIFF"}) {
        write_image(path(name), img);
        const Image back = read_image(path(name));
        ASSERT_EQ(back.width, img.width);
        ASSERT_EQ(back.height, img.height);
        for (size_t i = 0; i < img.rgba.size(); i += 4)
            for (size_t c = 0; c < 3; ++c)
                EXPECT_NEAR(linear_to_srgb(back.rgba[i + c]), linear_to_srgb(img.rgba[i + c]),
                            1.0 / 65535);
    }
    EXPECT_EQ(listing(), (std::set<std::string>{"a.tif", "b.TIFF"}));
}

// The files themselves hold sRGB codes (PNG, TIFF) and linear floats (EXR), read back raw.
TEST_F(ImageFiles, FilesHoldTheDocumentedEncoding) {
    Image img(1, 1);
    const float linear_red = float(srgb_to_linear(0.6));  // sRGB 0.6 is code 153 of 255
    img.rgba = {linear_red, 1.0f, 0.0f, 0.5f};
    write_image(path("e.png"), img);
    write_image(path("e.tif"), img);
    write_image(path("e.exr"), img);
    struct Want {
        const char* name;
        OIIO::TypeDesc::BASETYPE type;
        int channels;
    };
    for (const Want& w :
         {Want{"e.png", OIIO::TypeDesc::UINT8, 3}, Want{"e.tif", OIIO::TypeDesc::UINT16, 3},
          Want{"e.exr", OIIO::TypeDesc::FLOAT, 4}}) {
        auto in = OIIO::ImageInput::open(path(w.name));
        ASSERT_TRUE(in) << OIIO::geterror();
        EXPECT_EQ(in->spec().format.basetype, w.type) << w.name;
        ASSERT_EQ(in->spec().nchannels, w.channels) << w.name;
        float raw[4] = {};
        ASSERT_TRUE(in->read_image(0, 0, 0, w.channels, OIIO::TypeDesc::FLOAT, raw));
        const double code_step = w.type == OIIO::TypeDesc::UINT8    ? 1.0 / 255
                                 : w.type == OIIO::TypeDesc::UINT16 ? 1.0 / 65535
                                                                    : 0.0;
        const double red = w.type == OIIO::TypeDesc::FLOAT ? linear_red : 0.6;
        EXPECT_NEAR(raw[0], red, code_step / 2 + 1e-7) << w.name;
        EXPECT_EQ(raw[1], 1.0f) << w.name;
        EXPECT_EQ(raw[2], 0.0f) << w.name;
        if (w.channels == 4) {
            EXPECT_EQ(raw[3], 0.5f) << w.name;
        }
    }
}

TEST_F(ImageFiles, ExtensionIsCaseInsensitive) {
    write_image(path("UPPER.PNG"), pattern(4, 4));
    EXPECT_EQ(read_image(path("UPPER.PNG")).width, 4);
    EXPECT_EQ(listing(), std::set<std::string>{"UPPER.PNG"});
}

TEST_F(ImageFiles, PngClampsOutOfRange) {
    Image img(2, 1);
    img.pixel(0, 0)[0] = 5.0f;
    img.pixel(0, 0)[1] = -1.0f;
    img.pixel(1, 0)[2] = std::nanf("");
    write_image(path("c.png"), img);
    const Image back = read_image(path("c.png"));
    EXPECT_EQ(back.pixel(0, 0)[0], 1.0f);
    EXPECT_EQ(back.pixel(0, 0)[1], 0.0f);
    EXPECT_EQ(back.pixel(1, 0)[2], 0.0f);
}

TEST_F(ImageFiles, UnknownExtensionRejected) {
    try {
        write_image(path("a.jpg"), pattern(4, 4));
        FAIL() << "expected an error";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ErrorCode::InvalidArgument);
        const std::string msg = e.what();
        EXPECT_NE(msg.find("a.jpg"), std::string::npos) << msg;
        EXPECT_NE(msg.find(".png"), std::string::npos) << msg;
        EXPECT_NE(msg.find(".exr"), std::string::npos) << msg;
        EXPECT_NE(msg.find(".tif"), std::string::npos) << msg;
    }
    EXPECT_EQ(code_of([&] { write_image(path("noext"), pattern(4, 4)); }),
              ErrorCode::InvalidArgument);
    EXPECT_TRUE(listing().empty());
}

TEST_F(ImageFiles, FailedWriteLeavesNoFiles) {
    // Renaming onto a directory fails after the temporary file has been written.
    fs::create_directories(m_dir / "taken.png");
    EXPECT_EQ(code_of([&] { write_image(path("taken.png"), pattern(4, 4)); }), ErrorCode::Io);
    EXPECT_EQ(listing(), std::set<std::string>{"taken.png"});
    EXPECT_TRUE(fs::is_empty(m_dir / "taken.png"));
    // A directory that does not exist: nothing can be created at all.
    EXPECT_EQ(code_of([&] { write_image(path("missing/a.exr"), pattern(4, 4)); }), ErrorCode::Io);
    EXPECT_EQ(listing(), std::set<std::string>{"taken.png"});
}

TEST_F(ImageFiles, OverwriteReplacesWholeFile) {
    write_image(path("o.png"), pattern(40, 40));
    write_image(path("o.png"), pattern(3, 2));
    const Image back = read_image(path("o.png"));
    EXPECT_EQ(back.width, 3);
    EXPECT_EQ(back.height, 2);
    EXPECT_EQ(listing(), std::set<std::string>{"o.png"});
}

TEST_F(ImageFiles, MissingFileIsIo) {
    EXPECT_EQ(code_of([&] { read_image(path("nope.png")); }), ErrorCode::Io);
}

TEST_F(ImageFiles, TruncatedPngIsCorrupt) {
    write_image(path("t.png"), pattern(64, 64));
    const auto size = fs::file_size(path("t.png"));
    fs::resize_file(path("t.png"), size / 2);
    EXPECT_EQ(code_of([&] { read_image(path("t.png")); }), ErrorCode::CorruptData);
    // Only the signature and part of the header.
    fs::resize_file(path("t.png"), 12);
    EXPECT_EQ(code_of([&] { read_image(path("t.png")); }), ErrorCode::CorruptData);
}

TEST_F(ImageFiles, DamagedPngIsCorrupt) {
    write_image(path("d.png"), pattern(64, 64));
    const auto size = fs::file_size(path("d.png"));
    std::string bytes(size, '\0');
    std::ifstream(path("d.png"), std::ios::binary).read(bytes.data(), std::streamsize(size));
    // Flip bits in the middle of the image data: libpng's CRC check catches it.
    for (size_t i = size / 2; i < size / 2 + 16; ++i) bytes[i] = char(bytes[i] ^ 0x5a);
    std::ofstream(path("d.png"), std::ios::binary).write(bytes.data(), std::streamsize(size));
    EXPECT_EQ(code_of([&] { read_image(path("d.png")); }), ErrorCode::CorruptData);
    // A chunk length far past the end of the file.
    bytes[8] = char(0x7f);
    std::ofstream(path("d.png"), std::ios::binary).write(bytes.data(), std::streamsize(size));
    EXPECT_EQ(code_of([&] { read_image(path("d.png")); }), ErrorCode::CorruptData);
}

TEST_F(ImageFiles, TruncatedExrAndTiffAreCorrupt) {
    for (const char* name : {"t.exr", "t.tif"}) {
        write_image(path(name), pattern(64, 64));
        fs::resize_file(path(name), fs::file_size(path(name)) / 2);
        EXPECT_EQ(code_of([&] { read_image(path(name)); }), ErrorCode::CorruptData) << name;
    }
}

TEST_F(ImageFiles, GarbageIsCorrupt) {
    {
        std::ofstream f(path("g.png"), std::ios::binary);
        for (int i = 0; i < 4096; ++i) f.put(char((i * 2654435761u) >> 24));
    }
    EXPECT_EQ(code_of([&] { read_image(path("g.png")); }), ErrorCode::CorruptData);
    { std::ofstream f(path("empty.exr"), std::ios::binary); }
    EXPECT_EQ(code_of([&] { read_image(path("empty.exr")); }), ErrorCode::CorruptData);
}

// Writes a file with OIIO directly, to cover inputs fathom itself never writes.
void write_raw(const std::string& file, int w, int h, int nch, const std::vector<uint8_t>& px) {
    auto out = OIIO::ImageOutput::create(file);
    ASSERT_TRUE(out) << OIIO::geterror();
    OIIO::ImageSpec spec(w, h, nch, OIIO::TypeDesc::UINT8);
    if (nch == 2 || nch == 4) spec.alpha_channel = nch - 1;
    spec.attribute("oiio:UnassociatedAlpha", 1);  // store the bytes as given
    ASSERT_TRUE(out->open(file, spec)) << out->geterror();
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data())) << out->geterror();
    ASSERT_TRUE(out->close());
}

TEST_F(ImageFiles, ChannelCounts) {
    const double half = srgb_to_linear(128.0 / 255.0);
    const double quarter = srgb_to_linear(64.0 / 255.0);
    {
        write_raw(path("g1.png"), 1, 1, 1, {128});
        const Image img = read_image(path("g1.png"));
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(img.rgba[size_t(c)], half, 1e-6);
        EXPECT_EQ(img.rgba[3], 1.0f);
    }
    {
        write_raw(path("g2.png"), 1, 1, 2, {128, 51});
        const Image img = read_image(path("g2.png"));
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(img.rgba[size_t(c)], half, 1e-6);
        EXPECT_NEAR(img.rgba[3], 51.0 / 255.0, 1e-6);  // alpha is not sRGB-encoded
    }
    {
        write_raw(path("c3.png"), 1, 1, 3, {128, 64, 255});
        const Image img = read_image(path("c3.png"));
        EXPECT_NEAR(img.rgba[0], half, 1e-6);
        EXPECT_NEAR(img.rgba[1], quarter, 1e-6);
        EXPECT_NEAR(img.rgba[2], 1.0, 1e-6);
        EXPECT_EQ(img.rgba[3], 1.0f);
    }
    {
        // Unassociated alpha as stored: the colour is not divided or multiplied by it.
        write_raw(path("c4.png"), 1, 1, 4, {128, 64, 255, 102});
        const Image img = read_image(path("c4.png"));
        EXPECT_NEAR(img.rgba[0], half, 1e-6);
        EXPECT_NEAR(img.rgba[1], quarter, 1e-6);
        EXPECT_NEAR(img.rgba[2], 1.0, 1e-6);
        EXPECT_NEAR(img.rgba[3], 102.0 / 255.0, 1e-6);
    }
}

TEST_F(ImageFiles, SixteenBitPngIsDecodedToLinear) {
    // fathom writes 8-bit PNGs only (through libpng); 16-bit ones, from other tools, are
    // sRGB-coded like 8-bit ones, with the alpha as stored.
    const std::string file = path("w16.png");
    {
        auto out = OIIO::ImageOutput::create(file);
        ASSERT_TRUE(out) << OIIO::geterror();
        OIIO::ImageSpec spec(1, 1, 4, OIIO::TypeDesc::UINT16);
        spec.alpha_channel = 3;
        spec.attribute("oiio:UnassociatedAlpha", 1);
        spec.attribute("oiio:ColorSpace", "sRGB");
        const uint16_t px[4] = {32768, 16384, 65535, 40000};
        ASSERT_TRUE(out->open(file, spec)) << out->geterror();
        ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT16, px)) << out->geterror();
        ASSERT_TRUE(out->close());
    }
    const Image img = read_image(file);
    // A power-law 2.2 decoding would be off by 3.6e-3 in the red and 3.5e-3 in the green.
    EXPECT_NEAR(img.rgba[0], srgb_to_linear(32768.0 / 65535.0), 1e-6);
    EXPECT_NEAR(img.rgba[1], srgb_to_linear(16384.0 / 65535.0), 1e-6);
    EXPECT_NEAR(img.rgba[2], 1.0, 1e-6);
    EXPECT_NEAR(img.rgba[3], 40000.0 / 65535.0, 1e-6);
}

TEST_F(ImageFiles, EmptyImageRejected) {
    EXPECT_EQ(code_of([&] { write_image(path("e.png"), Image()); }), ErrorCode::InvalidArgument);
    EXPECT_TRUE(listing().empty());
}

}  // namespace
}  // namespace fathom
