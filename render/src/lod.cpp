#include <fathom/core/color.h>
#include <fathom/core/error.h>
#include <fathom/render/lod.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <optional>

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

PerceptualTf::PerceptualTf(const TransferFunction& tf, double lo, double hi, int entries)
    : m_lo(lo),
      m_scale(hi > lo ? (entries - 1) / (hi - lo) : 0.0),
      m_table(size_t(std::max(2, entries))) {
    for (size_t i = 0; i < m_table.size(); ++i) {
        const double v = m_scale > 0 ? lo + double(i) / m_scale : lo;
        const Rgba c = tf.evaluate(v);
        m_table[i] = linear_rgb_to_luv(Vec3d(c.r, c.g, c.b) * c.a);  // thesis eq. 3.1
    }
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
    const Vec3d mean = tstar(m.mean);
    const double w = (double(m.max) - double(m.min)) / 8.0;
    PerceptualTf::PerturbationRow row[3];
    for (int j = 0; j < 3; ++j) row[j] = tstar.perturbation_row(m.error_rms[j + 1]);
    double sum = 0, moved[3] = {0, 0, 0};
    for (int i = 0; i < 8; ++i) {
        if (m.histogram[i] == 0) continue;
        const double x = double(m.min) + (i + 0.5) * w, h = double(m.histogram[i]);
        // ΔE² directly: ΔE is the Euclidean distance in L*u*v*, and only its square sums.
        const Vec3d d = tstar(x) - mean;
        sum += dot(d, d) * h;
        const size_t at = tstar.perturbation_index(x);
        for (int j = 0; j < 3; ++j) moved[j] += h * double(row[j].at(at));
    }
    std::array<double, 5> s{};
    s[0] = std::sqrt(sum / double(kBlockVoxels));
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

namespace {

/// The TF's behaviour over value bins, so that classifying a block is two lookups instead of
/// a search through the TF's points. Conservative: a bin counts as visible (or as varying)
/// when the TF is anywhere visible (or not constant) within it, so a block is only called
/// empty or flat when the exact test would say so too.
class TfBins {
  public:
    TfBins(const TransferFunction& tf, double lo, double hi, int bins = 4096)
        : m_lo(lo),
          m_scale(hi > lo ? bins / (hi - lo) : 0.0),
          m_bins(bins),
          m_visible(size_t(bins) + 1, 0),
          m_run(size_t(bins), 0),
          m_constant(size_t(bins), 0) {
        const double w = hi > lo ? (hi - lo) / bins : 0.0;
        uint32_t run = 0;
        for (int i = 0; i < bins; ++i) {
            const double a = lo + i * w, b = lo + (i + 1) * w;
            m_visible[size_t(i) + 1] = m_visible[size_t(i)] + (tf.transparent_over(a, b) ? 0 : 1);
            m_constant[size_t(i)] = tf.constant_over(a, b);
            // A run continues while consecutive bins are constant and equal to each other.
            if (i > 0 &&
                !(m_constant[size_t(i)] && m_constant[size_t(i - 1)] && tf.constant_over(a - w, b)))
                ++run;
            m_run[size_t(i)] = run;
        }
    }
    bool transparent(double a, double b) const {
        const auto [i, j] = range(a, b);
        return m_visible[size_t(j) + 1] == m_visible[size_t(i)];
    }
    bool constant(double a, double b) const {
        const auto [i, j] = range(a, b);
        return m_constant[size_t(i)] && m_constant[size_t(j)] &&
               m_run[size_t(i)] == m_run[size_t(j)];
    }

  private:
    std::pair<int, int> range(double a, double b) const {
        const int i = std::clamp(int(std::floor((a - m_lo) * m_scale)), 0, m_bins - 1);
        const int j = std::clamp(int(std::floor((b - m_lo) * m_scale)), 0, m_bins - 1);
        return {i, j};
    }
    double m_lo, m_scale;
    int m_bins;
    std::vector<uint32_t> m_visible;  // prefix count of visible bins
    std::vector<uint32_t> m_run;
    std::vector<uint8_t> m_constant;
};

/// View-dependent factors for the upgrades of block b to levels 2, 4, 8 and 16: 0 outside
/// the frustum, (voxel/pixel)² where an upgrade's voxels project below a pixel, else 1.
std::array<double, 4> view_weights(const FvbReader& fvb, size_t b, const LodOptions& o) {
    std::array<double, 4> w{1, 1, 1, 1};
    if (!o.camera || o.width <= 0 || o.height <= 0) return w;
    const Camera& cam = *o.camera;
    const VolumeGeometry& g = fvb.geometry();
    const Vec3i org = fvb.grid().origin(b), ext = fvb.grid().extent(b);
    const Vec3d centre = g.index_to_patient(Vec3d(org.x, org.y, org.z) +
                                            Vec3d(ext.x - 1, ext.y - 1, ext.z - 1) * 0.5);
    const double radius = 0.5 * length(Vec3d(ext.x, ext.y, ext.z) * g.spacing);
    const Vec3d fwd = normalize(cam.target - cam.eye), right = normalize(cross(fwd, cam.up));
    const Vec3d up = cross(right, fwd);
    const Vec3d d = centre - cam.eye;
    const double depth = dot(d, fwd);
    const double aspect = double(o.width) / double(o.height);
    double half_h, pixel_mm;
    if (cam.perspective) {
        const double t = std::tan(0.5 * cam.fov_deg * 3.14159265358979323846 / 180.0);
        if (depth + radius <= 0) return {0, 0, 0, 0};  // behind the eye
        half_h = std::max(depth, 1e-6) * t;
        pixel_mm = 2.0 * half_h / o.height;
    } else {
        half_h = 0.5 * cam.view_height_mm;
        pixel_mm = cam.view_height_mm / o.height;
    }
    if (std::abs(dot(d, up)) > half_h + radius ||
        std::abs(dot(d, right)) > half_h * aspect + radius)
        return {0, 0, 0, 0};  // outside the frustum
    const double spacing = std::max({g.spacing.x, g.spacing.y, g.spacing.z});
    for (int i = 0; i < 4; ++i) {
        const double voxel_mm = spacing * 16.0 / kBlockLevels[i + 1];
        if (voxel_mm < pixel_mm) w[size_t(i)] = (voxel_mm / pixel_mm) * (voxel_mm / pixel_mm);
    }
    return w;
}

/// Buckets of the keys for the selection's first, linear pass.
constexpr int kKeyBuckets = 1 << 16;
/// The top 16 bits of a double's bits made unsigned-ordered (a larger key, a larger bucket).
inline uint32_t key_bucket(double key) {
    uint64_t u;
    std::memcpy(&u, &key, sizeof u);
    u = (u >> 63) ? ~u : (u | (uint64_t(1) << 63));
    return uint32_t(u >> 48);
}

struct Step {
    double key;
    uint32_t block;
    uint8_t from;  // level index
};
struct StepOrder {
    bool operator()(const Step& a, const Step& b) const {
        if (a.key != b.key) return a.key < b.key;  // max-heap on key
        return a.block > b.block;                  // then the lower block index first
    }
};

/// The TF's tables for the selection, kept between calls while the TF's points are the same
/// (an orbit, a budget or view change), rebuilt when they change: building them costs about
/// as much as a selection.
struct TfTables {
    std::vector<TfPoint> points;
    std::optional<PerceptualTf> tstar;
    std::optional<TfBins> bins;
};
const TfTables& tf_tables(const TransferFunction& tf) {
    static thread_local TfTables cache;
    const std::vector<TfPoint>& p = tf.points();
    bool same = cache.tstar.has_value() && cache.points.size() == p.size();
    for (size_t i = 0; same && i < p.size(); ++i)
        same = cache.points[i].value == p[i].value && cache.points[i].alpha == p[i].alpha &&
               cache.points[i].rgb.x == p[i].rgb.x && cache.points[i].rgb.y == p[i].rgb.y &&
               cache.points[i].rgb.z == p[i].rgb.z;
    if (same) return cache;
    // Over the TF's own span: it is constant beyond its first and last points, so clamped
    // lookups stay exact, and no pass over the blocks is needed to find the data range.
    const auto [lo, hi] = tf_span(tf);
    cache.tstar.emplace(tf, lo, hi, 1024);
    // The bins reach past the span, so a block wholly beyond it lands in a bin where the TF
    // is constant (flat or empty), never in the edge bin of a ramp.
    const double margin = (hi - lo) / 16;
    cache.bins.emplace(tf, lo - margin, hi + margin);
    cache.points = p;
    return cache;
}

}  // namespace

LodSelection select_lod(const FvbReader& fvb, const TransferFunction& tf, const LodOptions& o) {
    const auto t0 = std::chrono::steady_clock::now();
    const size_t nb = fvb.block_count();
    const size_t bpv = voxel_bytes(fvb.stored_type());
    size_t bytes[5];
    for (int i = 0; i < 5; ++i)
        bytes[i] = size_t(kBlockLevels[i]) * kBlockLevels[i] * kBlockLevels[i] * bpv;

    LodSelection sel;
    sel.budget_bytes = o.budget_bytes;
    sel.level.assign(nb, 0);
    sel.klass.assign(nb, BlockClass::Varying);
    // The TF only speaks through the "tf" strategy; the baselines ignore it entirely, so its
    // tables are built only for that strategy.
    const bool by_tf = o.strategy == LodStrategy::Tf;
    const PerceptualTf* tstar = nullptr;
    const TfBins* bins = nullptr;
    if (by_tf) {
        const TfTables& t = tf_tables(tf);
        tstar = &*t.tstar;
        bins = &*t.bins;
    }
    // One pass over the metadata: classify each block and, for tf and rece, list its upgrade
    // steps (see below).
    // Kept between calls: a fresh 14 MB vector per frame (full body) costs ~1 ms of page faults.
    static thread_local std::vector<Step> steps;
    steps.clear();
    // Bytes of the steps per key bucket (the top 16 bits of the key's order-preserving bit
    // pattern), so that the selection below only has to rank the steps of one bucket.
    static thread_local std::vector<uint64_t> bucket_bytes;
    if (o.strategy != LodStrategy::Uni) bucket_bytes.assign(kKeyBuckets, 0);  // uni has no steps
    size_t candidates = 0;
    for (size_t b = 0; b < nb; ++b) {
        const BlockMeta& m = fvb.meta(b);
        if (by_tf) {
            if (bins->transparent(m.min, m.max))
                sel.klass[b] = BlockClass::Empty;
            else if (bins->constant(m.min, m.max))
                sel.klass[b] = BlockClass::Flat;
        }
        if (sel.klass[b] == BlockClass::Empty) {
            ++sel.empty_blocks;
            continue;
        }
        ++candidates;
        sel.level[b] = 1;
        if (sel.klass[b] == BlockClass::Flat) {
            ++sel.flat_blocks;
            continue;
        }
        if (o.strategy == LodStrategy::Uni) continue;
        std::array<double, 5> s;
        if (by_tf) {
            s = block_significance(m, *tstar);
        } else {  // RecE: RMS reconstruction error in data units, made non-increasing
            for (int i = 0; i < 4; ++i) s[size_t(i)] = m.error_rms[i];
            s[4] = 0;
            for (int i = 1; i < 5; ++i) s[size_t(i)] = std::min(s[size_t(i)], s[size_t(i - 1)]);
        }
        const std::array<double, 4> view =
            o.camera ? view_weights(fvb, b, o) : std::array<double, 4>{1, 1, 1, 1};
        if (view[0] == 0) continue;  // outside the view frustum: no upgrades
        double effective = std::numeric_limits<double>::infinity();
        for (int i = 0; i < 4; ++i) {
            effective = std::min(effective, view[size_t(i)] * (s[size_t(i)] - s[size_t(i + 1)]) /
                                                double(bytes[i + 1] - bytes[i]));
            effective += 0.0;  // −0 → +0: the pop order does not tell them apart, buckets would
            steps.push_back({effective, uint32_t(b), uint8_t(i)});
            bucket_bytes[key_bucket(effective)] += bytes[i + 1] - bytes[i];
        }
    }
    const size_t minimum = candidates * bytes[0];
    FATHOM_THROW_IF(minimum > o.budget_bytes, OutOfBudget,
                    "--budget %zu bytes is too small: the %zu non-empty blocks need at least %zu "
                    "bytes (%.2f MiB) at one voxel each; raise the budget to at least that",
                    o.budget_bytes, candidates, minimum, double(minimum) / (1 << 20));

    if (o.strategy == LodStrategy::Uni) {
        int li = 0;
        while (li < 4 && candidates * bytes[li + 1] <= o.budget_bytes) ++li;
        for (size_t b = 0; b < nb; ++b)
            if (sel.level[b]) sel.level[b] = uint8_t(kBlockLevels[li]);
        sel.resident_bytes = candidates * bytes[li];
    } else {
        // The greedy queue of thesis §3.1.2, computed without a heap. A block's next step only
        // enters the queue once its previous step is applied, so a step is popped at the
        // smallest key along its chain so far (its "effective" key); popping in order of
        // effective key until a step does not fit is then the prefix of all steps sorted by
        // (effective key ↓, block ↑, step ↑) whose byte sum stays within the budget. That
        // prefix is found by a weighted quickselect in expected linear time.
        size_t resident = minimum;
        auto before = [](const Step& a, const Step& b) {  // pop order
            if (a.key != b.key) return a.key > b.key;
            if (a.block != b.block) return a.block < b.block;
            return a.from < b.from;
        };
        auto cost = [&](const Step& st) { return bytes[st.from + 1] - bytes[st.from]; };
        size_t left = o.budget_bytes - resident;
        // Whole buckets from the top while they fit: their steps all come before the first
        // that does not. Only the steps of the bucket where the budget runs out need ranking;
        // they go to the front of `steps`, the ones taken are applied now.
        int cut = kKeyBuckets;
        while (cut > 0 && bucket_bytes[size_t(cut - 1)] <= left) left -= bucket_bytes[size_t(--cut)];
        size_t ranked = 0;
        for (size_t i = 0; i < steps.size(); ++i) {
            const Step st = steps[i];
            const int bucket = int(key_bucket(st.key));
            if (bucket >= cut) {
                sel.level[st.block] =
                    std::max<uint8_t>(sel.level[st.block], uint8_t(kBlockLevels[st.from + 1]));
                resident += cost(st);
            } else if (bucket == cut - 1) {
                steps[ranked++] = st;
            }
        }
        // Weighted quickselect over those: steps[0, lo) are the first lo steps in pop order
        // and fit; steps[lo, hi) are, as a set, the ones ranked lo..hi−1; the answer lies in
        // [lo, hi].
        size_t lo = 0, hi = ranked;
        while (lo < hi) {
            const Step pivot = steps[lo + (hi - lo) / 2];
            const auto first = steps.begin() + long(lo);
            const auto split = std::partition(first, steps.begin() + long(hi),
                                              [&](const Step& x) { return before(x, pivot); });
            size_t head = 0;
            for (auto it = first; it != split; ++it) head += cost(*it);
            if (head > left) {  // the first step that does not fit is among those before the pivot
                hi = size_t(split - steps.begin());
                continue;
            }
            left -= head;
            lo = size_t(split - steps.begin());
            // The pivot is next in pop order.
            const auto pit = std::find_if(
                steps.begin() + long(lo), steps.begin() + long(hi),
                [&](const Step& x) { return x.block == pivot.block && x.from == pivot.from; });
            std::iter_swap(steps.begin() + long(lo), pit);
            if (cost(steps[lo]) > left) break;
            left -= cost(steps[lo]);
            ++lo;
        }
        for (size_t i = 0; i < lo; ++i) {
            const Step& st = steps[i];
            sel.level[st.block] =
                std::max<uint8_t>(sel.level[st.block], uint8_t(kBlockLevels[st.from + 1]));
            resident += cost(st);
        }
        sel.resident_bytes = resident;
    }
    for (size_t b = 0; b < nb; ++b)
        if (sel.level[b]) ++sel.blocks_per_level[size_t(std::countr_zero(unsigned(sel.level[b])))];
    sel.select_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return sel;
}

}  // namespace fathom
