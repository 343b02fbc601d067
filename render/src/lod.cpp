#include <fathom/core/color.h>
#include <fathom/core/error.h>
#include <fathom/render/lod.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdlib>
#include <limits>

#include <xsimd/xsimd.hpp>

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
    m_channels.resize(kRecord * n);
    for (size_t i = 0; i < n; ++i) {
        const double v = m_scale > 0 ? lo + double(i) / m_scale : lo;
        const Rgba c = tf.evaluate(v);
        const Vec3d rgb(c.r, c.g, c.b);
        tstar[i] = linear_rgb_to_luv(rgb * c.a);  // thesis eq. 3.1
        const double tau = -std::log1p(-std::min(double(c.a), 0.999));
        const Vec3d luv = linear_rgb_to_luv(seen(tau, rgb * tau));
        const double record[kRecord] = {tstar[i].x, tstar[i].y, tstar[i].z, tau,
                                        tau * c.r,  tau * c.g,  tau * c.b,  std::exp(-tau * m_depth_steps),
                                        luv.x,      luv.y,      luv.z,      0.0};
        for (size_t k = 0; k < kRecord; ++k) m_channels[kRecord * i + k] = float(record[k]);
    }
    // The perturbation rows in float, from T* over an index range wide enough for every
    // shifted read: e[c][y + off] is T*'s channel c at entry y, clamped to the ends, so that
    // linear interpolation there equals interpolating the clamped position.
    const size_t off = kPerturbationPad + (size_t(1) << ((kPerturbationRows - 1) / 2)) + 2;
    std::vector<float> e[3];
    for (size_t c = 0; c < 3; ++c) {
        e[c].resize(n + 2 * off);
        for (size_t y = 0; y < e[c].size(); ++y) {
            const size_t i = std::min(y > off ? y - off : 0, n - 1);
            e[c][y] = float(c == 0 ? tstar[i].x : c == 1 ? tstar[i].y : tstar[i].z);
        }
    }
    m_perturbation.resize(kPerturbationRows * stride());
    for (size_t k = 0; k < kPerturbationRows; ++k) {
        const double shift = std::exp2(0.5 * k);
        const size_t whole = size_t(shift);
        const float f = float(shift - double(whole));
        // x + shift lies between entries x + whole and x + whole + 1 (weight f on the upper);
        // x − shift between x − whole − 1 and x − whole (weight f on the lower), or on x − whole.
        const size_t below = f > 0 ? whole + 1 : whole;
        const float g = f > 0 ? 1.0f - f : 0.0f;
        float* row = m_perturbation.data() + k * stride();
        // Entry x = j − pad sits at y = j − pad + off.
        const float* t[3];
        for (size_t c = 0; c < 3; ++c) t[c] = e[c].data() + (off - kPerturbationPad);
        for (size_t j = 0; j < stride(); ++j) {
            float sum = 0;
            for (size_t c = 0; c < 3; ++c) {
                const float* v = t[c];
                const float a = v[j + whole] + f * (v[j + whole + 1] - v[j + whole]) - v[j];
                const float b = v[j - below] + g * (v[j - below + 1] - v[j - below]) - v[j];
                sum += a * a + b * b;
            }
            row[j] = 0.5f * sum;
        }
    }
}

PerceptualTf::HistogramTerms PerceptualTf::histogram_terms(const BlockMeta& m,
                                                           const PerturbationRow (&rows)[3]) const {
    HistogramTerms out;
    // Each segment's record is read as two 4-float batches (T* and τ; τ·rgb), so the sums
    // over the segments run over four channels at once; the seen colour is read at the mean.
    using Quad = xsimd::make_sized_batch_t<float, 4>;
    const size_t n = m_entries;
    const float* record = m_channels.data();
    const float top = float(n - 1), last = float(stride() - 1);
    const float pad = float(kPerturbationPad) + 0.5f;
    float h[8], x[8];
    int at[8], slot[8];
    segment_positions(m, x);
    for (int i = 0; i < 8; ++i) {
        at[i] = int(clamp_entry(x[i] + 0.5f, top));  // nearest entry
        slot[i] = int(clamp_entry(x[i] + pad, last));
        h[i] = float(m.histogram[i]);
    }
    // At the mean, interpolated: T* (and τ, unused) and the colour seen through it.
    Quad mean, mean_seen;
    {
        const float c = clamp_entry(float((double(m.mean) - m_lo) * m_scale), top);
        const size_t k = size_t(std::min(int(c), int(n) - 2));
        const Quad f(c - float(k));
        const float* r = record + kRecord * k;
        const Quad t0 = Quad::load_unaligned(r), t1 = Quad::load_unaligned(r + kRecord);
        const Quad s0 = Quad::load_unaligned(r + 8), s1 = Quad::load_unaligned(r + kRecord + 8);
        mean = t0 + f * (t1 - t0);
        mean_seen = s0 + f * (s1 - s0);
    }
    Quad tstar_tau(0.0f), emission(0.0f), spread(0.0f);
    for (int i = 0; i < 8; ++i) {
        const float* r = record + kRecord * size_t(at[i]);
        const Quad w(h[i]), t = Quad::load_unaligned(r), d = t - mean;
        tstar_tau += w * t;
        emission += w * Quad::load_unaligned(r + 4);
        spread += w * (d * d);
    }
    alignas(16) float lanes[3][4];
    tstar_tau.store_aligned(lanes[0]);
    emission.store_aligned(lanes[1]);
    spread.store_aligned(lanes[2]);
    out.extinction = lanes[0][3];
    out.emission = Vec3d(lanes[1][0], lanes[1][1], lanes[1][2]);
    out.spread = double(lanes[2][0] + lanes[2][1] + lanes[2][2]);
    alignas(16) float seen_lanes[4];
    mean_seen.store_aligned(seen_lanes);
    out.mean_seen = Vec3d(seen_lanes[0], seen_lanes[1], seen_lanes[2]);
    for (int i = 0; i < 8; ++i) out.count += h[i];
    for (int j = 0; j < 3; ++j) {
        float acc = 0;
        for (int i = 0; i < 8; ++i) acc += h[i] * rows[j].at(size_t(slot[i]));
        out.moved[j] = double(acc);
    }
    return out;
}

float PerceptualTf::transmittance(const BlockMeta& m) const {
    const float top = float(m_entries - 1);
    float x[8];
    segment_positions(m, x);
    double sum = 0, count = 0;
    for (int i = 0; i < 8; ++i) {
        const size_t at = size_t(clamp_entry(x[i] + 0.5f, top));  // nearest entry
        const double h = m.histogram[i];
        sum += h * double(m_channels[kRecord * at + 7]);  // e^(−τ·depth)
        count += h;
    }
    return count > 0 ? float(sum / count) : 1.0f;
}

namespace {

using Quad = xsimd::make_sized_batch_t<float, 4>;

/// Rows become columns: a, b, c, d hold lanes 0–3 of four records; afterwards a holds their
/// first channels, b their second, and so on.
void transpose(Quad& a, Quad& b, Quad& c, Quad& d) {
    using Pair = xsimd::make_sized_batch_t<double, 2>;
    // The low (or high) halves of x and y, as 64-bit pairs.
    auto low = [](const Quad& x, const Quad& y) {
        const Pair p = xsimd::zip_lo(xsimd::bitwise_cast<Pair>(x), xsimd::bitwise_cast<Pair>(y));
        return xsimd::bitwise_cast<Quad>(p);
    };
    auto high = [](const Quad& x, const Quad& y) {
        const Pair p = xsimd::zip_hi(xsimd::bitwise_cast<Pair>(x), xsimd::bitwise_cast<Pair>(y));
        return xsimd::bitwise_cast<Quad>(p);
    };
    const Quad t0 = xsimd::zip_lo(a, b), t1 = xsimd::zip_hi(a, b);
    const Quad t2 = xsimd::zip_lo(c, d), t3 = xsimd::zip_hi(c, d);
    a = low(t0, t2);
    b = high(t0, t2);
    c = low(t1, t3);
    d = high(t1, t3);
}

/// PerceptualTf::clamp_entry lane by lane: a < b ? a : b is b for NaN.
Quad clamped(const Quad& x, float top) {
    const Quad c = xsimd::select(x < Quad(top), x, Quad(top));
    return xsimd::select(c > Quad(0.0f), c, Quad(0.0f));
}

}  // namespace

void PerceptualTf::histogram_lanes(const BlockMeta* const (&metas)[4], HistogramLanes& out) const {
    // histogram_terms' operations, each on four blocks at once; only the table reads go lane
    // by lane (records read whole and transposed, perturbation values one by one).
    const size_t n = m_entries;
    const float* record = m_channels.data();
    const float* table = m_perturbation.data();
    const float top = float(n - 1), last = float(stride() - 1);
    const float pad = float(kPerturbationPad) + 0.5f;
    alignas(16) float base[4], step[4], mean_at[4], upper[3][4];
    int32_t lower_row[3][4], upper_row[3][4];  // offsets in m_perturbation (< 2^21)
    for (int l = 0; l < 4; ++l) {
        const BlockMeta& m = *metas[l];
        base[l] = float((double(m.min) - m_lo) * m_scale);
        step[l] = float((double(m.max) - double(m.min)) / 8.0 * m_scale);
        mean_at[l] = float((double(m.mean) - m_lo) * m_scale);
        for (int j = 0; j < 3; ++j) {
            const PerturbationRow row = perturbation_row(m.error_rms[j + 1]);
            lower_row[j][l] = int32_t(row.values - table);
            upper_row[j][l] = int32_t(row.values - table + row.next);
            upper[j][l] = row.upper;
            out.factor[j][l] = float(row.factor);
        }
    }
    auto load = [](const float* p) { return Quad::load_aligned(p); };
    auto at_record = [&](int32_t k, size_t offset) {
        return Quad::load_unaligned(record + kRecord * size_t(k) + offset);
    };
    // At the mean, interpolated: T* and the colour seen through it (τ is not needed there).
    Quad mean[3], mean_seen[3];
    {
        const Quad c = clamped(load(mean_at), top);
        // histogram_terms' min(int(c), n − 2) as int(min(c, n − 2)): the same for c ≥ 0.
        const auto k = xsimd::to_int(xsimd::min(c, Quad(float(n - 2))));
        const Quad f = c - xsimd::to_float(k);
        alignas(16) int32_t at[4];
        k.store_aligned(at);
        Quad t0[4], t1[4], s0[4], s1[4];
        for (int l = 0; l < 4; ++l) {
            t0[l] = at_record(at[l], 0);
            t1[l] = at_record(at[l], kRecord);
            s0[l] = at_record(at[l], 8);
            s1[l] = at_record(at[l], kRecord + 8);
        }
        transpose(t0[0], t0[1], t0[2], t0[3]);
        transpose(t1[0], t1[1], t1[2], t1[3]);
        transpose(s0[0], s0[1], s0[2], s0[3]);
        transpose(s1[0], s1[1], s1[2], s1[3]);
        for (int c = 0; c < 3; ++c) {
            mean[c] = t0[c] + f * (t1[c] - t0[c]);
            mean_seen[c] = s0[c] + f * (s1[c] - s0[c]);
        }
    }
    const Quad first = load(base), width = load(step);
    const Quad zero(0.0f);
    Quad spread[3] = {zero, zero, zero}, emission[3] = {zero, zero, zero}, moved[3] = {zero, zero, zero};
    Quad extinction = zero, count = zero;
    for (int i = 0; i < 8; ++i) {
        const Quad x = first + (float(i) + 0.5f) * width;
        alignas(16) int32_t at[4], slot[4];
        xsimd::to_int(clamped(x + 0.5f, top)).store_aligned(at);  // nearest entry
        xsimd::to_int(clamped(x + pad, last)).store_aligned(slot);
        const Quad h{float(metas[0]->histogram[i]), float(metas[1]->histogram[i]),
                     float(metas[2]->histogram[i]), float(metas[3]->histogram[i])};
        Quad t[4], e[4];
        for (int l = 0; l < 4; ++l) {
            t[l] = at_record(at[l], 0);
            e[l] = at_record(at[l], 4);
        }
        transpose(t[0], t[1], t[2], t[3]);  // L*, u*, v*, τ
        transpose(e[0], e[1], e[2], e[3]);  // τ·r, τ·g, τ·b (and e^(−τ·depth), unused here)
        extinction += h * t[3];
        for (int c = 0; c < 3; ++c) {
            emission[c] += h * e[c];
            const Quad d = t[c] - mean[c];
            spread[c] += h * (d * d);
        }
        for (int j = 0; j < 3; ++j) {
            auto value = [&](const int32_t(&row)[3][4], int l) {
                return table[row[j][l] + slot[l]];
            };
            const Quad v{value(lower_row, 0), value(lower_row, 1), value(lower_row, 2),
                         value(lower_row, 3)};
            const Quad w{value(upper_row, 0), value(upper_row, 1), value(upper_row, 2),
                         value(upper_row, 3)};
            moved[j] += h * (v + load(upper[j]) * (w - v));
        }
        count += h;
    }
    ((spread[0] + spread[1]) + spread[2]).store_aligned(out.spread);
    extinction.store_aligned(out.extinction);
    count.store_aligned(out.count);
    for (int c = 0; c < 3; ++c) {
        moved[c].store_aligned(out.moved[c]);
        emission[c].store_aligned(out.emission[c]);
        mean_seen[c].store_aligned(out.mean_seen[c]);
    }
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

std::pair<double, double> tf_span(const TransferFunction& tf, std::pair<double, double> data) {
    // The TF is constant before its first point and after its last, and also up to the last
    // of the leading points that repeat the first one's colour and opacity (and from the first
    // of the trailing ones that repeat the last's).
    const auto& p = tf.points();
    const auto same = [](const TfPoint& a, const TfPoint& b) {
        return a.alpha == b.alpha && a.rgb.x == b.rgb.x && a.rgb.y == b.rgb.y && a.rgb.z == b.rgb.z;
    };
    size_t first = 0, last = p.empty() ? 0 : p.size() - 1;
    while (first < last && same(p[first + 1], p[first])) ++first;
    while (last > first && same(p[last - 1], p[last])) --last;
    double lo = p.empty() ? 0.0 : p[first].value;
    double hi = p.empty() ? 1.0 : p[last].value;
    // A step at lo (two points at that value): the TF there is the later point's, not the
    // constant before it, so the span starts a little below, and a table's first entry holds
    // the constant that clamped lookups below it must give.
    if (first + 1 < p.size() && p[first + 1].value == lo)
        lo -= std::max((hi - lo) * 1e-3, std::max(1.0, std::abs(lo)) * 1e-6);
    const double width = data.second - data.first;
    const double margin = width > 0 ? width / 2 : std::max(1.0, std::abs(data.first)) * 1e-3;
    const double d_lo = data.first - margin, d_hi = data.second + margin;
    if (hi < d_lo || lo > d_hi) {  // the TF is constant over all the data
        lo = d_lo;
        hi = d_hi;
    } else {
        lo = std::max(lo, d_lo);
        hi = std::min(hi, d_hi);
    }
    return {lo, hi > lo ? hi : lo + std::max(1.0, std::abs(lo)) * 1e-6};
}

namespace {

/// CIELUV of linear RGB, lane by lane (linear_rgb_to_luv in float).
std::array<Quad, 3> luv_of(const Quad& r, const Quad& g, const Quad& b) {
    using namespace cie;
    auto row = [&](int i) {
        return float(k_rgb_to_xyz(i, 0)) * r + float(k_rgb_to_xyz(i, 1)) * g + float(k_rgb_to_xyz(i, 2)) * b;
    };
    const Quad x = row(0), y = row(1), z = row(2);
    const Quad yr = y * float(1.0 / k_yn);
    const Quad l =
        xsimd::select(yr > float(k_epsilon), 116.0f * xsimd::cbrt(yr) - 16.0f, float(k_kappa) * yr);
    const Quad d = x + 15.0f * y + 3.0f * z;
    const auto black = d == 0.0f;  // no chromaticity; u* = v* = 0
    const Quad inv_d = 1.0f / xsimd::select(black, Quad(1.0f), d);
    const Quad u = xsimd::select(black, Quad(0.0f), 13.0f * l * (4.0f * x * inv_d - float(k_un)));
    const Quad v = xsimd::select(black, Quad(0.0f), 13.0f * l * (9.0f * y * inv_d - float(k_vn)));
    return {l, u, v};
}

}  // namespace

std::array<double, 5> block_significance(const BlockMeta& m, const PerceptualTf& tstar) {
    const BlockMeta* one = &m;
    std::array<double, 5> s;
    block_significance(&one, 1, tstar, &s);
    return s;
}

void block_significance(const BlockMeta* const* metas, size_t count, const PerceptualTf& tstar,
                        std::array<double, 5>* out) {
    // Each lane is one block: the table reads lane by lane (histogram_lanes), everything
    // else in SIMD across four blocks, whose square roots, exponential and cube root would
    // otherwise wait on each other block by block.
    // √(coefficients left out at λ = 2, 4, 8 / those left out at 1): a(λ)'s share of s(1)
    // is this times the ratio of the stored detail RMS.
    float kept[3];
    for (int j = 0; j < 3; ++j) {
        const double left = kBlockLevels[j + 1];
        kept[j] = float(std::sqrt((kBlockVoxels - left * left * left) / (kBlockVoxels - 1.0)));
    }
    // 1/√λ for λ = 2, 4, 8: the RMS of the mean of λ independent errors of equal RMS.
    float ray_average[3];
    for (int j = 0; j < 3; ++j) ray_average[j] = float(1.0 / std::sqrt(double(kBlockLevels[j + 1])));
    constexpr size_t W = 4;
    for (size_t first = 0; first < count; first += W) {
        const size_t lanes = std::min(W, count - first);
        // A partial batch repeats its last block in the spare lanes, whose results are dropped.
        const BlockMeta* group[W];
        for (size_t l = 0; l < W; ++l) group[l] = metas[first + std::min(l, lanes - 1)];
        // thesis eq. 3.2: distortion of replacing the block by its mean, from the simplified
        // histogram (segment midpoints x_i, voxel counts h_i·w); in the same pass, the
        // distortion of every voxel moved by ± each level's RMS error (PerceptualTf::
        // perturbation_row). ΔE² directly: only its square sums.
        PerceptualTf::HistogramLanes t;
        tstar.histogram_lanes(group, t);
        // The detail RMS at 1, 2, 4, 8: one record per block, transposed.
        Quad rms[4];
        for (size_t l = 0; l < W; ++l) rms[l] = Quad::load_unaligned(group[l]->detail_rms);
        transpose(rms[0], rms[1], rms[2], rms[3]);
        auto load = [](const float* p) { return Quad::load_aligned(p); };
        Quad s0 = xsimd::sqrt(load(t.spread) * (1.0f / float(kBlockVoxels)));
        // What a ray through the block sees (beyond eq. 3.2): the block's composited colour
        // over a path of block_depth_mm through a fine mixture of its histogram (mean
        // extinction and emission), against the same through its mean. A sheet thinner than
        // the block, such as a body bag or a cortex, covers the block's whole footprint in
        // the image though it holds few of its voxels; the voxel average under-weights it.
        const Quad n = load(t.count);
        const auto filled = n > 0.0f;
        const Quad inv_n = 1.0f / xsimd::select(filled, n, Quad(1.0f));
        const Quad tau = load(t.extinction) * inv_n;
        const float depth = float(tstar.depth_steps());
        // (1 − e^(−τ·depth)) / τ, the path's emission weight; depth as τ → 0.
        const auto clear = tau > 1e-9f;
        const Quad path = xsimd::select(
            clear, -xsimd::expm1(-tau * depth) / xsimd::select(clear, tau, Quad(1.0f)), Quad(depth));
        const auto luv = luv_of(load(t.emission[0]) * inv_n * path, load(t.emission[1]) * inv_n * path,
                                load(t.emission[2]) * inv_n * path);
        Quad seen2(0.0f);
        for (int c = 0; c < 3; ++c) {
            const Quad d = luv[size_t(c)] - load(t.mean_seen[c]);
            seen2 += d * d;
        }
        s0 = xsimd::select(filled, xsimd::max(s0, xsimd::sqrt(seen2)), s0);
        // Levels 2, 4, 8: the share a(λ) of s(1) by the square root of the detail energy they
        // drop (RMS² × the coefficients left out), weighed against the perturbation p(λ).
        const Quad rms1 = xsimd::abs(rms[0]);
        const auto detail = rms1 > 0.0f;
        const Quad inv_rms1 = 1.0f / xsimd::select(detail, rms1, Quad(1.0f));
        Quad s[5] = {s0, s0, s0, s0, Quad(0.0f)};
        for (int j = 0; j < 3; ++j) {
            const Quad share =
                xsimd::select(detail, s0 * (xsimd::abs(rms[j + 1]) * inv_rms1) * kept[j], Quad(0.0f));
            Quad p = xsimd::sqrt(load(t.moved[j]) * load(t.factor[j]) * (1.0f / float(kBlockVoxels)));
            p = xsimd::select(xsimd::isfinite(p), p, Quad(0.0f));
            s[j + 1] = xsimd::min(xsimd::sqrt(share * xsimd::min(share, p)), s[j]);
        }
        // What a ray sees of what is left out at λ = 2, 4, 8: that error varies over 16/λ
        // voxels, so a ray through the block's 16 averages about λ independent pieces of it.
        for (int j = 1; j < 4; ++j) s[j] = s[j] * ray_average[j - 1];
        alignas(64) float lane[5][W];
        for (int i = 0; i < 5; ++i) s[i].store_aligned(lane[i]);
        for (size_t l = 0; l < lanes; ++l)
            for (int i = 0; i < 5; ++i) out[first + l][size_t(i)] = double(lane[i][l]);
    }
}

}  // namespace fathom
