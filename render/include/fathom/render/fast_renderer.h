#pragma once
/// The fast renderer: image tiles over oneTBB, struct-of-arrays ray packets traced with SIMD
/// kernels chosen at run time, empty-space skipping over the block grid, per-block steps and
/// interblock interpolation over the block pool (thesis §3.1.4, paper IV).
#include <fathom/core/camera.h>
#include <fathom/core/image.h>
#include <fathom/core/transfer_function.h>
#include <fathom/render/block_pool.h>
#include <fathom/render/interblock.h>
#include <fathom/render/isa.h>
#include <fathom/render/reference_renderer.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace fathom {

/// How rays skip the blocks they need not sample.
enum class SkipMethod {
    Dda,     ///< a 3-D DDA over the block grid, per lane
    Embree,  ///< an Embree 3 BVH over the needed blocks, queried with ray packets
};
/// "dda" or "embree"; InvalidArgument otherwise.
SkipMethod parse_skip_method(const std::string& name);
const char* skip_method_name(SkipMethod m);

/// What the fast renderer does beyond the shared RenderSettings.
struct FastOptions {
    SkipMethod skip = SkipMethod::Dda;
    InterblockMode interp = InterblockMode::Max;
    /// Inside a block at level n, step at step × 16/n with opacity corrected for that length;
    /// false keeps the base step everywhere (as the reference renderer does).
    bool per_block_step = true;
    std::optional<Isa> isa;  ///< default: active_isa() (FATHOM_ISA or the best the CPU has)
    /// Rays per packet: 1 (scalar only), 8, 16 or 32 (AVX-512 only); 0: the ISA's default.
    int packet_width = 0;
    bool profile = false;    ///< time the skip, sample and shade phases (costs a few %)
    /// Blocks whose nine neighbours across a face are at their own level (level 16, or with
    /// `max` any level) are sampled through bricks: per-thread copies with a one-sample apron
    /// (256 per thread, 3 MiB of 16-bit samples; in shaded frames two samples at level 16, 4
    /// MiB, so that gradients read from them too), so the fast path reaches those faces. false:
    /// the face and interblock paths there (the same values up to float rounding; for A/B).
    bool bricks = true;
    /// Unshaded, not MIP, 16-bit samples: while every lane of a packet samples a level-16
    /// brick, whole steps run with the packet in registers (the same values as the general
    /// step; false: the general step always, for A/B).
    bool brick_runs = true;
    /// Image tiles whose rays all miss the box of the needed blocks (CameraRays::pixel_bounds)
    /// are background at once, without tracing their rays (the same image; false: every ray
    /// is traced, for A/B).
    bool tile_culling = true;
    double shade_alpha_threshold = 1e-3;  ///< samples with α below this are not shaded
};

/// What a fast frame cost, beyond RenderStats.
struct FastStats {
    Isa isa = Isa::Scalar;
    int packet_width = 0;
    uint64_t blocks_visited = 0;  ///< non-empty (or bordering) blocks entered by a ray
    uint64_t slow_samples = 0;    ///< samples that took the interblock path near a face
    double lane_utilization = 0;  ///< mean share of active lanes over packet steps
    double samples_per_second_per_core = 0;
    double skip_ms = 0, sample_ms = 0, shade_ms = 0;  ///< CPU ms summed over threads (profile)
    uint64_t brick_builds = 0;                        ///< blocks copied with their apron (bricks)
    double brick_ms = 0;        ///< their cost, part of sample_ms (profile)
    uint64_t run_samples = 0;   ///< samples taken in brick runs (FastOptions::brick_runs)
    uint64_t culled_pixels = 0;  ///< background pixels of culled tiles (FastOptions::tile_culling)
    double prepare_ms = 0;  ///< rebuilding block and TF tables this frame (0 when cached)
};

/// Renders a block pool. Tables derived from the pool (block table, skipping grid) are rebuilt
/// only when the pool's generation or the interpolation mode changes, and the TF tables only
/// when the TF or the step changes. Not thread-safe; one renderer per pool and thread.
class FastRenderer {
  public:
    explicit FastRenderer(const BlockPool& pool);
    ~FastRenderer();
    FastRenderer(const FastRenderer&) = delete;
    FastRenderer& operator=(const FastRenderer&) = delete;

    /// Renders a frame. Each pixel depends only on its own ray, so the image is bit-identical
    /// for any thread count. Throws InvalidArgument for bad settings or an unbuilt width, and
    /// Unsupported for an ISA the CPU lacks.
    Image render(const TransferFunction& tf, const Camera& camera, const RenderSettings& settings,
                 const FastOptions& options = {}, RenderStats* stats = nullptr,
                 FastStats* fast_stats = nullptr);
    /// The same into `image`, whose pixels are reused when its size already matches (no
    /// allocation or clearing between frames of an orbit).
    void render_into(Image& image, const TransferFunction& tf, const Camera& camera,
                     const RenderSettings& settings, const FastOptions& options = {},
                     RenderStats* stats = nullptr, FastStats* fast_stats = nullptr);

    /// Traces explicit rays (patient space, unit directions) on the calling thread, in packets
    /// of consecutive rays, so a count that is not a multiple of the width ends in a partial
    /// packet. Returns RGBA per ray, composited over the background (as render's pixels).
    std::vector<float> trace(const std::vector<Ray>& rays, const TransferFunction& tf,
                             const RenderSettings& settings, const FastOptions& options = {},
                             FastStats* fast_stats = nullptr);

    /// Throws what render would for the ISA and packet width of `options` (FATHOM_ISA and
    /// FATHOM_PACKET_WIDTH included), so a caller can refuse them before any work.
    static void check_options(const FastOptions& options);

  private:
    struct Impl;
    std::unique_ptr<Impl> m;
};

}  // namespace fathom
