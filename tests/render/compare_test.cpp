#include <fathom/core/color.h>
#include <fathom/core/error.h>
#include <fathom/render/compare.h>

#include <gtest/gtest.h>

#include <cmath>

namespace fathom {
namespace {

Image filled(int w, int h, Vec3d rgb) {
    Image img(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = img.pixel(x, y);
            p[0] = float(rgb.x);
            p[1] = float(rgb.y);
            p[2] = float(rgb.z);
            p[3] = 1.0f;
        }
    return img;
}

Vec3d as_float(Vec3d v) {
    return {double(float(v.x)), double(float(v.y)), double(float(v.z))};
}

TEST(CompareImages, IdenticalImagesHaveNoError) {
    Image a(13, 7);
    for (size_t i = 0; i < a.rgba.size(); ++i) a.rgba[i] = float(i % 11) / 10.0f;
    const ImageDiff d = compare_images(a, a);
    EXPECT_EQ(d.width, 13);
    EXPECT_EQ(d.height, 7);
    ASSERT_EQ(d.per_pixel.size(), 13u * 7u);
    EXPECT_EQ(d.delta_e_rms, 0.0);
    EXPECT_EQ(d.delta_e6, 0.0);
    EXPECT_EQ(d.delta_e_max, 0.0);
    for (float v : d.per_pixel) EXPECT_EQ(v, 0.0f);
}

TEST(CompareImages, PureColourDifferenceIsDeltaE) {
    const Vec3d ca{0.8, 0.2, 0.1}, cb{0.3, 0.5, 0.6};
    const ImageDiff d = compare_images(filled(5, 4, ca), filled(5, 4, cb));
    // The images hold floats, so compare against the colours as stored.
    const double want = delta_e(linear_rgb_to_luv(as_float(ca)), linear_rgb_to_luv(as_float(cb)));
    ASSERT_GT(want, 6.0);
    EXPECT_NEAR(d.delta_e_rms, want, 1e-9 * want);
    EXPECT_NEAR(d.delta_e_max, want, 1e-9 * want);
    EXPECT_EQ(d.delta_e6, 1.0);
    for (float v : d.per_pixel) EXPECT_NEAR(v, want, 1e-5 * want);
}

TEST(CompareImages, AlphaIsIgnoredAndColourClamped) {
    Image a = filled(2, 1, {0.5, 0.5, 0.5});
    Image b = a;
    b.pixel(0, 0)[3] = 0.0f;
    EXPECT_EQ(compare_images(a, b).delta_e_max, 0.0);
    // Over-range values compare as the displayable 1, NaN as 0: never NaN out.
    a.pixel(1, 0)[0] = 4.0f;
    b.pixel(1, 0)[0] = 1.0f;
    EXPECT_EQ(compare_images(a, b).delta_e_max, 0.0);
    a.pixel(0, 0)[1] = std::nanf("");
    const ImageDiff d = compare_images(a, b);
    EXPECT_FALSE(std::isnan(d.delta_e_rms));
    EXPECT_GT(d.delta_e_max, 0.0);
}

TEST(CompareImages, DeltaE6CountsPixelsAboveSix) {
    // Reference mid-grey; 3 of 10 pixels get a large change, 2 a small one, 5 none.
    const Vec3d grey{0.2, 0.2, 0.2};
    const Image ref = filled(10, 1, grey);
    Image test = ref;
    const Vec3d big{0.2, 0.35, 0.2}, small{0.205, 0.2, 0.2};
    const Vec3d luv_grey = linear_rgb_to_luv(as_float(grey));
    const double de_big = delta_e(linear_rgb_to_luv(as_float(big)), luv_grey);
    const double de_small = delta_e(linear_rgb_to_luv(as_float(small)), luv_grey);
    ASSERT_GT(de_big, 6.5);  // the crafted colours sit clearly on either side of 6
    ASSERT_LT(de_small, 5.5);
    ASSERT_GT(de_small, 0.1);
    for (int x : {1, 4, 8}) {
        float* p = test.pixel(x, 0);
        p[0] = float(big.x), p[1] = float(big.y), p[2] = float(big.z);
    }
    for (int x : {2, 9}) {
        float* p = test.pixel(x, 0);
        p[0] = float(small.x), p[1] = float(small.y), p[2] = float(small.z);
    }
    const ImageDiff d = compare_images(test, ref);
    EXPECT_DOUBLE_EQ(d.delta_e6, 0.3);
    EXPECT_NEAR(d.delta_e_max, de_big, 1e-9);
    const double rms = std::sqrt((3 * de_big * de_big + 2 * de_small * de_small) / 10);
    EXPECT_NEAR(d.delta_e_rms, rms, 1e-9 * rms);
    int above = 0;
    for (float v : d.per_pixel) above += v > 6.0f;
    EXPECT_EQ(above, 3);
}

TEST(CompareImages, SizeMismatchThrows) {
    try {
        compare_images(Image(4, 4), Image(4, 5));
        FAIL() << "expected an error";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ErrorCode::InvalidArgument);
    }
    Image broken(2, 2);
    broken.rgba.pop_back();
    EXPECT_THROW(compare_images(broken, Image(2, 2)), Error);
}

TEST(CompareImages, EmptyImagesCompareEqual) {
    const ImageDiff d = compare_images(Image(), Image());
    EXPECT_EQ(d.delta_e_rms, 0.0);
    EXPECT_EQ(d.delta_e6, 0.0);
    EXPECT_TRUE(d.per_pixel.empty());
}

TEST(DeltaEHeatmap, RampsBlackRedYellowWhite) {
    ImageDiff d;
    d.width = 5;
    d.height = 1;
    d.per_pixel = {0.0f, 4.0f, 8.0f, 12.0f, 100.0f};
    const Image h = delta_e_heatmap(d, 12.0);
    ASSERT_EQ(h.width, 5);
    ASSERT_EQ(h.height, 1);
    auto expect_rgb = [&](int x, Vec3d want) {
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(h.pixel(x, 0)[c], want[c], 1e-6) << x;
    };
    expect_rgb(0, {0, 0, 0});
    expect_rgb(1, {1, 0, 0});  // a third of the way: red
    expect_rgb(2, {1, 1, 0});  // two thirds: yellow
    expect_rgb(3, {1, 1, 1});  // max_de: white
    expect_rgb(4, {1, 1, 1});  // beyond: still white
    for (int x = 0; x < 5; ++x) EXPECT_EQ(h.pixel(x, 0)[3], 1.0f);
    // Brightness never decreases with ΔE.
    double prev = -1;
    for (int i = 0; i <= 120; ++i) {
        ImageDiff one;
        one.width = one.height = 1;
        one.per_pixel = {float(i) / 10.0f};
        const Image img = delta_e_heatmap(one, 12.0);
        const float* p = img.pixel(0, 0);
        const double sum = double(p[0]) + p[1] + p[2];
        EXPECT_GE(sum, prev);
        prev = sum;
    }
    EXPECT_THROW(delta_e_heatmap(d, 0.0), Error);
}


// SSIM on display luma: constant images have zero variance, so SSIM reduces to the luminance
// term (2·μa·μb + C1) / (μa² + μb² + C1) with μ the sRGB-encoded grey level.
TEST(Ssim, ConstantImagesGiveTheLuminanceTerm) {
    const Image a = filled(20, 12, srgb_to_linear(Vec3d{0.5, 0.5, 0.5}));
    const Image b = filled(20, 12, srgb_to_linear(Vec3d{0.25, 0.25, 0.25}));
    const double c1 = 1e-4;
    const double expected = (2 * 0.5 * 0.25 + c1) / (0.25 + 0.0625 + c1);
    EXPECT_NEAR(ssim(a, b), expected, 1e-5);
    EXPECT_NEAR(ssim(b, a), expected, 1e-5);
    EXPECT_NEAR(ssim(a, a), 1.0, 1e-12);
}

TEST(Ssim, InvertedStructureScoresBelowNoiseAndNoiseBelowIdentity) {
    Image checker(32, 32), inverse(32, 32), noisy(32, 32);
    uint32_t state = 12345;
    for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 32; ++x) {
            const float v = ((x / 2 + y / 2) % 2) ? 0.8f : 0.1f;
            state = state * 1664525u + 1013904223u;
            const float noise = 0.05f * (float(state >> 8) / float(1 << 24) - 0.5f);
            for (int c = 0; c < 3; ++c) {
                checker.pixel(x, y)[c] = v;
                inverse.pixel(x, y)[c] = 0.9f - v;
                noisy.pixel(x, y)[c] = v + noise;
            }
            checker.pixel(x, y)[3] = inverse.pixel(x, y)[3] = noisy.pixel(x, y)[3] = 1;
        }
    const double s_noisy = ssim(noisy, checker), s_inverse = ssim(inverse, checker);
    EXPECT_LT(s_noisy, 1.0 - 1e-4);
    EXPECT_GT(s_noisy, 0.9);
    EXPECT_LT(s_inverse, 0.0);  // anticorrelated structure
}

TEST(Ssim, SizeMismatchThrows) {
    EXPECT_THROW(ssim(Image(4, 4), Image(4, 5)), Error);
}

}  // namespace
}  // namespace fathom
