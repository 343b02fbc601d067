// libFuzzer target for the transfer-function JSON parser: any bytes must give a clean
// fathom::Error or a TF whose evaluation is finite, with alpha in [0, 1] and colours in
// [0, 1], and whose range checks agree with evaluation at the points they name. A crash, a
// hang, an out-of-bounds read or a broken property aborts.
#include <fathom/core/error.h>
#include <fathom/core/transfer_function.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <string>

namespace {

void check(bool ok) {
    if (!ok) std::abort();
}

void check_rgba(const fathom::Rgba& c) {
    // Mixtures of colours in [0, 1] stay there, up to rounding.
    for (double v : {c.r, c.g, c.b, c.a}) check(std::isfinite(v) && v >= 0 && v <= 1 + 1e-9);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    fathom::TransferFunction tf;
    try {
        tf = fathom::TransferFunction::from_json(text, "fuzz.json");
    } catch (const fathom::Error&) {
        return 0;
    }
    const auto& pts = tf.points();
    check(!pts.empty());
    check(std::isfinite(tf.reference_step_mm()) && tf.reference_step_mm() > 0);
    const double inf = std::numeric_limits<double>::infinity();
    for (double v : {-inf, -1e300, -1e9, -1000.0, 0.0, 0.5, 1000.0, 1e9, 1e300, inf, std::nan("")})
        check_rgba(tf.evaluate(v));
    for (size_t i = 0; i < pts.size(); ++i) {
        check(std::isfinite(pts[i].value));
        check_rgba(tf.evaluate(pts[i].value));
        if (i > 0) check(pts[i - 1].value <= pts[i].value);
        // Between two neighbouring points: a TF transparent over the interval is 0 at its
        // ends and middle.
        const double lo = pts[i == 0 ? 0 : i - 1].value, hi = pts[i].value;
        if (tf.transparent_over(lo, hi))
            for (double v : {lo, 0.5 * (lo + hi), hi}) check(tf.evaluate(v).a == 0);
    }
    const double lo = pts.front().value - 1, hi = pts.back().value + 1;
    if (tf.constant_over(lo, hi)) {
        const fathom::Rgba a = tf.evaluate(lo), b = tf.evaluate(hi);
        check(a.a == b.a);
    }
    return 0;
}
