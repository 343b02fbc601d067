#include <fathom/core/color.h>
#include <fathom/core/error.h>
#include <fathom/render/lod.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdlib>

namespace fathom {

LodStrategy parse_lod_strategy(const std::string& name, const std::string& flag) {
    if (name == "tf") return LodStrategy::Tf;
    if (name == "rece") return LodStrategy::RecE;
    if (name == "uni") return LodStrategy::Uni;
    FATHOM_THROW(InvalidArgument, "%s '%s': use tf, rece or uni", flag.c_str(), name.c_str());
}

const char* lod_strategy_name(LodStrategy s) {
    switch (s) {
        case LodStrategy::Tf:
            return "tf";
        case LodStrategy::RecE:
            return "rece";
        case LodStrategy::Uni:
            return "uni";
    }
    return "?";
}

PerceptualTf::PerceptualTf(const TransferFunction& tf, double lo, double hi, int entries,
                           double block_depth_mm)
    : m_lo(lo),
      m_scale(hi > lo ? (entries - 1) / (hi - lo) : 0.0),
      m_depth_steps(block_depth_mm / tf.reference_step_mm()),
      m_entries(size_t(std::max(2, entries))) {
    const size_t n = m_entries;
    std::vector<Vec3d> tstar(n);  // T* in double, for the perturbation rows
    m_channels.resize(kChannels * n);
    for (size_t i = 0; i < n; ++i) {
        const double v = m_scale > 0 ? lo + double(i) / m_scale : lo;
        const Rgba c = tf.evaluate(v);
        const Vec3d rgb(c.r, c.g, c.b);
        tstar[i] = linear_rgb_to_luv(rgb * c.a);  // thesis eq. 3.1
        const double tau = -std::log1p(-std::min(double(c.a), 0.999));
        const Vec3d luv = linear_rgb_to_luv(seen(tau, rgb * tau));
        const double channel[kChannels] = {tstar[i].x, tstar[i].y, tstar[i].z, tau,   tau * c.r,
                                           tau * c.g,  tau * c.b,  luv.x,      luv.y, luv.z};
        for (size_t k = 0; k < kChannels; ++k) m_channels[k * n + i] = float(channel[k]);
    }
    // T* at fractional entry x (linear interpolation, clamped at the ends).
    auto at_entry = [&](double x) {
        x = std::clamp(x, 0.0, double(n - 1));
        const size_t i = std::min(size_t(x), n - 2);
        const double f = x - double(i);
        return tstar[i] * (1 - f) + tstar[i + 1] * f;
    };
    m_perturbation.resize(size_t(kPerturbationRows) * stride());
    for (int k = 0; k < kPerturbationRows; ++k) {
        const double shift = std::exp2(0.5 * k);
        float* row = m_perturbation.data() + size_t(k) * stride();
        for (size_t j = 0; j < stride(); ++j) {
            const double x = double(j) - double(kPerturbationPad);
            const Vec3d t = at_entry(x), a = at_entry(x + shift) - t, b = at_entry(x - shift) - t;
            row[j] = float(0.5 * (dot(a, a) + dot(b, b)));
        }
    }
}

PerceptualTf::HistogramTerms PerceptualTf::histogram_terms(const BlockMeta& m,
                                                           const PerturbationRow (&rows)[3]) const {
    HistogramTerms out;
    // Written as loops over the eight segments with the table reads gathered apart, so that
    // the compiler vectorizes the arithmetic (it is most of a selection after a TF change).
    const size_t n = m_entries;
    const float* chan[kChannels];
    for (size_t c = 0; c < kChannels; ++c) chan[c] = m_channels.data() + c * n;
    const float top = float(n - 1), last = float(stride() - 1);
    const float base = float((double(m.min) - m_lo) * m_scale);
    const float step = float((double(m.max) - double(m.min)) / 8.0 * m_scale);
    const float pad = float(kPerturbationPad) + 0.5f;
    // Clamped so that NaN lands on an end: a < b ? a : b is b for NaN.
    auto entry = [&](float x) { const float c = x < top ? x : top; return c > 0.0f ? c : 0.0f; };
    auto index = [&](float x) { const float c = x < last ? x : last; return c > 0.0f ? c : 0.0f; };
    float h[8];
    int at[8], slot[8];
    for (int i = 0; i < 8; ++i) {
        const float x = base + (float(i) + 0.5f) * step;
        at[i] = int(entry(x + 0.5f));  // nearest entry
        slot[i] = int(index(x + pad));
        h[i] = float(m.histogram[i]);
    }
    // At the mean: T* (channels 0–2) and the colour seen through it (7–9), interpolated.
    float mean[kChannels];
    {
        const float c = entry(float((double(m.mean) - m_lo) * m_scale));
        const int k = std::min(int(c), int(n) - 2);
        for (size_t ch : {0, 1, 2, 7, 8, 9})
            mean[ch] = chan[ch][k] + (c - float(k)) * (chan[ch][k + 1] - chan[ch][k]);
    }
    out.mean_seen = Vec3d(mean[7], mean[8], mean[9]);
    float absorbed[4] = {};
    for (int ch = 3; ch < 7; ++ch) {
        float acc = 0;
        for (int i = 0; i < 8; ++i) acc += h[i] * chan[ch][at[i]];
        absorbed[ch - 3] = acc;
    }
    out.extinction = absorbed[0];
    out.emission = Vec3d(absorbed[1], absorbed[2], absorbed[3]);
    for (int i = 0; i < 8; ++i) out.count += h[i];
    float sum[8] = {};
    for (int ch = 0; ch < 3; ++ch) {
        float a[8];
        for (int i = 0; i < 8; ++i) a[i] = chan[ch][at[i]];
        for (int i = 0; i < 8; ++i) {
            const float d = a[i] - mean[ch];
            sum[i] += d * d;
        }
    }
    float total = 0;
    for (int i = 0; i < 8; ++i) total += h[i] * sum[i];
    out.spread = double(total);
    for (int j = 0; j < 3; ++j) {
        float acc = 0;
        for (int i = 0; i < 8; ++i) acc += h[i] * rows[j].at(size_t(slot[i]));
        out.moved[j] = double(acc);
    }
    return out;
}

size_t parse_budget(const std::string& text) {
    size_t used = 0;
    double v = 0;
    try {
        v = std::stod(text, &used);
    } catch (...) {
        used = 0;
    }
    const std::string unit = used ? text.substr(used) : "";
    double mul = 0;
    if (unit.empty() || unit == "B")
        mul = 1;
    else if (unit == "KiB" || unit == "K" || unit == "KB")
        mul = 1024.0;
    else if (unit == "MiB" || unit == "M" || unit == "MB")
        mul = 1024.0 * 1024;
    else if (unit == "GiB" || unit == "G" || unit == "GB")
        mul = 1024.0 * 1024 * 1024;
    FATHOM_THROW_IF(used == 0 || mul == 0 || !(v > 0) || !std::isfinite(v) || v * mul > 1e15,
                    InvalidArgument,
                    "--budget '%s': give bytes with an optional KiB, MiB or GiB suffix, e.g. 64MiB",
                    text.c_str());
    return size_t(v * mul);
}

std::pair<double, double> tf_span(const TransferFunction& tf) {
    const auto& p = tf.points();
    const double lo = p.empty() ? 0.0 : p.front().value;
    const double hi = p.empty() ? 1.0 : p.back().value;
    return {lo, hi > lo ? hi : lo + 1.0};
}

std::array<double, 5> block_significance(const BlockMeta& m, const PerceptualTf& tstar) {
    // thesis eq. 3.2: distortion of replacing the block by its mean, from the simplified
    // histogram (segment midpoints x_i, voxel counts h_i·w); in the same pass, the
    // distortion of every voxel moved by ± each level's RMS error (PerceptualTf::perturbation).
    // ΔE² directly: ΔE is the Euclidean distance in L*u*v*, and only its square sums.
    PerceptualTf::PerturbationRow row[3];
    for (int j = 0; j < 3; ++j) row[j] = tstar.perturbation_row(m.error_rms[j + 1]);
    const PerceptualTf::HistogramTerms t = tstar.histogram_terms(m, row);
    const double* moved = t.moved;
    std::array<double, 5> s{};
    s[0] = std::sqrt(t.spread / double(kBlockVoxels));
    // What a ray through the block sees (beyond eq. 3.2): the block's composited colour over
    // a path of block_depth_mm through a fine mixture of its histogram (mean extinction and
    // emission), against the same through its mean. A sheet thinner than the block, such as a
    // body bag or a cortex, covers the block's whole footprint in the image though it holds
    // few of its voxels; the voxel average above under-weights it and this does not.
    if (t.count > 0) {
        const Vec3d d =
            linear_rgb_to_luv(tstar.seen(t.extinction / t.count, t.emission * (1.0 / t.count))) - t.mean_seen;
        s[0] = std::max(s[0], std::sqrt(dot(d, d)));
    }
    // Detail energy dropped at λ: RMS² × the number of coefficients left out.
    auto energy = [&](int li) {
        const double n = kBlockLevels[li];
        return double(m.detail_rms[li]) * m.detail_rms[li] * (kBlockVoxels - n * n * n);
    };
    const double e1 = energy(0), inv_e1 = e1 > 0 ? 1.0 / e1 : 0.0;
    double v[3];
    for (int j = 0; j < 3; ++j) {  // independent, so their square roots overlap
        const double share = s[0] * std::sqrt(energy(j + 1) * inv_e1);
        const double p = std::sqrt(moved[j] * row[j].factor / double(kBlockVoxels));
        v[j] = std::sqrt(share * std::min(share, std::isfinite(p) ? p : 0.0));
    }
    for (int li = 1; li < 4; ++li) s[size_t(li)] = std::min(v[li - 1], s[size_t(li - 1)]);
    s[4] = 0;
    return s;
}

}  // namespace fathom
