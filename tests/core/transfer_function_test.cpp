#include <fathom/core/color.h>
#include <fathom/core/error.h>
#include <fathom/core/transfer_function.h>

#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <limits>
#include <string>

namespace fathom {
namespace {

namespace fs = std::filesystem;

// Exact piecewise-linear arithmetic on small numbers: only rounding error is left.
constexpr double k_tol = 1e-12;
// Overlapping components are resampled; their colour is guaranteed within 1e-3 per channel.
constexpr double k_mix_tol = 2e-3;

void expect_error(const std::function<void()>& f, ErrorCode code,
                  std::initializer_list<const char*> in_message) {
    try {
        f();
        ADD_FAILURE() << "no fathom::Error thrown";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), code) << error_code_name(e.code()) << ": " << e.what();
        const std::string msg = e.what();
        for (const char* s : in_message)
            EXPECT_NE(msg.find(s), std::string::npos) << "'" << s << "' not in: " << msg;
    }
}

TfPoint pt(double v, double a, Vec3d rgb = {1, 1, 1}) {
    return {v, rgb, a};
}

// ---- evaluation ----------------------------------------------------------------------------

TEST(TransferFunction, EvaluatesPiecewiseLinearly) {
    const TransferFunction tf({pt(100, 0.8, {0, 1, 0}), pt(0, 0.0, {1, 0, 0})});  // unsorted
    EXPECT_NEAR(tf.evaluate(0).a, 0.0, k_tol);
    EXPECT_NEAR(tf.evaluate(25).a, 0.2, k_tol);
    EXPECT_NEAR(tf.evaluate(100).a, 0.8, k_tol);
    EXPECT_NEAR(tf.evaluate(25).r, 0.75, k_tol);
    EXPECT_NEAR(tf.evaluate(25).g, 0.25, k_tol);
    // Constant continuation outside the points.
    EXPECT_EQ(tf.evaluate(-1e6).a, 0.0);
    EXPECT_EQ(tf.evaluate(-1e6).r, 1.0);
    EXPECT_NEAR(tf.evaluate(1e6).a, 0.8, k_tol);
    EXPECT_EQ(tf.evaluate(1e6).g, 1.0);
    ASSERT_EQ(tf.points().size(), 2u);
    EXPECT_LT(tf.points()[0].value, tf.points()[1].value);
}

TEST(TransferFunction, EqualValuesMakeAStep) {
    // At the step value the later point holds; just below it, the earlier one.
    const TransferFunction tf({pt(0, 0.0), pt(10, 0.2), pt(10, 0.9), pt(20, 0.9)});
    EXPECT_NEAR(tf.evaluate(5).a, 0.1, k_tol);
    EXPECT_NEAR(tf.evaluate(10 - 1e-9).a, 0.2, 1e-9);
    EXPECT_EQ(tf.evaluate(10).a, 0.9);
    EXPECT_EQ(tf.evaluate(15).a, 0.9);
    // A step at the first and at the last value.
    const TransferFunction edges({pt(0, 0.1), pt(0, 0.5), pt(5, 0.5), pt(5, 0.0)});
    EXPECT_EQ(edges.evaluate(-1).a, 0.1);
    EXPECT_EQ(edges.evaluate(0).a, 0.5);
    EXPECT_EQ(edges.evaluate(4.99).a, 0.5);
    EXPECT_EQ(edges.evaluate(5).a, 0.0);
    EXPECT_EQ(edges.evaluate(6).a, 0.0);
}

TEST(TransferFunction, NeverProducesNaN) {
    const TransferFunction tf({pt(0, 0.0), pt(10, 1.0)});
    for (double v :
         {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
          -std::numeric_limits<double>::infinity(), -32768.0, 32767.0}) {
        const Rgba c = tf.evaluate(v);
        EXPECT_FALSE(std::isnan(c.r) || std::isnan(c.g) || std::isnan(c.b) || std::isnan(c.a)) << v;
    }
}

TEST(TransferFunction, ConstructorValidates) {
    expect_error([] { TransferFunction(std::vector<TfPoint>{}); }, ErrorCode::InvalidArgument, {});
    expect_error([] { TransferFunction({pt(0, 1.5)}); }, ErrorCode::InvalidArgument, {"alpha"});
    expect_error([] { TransferFunction({pt(std::nan(""), 0.5)}); }, ErrorCode::InvalidArgument, {});
    expect_error(
        [] {
            TransferFunction({pt(0, 0.5, {std::nan(""), 0, 0})});
        },
        ErrorCode::InvalidArgument, {});
    expect_error([] { TransferFunction({pt(0, 0.5)}, 0.0); }, ErrorCode::InvalidArgument, {});
}

TEST(TransferFunction, DefaultIsEmptyAndTransparent) {
    const TransferFunction tf;
    EXPECT_EQ(tf.evaluate(0).a, 0.0);
    EXPECT_TRUE(tf.transparent_over(-1e9, 1e9));
    EXPECT_TRUE(tf.points().empty());
}

TEST(TransferFunction, TransparentOver) {
    // 0 up to 100, a hidden triangle on [200, 300], 0 to 400, then a step up at 400.
    const TransferFunction tf(
        {pt(0, 0), pt(100, 0), pt(200, 0), pt(250, 0.3), pt(300, 0), pt(400, 0), pt(400, 0.5)});
    EXPECT_TRUE(tf.transparent_over(-1000, 199));
    EXPECT_TRUE(tf.transparent_over(-1000, 200));
    EXPECT_FALSE(tf.transparent_over(150, 350));  // zero at both ends, not inside
    EXPECT_FALSE(tf.transparent_over(199, 201));
    EXPECT_TRUE(tf.transparent_over(300, 399.999));
    EXPECT_FALSE(tf.transparent_over(300, 400));  // the step's later point holds at 400
    EXPECT_FALSE(tf.transparent_over(400, 1e6));
    EXPECT_TRUE(tf.transparent_over(350, 350));
    EXPECT_TRUE(tf.transparent_over(350, 310));  // reversed bounds are accepted
    // A step down: zero from 10 on, although the earlier point at 10 is opaque.
    const TransferFunction down({pt(0, 0.5), pt(10, 0.5), pt(10, 0), pt(20, 0)});
    EXPECT_TRUE(down.transparent_over(10, 50));
    EXPECT_FALSE(down.transparent_over(9.9, 50));
    EXPECT_FALSE(down.transparent_over(std::nan(""), 50));
}

TEST(TransferFunction, ConstantOver) {
    const TransferFunction tf({pt(0, 0, {1, 0, 0}), pt(10, 0.5, {1, 0, 0}), pt(20, 0.5, {1, 0, 0}),
                               pt(30, 0.5, {0, 0, 1}), pt(40, 0.0)});
    EXPECT_TRUE(tf.constant_over(10, 20));
    EXPECT_TRUE(tf.constant_over(12, 18));
    EXPECT_FALSE(tf.constant_over(9, 20));   // alpha changes
    EXPECT_FALSE(tf.constant_over(15, 25));  // colour changes, alpha does not
    EXPECT_TRUE(tf.constant_over(50, 1e6));  // constant continuation
    EXPECT_TRUE(tf.constant_over(-1e6, 0));
    EXPECT_FALSE(tf.constant_over(-1e6, 0.1));
}

// ---- presets (ANCHORS.md) ------------------------------------------------------------------

TEST(TransferFunctionPresets, ListsFive) {
    const auto names = TransferFunction::preset_names();
    EXPECT_EQ(names, (std::vector<std::string>{"bodybag", "skin", "bone", "vessels", "soft"}));
    for (const auto& n : names) {
        const TransferFunction tf = TransferFunction::preset(n);
        EXPECT_EQ(tf.name(), n);
        EXPECT_EQ(tf.reference_step_mm(), 1.0);
        EXPECT_FALSE(tf.points().empty());
        EXPECT_TRUE(tf.transparent_over(-1024, -800)) << n;  // air is always clear
        EXPECT_FALSE(tf.transparent_over(-1024, 3071)) << n;
        for (const TfPoint& p : tf.points()) {
            EXPECT_GE(p.alpha, 0.0);
            EXPECT_LE(p.alpha, 1.0);
        }
        EXPECT_EQ(TransferFunction::load(n).points().size(), tf.points().size());
    }
    expect_error([] { TransferFunction::preset("bones"); }, ErrorCode::InvalidArgument,
                 {"bones", "bodybag", "vessels"});
    expect_error([] { TransferFunction::load("bones"); }, ErrorCode::InvalidArgument,
                 {"bones", "skin"});
}

TEST(TransferFunctionPresets, BoneMatchesAnchors) {
    const TransferFunction tf = TransferFunction::preset("bone");
    EXPECT_EQ(tf.evaluate(200).a, 0.0);
    EXPECT_TRUE(tf.transparent_over(-1024, 200));
    EXPECT_NEAR(tf.evaluate(450).a, 0.4, k_tol);
    EXPECT_NEAR(tf.evaluate(700).a, 0.8, k_tol);
    EXPECT_NEAR(tf.evaluate(3000).a, 0.8, k_tol);
    for (double v : {300.0, 700.0, 2000.0}) {
        const Rgba c = tf.evaluate(v);
        EXPECT_NEAR(c.r, 1.0, k_tol);
        EXPECT_NEAR(c.g, 1.0, k_tol);
        EXPECT_NEAR(c.b, 1.0, k_tol);
    }
}

TEST(TransferFunctionPresets, SkinMatchesAnchors) {
    const TransferFunction tf = TransferFunction::preset("skin");
    EXPECT_EQ(tf.evaluate(-500).a, 0.0);
    EXPECT_TRUE(tf.transparent_over(-1024, -500));
    EXPECT_NEAR(tf.evaluate(-300).a, 0.05, k_tol);
    EXPECT_NEAR(tf.evaluate(-400).a, 0.025, k_tol);
    EXPECT_NEAR(tf.evaluate(-100).a, 0.2, k_tol);
    EXPECT_NEAR(tf.evaluate(50).a, 0.05, k_tol);
    EXPECT_NEAR(tf.evaluate(200).a, 0.05, k_tol);
    EXPECT_NEAR(tf.evaluate(700).a, 0.8, k_tol);
    // Skin-toned (warm: r > g > b, not grey) up to -100 HU, white from 700 HU.
    for (double v : {-450.0, -300.0, -100.0}) {
        const Rgba c = tf.evaluate(v);
        EXPECT_GT(c.r, c.g + 0.1) << v;
        EXPECT_GT(c.g, c.b + 0.05) << v;
    }
    for (double v : {700.0, 1500.0}) {
        const Rgba c = tf.evaluate(v);
        EXPECT_NEAR(c.r, 1.0, k_tol);
        EXPECT_NEAR(c.g, 1.0, k_tol);
        EXPECT_NEAR(c.b, 1.0, k_tol);
    }
}

TEST(TransferFunctionPresets, BodybagShowsTheSheetAndFaintBone) {
    const TransferFunction tf = TransferFunction::preset("bodybag");
    EXPECT_TRUE(tf.transparent_over(-1024, -750));
    EXPECT_NEAR(tf.evaluate(-550).a, 0.12, k_tol);
    EXPECT_NEAR(tf.evaluate(-400).a, 0.12, k_tol);
    EXPECT_NEAR(tf.evaluate(-250).a, 0.12, k_tol);
    EXPECT_TRUE(tf.transparent_over(-150, 300));  // skin, fat, muscle stay clear
    const Rgba sheet = tf.evaluate(-400);
    EXPECT_GT(sheet.b, sheet.r);  // bluish grey
    const double bone = tf.evaluate(1500).a;
    EXPECT_GT(bone, 0.0);
    EXPECT_LE(bone, 0.25);  // faint
}

TEST(TransferFunctionPresets, VesselsAreRed) {
    const TransferFunction tf = TransferFunction::preset("vessels");
    EXPECT_TRUE(tf.transparent_over(-1024, 150));
    for (double v : {230.0, 300.0, 450.0}) {
        const Rgba c = tf.evaluate(v);
        EXPECT_NEAR(c.a, 0.7, k_tol) << v;
        EXPECT_GT(c.r, 3 * c.g) << v;
        EXPECT_GT(c.r, 3 * c.b) << v;
    }
    EXPECT_TRUE(tf.transparent_over(600, 700));
    EXPECT_LE(tf.evaluate(2000).a, 0.2);  // dense bone only faint
}

TEST(TransferFunctionPresets, SoftShowsFatAndMuscle) {
    const TransferFunction tf = TransferFunction::preset("soft");
    const Rgba fat = tf.evaluate(-90);
    EXPECT_GT(fat.a, 0.0);
    EXPECT_GT(fat.g, fat.b);  // yellow: red and green over blue
    EXPECT_GT(fat.r, fat.b);
    const Rgba muscle = tf.evaluate(50);
    EXPECT_GT(muscle.a, fat.a);
    EXPECT_LT(muscle.a, 0.5);
    EXPECT_GT(muscle.r, 2 * muscle.g);  // red-brown
    EXPECT_GT(tf.evaluate(1200).a, 0.0);
    EXPECT_LE(tf.evaluate(1200).a, 0.5);
}

// ---- JSON ----------------------------------------------------------------------------------

TEST(TransferFunctionJson, ParsesTheDocumentedExample) {
    const std::string text = R"({ "name": "bone", "reference_step_mm": 1.0,
      "components": [
        {"type": "ramp", "from": 200, "to": 700, "alpha": 0.8, "color": [1, 1, 1]},
        {"type": "trapezoid", "lo": 150, "top_lo": 250, "top_hi": 450, "hi": 600,
         "alpha": 0.5, "color": "#d03020"} ],
      "points": [ {"value": -1000, "color": [0,0,0], "alpha": 0} ] })";
    const TransferFunction tf = TransferFunction::from_json(text, "example.json");
    EXPECT_EQ(tf.name(), "bone");
    EXPECT_EQ(tf.reference_step_mm(), 1.0);
    EXPECT_TRUE(tf.transparent_over(-1024, 150));
    // Below the ramp only the trapezoid shows, in its own colour.
    const Vec3d red = srgb_to_linear(Vec3d{0xd0, 0x30, 0x20} / 255.0);
    const Rgba c = tf.evaluate(200);
    EXPECT_NEAR(c.a, 0.25, k_tol);
    EXPECT_NEAR(c.r, red.x, k_mix_tol);
    EXPECT_NEAR(c.g, red.y, k_mix_tol);
    EXPECT_NEAR(c.b, red.z, k_mix_tol);
    // Alphas add (exactly: both are linear here), the colour is the alpha-weighted mean.
    const double a_ramp = 0.8 * (400.0 - 200.0) / 500.0;
    const Rgba m = tf.evaluate(400);
    EXPECT_NEAR(m.a, a_ramp + 0.5, k_tol);
    EXPECT_NEAR(m.g, (a_ramp * 1.0 + 0.5 * red.y) / (a_ramp + 0.5), k_mix_tol);
    EXPECT_NEAR(tf.evaluate(1000).a, 0.8, k_tol);
}

TEST(TransferFunctionJson, SumIsClampedToOneExactly) {
    const TransferFunction tf = TransferFunction::from_json(
        R"({"components": [{"type": "ramp", "from": 0, "to": 100, "alpha": 0.8,
                            "color": [1, 0, 0]},
                           {"type": "ramp", "from": 50, "to": 150, "alpha": 0.8,
                            "color": [0, 0, 1]}]})",
        "sum.json");
    // Σα = 0.016 v − 0.4 on [50, 100] crosses 1 at 87.5.
    EXPECT_NEAR(tf.evaluate(75).a, 0.8, k_tol);
    EXPECT_NEAR(tf.evaluate(80).a, 0.88, k_tol);
    EXPECT_NEAR(tf.evaluate(87.5).a, 1.0, k_tol);
    EXPECT_NEAR(tf.evaluate(95).a, 1.0, k_tol);
    EXPECT_NEAR(tf.evaluate(500).a, 1.0, k_tol);
    // At 75 the weights are 0.6 (red) and 0.2 (blue).
    const Rgba c = tf.evaluate(75);
    EXPECT_NEAR(c.r, 0.75, k_mix_tol);
    EXPECT_NEAR(c.g, 0.0, k_mix_tol);
    EXPECT_NEAR(c.b, 0.25, k_mix_tol);
    // Where only one component is visible its colour is exact.
    EXPECT_NEAR(tf.evaluate(25).r, 1.0, k_tol);
    EXPECT_NEAR(tf.evaluate(25).b, 0.0, k_tol);
}

TEST(TransferFunctionJson, DisjointComponentsKeepTheirColours) {
    const TransferFunction tf = TransferFunction::from_json(
        R"({"components": [
            {"type": "trapezoid", "lo": 0, "top_lo": 10, "top_hi": 20, "hi": 30, "alpha": 0.4,
             "color": "#ff0000"},
            {"type": "trapezoid", "lo": 100, "top_lo": 100, "top_hi": 120, "hi": 130,
             "alpha": 0.6, "color": "#0000FF"}]})",
        "two.json");
    EXPECT_TRUE(tf.transparent_over(30, 99.9));
    EXPECT_FALSE(tf.transparent_over(30, 100));  // lo == top_lo: a step up at 100
    EXPECT_TRUE(tf.constant_over(10, 20));
    for (double v : {5.0, 15.0, 29.0}) {
        EXPECT_NEAR(tf.evaluate(v).r, 1.0, k_tol) << v;
        EXPECT_NEAR(tf.evaluate(v).b, 0.0, k_tol) << v;
    }
    EXPECT_NEAR(tf.evaluate(5).a, 0.2, k_tol);
    EXPECT_NEAR(tf.evaluate(100).a, 0.6, k_tol);
    EXPECT_NEAR(tf.evaluate(125).a, 0.3, k_tol);
    EXPECT_NEAR(tf.evaluate(125).b, 1.0, k_tol);
    EXPECT_NEAR(tf.evaluate(125).r, 0.0, k_tol);
}

TEST(TransferFunctionJson, FallingRamp) {
    const TransferFunction tf = TransferFunction::from_json(
        R"({"components": [{"type": "ramp", "from": 100, "to": 0, "alpha": 0.6}]})", "f.json");
    EXPECT_NEAR(tf.evaluate(-50).a, 0.6, k_tol);
    EXPECT_NEAR(tf.evaluate(0).a, 0.6, k_tol);
    EXPECT_NEAR(tf.evaluate(50).a, 0.3, k_tol);
    EXPECT_EQ(tf.evaluate(100).a, 0.0);
    EXPECT_TRUE(tf.transparent_over(100, 1e6));
    EXPECT_NEAR(tf.evaluate(50).g, 1.0, k_tol);  // colour defaults to white
}

TEST(TransferFunctionJson, PointsAreSrgbAndUsedDirectly) {
    const TransferFunction tf = TransferFunction::from_json(
        R"({"name": "p", "reference_step_mm": 0.5, "points": [
            {"value": 10, "color": [0.5, 0.5, 0.5], "alpha": 0.5},
            {"value": -10, "color": "#FF8000", "alpha": 0}]})",
        "p.json");
    EXPECT_EQ(tf.reference_step_mm(), 0.5);
    ASSERT_EQ(tf.points().size(), 2u);
    const Rgba grey = tf.evaluate(10);
    EXPECT_NEAR(grey.r, 0.21404, 1e-5);  // sRGB 0.5 is linear 0.214
    EXPECT_NEAR(grey.a, 0.5, k_tol);
    const Rgba orange = tf.evaluate(-10);  // colour kept even where alpha is 0
    EXPECT_NEAR(orange.r, 1.0, k_tol);
    EXPECT_NEAR(orange.g, srgb_to_linear(128.0 / 255.0), 1e-12);
    EXPECT_NEAR(orange.b, 0.0, k_tol);
}

TEST(TransferFunctionJson, RejectsBadInput) {
    const ErrorCode bad = ErrorCode::CorruptData;
    auto parse = [](const std::string& text) {
        return [text] { TransferFunction::from_json(text, "mytf.json"); };
    };
    const std::string ramp = R"("type": "ramp", "from": 0, "to": 10, "alpha": 0.5)";
    expect_error(parse(R"({"colour_space": "srgb", "points": []})"), bad,
                 {"mytf.json", "colour_space", "reference_step_mm"});
    expect_error(parse(R"({"components": [{)" + ramp + R"(, "opacity": 1}]})"), bad,
                 {"mytf.json", "components[0].opacity", "alpha"});
    expect_error(parse(R"({"points": [{"value": 0, "alpha": 0.5, "colour": "#ffffff"}]})"), bad,
                 {"mytf.json", "points[0].colour"});
    expect_error(parse(R"({"components": [{"type": "ramp", "from": 0, "to": 10,
                                           "alpha": "0.5"}]})"),
                 bad, {"mytf.json", "components[0].alpha", "number", "string"});
    expect_error(parse(R"({"components": [{"type": "ramp", "from": 0, "to": 10,
                                           "alpha": true}]})"),
                 bad, {"components[0].alpha", "boolean"});
    expect_error(parse(R"({"components": [{)" + ramp + R"(, "color": [1, 1]}]})"), bad,
                 {"components[0].color"});
    expect_error(parse(R"({"points": [{"value": 0, "alpha": 1.5}]})"), bad,
                 {"mytf.json", "points[0].alpha", "[0, 1]"});
    expect_error(parse(R"({"points": [{"value": 0, "alpha": -0.1}]})"), bad, {"points[0].alpha"});
    expect_error(parse(R"({"points": [{"value": 0, "alpha": 0.5, "color": [1.2, 0, 0]}]})"), bad,
                 {"points[0].color[0]", "[0, 1]"});
    expect_error(parse(R"({"points": [{"value": 0, "alpha": 0.5, "color": "#12345g"}]})"), bad,
                 {"points[0].color", "#12345g", "#rrggbb"});
    expect_error(parse(R"({"points": [{"value": 0, "alpha": 0.5, "color": "#fff"}]})"), bad,
                 {"points[0].color", "#rrggbb"});
    expect_error(parse(R"({"points": [{"value": 0, "alpha": 0.5)"), bad,
                 {"mytf.json", "invalid JSON", "byte"});
    expect_error(parse(""), bad, {"mytf.json", "invalid JSON"});
    expect_error(parse("{}"), bad, {"mytf.json", "components", "points"});
    expect_error(parse(R"({"components": []})"), bad, {"mytf.json", "empty"});
    expect_error(parse(R"({"points": []})"), bad, {"mytf.json", "empty"});
    expect_error(parse("[1, 2]"), bad, {"mytf.json", "object"});
    expect_error(parse(R"({"components": {"type": "ramp"}})"), bad, {"components", "array"});
    expect_error(parse(R"({"points": [{"value": NaN, "alpha": 0.5}]})"), bad,
                 {"mytf.json", "invalid JSON"});
    expect_error(parse(R"({"points": [{"value": 1e400, "alpha": 0.5}]})"), bad, {"mytf.json"});
    expect_error(parse(R"({"points": [{"value": 1e300, "alpha": 0.5}]})"), bad,
                 {"mytf.json", "points[0].value"});
    expect_error(parse(R"({"points": [{"value": 0, "alpha": 1e-400}], "name": 3})"), bad,
                 {"mytf.json", "name", "string"});
    expect_error(parse(R"({"points": [{"alpha": 0.5}]})"), bad, {"points[0].value", "missing"});
    expect_error(parse(R"({"reference_step_mm": 0, "points": [{"value": 0, "alpha": 0}]})"), bad,
                 {"reference_step_mm"});
    expect_error(parse(R"({"components": [{"type": "ramp", "from": 5, "to": 5,
                                           "alpha": 0.5}]})"),
                 bad, {"mytf.json", "components[0]", "from", "to"});
    expect_error(parse(R"({"components": [{"type": "trapezoid", "lo": 0, "top_lo": 20,
                                           "top_hi": 10, "hi": 30, "alpha": 0.5}]})"),
                 bad, {"mytf.json", "components[0]", "top_lo", "top_hi"});
    expect_error(parse(R"({"components": [{"type": "gaussian", "alpha": 0.5}]})"), bad,
                 {"components[0].type", "gaussian", "ramp", "trapezoid"});
    expect_error(parse(R"({"components": [{"from": 0, "to": 1, "alpha": 0.5}]})"), bad,
                 {"components[0].type", "missing"});
    expect_error(parse(R"({"components": [{"type": "ramp", "from": 0, "alpha": 0.5}]})"), bad,
                 {"components[0].to", "missing"});
    expect_error(parse(R"({"components": [{"type": "trapezoid", "lo": 0, "top_lo": 0,
                                           "top_hi": 0, "hi": 10, "alpha": 0.5,
                                           "from": 3}]})"),
                 bad, {"components[0].from", "top_lo"});
}

// ---- files ---------------------------------------------------------------------------------

class TransferFunctionFiles : public ::testing::Test {
  protected:
    void SetUp() override { m_dir = test::scratch_dir("tf"); }
    void TearDown() override {
        std::error_code ec;
        fs::remove_all(m_dir, ec);
    }
    std::string write(const std::string& name, const std::string& text) const {
        const std::string p = (m_dir / name).string();
        std::ofstream(p, std::ios::binary) << text;
        return p;
    }
    fs::path m_dir;
};

TEST_F(TransferFunctionFiles, ReadsAFile) {
    const std::string p = write("lungs.json", R"({"components": [{"type": "trapezoid",
        "lo": -950, "top_lo": -900, "top_hi": -700, "hi": -600, "alpha": 0.05}]})");
    const TransferFunction tf = TransferFunction::from_file(p);
    EXPECT_EQ(tf.name(), "lungs");  // the file stem when no name is given
    EXPECT_NEAR(tf.evaluate(-800).a, 0.05, k_tol);
    EXPECT_NEAR(TransferFunction::load(p).evaluate(-800).a, 0.05, k_tol);
}

TEST_F(TransferFunctionFiles, ErrorsNameTheFile) {
    const std::string p = write("broken.json", R"({"points": [{"value": 0, "alpha": 2}]})");
    expect_error([&] { TransferFunction::from_file(p); }, ErrorCode::CorruptData,
                 {"broken.json", "points[0].alpha"});
    const std::string missing = (m_dir / "absent.json").string();
    expect_error([&] { TransferFunction::from_file(missing); }, ErrorCode::Io, {"absent.json"});
    expect_error([&] { TransferFunction::load(missing); }, ErrorCode::Io, {"absent.json"});
    expect_error([&] { TransferFunction::from_file(m_dir.string()); }, ErrorCode::Io, {});
}

TEST_F(TransferFunctionFiles, RefusesHugeFiles) {
    // Valid JSON (whitespace) but over the 16 MiB limit.
    const std::string p = write("huge.json", R"({"points": [{"value": 0, "alpha": 0}]})" +
                                                 std::string((16u << 20) + 16, ' '));
    expect_error([&] { TransferFunction::from_file(p); }, ErrorCode::CorruptData, {"huge.json"});
}

}  // namespace
}  // namespace fathom
