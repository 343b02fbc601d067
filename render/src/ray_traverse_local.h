#pragma once
// Ray packets and their traversal of the block grid (per-lane 3-D DDA with leaps, or Embree
// packet queries): part of the per-ISA kernel, included by ray_kernel_local.h under the
// including file's FATHOM_KERNEL_NS (see there).
#include "brick_cache_local.h"
#include "ray_interblock_local.h"
#include "ray_sampler_local.h"
#include "ray_scene_local.h"

#include <embree3/rtcore.h>

#include <cstdint>
#include <type_traits>

#ifndef FATHOM_KERNEL_NS
#error "define FATHOM_KERNEL_NS before including ray_traverse_local.h"
#endif

namespace fathom::detail::FATHOM_KERNEL_NS {

// ---------------------------------------------------------------------------------------
// Packets and traversal.

/// A packet of W rays, struct of arrays (STYLE.md item 5). Positions are in index space.
template <int W> struct RayPacket {
    alignas(64) float org_x[W], org_y[W], org_z[W];  ///< index-space origin
    alignas(64) float dir_x[W], dir_y[W], dir_z[W];  ///< index-space voxels per mm
    alignas(64) float view_x[W], view_y[W], view_z[W];  ///< patient-space unit direction
    alignas(64) float k[W];      ///< current sample index: t = k · step
    alignas(64) float kstep[W];  ///< sample indices per step in the current block
    alignas(64) float table[W];  ///< TF table of the current block's step
    alignas(64) float active[W]; ///< 1 while the lane marches
    alignas(64) float r[W], g[W], b[W], a[W];  ///< accumulated premultiplied colour, opacity
    alignas(64) float vmax[W];   ///< MIP: largest value so far
    alignas(64) float unshaded[W];  ///< weight (1 − A)·α of its samples left unshaded so far
    // The block each lane marches through, cached when it enters (SoA).
    alignas(64) float blk_org[3][W];   ///< index of the block's first voxel
    alignas(64) float blk_lo[3][W], blk_hi[3][W];  ///< fast range, local voxel coordinates
    alignas(64) float blk_last[3][W];  ///< last sample index per axis
    /// Lowest sample index per axis (−brick_apron_at: a brick's apron).
    alignas(64) float blk_first[3][W];
    alignas(64) float blk_inv_f[W];
    alignas(64) float blk_row[W];  ///< samples per row of blk_samples (n, or brick_row)
    /// 1 when blk_samples is a brick (brick_acquire), 2 when its gradient positions reach
    /// beyond the block's box too (gradient_range).
    alignas(64) float blk_in_brick[W];
    alignas(
        64) float blk_at[W];  ///< a 16-bit brick's sample (0, 0, 0): its index in the cache's data
    const void* blk_samples[W];
    int blk_brick[W];              ///< the pinned brick slot (brick_acquire), or −1
    BrickCache* bricks = nullptr;  ///< this thread's, while the scene has bricks
    int blk_n[W];
    bool blk_full[W];  ///< level 16 with every neighbour at 16 or not resident
    DualCell dual[W];  ///< the dual cell each lane last blended in
    DualCellLanes<W> cells;  ///< their copies for interblock_lanes
    // Per-lane DDA over the block grid (index space, double precision).
    int cell[W][3], step[W][3];
    int octant[W];  ///< KernelBlock::octant_run's index for the lane's direction
    double tmax[W][3], tdelta[W][3];
    double o[W][3], d[W][3];
    double t_in[W], t_exit[W], t_end[W];
    double t_query[W];  ///< Embree: where the next query starts (just past t_in)
    alignas(64) float t_exit_f[W];  ///< t_exit a little low, for the vector test
    /// The band a brick serves too (KernelBlock::band_side), local voxel coordinates, in the
    /// lanes of band_bits (the others' are stale).
    alignas(64) float blk_band_lo[3][W], blk_band_hi[3][W];
    uint32_t band_bits = 0;
};

/// Ray/box overlap in index space: the interval [t0, t1] where o + d·t lies in [lo, hi] on
/// every axis; false when there is none, and for a ray with a NaN or infinite part or without
/// a direction (a camera whose eye is its target), which would never reach its exit.
inline bool clip_box(const double o[3], const double d[3], const double lo[3], const double hi[3],
                     double& t0, double& t1) {
    t0 = -1e300;
    t1 = 1e300;
    for (int a = 0; a < 3; ++a) {
        if (lo[a] > hi[a]) return false;  // an empty box (no block needed)
        if (!__builtin_isfinite(o[a]) || !__builtin_isfinite(d[a])) return false;
        if (__builtin_fabs(d[a]) < 1e-300) {
            if (o[a] < lo[a] || o[a] > hi[a]) return false;
            continue;
        }
        double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
        if (ta > tb) {
            const double t = ta;
            ta = tb;
            tb = t;
        }
        t0 = dmax(t0, ta);
        t1 = dmin(t1, tb);
    }
    return t0 <= t1 && t1 < 1e300;
}

template <int W> bool enter_block(const KernelScene& s, RayPacket<W>& P, int l, const KernelBlock& e,
                                  double t_exit, KernelCounters& n);
template <int W>
void cache_block(const KernelScene& s, RayPacket<W>& P, int l, const KernelBlock& e,
                 KernelCounters& n);

/// The largest float below 15.5, a block's box's top in local voxel coordinates.
constexpr float kBoxTop = 15.5f - 0x1p-20f;

/// Pins block `block`'s brick in c, building it on a miss; *origin is its sample (0, 0, 0).
inline int brick_acquire(BrickCache& c, const KernelScene& s, uint32_t block, int level,
                         const void** origin, KernelCounters& n) {
    int id = c.hint[brick_hint(block)];
    if (c.slots[id].block != block) id = brick_build(c, s, block, n);
    ++c.slots[id].users;
    c.slots[id].recent = 1;
    *origin = c.data + size_t(id) * s.brick_stride +
              size_t(s.brick_centre_at[level]) * (s.stored_type == 0 ? 1 : 2);
    return id;
}

/// Unpins lane l's brick, if it holds one.
template <int W>
void brick_release(RayPacket<W>& P, int l) {
    if (P.blk_brick[l] < 0) return;
    --P.bricks->slots[P.blk_brick[l]].users;
    P.blk_brick[l] = -1;
}

/// The DDA state of lane l for the cell containing the ray at t (cell already chosen).
template <int W> void set_cell_bounds(RayPacket<W>& P, int l) {
    for (int a = 0; a < 3; ++a) {
        const int c = P.cell[l][a];
        const double d = P.d[l][a];
        if (d > 1e-300)
            P.tmax[l][a] = ((c + 1) * 16.0 - 0.5 - P.o[l][a]) / d;
        else if (d < -1e-300)
            P.tmax[l][a] = (c * 16.0 - 0.5 - P.o[l][a]) / d;
        else
            P.tmax[l][a] = 1e300;
    }
}

/// Puts lane l's DDA at t on its ray: the cell there (clamped to the grid), its steps and
/// bounds.
template <int W>
void start_dda(const KernelScene& s, RayPacket<W>& P, int l, double t) {
    for (int a = 0; a < 3; ++a) {
        const double p = P.o[l][a] + P.d[l][a] * t;
        P.cell[l][a] = imax(0, imin(int(__builtin_floor((p + 0.5) / 16.0)), s.blocks_dim[a] - 1));
        const double d = P.d[l][a];
        P.step[l][a] = d > 1e-300 ? 1 : (d < -1e-300 ? -1 : 0);
        P.tdelta[l][a] = P.step[l][a] ? 16.0 / __builtin_fabs(d) : 1e300;
    }
    P.octant[l] = (P.step[l][0] < 0) | (P.step[l][1] < 0) << 1 | (P.step[l][2] < 0) << 2;
    set_cell_bounds(P, l);
}

/// Jumps lane l out of the cube of h blocks a side that starts at its cell and reaches along
/// its direction (all of them known not needed) into the cell it enters next; false when that
/// is past the ray's end or the grid.
template <int W> bool leap(const KernelScene& s, RayPacket<W>& P, int l, int h) {
    double t = 1e300;
    int axis = -1;
    for (int a = 0; a < 3; ++a) {
        const double d = P.d[l][a];
        if (P.step[l][a] == 0) continue;
        const double face = P.step[l][a] > 0 ? (P.cell[l][a] + h) * 16.0 - 0.5
                                             : (P.cell[l][a] - h + 1) * 16.0 - 0.5;
        const double ta = (face - P.o[l][a]) / d;
        if (ta < t) {
            t = ta;
            axis = a;
        }
    }
    if (axis < 0 || t >= P.t_end[l]) return false;
    const int exit_cell = P.cell[l][axis] + P.step[l][axis] * h;
    if (exit_cell < 0 || exit_cell >= s.blocks_dim[axis]) return false;
    for (int a = 0; a < 3; ++a) {
        if (a == axis || P.step[l][a] == 0) continue;
        // Inside the cube on the other axes, up to rounding.
        const int c = int(__builtin_floor((P.o[l][a] + P.d[l][a] * t + 0.5) / 16.0));
        const int far = P.cell[l][a] + P.step[l][a] * (h - 1);
        const int lo = imax(0, imin(P.cell[l][a], far)),
                  hi = imin(s.blocks_dim[a] - 1, imax(P.cell[l][a], far));
        P.cell[l][a] = imax(lo, imin(c, hi));
    }
    P.cell[l][axis] = exit_cell;
    P.t_in[l] = dmax(P.t_in[l], t);
    set_cell_bounds(P, l);
    return true;
}

/// Moves lane l to the next needed block whose interval holds a sample; false when the ray
/// leaves the volume (3-D DDA, Amanatides & Woo, over 16³ blocks).
template <int W> bool next_block(const KernelScene& s, RayPacket<W>& P, int l, bool first,
                                 KernelCounters& n) {
    for (;;) {
        if (!first) {
            int a = 0;
            if (P.tmax[l][1] < P.tmax[l][a]) a = 1;
            if (P.tmax[l][2] < P.tmax[l][a]) a = 2;
            // Never back in t: rounding may start a ray in the cell past a face it crosses
            // before it enters the volume.
            P.t_in[l] = dmax(P.t_in[l], P.tmax[l][a]);
            if (P.t_in[l] >= P.t_end[l]) return false;
            P.cell[l][a] += P.step[l][a];
            if (P.cell[l][a] < 0 || P.cell[l][a] >= s.blocks_dim[a]) return false;
            P.tmax[l][a] += P.tdelta[l][a];
        }
        first = false;
        const KernelBlock& e = block_at(s, P.cell[l][0], P.cell[l][1], P.cell[l][2]);
        if (!e.needed) {
            const int h = e.octant_run[P.octant[l]];
            if (h >= 2) {
                // The cube of h blocks a side ahead of the ray is skipped: leave it.
                if (!leap(s, P, l, h)) return false;
                first = true;
            }
            continue;
        }
        const double t_exit = dmin(dmin(P.tmax[l][0], P.tmax[l][1]), dmin(P.tmax[l][2], P.t_end[l]));
        if (enter_block(s, P, l, e, t_exit, n)) return true;
    }
}

/// Puts lane l at the first sample of block e (its cell already set) in [t_in, t_exit); false
/// when no sample of the block's step falls there.
template <int W> bool enter_block(const KernelScene& s, RayPacket<W>& P, int l, const KernelBlock& e,
                                  double t_exit, KernelCounters& n) {
    const double ks = double(1 << e.step_table);
    const double k = __builtin_ceil(P.t_in[l] / (s.step_mm * ks)) * ks;
    if (k * s.step_mm >= t_exit) return false;
    P.t_exit[l] = t_exit;
    P.t_exit_f[l] = float(t_exit * (1 - 1e-6) - 1e-6);
    P.k[l] = float(k);
    P.kstep[l] = float(ks);
    P.table[l] = float(e.step_table);
    cache_block(s, P, l, e, n);
    ++n.blocks_visited;
    return true;
}

/// Caches block e (the lane's cell) in lane l's block fields, pinning its brick when it has
/// one: what sample_march reads for the lane.
template <int W>
void cache_block(const KernelScene& s, RayPacket<W>& P, int l, const KernelBlock& e,
                 KernelCounters& n) {
    for (int a = 0; a < 3; ++a) {
        P.blk_org[a][l] = float(P.cell[l][a] * 16);
        P.blk_last[a][l] = float(e.last[a]);
        P.blk_first[a][l] = 0;
        // A block that is not resident (visible mean, hand-made pools only) takes the
        // position-based path. The fast range is kept inside the block's box [−0.5, 15.5)
        // (kBoxTop: the largest float below 15.5), so that one pair of tests holds both.
        P.blk_lo[a][l] = e.level ? (e.fast_lo[a] < -0.5f ? -0.5f : e.fast_lo[a]) : 1e30f;
        P.blk_hi[a][l] = e.level ? (e.fast_hi[a] > kBoxTop ? kBoxTop : e.fast_hi[a]) : -1e30f;
    }
    P.blk_inv_f[l] = e.inv_f;
    P.blk_row[l] = float(e.level);
    P.blk_samples[l] = e.samples;
    P.blk_in_brick[l] = 0;
    P.band_bits &= ~(1u << l);  // no band (its ranges are read only where the bit is set)
    brick_release(P, l);
    // Bricks serve a band beside a closed side too (KernelBlock::band_side). Shading's
    // gradient positions take their bricks' fast ranges only (gradient_ranges); where they
    // leave them, sample_march tests the band as it does for the march's positions.
    const bool band = e.band_side != 0;
    if ((e.brick_open || band) && P.bricks) {
        // Through the brick, the fast range reaches each open side's face: the cell there
        // takes its upper (or lower) corners from the apron, the neighbour's samples.
        P.blk_brick[l] =
            brick_acquire(*P.bricks, s, uint32_t(&e - s.blocks), e.level, &P.blk_samples[l], n);
        const int apron = brick_apron_at(s, e.level);
        P.blk_row[l] = float(brick_row(e.level, apron));
        // A shaded frame's level-16 brick whose neighbours are all at level 16 or not resident
        // (full_neighbourhood) serves gradient positions beyond its box (gradient_range).
        P.blk_in_brick[l] = apron == 2 && e.full_neighbourhood ? 2 : 1;
        // Exact in float: below kBricks · brick_bytes / 2 < 2^24.
        P.blk_at[l] =
            float(size_t(P.blk_brick[l]) * (s.brick_stride / 2) + s.brick_centre_at[e.level]);
        const float top = 16.0f - float(1 << e.shift);  // the last sample's local position
        for (int a = 0; a < 3; ++a) {
            if (e.brick_open & brick_side(a, false)) {
                P.blk_first[a][l] = -float(apron);
                P.blk_lo[a][l] = -0.5f;
            } else if (e.brick_clip & brick_side(a, false)) {
                P.blk_lo[a][l] = 0;
            }
            if (e.brick_open & brick_side(a, true)) {
                P.blk_last[a][l] = float(e.level + apron - 1);
                P.blk_hi[a][l] = kBoxTop;
            } else if (e.brick_clip & brick_side(a, true)) {
                P.blk_hi[a][l] = top;
            }
        }
        // The band beside a closed side: its apron is built with the brick (brick_cache.cpp);
        // box 1 never reads it with a weight, its range on that axis ending at the block's last
        // sample there.
        if (band) {
            int k = 0;
            for (int a = 0; a < 3; ++a) {
                const bool low = e.band_side & brick_side(a, false),
                           high = e.band_side & brick_side(a, true);
                if (low || high) {
                    // The fast range's other end, not the brick's: the band must not reach
                    // into another open side's band where box 1's ranges are clipped.
                    P.blk_band_lo[a][l] = low || e.fast_lo[a] < -0.5f ? -0.5f : e.fast_lo[a];
                    P.blk_band_hi[a][l] = high || e.fast_hi[a] > kBoxTop ? kBoxTop : e.fast_hi[a];
                    if (low) P.blk_first[a][l] = -1.0f;
                    if (high) P.blk_last[a][l] = float(e.level);
                } else {
                    P.blk_band_lo[a][l] = 0.5f * float(e.band_lo[k]);
                    const float hi = 0.5f * float(e.band_hi[k]);
                    P.blk_band_hi[a][l] = hi > kBoxTop ? kBoxTop : hi;
                    ++k;
                }
            }
            P.band_bits |= 1u << l;
        }
    }
    P.blk_n[l] = e.level;
    P.blk_full[l] = e.full_neighbourhood != 0;
}

/// Finds, for every lane in `want`, the next needed block from its t_in: one Embree packet
/// query (rtcIntersect1/8/16; two 16-lane queries for 32 lanes) jumps to where it may begin,
/// and the lane's DDA enters it from there. Lanes that find none are deactivated.
template <int W> void embree_next(const KernelScene& s, RayPacket<W>& P, bool* want, KernelCounters& n) {
    RTCScene scene = static_cast<RTCScene>(s.embree_scene);
    bool any = false;
    for (int l = 0; l < W; ++l) any = any || want[l];
    if (!any) return;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    float t_hit[W];
    bool hit[W];
    if constexpr (W == 1) {
        RTCRayHit rh;
        rh.ray.org_x = P.org_x[0];
        rh.ray.org_y = P.org_y[0];
        rh.ray.org_z = P.org_z[0];
        rh.ray.dir_x = P.dir_x[0];
        rh.ray.dir_y = P.dir_y[0];
        rh.ray.dir_z = P.dir_z[0];
        rh.ray.tnear = float(P.t_query[0]);
        rh.ray.tfar = float(P.t_end[0]);
        rh.ray.time = 0;
        rh.ray.mask = ~0u;
        rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(scene, &ctx, &rh);
        hit[0] = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
        t_hit[0] = rh.ray.tfar;
    } else {
        // One rtcIntersect8 or rtcIntersect16 per 8 or 16 lanes (two for 32 lanes).
        constexpr int Q = W == 8 ? 8 : 16;
        using RayHit = std::conditional_t<Q == 8, RTCRayHit8, RTCRayHit16>;
        for (int base = 0; base < W; base += Q) {
            alignas(64) RayHit rh;
            alignas(64) int valid[Q];
            bool any_here = false;
            for (int q = 0; q < Q; ++q) {
                const int l = base + q;
                any_here = any_here || want[l];
                valid[q] = want[l] ? -1 : 0;
                rh.ray.org_x[q] = P.org_x[l];
                rh.ray.org_y[q] = P.org_y[l];
                rh.ray.org_z[q] = P.org_z[l];
                rh.ray.dir_x[q] = P.dir_x[l];
                rh.ray.dir_y[q] = P.dir_y[l];
                rh.ray.dir_z[q] = P.dir_z[l];
                rh.ray.tnear[q] = want[l] ? float(P.t_query[l]) : 0.0f;
                rh.ray.tfar[q] = want[l] ? float(P.t_end[l]) : -1.0f;
                rh.ray.time[q] = 0;
                rh.ray.mask[q] = ~0u;
                rh.ray.flags[q] = 0;
                rh.hit.geomID[q] = RTC_INVALID_GEOMETRY_ID;
            }
            if (any_here) {
                if constexpr (Q == 8)
                    rtcIntersect8(valid, scene, &ctx, &rh);
                else
                    rtcIntersect16(valid, scene, &ctx, &rh);
            }
            for (int q = 0; q < Q; ++q) {
                hit[base + q] = rh.hit.geomID[q] != RTC_INVALID_GEOMETRY_ID;
                t_hit[base + q] = rh.ray.tfar[q];
            }
        }
    }
    for (int l = 0; l < W; ++l) {
        if (!want[l]) continue;
        want[l] = false;
        if (!hit[l]) {
            P.active[l] = 0;
            continue;
        }
        // Embree's float boxes (a little larger than the blocks) say where the next
        // needed block may begin. The double DDA decides from just before there which
        // cells the ray is in: near a face a float ray can lie on the other side of it
        // (a direction's part of 1e-16 rounds away), where Embree's block is not the ray's.
        const double t = dmax(P.t_in[l], double(t_hit[l]) * (1 - 1e-6) - 1e-6);
        P.t_in[l] = t;
        start_dda(s, P, l, t);
        P.active[l] = next_block(s, P, l, true, n) ? 1.0f : 0.0f;
    }
}

/// Sets up lane l for `ray`; false when it misses the volume or meets no needed block.
template <int W> bool start_lane(const KernelScene& s, RayPacket<W>& P, int l, const Ray& ray,
                                 KernelCounters& n) {
    const double rel[3] = {ray.origin.x - s.origin[0], ray.origin.y - s.origin[1],
                           ray.origin.z - s.origin[2]};
    const double dir[3] = {ray.dir.x, ray.dir.y, ray.dir.z};
    for (int r = 0; r < 3; ++r) {
        P.o[l][r] = s.to_index[r * 3] * rel[0] + s.to_index[r * 3 + 1] * rel[1] + s.to_index[r * 3 + 2] * rel[2];
        P.d[l][r] = s.to_index[r * 3] * dir[0] + s.to_index[r * 3 + 1] * dir[1] + s.to_index[r * 3 + 2] * dir[2];
    }
    P.org_x[l] = float(P.o[l][0]);
    P.org_y[l] = float(P.o[l][1]);
    P.org_z[l] = float(P.o[l][2]);
    P.dir_x[l] = float(P.d[l][0]);
    P.dir_y[l] = float(P.d[l][1]);
    P.dir_z[l] = float(P.d[l][2]);
    P.view_x[l] = float(ray.dir.x);
    P.view_y[l] = float(ray.dir.y);
    P.view_z[l] = float(ray.dir.z);
    // The volume spans voxel faces [−0.5, n − 0.5]; rays need only its part where blocks
    // are needed.
    double lo[3], hi[3], t0, t1;
    for (int a = 0; a < 3; ++a) {
        lo[a] = dmax(-0.5, s.needed_lo[a]);
        hi[a] = dmin(s.dims[a] - 0.5, s.needed_hi[a]);
    }
    if (!clip_box(P.o[l], P.d[l], lo, hi, t0, t1)) return false;
    t0 = dmax(t0, 0.0);
    if (t1 < t0) return false;
    P.t_in[l] = t0;
    P.t_end[l] = t1;
    if (s.embree) return true;  // the packet's first Embree query finds its block
    start_dda(s, P, l, t0);
    return next_block(s, P, l, true, n);
}

}  // namespace fathom::detail::FATHOM_KERNEL_NS
