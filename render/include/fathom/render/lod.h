#pragma once
/// Per-frame, TF-driven level-of-detail selection under a memory budget (thesis §3.1.2).
#include <fathom/codec/fvb.h>
#include <fathom/core/camera.h>
#include <fathom/core/transfer_function.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace fathom {

/// How blocks earn resolution: TF significance (the thesis), reconstruction error in data
/// units ignoring the TF (RecE), or one level everywhere (Uni).
enum class LodStrategy { Tf, RecE, Uni };
/// "tf", "rece" or "uni"; InvalidArgument otherwise.
LodStrategy parse_lod_strategy(const std::string& name, const std::string& flag = "--lod");
const char* lod_strategy_name(LodStrategy s);

/// What a TF makes of a block, judged from its value range alone.
enum class BlockClass : uint8_t {
    Empty,    ///< α = 0 on [min, max]: never decoded or sampled
    Flat,     ///< colour and α constant on [min, max]: one voxel suffices
    Varying,  ///< resolution by significance
};

/// The perceptual TF T*(v) = CIELUV(α(v)·rgb(v)) (thesis eq. 3.1), tabulated once per TF.
class PerceptualTf {
  public:
    /// Over [lo, hi] in `entries` steps; block_depth_mm is a ray's path through a block (for
    /// the colour a ray composites through one, see block_significance).
    PerceptualTf(const TransferFunction& tf, double lo, double hi, int entries = 4096,
                 double block_depth_mm = 16.0);
    /// The perturbation P(v, e) = ½(|T*(v+e) − T*(v)|² + |T*(v−e) − T*(v)|²): the squared ΔE
    /// of a voxel of value v moved by ±e, tabulated over v (the entries, nearest) and e
    /// (half-octave steps of the entry spacing, linear in log e between two rows; below one
    /// spacing it scales as e²).
    /// For a block, the row is looked up once per error e, then read at each value's entry
    /// (histogram_terms): P(v, e) ≈ row.at(entry of v + the pad) · row.factor.
    struct PerturbationRow {
        const float* values;  ///< P(·, e) over the entries, rows k and k + 1 (stride apart)
        double factor;        ///< (e / spacing)² below one spacing, else 1
        float upper;          ///< weight of row k + 1: linear in log2 e between the rows
        size_t next;          ///< offset of row k + 1 (0 at the last row)
        float at(size_t i) const { return values[i] + upper * (values[i + next] - values[i]); }
    };
    PerturbationRow perturbation_row(double e) const {
        const double t = std::abs(e) * m_scale;  // the error in entries
        // Without branches (whether a block's error is below an entry follows no pattern).
        // Below one entry (also 0, and NaN, whose factor is NaN): row 0 scaled by t².
        const bool small = !(t >= 1.0);
        // 2·log2 t from the float's exponent and its mantissa m (log2(1 + m) ≈ m, good to
        // 0.09 in log2, for the weight between two rows half an octave apart).
        const uint32_t bits = std::bit_cast<uint32_t>(small ? 1.0f : float(std::min(t, 1e30)));
        float half_octaves = 2.0f * (float(int(bits >> 23) - 127) + float(bits & 0x7fffffu) * 0x1p-23f);
        constexpr float kLast = float(kPerturbationRows - 1);  // larger errors use the last row
        half_octaves = half_octaves < kLast ? half_octaves : kLast;
        const int k = int(half_octaves);
        return {m_perturbation.data() + size_t(k) * stride(), small ? t * t : 1.0, half_octaves - float(k),
                k < int(kPerturbationRows) - 1 ? stride() : 0};
    }
    /// Over a block's simplified histogram (segment midpoints x_i, counts h_i, each read at
    /// its nearest entry: the same report figures as interpolating, and fewer reads), in float:
    /// Σ h_i·|T*(x_i) − T*(mean)|², for each row j Σ h_i·rows[j].at(x_i's entry) (to be scaled
    /// by rows[j].factor), and the sums the ray term of block_significance needs.
    struct HistogramTerms {
        double spread = 0;           ///< Σ h_i·|T*(x_i) − T*(mean)|²
        double moved[3] = {};        ///< Σ h_i·rows[j].at(x_i's entry)
        double count = 0;            ///< Σ h_i
        double extinction = 0;       ///< Σ h_i·τ(x_i), τ = −ln(1 − α) per reference step
        Vec3d emission;              ///< Σ h_i·τ(x_i)·rgb(x_i), linear
        Vec3d mean_seen;             ///< L*u*v* of seen(τ(mean), τ(mean)·rgb(mean))
    };
    HistogramTerms histogram_terms(const BlockMeta& meta, const PerturbationRow (&rows)[3]) const;
    /// histogram_terms for four blocks at once, lane l for *metas[l] with the rows of its
    /// error_rms[1 … 3], in SIMD across the blocks: what block_significance uses. Bit for bit
    /// what histogram_terms gives (the same float operations in the same order, lane by lane),
    /// which stays as the readable one-block form the tests compare against.
    struct HistogramLanes {
        alignas(16) float spread[4];
        alignas(16) float moved[3][4];
        alignas(16) float factor[3][4];  ///< rows[j].factor
        alignas(16) float count[4];
        alignas(16) float extinction[4];
        alignas(16) float emission[3][4];
        alignas(16) float mean_seen[3][4];
    };
    void histogram_lanes(const BlockMeta* const (&metas)[4], HistogramLanes& out) const;
    /// The share of a ray's light that crosses a block's depth (depth_steps), from its
    /// simplified histogram (each segment at its nearest entry) as if each segment's voxels
    /// formed their own columns along the ray: Σ h_i·e^(−τ_i·depth) / Σ h_i. That is the
    /// most a block with this histogram can let through on average (a fine mixture lets
    /// through e^(−τ̄·depth), less), so a thin opaque sheet or a rib hides only the share
    /// of the block it fills.
    float transmittance(const BlockMeta& meta) const;
    /// A block's depth in reference steps.
    double depth_steps() const { return m_depth_steps; }
    /// The linear colour a ray composites over a block's depth through a medium of extinction
    /// τ (per reference step) and emission τ·rgb, over black.
    Vec3d seen(double tau, const Vec3d& emission) const {
        return tau > 1e-9 ? emission * ((1.0 - std::exp(-tau * m_depth_steps)) / tau) : emission * m_depth_steps;
    }

  private:
    /// Rows of the perturbation table: shifts 2^(k/2) entries, k = 0 … 20 (one entry to 1024,
    /// the selection's whole table; larger errors use the last row). Each row runs
    /// kPerturbationPad entries past both ends of the TF's span, so that values beyond it see
    /// their true perturbation (0 once v ± e stays outside).
    static constexpr size_t kPerturbationRows = 21;
    static constexpr size_t kRecord = 12;  ///< floats per entry in m_channels
    static constexpr size_t kPerturbationPad = 1024;
    size_t stride() const { return m_entries + 2 * kPerturbationPad; }
    /// The midpoints of a block's eight histogram segments, in entries (not clamped).
    void segment_positions(const BlockMeta& m, float (&x)[8]) const {
        const float base = float((double(m.min) - m_lo) * m_scale);
        const float step = float((double(m.max) - double(m.min)) / 8.0 * m_scale);
        for (int i = 0; i < 8; ++i) x[i] = base + (float(i) + 0.5f) * step;
    }
    /// x clamped to [0, top]; NaN lands on an end (a < b ? a : b is b for NaN).
    static float clamp_entry(float x, float top) {
        const float c = x < top ? x : top;
        return c > 0.0f ? c : 0.0f;
    }

    double m_lo, m_scale;
    double m_depth_steps = 16.0;  ///< a block's depth in reference steps
    size_t m_entries;
    /// Per entry a record of 12 floats: T*'s L*, u*, v* and τ; τ·rgb and e^(−τ·depth_steps)
    /// (what crosses a block's depth); the L*u*v* of seen(τ, τ·rgb) and a 0.
    std::vector<float> m_channels;
    std::vector<float> m_perturbation;  ///< rows of the entries and a pad past each end
};

/// A budget in bytes from "64MiB", "1.5GiB", "512KiB" or plain bytes; InvalidArgument otherwise.
size_t parse_budget(const std::string& text);

struct LodOptions {
    LodStrategy strategy = LodStrategy::Tf;
    size_t budget_bytes = size_t(64) << 20;  ///< decoded voxel bytes the pool may hold
    /// Optional view-dependent weighting (beyond the thesis): when set, an upgrade whose voxels
    /// would project smaller than a pixel is down-weighted by (voxel/pixel)², and blocks
    /// entirely outside the view frustum get no upgrades at all.
    const Camera* camera = nullptr;
    int width = 0, height = 0;  ///< image size for the view-dependent weighting
    /// With a camera and the tf strategy, also scale each block's upgrades by the mean
    /// transmittance along the view's rays through it (what PerceptualTf::transmittance lets
    /// through the blocks before each point, and the block itself): what the TF hides needs
    /// no resolution.
    bool occlusion = true;
};

/// The chosen level of every block, and what it costs.
struct LodSelection {
    std::vector<uint8_t> level;     ///< per block: 0 (not resident), 1, 2, 4, 8 or 16
    std::vector<BlockClass> klass;  ///< per block
    size_t budget_bytes = 0;
    size_t resident_bytes = 0;  ///< Σ level³ · bytes per voxel
    std::array<size_t, 5> blocks_per_level{};  ///< at 1, 2, 4, 8, 16
    size_t empty_blocks = 0, flat_blocks = 0;
    double select_ms = 0;
};

/// The span a table of TF values needs: the TF's [first point, last point] (beyond it the TF
/// is constant; leading and trailing points that repeat their end's colour and opacity left
/// out), cut to the data's span widened by half its width on each side (values beyond
/// that do not occur, though a coarse level may overshoot its block's range a little). So a TF
/// whose points reach far past the data (a point at ±10⁹ HU) does not spread a table's entries
/// over values no sample can take. Widened to a small width when it would be a single value.
std::pair<double, double> tf_span(const TransferFunction& tf, std::pair<double, double> data);

/// Significance s(λ) of one block for λ = 1, 2, 4, 8, 16 (s(16) = 0). s(1) is the larger of
/// thesis eq. 3.2 (the RMS over the block's voxels of |T*(v) − T*(mean)|) and the ΔE between
/// the colours a ray composites over a block's depth through a fine mixture of the block's
/// histogram and through its mean: thin sheets (a body bag, a cortex) hold few voxels but
/// cover the block's footprint in the image. For the intermediate levels, a share a(λ) of
/// s(1) in proportion to the square root of the detail energy they drop (the stored
/// per-level detail RMS) is weighed against the distortion p(λ) of every voxel moved by ±
/// the level's stored RMS reconstruction error, seen through T* over the block's histogram:
/// √(a · min(a, p)), made non-increasing. What a ray sees of that is less: the error left at
/// λ varies over 16/λ voxels, so a ray through the block averages about λ independent pieces
/// of it, and s(λ) = √(a · min(a, p)) / √λ. (Figures for each refinement from the
/// speed-versus-error report are in BENCHMARKS.md.)
std::array<double, 5> block_significance(const BlockMeta& meta, const PerceptualTf& tstar);
/// The same for `count` blocks at once, out[i] for *metas[i] (in float, SIMD across blocks:
/// each block's values are what the one-block form gives).
void block_significance(const BlockMeta* const* metas, size_t count, const PerceptualTf& tstar,
                        std::array<double, 5>* out);

/// Classifies every block and runs the greedy upgrade queue keyed by Δsignificance/Δbytes
/// until the next step would pass the budget. Deterministic: ties go to the lower block
/// index. Throws Error(OutOfBudget) naming the smallest workable budget when even the
/// lowest level of every non-empty block does not fit.
LodSelection select_lod(const FvbReader& fvb, const TransferFunction& tf, const LodOptions& options);
/// The same into `out`, reusing its storage: a renderer's frame loop keeps one selection, so
/// that a frame's selection does not fault in fresh pages for its per-block vectors. `out`
/// is left as it was when the budget is too small.
void select_lod(const FvbReader& fvb, const TransferFunction& tf, const LodOptions& options,
                LodSelection& out);

}  // namespace fathom
