#pragma once
// What the per-ISA ray-casting kernels read: plain data only, so the header means the same
// in every translation unit whatever its ISA flags.
#include <fathom/core/camera.h>

#include <cstddef>
#include <cstdint>

namespace fathom::detail {

/// One block as the kernels see it (index-space voxel units).
struct KernelBlock {
    const void* samples = nullptr;  ///< first stored sample of its slot; null when not resident
    float mean_stored = 0;          ///< what a non-resident block stands for, in stored units
    /// Per axis, the local-coordinate range (voxels from the block's first voxel) where the
    /// value is the block's own clamped trilinear sample and no neighbour takes part.
    float fast_lo[3] = {0, 0, 0}, fast_hi[3] = {0, 0, 0};
    float inv_f = 1;              ///< n / 16: local voxel coordinate to sample coordinate
    uint8_t level = 0;            ///< 0 (not resident), 1, 2, 4, 8, 16
    uint8_t shift = 0;            ///< log2(16 / level)
    uint8_t last[3] = {0, 0, 0};  ///< last sample index covering real voxels, per axis
    uint8_t step_table = 0;       ///< which opacity-corrected TF table: step × 2^step_table
    uint8_t needed = 0;           ///< 1 when rays must sample it
    /// Per octant of ray directions (bit a set: the ray goes down axis a), the side in blocks
    /// of the largest cube with this block as its first corner, reaching along the octant,
    /// that holds no needed block (0 for a needed one, at most 255; octant_runs): a ray in
    /// that octant leaves the cube in one jump.
    uint8_t octant_run[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    /// 1 when it and all 26 neighbours are at level 16 or not resident: near its faces every
    /// interpolation mode is then trilinear over the voxel grid, a block not resident standing
    /// for its mean.
    uint8_t full_neighbourhood = 0;
    /// The sides (brick_side bits) whose nine neighbours across are all at this block's level
    /// (level 16, or with `max` any level; at level 16 with `nearest`, any level), where the
    /// blend is trilinear over the blocks' common sample grid (or the nearest-block voxels) and
    /// a brick's apron lets the fast path run up to the face. 0: none.
    uint8_t brick_open = 0;
    /// Through a brick, the sides (brick_side bits) whose clamp band (a fast range reaching
    /// past the block's last sample toward a face) is cut back to the block's own samples:
    /// there it would meet another axis's open band, where the blend takes in blocks no apron
    /// stands for. (Blocks not resident blend in as their mean within half a voxel of a face,
    /// as full-resolution ones do, so they no longer make such a band themselves.)
    uint8_t brick_clip = 0;
    /// Through a brick, a second box the fast path serves: the fast range reaching the face of the
    /// closed side `band_side` (a brick_side bit; 0: none), whose face neighbour is at this block's
    /// level (at level 16, or not resident), and on the other two axes (in axis order) the ranges
    /// band_lo..band_hi in half voxels, narrowed so that no other block across that side weighs
    /// anything there. The blend there is the block's and its face neighbour's alone, trilinear
    /// over their common grid, which the brick's apron on that side holds (brick_band).
    uint8_t band_side = 0;
    int8_t band_lo[2] = {0, 0}, band_hi[2] = {0, 0};
    /// The sample of a resident block nearest its local voxel v (0..15) on one axis: sample s
    /// sits on voxel s·16/level (the nearest-block voxel, BlockPool::voxel).
    int nearest_sample(int v) const {
        const int s = (v + ((16 / level) >> 1)) >> shift;
        return s < level - 1 ? s : level - 1;
    }
};

/// TF tables: per step factor 2^k (k = 0..4) and one uncorrected (k = 5, for MIP), each
/// `entries` records of 8 floats: linear rgb and α (per step) at x_i = lo + i/inv_dx, then the
/// same just below x_{i+1}.
struct KernelTf {
    const float* table = nullptr;
    int entries = 0;
    float lo = 0, inv_dx = 1;
};

struct KernelScene {
    const KernelBlock* blocks = nullptr;
    int blocks_dim[3] = {0, 0, 0};
    int dims[3] = {0, 0, 0};
    int stored_type = 0;  ///< 0 uint8, 1 int16, 2 uint16
    float slope = 1, intercept = 0;
    int interp = 0;  ///< 0 nearest, 1 min, 2 split, 3 max
    KernelTf tf;
    double step_mm = 0.5;  ///< the base step; a block steps at step_mm × 2^step_table
    // Patient space to index space.
    double to_index[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    double origin[3] = {0, 0, 0};
    // Index-space gradient (physical units per voxel) to patient-space gradient per mm.
    double grad_to_patient[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    bool mip = false, shade = false;
    float early_termination = 0.99f;
    float shade_alpha_threshold = 1e-3f;  ///< α below which a sample is not shaded
    float ambient = 0.3f, diffuse = 0.7f, specular = 0.25f, shininess = 32;
    /// shininess when it is a whole number in [1, 256] (the specular power by squarings), else 0.
    int shininess_whole = 32;
    /// GradientFade's lo and 1/(hi − lo) (reference_renderer.h), per voxel.
    float fade_lo = 0, fade_scale = 1e30f;
    float background[3] = {0, 0, 0};
    bool profile = false;  ///< time the skip, sample and shade phases (TSC cycles)
    /// Identifies the block table the bricks copy, and their apron (brick_cache_local.h);
    /// 0: no bricks.
    uint64_t brick_epoch = 0;
    /// Samples of apron on each side of a brick: 2 in shaded frames (gradient_range), else 1;
    /// with it the bytes from one brick to the next (brick_bytes) and, by level, the offset
    /// of sample (0, 0, 0) in a brick (brick_centre), so that entering a block computes
    /// neither. Set together by set_brick_apron (brick_cache_local.h).
    int brick_apron = 1;
    size_t brick_stride = 0;
    uint32_t brick_centre_at[17] = {};
    /// Identifies the block table, new on each rebuild (the dual-cell memo's, in
    /// ray_sampler_local.h); 0: no memo.
    uint64_t table_epoch = 0;
    bool brick_runs = true;  ///< level-16 bricks' lanes step in brick runs (ray_brick_run_local.h)
    /// The index-space box of the needed blocks (each spans [16c − 0.5, 16c + 15.5]); rays
    /// are clipped to it, so rays that pass beside everything visible cost one box test.
    /// Empty (lo > hi) when no block is needed.
    double needed_lo[3] = {-0.5, -0.5, -0.5}, needed_hi[3] = {1e300, 1e300, 1e300};
    // Empty-space skipping: the block DDA, or an Embree BVH over the needed blocks.
    bool embree = false;
    void* embree_scene = nullptr;  ///< RTCScene
};

/// What a batch of packets cost; summed over tiles.
struct KernelCounters {
    uint64_t samples = 0;         ///< lane samples: interpolation + TF + compositing
    uint64_t rays = 0;            ///< rays that met at least one needed block
    uint64_t lane_steps = 0;      ///< active lanes summed over packet steps
    uint64_t packet_steps = 0;    ///< packet steps × packet width
    uint64_t blocks_visited = 0;  ///< needed blocks entered by a lane
    uint64_t slow_samples = 0;    ///< samples that took the interblock (face) path
    uint64_t skip_cycles = 0, sample_cycles = 0, shade_cycles = 0;
    uint64_t brick_builds = 0;  ///< bricks built (brick_cache_local.h)
    uint64_t brick_cycles = 0;  ///< their cost, inside skip_cycles (profile)
    uint64_t run_samples = 0;   ///< lane samples taken in brick runs
    uint64_t culled_pixels = 0;  ///< pixels of tiles culled before tracing (tile_culling)
    void add(const KernelCounters& o) {
        culled_pixels += o.culled_pixels;
        brick_builds += o.brick_builds;
        brick_cycles += o.brick_cycles;
        run_samples += o.run_samples;
        samples += o.samples;
        rays += o.rays;
        lane_steps += o.lane_steps;
        packet_steps += o.packet_steps;
        blocks_visited += o.blocks_visited;
        slow_samples += o.slow_samples;
        skip_cycles += o.skip_cycles;
        sample_cycles += o.sample_cycles;
        shade_cycles += o.shade_cycles;
    }
};

/// Traces `count` rays (patient space, unit directions) in packets of `width` lanes and writes
/// premultiplied linear RGBA composited over the background, 4 floats per ray.
using TraceFn = void (*)(const KernelScene& scene, const Ray* rays, int count, float* rgba,
                         KernelCounters& counters);

/// Per-ISA entry points: width 1, 8, 16 or 32 (the scalar build has 1, 8 and 16; the SIMD
/// builds 8 and 16, and AVX-512 32 as well). Null when a width is not built for that ISA.
struct KernelTable {
    TraceFn trace[4] = {nullptr, nullptr, nullptr, nullptr};  // widths 1, 8, 16, 32
};
KernelTable kernels_scalar();
KernelTable kernels_sse42();
KernelTable kernels_avx2();
KernelTable kernels_avx512();

}  // namespace fathom::detail
