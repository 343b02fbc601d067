// LOD selection (thesis §3.1.2): each block's class and per-upgrade significance gains,
// kept per reader and TF, then per frame the greedy upgrade queue under the budget.
#include "lod_occlusion_local.h"

#include <fathom/core/error.h>
#include <fathom/render/lod.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <optional>

namespace fathom {

namespace {

/// The TF's behaviour over value bins, so that classifying a block is two lookups instead of
/// a search through the TF's points. Conservative: a bin counts as visible (or as varying)
/// when the TF is anywhere visible (or not constant) within it, so a block is only called
/// empty or flat when the exact test would say so too.
class TfBins {
  public:
    TfBins(const TransferFunction& tf, double lo, double hi)
        : m_lo(lo), m_scale(hi > lo ? kBins / (hi - lo) : 0.0), m_bin(size_t(kBins), 0) {
        const double w = hi > lo ? (hi - lo) / kBins : 0.0;
        uint32_t visible = 0, run = 0;
        bool constant_before = false;
        for (int i = 0; i < kBins; ++i) {
            const double a = lo + i * w, b = lo + (i + 1) * w;
            const bool seen = !tf.transparent_over(a, b), constant = tf.constant_over(a, b);
            // A run continues while consecutive bins are constant and equal to each other.
            if (i > 0 && !(constant && constant_before && tf.constant_over(a - w, b))) ++run;
            m_bin[size_t(i)] = visible << kVisibleShift | run << kRunShift | uint32_t(constant) << 1 | uint32_t(seen);
            if (seen && m_first_visible == size_t(kBins)) m_first_visible = size_t(i);
            visible += seen;
            constant_before = constant;
        }
    }
    /// Empty, Flat or Varying for a block whose values span [a, b].
    BlockClass classify(double a, double b) const {
        const uint32_t lo = m_bin[bin(a)], hi = m_bin[bin(b)];
        // Visible bins before j + 1 against before i; both constant and in one run. Without
        // branches: which class a block is follows no pattern the predictor could learn.
        const bool empty = (hi >> kVisibleShift) + (hi & 1) == (lo >> kVisibleShift);
        const bool flat = (lo & hi & 2) != 0 && ((lo ^ hi) & kRunMask) == 0;
        return empty ? BlockClass::Empty : flat ? BlockClass::Flat : BlockClass::Varying;
    }

    /// The first bin where the TF is visible (kBins when none is).
    size_t first_visible() const { return m_first_visible; }
    size_t bin(double v) const {
        // Clamped before the conversion, so that values far outside stay in range; NaN fails
        // the first test and lands in bin 0.
        double x = (v - m_lo) * m_scale;
        x = x > 0.0 ? x : 0.0;
        x = x < double(kBins - 1) ? x : double(kBins - 1);
        return size_t(x);
    }

  private:
    // Per bin, one word: the visible bins before it (bits 18–31), its run of equal constant
    // bins (bits 2–17), constant (bit 1), visible (bit 0). Two reads classify a block.
    static constexpr int kBins = 4096;
    static constexpr int kVisibleShift = 18, kRunShift = 2;
    static constexpr uint32_t kRunMask = 0xffffu << kRunShift;
    static_assert(kBins < (1 << 14) && kBins <= 0xffff);
    double m_lo, m_scale;
    std::vector<uint32_t> m_bin;
    size_t m_first_visible = kBins;
};

/// A block's bounding sphere in patient mm, for the view term.
struct BlockSphere {
    Vec3d centre;
    double radius;
};

/// The bounding spheres of `blocks`, in their order.
void block_spheres(const FvbReader& fvb, const std::vector<uint32_t>& blocks,
                   std::vector<BlockSphere>& out) {
    const VolumeGeometry& g = fvb.geometry();
    out.resize(blocks.size());
    for (size_t i = 0; i < blocks.size(); ++i) {
        const Vec3i c = fvb.grid().coord(blocks[i]), ext = fvb.grid().extent(c);
        const Vec3d centre = g.index_to_patient(Vec3d(c.x * 16, c.y * 16, c.z * 16) +
                                                Vec3d(ext.x - 1, ext.y - 1, ext.z - 1) * 0.5);
        out[i] = {centre, 0.5 * length(Vec3d(ext.x, ext.y, ext.z) * g.spacing)};
    }
}

/// View-dependent factors for the upgrades of a block to levels 2, 4, 8 and 16: 0 outside
/// the frustum, (voxel/pixel)² where an upgrade's voxels project below a pixel, else 1. The
/// camera's frame, and for orthographic views the pixel factors, are worked out once per
/// selection, not per block; the blocks' spheres once per set of varying blocks.
class ViewTerm {
  public:
    ViewTerm(const FvbReader& fvb, const LodOptions& o)
        : m_on(o.camera && o.width > 0 && o.height > 0) {
        if (!m_on) return;
        const Camera& cam = *o.camera;
        m_eye = cam.eye;
        m_fwd = normalize(cam.target - cam.eye);
        m_right = normalize(cross(m_fwd, cam.up));
        m_up = cross(m_right, m_fwd);
        m_aspect = double(o.width) / double(o.height);
        m_perspective = cam.perspective;
        m_height = o.height;
        const Vec3d sp = fvb.geometry().spacing;
        m_spacing = std::max({sp.x, sp.y, sp.z});
        if (cam.perspective) {
            m_tan = std::tan(0.5 * cam.fov_deg * std::numbers::pi / 180.0);
        } else {
            m_half_h = 0.5 * cam.view_height_mm;
            m_pixel = pixel_weights(cam.view_height_mm / o.height);
        }
    }
    std::array<double, 4> weights(const BlockSphere& sphere) const {
        if (!m_on) return {1, 1, 1, 1};
        const double radius = sphere.radius;
        const Vec3d d = sphere.centre - m_eye;
        double half_h = m_half_h;
        if (m_perspective) {
            const double depth = dot(d, m_fwd);
            if (depth + radius <= 0) return {0, 0, 0, 0};  // behind the eye
            half_h = std::max(depth, 1e-6) * m_tan;
        }
        if (std::abs(dot(d, m_up)) > half_h + radius ||
            std::abs(dot(d, m_right)) > half_h * m_aspect + radius)
            return {0, 0, 0, 0};  // outside the frustum
        return m_perspective ? pixel_weights(2.0 * half_h / m_height) : m_pixel;
    }

  private:
    std::array<double, 4> pixel_weights(double pixel_mm) const {
        std::array<double, 4> w{1, 1, 1, 1};
        for (int i = 0; i < 4; ++i) {
            const double voxel_mm = m_spacing * 16.0 / kBlockLevels[i + 1];
            if (voxel_mm < pixel_mm) w[size_t(i)] = (voxel_mm / pixel_mm) * (voxel_mm / pixel_mm);
        }
        return w;
    }
    bool m_on;
    bool m_perspective = false;
    Vec3d m_eye, m_fwd, m_right, m_up;
    double m_aspect = 1, m_tan = 0, m_half_h = 0, m_spacing = 0;
    std::array<double, 4> m_pixel{1, 1, 1, 1};
    int m_height = 1;
};

/// Buckets of the keys for the selection's first, linear pass.
constexpr int kKeyBuckets = 1 << 16;
/// The top 16 bits of a non-negative float key (sign, exponent, 7 mantissa bits): a larger
/// key, a larger or equal bucket.
inline uint32_t key_bucket(float key) { return std::bit_cast<uint32_t>(key) >> 16; }

/// An upgrade step as one integer whose descending order is the queue's pop order: key ↓,
/// then block ↑, then step ↑.
constexpr uint64_t kMaxBlocks = uint64_t(1) << 30;
inline uint64_t step_code(float key, size_t block, int from) {
    return (uint64_t(std::bit_cast<uint32_t>(key)) << 32) |
           ((kMaxBlocks - 1 - block) << 2) | uint64_t(3 - from);
}
inline size_t step_block(uint64_t code) { return size_t(kMaxBlocks - 1 - ((code & 0xffffffffu) >> 2)); }
inline int step_from(uint64_t code) { return 3 - int(code & 3); }

/// The TF's tables for the selection, kept between calls while the TF's points are the same,
/// rebuilt when they change.
struct TfTables {
    std::vector<TfPoint> points;
    double depth_mm = 0;
    std::pair<double, double> data;  ///< the reader's value_range
    std::optional<PerceptualTf> tstar;
    std::optional<TfBins> bins;
};
bool same_points(const std::vector<TfPoint>& a, const std::vector<TfPoint>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i)
        if (a[i].value != b[i].value || a[i].alpha != b[i].alpha || a[i].rgb.x != b[i].rgb.x ||
            a[i].rgb.y != b[i].rgb.y || a[i].rgb.z != b[i].rgb.z)
            return false;
    return true;
}
/// A ray's path through a block: 16 voxels at the mean spacing.
double block_depth_mm(const FvbReader& fvb) {
    const Vec3d sp = fvb.geometry().spacing;
    return 16.0 * (sp.x + sp.y + sp.z) / 3.0;
}
const TfTables& tf_tables(const TransferFunction& tf, const FvbReader& fvb) {
    static thread_local TfTables cache;
    const double depth_mm = block_depth_mm(fvb);
    const std::pair<double, double> data = fvb.value_range();
    if (cache.tstar && cache.depth_mm == depth_mm && cache.data == data &&
        same_points(cache.points, tf.points()))
        return cache;
    // Over the TF's span cut to the data's: the TF is constant beyond its first and last
    // points, and no block holds values beyond the data's, so clamped lookups stay exact.
    const auto [lo, hi] = tf_span(tf, data);
    cache.tstar.emplace(tf, lo, hi, 1024, depth_mm);
    // The bins reach past the span, so a block wholly beyond it lands in a bin where the TF
    // is constant (flat or empty), never in the edge bin of a ramp.
    const double margin = (hi - lo) / 16;
    cache.bins.emplace(tf, lo - margin, hi + margin);
    cache.points = tf.points();
    cache.depth_mm = depth_mm;
    cache.data = data;
    return cache;
}

/// The reader's blocks in ascending order of the larger end of their value range (NaN ends
/// left out; a block with none first), kept per reader: a TF that is transparent below some
/// bin makes every block before the first whose larger end reaches that bin empty.
struct RangeOrder {
    uint64_t reader = 0;
    std::vector<uint32_t> block;
    std::vector<float> top;  ///< the larger end, in that order
};
const RangeOrder& range_order(const FvbReader& fvb) {
    static thread_local RangeOrder cache;
    if (cache.reader == fvb.serial()) return cache;
    const std::span<const std::array<float, 2>> range = fvb.value_ranges();
    auto top = [](const std::array<float, 2>& r) {
        const float a = std::isnan(r[0]) ? -std::numeric_limits<float>::infinity() : r[0];
        const float b = std::isnan(r[1]) ? -std::numeric_limits<float>::infinity() : r[1];
        return a > b ? a : b;
    };
    std::vector<std::pair<float, uint32_t>> sorted(range.size());
    for (size_t b = 0; b < range.size(); ++b) sorted[b] = {top(range[b]), uint32_t(b)};
    std::sort(sorted.begin(), sorted.end());
    cache.block.resize(range.size());
    cache.top.resize(range.size());
    for (size_t i = 0; i < range.size(); ++i) {
        cache.top[i] = sorted[i].first;
        cache.block[i] = sorted[i].second;
    }
    cache.reader = fvb.serial();
    return cache;
}

/// A block's decoded bytes at each level index (1, 2, 4, 8, 16 voxels a side).
std::array<size_t, 5> level_bytes(const FvbReader& fvb) {
    const size_t bpv = voxel_bytes(fvb.stored_type());
    std::array<size_t, 5> bytes;
    for (size_t i = 0; i < 5; ++i) bytes[i] = size_t(kBlockLevels[i]) * kBlockLevels[i] * kBlockLevels[i] * bpv;
    return bytes;
}

/// What the selection needs of each block before any budget: its class, and for each of its
/// four upgrades the significance gained per byte, (s(λ_i) − s(λ_{i+1})) / Δbytes (tf: thesis
/// eq. 3.2 and block_significance; rece: the RMS reconstruction error, made non-increasing).
/// It depends only on the metadata and, for tf, the TF, so it is kept while the reader, the
/// strategy and the TF's points stay the same (an orbit, a budget or a view change) and
/// rebuilt when any of them changes. Computing it is most of a selection after a TF change.
/// Without a view term the queue's keys follow from it alone, so they and their per-bucket
/// bytes are kept too.
struct BlockGains {
    uint64_t reader = 0;
    LodStrategy strategy = LodStrategy::Uni;
    std::vector<TfPoint> points;
    std::vector<BlockClass> klass;
    std::vector<uint32_t> varying;           ///< the varying blocks, ascending
    std::vector<std::array<float, 4>> rate;  ///< per varying block: gain per byte of each step
    std::vector<std::array<float, 4>> key;   ///< per varying block: the keys without a view term
    std::vector<uint64_t> bucket_bytes;      ///< bytes of those keys' steps per key bucket
    size_t empty = 0, flat = 0;
    uint64_t build = 0;  ///< changes at every rebuild (for what is derived from the classes)
};

/// A block's queue keys: a step enters the queue only once the one before it is applied, so
/// it is popped at the smallest key along its chain so far (its "effective" key).
inline void chain_keys(std::array<float, 4>& k) {
    for (int i = 1; i < 4; ++i) k[size_t(i)] = k[size_t(i)] < k[size_t(i - 1)] ? k[size_t(i)] : k[size_t(i - 1)];
}

const BlockGains& block_gains(const FvbReader& fvb, const TransferFunction& tf, LodStrategy strategy) {
    static thread_local BlockGains cache;
    const bool by_tf = strategy == LodStrategy::Tf;
    if (cache.reader == fvb.serial() && cache.strategy == strategy &&
        (!by_tf || same_points(cache.points, tf.points())))
        return cache;
    const size_t nb = fvb.block_count();
    const std::array<size_t, 5> bytes = level_bytes(fvb);
    double per_byte[4];  // 1 / the step's bytes
    size_t step_bytes[4];
    for (size_t i = 0; i < 4; ++i) {
        step_bytes[i] = bytes[i + 1] - bytes[i];
        per_byte[i] = 1.0 / double(step_bytes[i]);
    }
    // A TF change on the reader of the last call, rather than its first selection (which may
    // be the only one, as in a one-frame render): the pass below may then sort the reader's
    // blocks once, so that this and later changes skip the blocks below the TF.
    const bool tf_change = cache.reader == fvb.serial();
    cache.reader = 0;  // invalid until built
    // By the TF, a block is empty unless the classification below says otherwise.
    cache.klass.assign(nb, by_tf ? BlockClass::Empty : BlockClass::Varying);
    cache.empty = cache.flat = 0;
    cache.varying.clear();
    if (strategy != LodStrategy::Uni) {
        cache.bucket_bytes.assign(kKeyBuckets, 0);
        // The v-th varying block's gains per byte from its s(λ), its keys, and their bytes
        // per bucket.
        auto set_gains = [&](size_t v, const std::array<double, 5>& s) {
            std::array<float, 4> r;
            for (int i = 0; i < 4; ++i) {
                const float rate = float((s[size_t(i)] - s[size_t(i + 1)]) * per_byte[i]);
                r[size_t(i)] = rate > 0 ? rate : 0.0f;  // also NaN from hostile metadata
            }
            std::array<float, 4> k = r;
            chain_keys(k);
            cache.rate[v] = r;
            cache.key[v] = k;
            for (int i = 0; i < 4; ++i) cache.bucket_bytes[key_bucket(k[size_t(i)])] += step_bytes[i];
        };
        if (by_tf) {
            const TfTables& t = tf_tables(tf, fvb);
            // Classes first, from min and max alone; then the varying blocks' significance
            // in batches (block_significance works across the blocks of a batch at once).
            // Listed into a buffer kept at nb entries (resizing the list itself to nb on every
            // call would zero-fill it), then copied.
            static thread_local std::vector<uint32_t> listed;
            listed.resize(nb);
            const std::span<const std::array<float, 2>> range = fvb.value_ranges();
            // Only blocks whose range reaches the TF's first visible bin can be anything but
            // empty; they are marked in a bitmap and classified in ascending order. (On a
            // reader's first selection every block is marked: no sorting for one frame.)
            static thread_local std::vector<uint64_t> marked;
            if (tf_change) {
                const RangeOrder& order = range_order(fvb);
                const size_t first = t.bins->first_visible();
                const size_t skip = size_t(
                    std::partition_point(order.top.begin(), order.top.end(),
                                         [&](float v) { return t.bins->bin(v) < first; }) -
                    order.top.begin());
                marked.assign((nb + 63) / 64, 0);
                for (size_t i = skip; i < nb; ++i) marked[order.block[i] >> 6] |= uint64_t(1) << (order.block[i] & 63);
            } else {
                marked.assign((nb + 63) / 64, ~uint64_t(0));
                if (nb % 64) marked.back() = (uint64_t(1) << (nb % 64)) - 1;
            }
            size_t count = 0, flat = 0;
            for (size_t w = 0; w < marked.size(); ++w)
                for (uint64_t bits = marked[w]; bits; bits &= bits - 1) {
                    const size_t b = w * 64 + size_t(std::countr_zero(bits));
                    const BlockClass c = t.bins->classify(range[b][0], range[b][1]);
                    cache.klass[b] = c;
                    listed[count] = uint32_t(b);  // kept only when varying
                    count += c == BlockClass::Varying;
                    flat += c == BlockClass::Flat;
                }
            std::vector<uint32_t>& varying = cache.varying;
            varying.assign(listed.begin(), listed.begin() + long(count));
            cache.flat = flat;
            cache.empty = nb - count - flat;
            cache.rate.resize(varying.size());
            cache.key.resize(varying.size());
            constexpr size_t kBatch = 16;
            const BlockMeta* metas[kBatch];
            std::array<double, 5> s[kBatch];
            for (size_t first = 0; first < varying.size(); first += kBatch) {
                const size_t n = std::min(kBatch, varying.size() - first);
                for (size_t i = 0; i < n; ++i) metas[i] = &fvb.meta(varying[first + i]);
                // The next batch's metadata (two cache lines each) while this one computes:
                // the varying blocks lie apart, so the hardware prefetcher does not find them.
                for (size_t i = first + kBatch; i < std::min(first + 2 * kBatch, varying.size()); ++i) {
                    const char* p = reinterpret_cast<const char*>(&fvb.meta(varying[i]));
                    __builtin_prefetch(p);
                    __builtin_prefetch(p + sizeof(BlockMeta) - 1);
                }
                block_significance(metas, n, *t.tstar, s);
                for (size_t i = 0; i < n; ++i) set_gains(first + i, s[i]);
            }
        } else {  // RecE: RMS reconstruction error in data units, made non-increasing
            cache.varying.resize(nb);
            cache.rate.resize(nb);
            cache.key.resize(nb);
            for (size_t b = 0; b < nb; ++b) {
                cache.varying[b] = uint32_t(b);
                const BlockMeta& m = fvb.meta(b);
                std::array<double, 5> s;
                for (int i = 0; i < 4; ++i) s[size_t(i)] = m.error_rms[i];
                s[4] = 0;
                for (int i = 1; i < 5; ++i) s[size_t(i)] = std::min(s[size_t(i)], s[size_t(i - 1)]);
                set_gains(b, s);  // every block is its own v
            }
        }
    }
    cache.strategy = strategy;
    cache.points = by_tf ? tf.points() : std::vector<TfPoint>{};
    cache.reader = fvb.serial();
    static thread_local uint64_t builds = 0;
    cache.build = ++builds;
    return cache;
}

/// Weighted quickselect: the longest prefix, in pop order (descending codes), of `steps`
/// whose costs fit in `left`. Moves that prefix to the front and returns its length; expected
/// linear time.
template <typename Cost>
size_t fitting_prefix(std::vector<uint64_t>& steps, size_t count, size_t left, Cost cost) {
    // steps[0, lo) are the first lo steps in pop order and fit; steps[lo, hi) are, as a set,
    // the ones ranked lo … hi−1; the answer lies in [lo, hi].
    size_t lo = 0, hi = count;
    while (lo < hi) {
        const uint64_t pivot = steps[lo + (hi - lo) / 2];
        const auto first = steps.begin() + long(lo);
        const auto split =
            std::partition(first, steps.begin() + long(hi), [&](uint64_t x) { return x > pivot; });
        size_t head = 0;
        for (auto it = first; it != split; ++it) head += cost(*it);
        if (head > left) {  // the first step that does not fit is among those before the pivot
            hi = size_t(split - steps.begin());
            continue;
        }
        left -= head;
        lo = size_t(split - steps.begin());
        // The pivot is next in pop order (codes are unique).
        std::iter_swap(steps.begin() + long(lo),
                       std::find(steps.begin() + long(lo), steps.begin() + long(hi), pivot));
        if (cost(steps[lo]) > left) break;
        left -= cost(steps[lo]);
        ++lo;
    }
    return lo;
}

}  // namespace

LodSelection select_lod(const FvbReader& fvb, const TransferFunction& tf, const LodOptions& o) {
    LodSelection sel;
    select_lod(fvb, tf, o, sel);
    return sel;
}

void select_lod(const FvbReader& fvb, const TransferFunction& tf, const LodOptions& o, LodSelection& sel) {
    const auto t0 = std::chrono::steady_clock::now();
    const size_t nb = fvb.block_count();
    FATHOM_THROW_IF(nb >= kMaxBlocks, InvalidArgument,
                    "%s: %zu blocks are more than the LOD selection handles (2^30)",
                    fvb.path().c_str(), nb);
    const std::array<size_t, 5> bytes = level_bytes(fvb);

    // The TF only speaks through the "tf" strategy; the baselines ignore it entirely.
    const BlockGains& g = block_gains(fvb, tf, o.strategy);
    const size_t candidates = nb - g.empty;
    const size_t minimum = candidates * bytes[0];
    FATHOM_THROW_IF(minimum > o.budget_bytes, OutOfBudget,
                    "--budget %zu bytes is too small: the %zu non-empty blocks need at least %zu "
                    "bytes (%.2f MiB) at one voxel each; raise the budget to at least that",
                    o.budget_bytes, candidates, minimum, double(minimum) / (1 << 20));
    sel.budget_bytes = o.budget_bytes;
    sel.blocks_per_level = {};
    sel.klass = g.klass;
    sel.empty_blocks = g.empty;
    sel.flat_blocks = g.flat;
    sel.level.resize(nb);
    for (size_t b = 0; b < nb; ++b) sel.level[b] = g.klass[b] == BlockClass::Empty ? 0 : 1;

    if (o.strategy == LodStrategy::Uni) {
        int li = 0;
        while (li < 4 && candidates * bytes[li + 1] <= o.budget_bytes) ++li;
        for (size_t b = 0; b < nb; ++b)
            if (sel.level[b]) sel.level[b] = uint8_t(kBlockLevels[li]);
        sel.resident_bytes = candidates * bytes[li];
        sel.blocks_per_level[size_t(li)] = candidates;
    } else {
        // The greedy queue of thesis §3.1.2, computed without a heap. A block's next step only
        // enters the queue once its previous step is applied, so a step is popped at the
        // smallest key along its chain so far (its "effective" key); popping in order of
        // effective key until a step does not fit is then the prefix of all steps sorted by
        // (effective key ↓, block ↑, step ↑) whose byte sum stays within the budget.
        // Each varying block's keys, and the bytes of the steps per key bucket, so that only
        // the steps of the bucket where the budget runs out need ranking. Without a view term
        // both come with the gains; with one they are made here (kept between calls: fresh
        // vectors per frame cost page faults).
        const std::vector<std::array<float, 4>>* keys = &g.key;
        const std::vector<uint64_t>* bucket_bytes = &g.bucket_bytes;
        if (o.camera) {
            static thread_local std::vector<std::array<float, 4>> view_keys;
            static thread_local std::vector<uint64_t> view_bucket_bytes;
            view_keys.resize(g.varying.size());
            view_bucket_bytes.assign(kKeyBuckets, 0);
            const ViewTerm view_term(fvb, o);
            static thread_local std::vector<BlockSphere> spheres;
            static thread_local uint64_t spheres_build = 0;
            if (spheres_build != g.build) {
                block_spheres(fvb, g.varying, spheres);
                spheres_build = g.build;
            }
            static thread_local std::vector<float> visibility;
            const bool occlusion =
                o.occlusion && o.strategy == LodStrategy::Tf && o.width > 0 && o.height > 0;
            if (occlusion)
                block_visibility(fvb, g.klass, g.build, *tf_tables(tf, fvb).tstar,
                                 tf.reference_step_mm(), *o.camera, o.width, o.height, visibility);
            for (size_t v = 0; v < g.varying.size(); ++v) {
                const size_t b = g.varying[v];
                std::array<float, 4>& k = view_keys[v];
                const std::array<double, 4> view = view_term.weights(spheres[v]);
                if (view[0] == 0) {  // outside the view frustum: no upgrades
                    k = {-1, -1, -1, -1};
                    continue;
                }
                const float seen = occlusion ? visibility[b] : 1.0f;
                for (int i = 0; i < 4; ++i)
                    k[size_t(i)] = float(view[size_t(i)]) * seen * g.rate[v][size_t(i)];
                chain_keys(k);
                for (int i = 0; i < 4; ++i) view_bucket_bytes[key_bucket(k[size_t(i)])] += bytes[i + 1] - bytes[i];
            }
            keys = &view_keys;
            bucket_bytes = &view_bucket_bytes;
        }
        size_t resident = minimum, left = o.budget_bytes - minimum;
        // Whole buckets from the top while they fit: their steps all come before the first
        // that does not.
        uint32_t cut = kKeyBuckets;
        while (cut > 0 && (*bucket_bytes)[cut - 1] <= left) left -= (*bucket_bytes)[--cut];
        // Apply those; list the steps of the bucket below the cut for ranking. A block's keys
        // do not increase, so its taken steps are a prefix and its listed ones follow them.
        static thread_local std::vector<uint64_t> ranked;
        ranked.clear();
        for (size_t v = 0; v < g.varying.size(); ++v) {
            const size_t b = g.varying[v];
            const std::array<float, 4>& k = (*keys)[v];
            int taken = 0;
            while (taken < 4 && k[size_t(taken)] >= 0 && key_bucket(k[size_t(taken)]) >= cut) ++taken;
            sel.level[b] = uint8_t(kBlockLevels[taken]);
            resident += bytes[taken] - bytes[0];
            for (int i = taken; i < 4 && k[size_t(i)] >= 0 && key_bucket(k[size_t(i)]) + 1 == cut; ++i)
                ranked.push_back(step_code(k[size_t(i)], b, i));
        }
        auto cost = [&](uint64_t code) { return bytes[step_from(code) + 1] - bytes[step_from(code)]; };
        const size_t fit = fitting_prefix(ranked, ranked.size(), left, cost);
        for (size_t i = 0; i < fit; ++i) {
            const size_t b = step_block(ranked[i]);
            const int from = step_from(ranked[i]);
            sel.level[b] = std::max<uint8_t>(sel.level[b], uint8_t(kBlockLevels[from + 1]));
            resident += cost(ranked[i]);
        }
        sel.resident_bytes = resident;
        // Flat blocks stay at one voxel; only the varying ones need counting.
        sel.blocks_per_level[0] = g.flat;
        for (const uint32_t b : g.varying) ++sel.blocks_per_level[size_t(std::countr_zero(unsigned(sel.level[b])))];
    }
    sel.select_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace fathom
