#pragma once
// The kernels' sampler: the block, face and interblock sampling of a pool in float (stored
// units), mirroring render/src/interblock.cpp, on the lanes of ray_lanes_local.h. Included by
// ray_kernel_local.h, under the including file's FATHOM_KERNEL_NS (see there).
#include "brick_cache_local.h"
#include "ray_lanes_local.h"
#include "ray_scene_local.h"

#include <array>
#include <cstdint>
#include <cstring>
#include <memory>
#include <type_traits>

#ifndef FATHOM_KERNEL_NS
#error "define FATHOM_KERNEL_NS before including ray_sampler_local.h"
#endif

namespace fathom::detail::FATHOM_KERNEL_NS {

// ---------------------------------------------------------------------------------------
// Sampling (stored units). Mirrors render/src/interblock.cpp and the pooled reference sampler
// in float, over the kernel's block table.

/// The eight corners and three fractions of block e's own clamped trilinear sample at local
/// voxel coordinates (resident blocks only).
template <class T> void block_corners(const KernelBlock& e, const float local[3], float c[8], float f[3]) {
    const int n = e.level;
    const int stride[3] = {1, n, n * n};
    int i0[3], o[3];
    for (int a = 0; a < 3; ++a) {
        const float x = fclamp(local[a] * e.inv_f, 0.0f, float(e.last[a]));
        i0[a] = int(x);
        if (i0[a] >= e.last[a]) {
            i0[a] = e.last[a];
            o[a] = 0;
            f[a] = 0;
        } else {
            o[a] = stride[a];
            f[a] = x - float(i0[a]);
        }
    }
    const T* q = static_cast<const T*>(e.samples) + (i0[2] * n + i0[1]) * n + i0[0];
    c[0] = float(q[0]);
    c[1] = float(q[o[0]]);
    c[2] = float(q[o[1]]);
    c[3] = float(q[o[1] + o[0]]);
    c[4] = float(q[o[2]]);
    c[5] = float(q[o[2] + o[0]]);
    c[6] = float(q[o[2] + o[1]]);
    c[7] = float(q[o[2] + o[1] + o[0]]);
}

/// The trilinear blend of eight corners (bit a of the index: the upper corner on axis a) at
/// fractions f, x first: trilinear_at's operations in its order, for one lane.
inline float trilinear(const float c[8], const float f[3]) {
    const float c00 = flerp(c[0], c[1], f[0]), c10 = flerp(c[2], c[3], f[0]);
    const float c01 = flerp(c[4], c[5], f[0]), c11 = flerp(c[6], c[7], f[0]);
    return flerp(flerp(c00, c10, f[1]), flerp(c01, c11, f[1]), f[2]);
}

/// Block b's own clamped trilinear value at local voxel coordinates (sample s on voxel s·f).
template <class T> float block_value(const KernelBlock& e, float lx, float ly, float lz) {
    if (e.level == 0) return e.mean_stored;
    const float local[3] = {lx, ly, lz};
    float c[8], f[3];
    block_corners<T>(e, local, c, f);
    return trilinear(c, f);
}

inline const KernelBlock& block_at(const KernelScene& s, int bx, int by, int bz) {
    return s.blocks[(size_t(bz) * size_t(s.blocks_dim[1]) + size_t(by)) * size_t(s.blocks_dim[0]) +
                    size_t(bx)];
}

/// Nearest-block voxel (i, j, k): the nearest coarse sample of the block holding it.
template <class T> float pool_voxel(const KernelScene& s, int i, int j, int k) {
    const KernelBlock& e = block_at(s, i >> 4, j >> 4, k >> 4);
    if (e.level == 0) return e.mean_stored;
    const int n = e.level;
    const int x = e.nearest_sample(i & 15), y = e.nearest_sample(j & 15),
              z = e.nearest_sample(k & 15);
    return float(static_cast<const T*>(e.samples)[(z * n + y) * n + x]);
}

/// Full-resolution trilinear over nearest-block voxels (the pooled reference's level-16 path).
template <class T> float voxel_trilinear(const KernelScene& s, float x, float y, float z) {
    const int i0 = int(x), j0 = int(y), k0 = int(z);
    const int i1 = imin(i0 + 1, s.dims[0] - 1), j1 = imin(j0 + 1, s.dims[1] - 1),
              k1 = imin(k0 + 1, s.dims[2] - 1);
    const float fx = x - float(i0), fy = y - float(j0), fz = z - float(k0);
    const float c00 = flerp(pool_voxel<T>(s, i0, j0, k0), pool_voxel<T>(s, i1, j0, k0), fx);
    const float c10 = flerp(pool_voxel<T>(s, i0, j1, k0), pool_voxel<T>(s, i1, j1, k0), fx);
    const float c01 = flerp(pool_voxel<T>(s, i0, j0, k1), pool_voxel<T>(s, i1, j0, k1), fx);
    const float c11 = flerp(pool_voxel<T>(s, i0, j1, k1), pool_voxel<T>(s, i1, j1, k1), fx);
    return flerp(flerp(c00, c10, fy), flerp(c01, c11, fy), fz);
}

// Float copies of interblock_delta_low/high (fathom/render/interblock.h), inline for the kernels.
inline float delta_low(int level) { return level == 1 ? 8.0f : 0.5f; }
inline float delta_high(int level) {
    return level == 1 ? 8.0f : (level == 0 ? 0.5f : 16.0f / float(level) - 0.5f);
}

/// One dual cell (the 2×2×2 blocks around a position, block centres at 16k + 7.5): its
/// blocks and the edge weight of each of its 12 pairs. Consecutive samples of a ray mostly
/// stay in one cell, so a lane keeps the last one it used.
/// Left uninitialised but for lo[0] (set to −1, no cell, by invalidate()), so that a packet's
/// cells cost nothing to set up.
struct DualCell {
    int lo[3];
    bool two[3];
    bool full;  ///< every block at level 16 or not resident
    /// With max interpolation, the level n < 16 when every block is resident at n (else 0):
    /// the blend is then exactly trilinear over the blocks' common sample grid (uniform_value).
    uint8_t uniform;
    const KernelBlock* blk[8];
    /// Per axis and pair, the edge weight as a clamped line, e = clamp(m + x · (x < 0 ? k_lo :
    /// k_hi), 0, 1), from δ_high of the lower block and δ_low of the upper (edge_line). An axis
    /// with one block has e = 0.
    float k_lo[3][4], k_hi[3][4], m[3][4];
    void invalidate() { lo[0] = -1; }
};

/// The edge weight of the upper block (DESIGN.md), for x from the face between −δa and +δb, as
/// a clamped line: max (x + δa)/(δa + δb); split ½(x + δa)/δa below the face, ½ + ½x/δb above;
/// min (x + d)/(2d) with d = min(δa, δb). Modes 1 (min), 2 (split), 3 (max).
inline void edge_line(int mode, float da, float db, float& k_lo, float& k_hi, float& m) {
    if (mode == 2) {  // split
        k_lo = 0.5f / da;
        k_hi = 0.5f / db;
        m = 0.5f;
    } else if (mode == 1) {  // min
        k_lo = k_hi = 0.5f / (da < db ? da : db);
        m = 0.5f;
    } else {  // max
        k_lo = k_hi = 1.0f / (da + db);
        m = da * k_lo;
    }
}

/// edge_line for every pair of levels (index 0 for level 0, else 1 + log2 level) under one
/// mode, worked out once: a dual cell's twelve pairs then cost lookups, not divisions.
struct EdgeLines {
    float k_lo[6][6], k_hi[6][6], m[6][6];
};
inline const EdgeLines& edge_lines(int mode) {
    static const auto tables = [] {
        std::array<EdgeLines, 4> t{};
        for (int mode = 0; mode <= 3; ++mode)  // 0 (nearest) gets max's, as edge_line gives
            for (int a = 0; a < 6; ++a)
                for (int b = 0; b < 6; ++b) {
                    const int la = a ? 1 << (a - 1) : 0, lb = b ? 1 << (b - 1) : 0;
                    // A pair with a block not resident blends by min (pair_mode).
                    edge_line(la && lb ? mode : 1, delta_high(la), delta_low(lb),
                              t[size_t(mode)].k_lo[a][b], t[size_t(mode)].k_hi[a][b],
                              t[size_t(mode)].m[a][b]);
                }
        return t;
    }();
    return tables[size_t(mode & 3)];
}
inline int level_slot(int level) {
    return level ? __builtin_ctz(unsigned(level)) + 1 : 0;
}

/// The dual cell around clamped index position p: its lowest block and, per axis, whether it
/// spans two blocks (one at the volume's faces).
inline void dual_cell_at(const KernelScene& s, const float p[3], int lo[3], bool two[3]) {
    for (int a = 0; a < 3; ++a) {
        const int c = int(__builtin_floorf((p[a] - 7.5f) * 0.0625f));
        two[a] = c >= 0 && c + 1 < s.blocks_dim[a];
        lo[a] = imax(0, imin(c, s.blocks_dim[a] - 1));
        if (!two[a] && c + 1 >= s.blocks_dim[a]) lo[a] = s.blocks_dim[a] - 1;
    }
}

inline bool holds_dual_cell(const DualCell& dc, const int lo[3], const bool two[3]) {
    return dc.lo[0] == lo[0] && dc.lo[1] == lo[1] && dc.lo[2] == lo[2] && dc.two[0] == two[0] &&
           dc.two[1] == two[1] && dc.two[2] == two[2];
}

/// dc for the dual cell (lo, two) of dual_cell_at.
inline void fill_dual_cell(const KernelScene& s, const int lo[3], const bool two[3], DualCell& dc) {
    dc.full = true;
    for (int a = 0; a < 3; ++a) {
        dc.lo[a] = lo[a];
        dc.two[a] = two[a];
    }
    bool same = s.interp == 3;
    for (int corner = 0; corner < 8; ++corner) {
        const int c[3] = {lo[0] + (two[0] ? corner & 1 : 0), lo[1] + (two[1] ? (corner >> 1) & 1 : 0),
                          lo[2] + (two[2] ? (corner >> 2) & 1 : 0)};
        dc.blk[corner] = &block_at(s, c[0], c[1], c[2]);
        dc.full = dc.full && (dc.blk[corner]->level == 16 || dc.blk[corner]->level == 0);
        same = same && dc.blk[corner]->level == dc.blk[0]->level;
    }
    const int n = dc.blk[0]->level;
    dc.uniform = same && n > 0 && n < 16 ? uint8_t(n) : 0;
    if (dc.uniform) return;  // uniform_value needs no edge lines
    const EdgeLines& lines = edge_lines(s.interp);
    for (int a = 0; a < 3; ++a) {
        const int u = (a + 1) % 3, v = (a + 2) % 3;
        for (int pair = 0; pair < 4; ++pair) {
            const int corner = ((pair & 1) << u) | (((pair >> 1) & 1) << v);
            if (two[a]) {
                const int la = level_slot(dc.blk[corner]->level),
                          lb = level_slot(dc.blk[corner | (1 << a)]->level);
                dc.k_lo[a][pair] = lines.k_lo[la][lb];
                dc.k_hi[a][pair] = lines.k_hi[la][lb];
                dc.m[a][pair] = lines.m[la][lb];
            } else {
                dc.k_lo[a][pair] = dc.k_hi[a][pair] = dc.m[a][pair] = 0;
            }
        }
    }
}

/// One thread's dual cells by cell, filled as lanes reach them, for one block table
/// (KernelScene::table_epoch): the rays of a tile cross the same cells, and filling one reads
/// its eight blocks' records and edge lines. Direct-mapped; a cell's record depends only on
/// the table, so images do not depend on what the memo held.
struct DualCellMemo {
    static constexpr int kBits = 8;
    uint64_t epoch = 0;
    uint64_t key[size_t(1) << kBits];
    DualCell cell[size_t(1) << kBits];
};

/// This thread's memo, emptied when it last served another table than `epoch` (non-zero).
inline DualCellMemo& thread_dual_cells(uint64_t epoch) {
    thread_local std::unique_ptr<DualCellMemo> memo;
    if (!memo) memo = std::make_unique<DualCellMemo>();
    if (memo->epoch != epoch) {
        memo->epoch = epoch;
        // A plain loop, not std::fill: a library template instantiated under this file's ISA
        // flags could be the copy the linker keeps for every ISA (ray_kernel_local.h).
        for (uint64_t& k : memo->key) k = UINT64_MAX;
    }
    return *memo;
}

/// The dual cell around clamped index position p, in `dc` (kept when p is still in the cell
/// dc holds), through `memo` when there is one. Returns true when it changed.
inline bool update_dual_cell(const KernelScene& s, const float p[3], DualCell& dc,
                             DualCellMemo* memo = nullptr) {
    int lo[3];
    bool two[3];
    dual_cell_at(s, p, lo, two);
    if (holds_dual_cell(dc, lo, two)) return false;
    if (!memo) {
        fill_dual_cell(s, lo, two, dc);
        return true;
    }
    const uint64_t key = ((uint64_t(lo[2]) * uint64_t(s.blocks_dim[1]) + uint64_t(lo[1])) *
                              uint64_t(s.blocks_dim[0]) +
                          uint64_t(lo[0]))
                             << 3 |
                         uint64_t(two[0]) | uint64_t(two[1]) << 1 | uint64_t(two[2]) << 2;
    const size_t slot = size_t((key * 0x9e3779b97f4a7c15ull) >> (64 - DualCellMemo::kBits));
    if (memo->key[slot] != key) {
        fill_dual_cell(s, lo, two, memo->cell[slot]);
        memo->key[slot] = key;
    }
    dc = memo->cell[slot];
    return true;
}

/// The last sample coordinate of a uniform cell on axis a, counted from the lower block's
/// first sample over its one or two blocks: 2n − 1 at most, less what the last block's true
/// extent cuts.
inline int uniform_last(const DualCell& dc, int a) {
    return dc.two[a] ? dc.uniform + dc.blk[1 << a]->last[a] : dc.blk[0]->last[a];
}

/// Max interpolation in a dual cell whose blocks are all resident at one level n < 16
/// (dc.uniform): trilinear over their common sample grid. Along each axis the blocks'
/// samples lie every f = 16/n voxels (sample j of block b on voxel 16b + j·f; the one sample
/// of a level-1 block, by its δ of 8, at its centre 16b + 7.5), and the max edge weight rises
/// linearly from the last sample of the lower block to the first of the upper, where each
/// block's clamped value stays at its boundary sample. The dual-grid blend is therefore the
/// linear interpolation between those two samples along every axis that crosses a face, and
/// the block's own trilinear one along the others: one trilinear sample over the grid, from
/// eight samples instead of eight blocks' trilinear samples. Equal to interblock_value's
/// general blend up to float rounding.
template <class T>
float uniform_value(const float p[3], const DualCell& dc) {
    const int n = dc.uniform;
    const float inv_f = float(n) * 0.0625f, origin = n == 1 ? 7.5f : 0.0f;
    int i0[3], i1[3];
    float f[3];
    for (int a = 0; a < 3; ++a) {
        const int last = uniform_last(dc, a);
        const float x = fclamp((p[a] - float(dc.lo[a] * 16) - origin) * inv_f, 0.0f, float(last));
        i0[a] = int(x);
        if (i0[a] >= last) {
            i0[a] = i1[a] = last;
            f[a] = 0;
        } else {
            i1[a] = i0[a] + 1;
            f[a] = x - float(i0[a]);
        }
    }
    float c[8];
    for (int corner = 0; corner < 8; ++corner) {
        const int i = corner & 1 ? i1[0] : i0[0], j = corner & 2 ? i1[1] : i0[1],
                  k = corner & 4 ? i1[2] : i0[2];
        // Sample index i on an axis is in the upper block when i ≥ n.
        const int b = int(i >= n) | int(j >= n) << 1 | int(k >= n) << 2;
        const int x = i - (i >= n ? n : 0), y = j - (j >= n ? n : 0), z = k - (k >= n ? n : 0);
        c[corner] = float(static_cast<const T*>(dc.blk[b]->samples)[(z * n + y) * n + x]);
    }
    return trilinear(c, f);
}

/// Interblock interpolation at clamped index position p (thesis §3.1.4): the dual-grid
/// blend of up to 8 blocks, each at the nearest point of its own sample box. `cell` (may be
/// null) caches the blocks and pair δ between calls.
template <class T>
float interblock_value(const KernelScene& s, const float p[3], const int home[3], DualCell* cell = nullptr) {
    DualCell local_cell;
    local_cell.invalidate();
    DualCell& dc = cell ? *cell : local_cell;
    update_dual_cell(s, p, dc);
    const int* lo = dc.lo;
    const KernelBlock* const* blk = dc.blk;
    const bool full = dc.full;
    // Where every block of the dual cell is at full resolution or not resident, all δ are 0.5
    // and the blend is exactly trilinear over the voxel grid, a block that is not resident
    // standing for its mean.
    if (full) {
        int i0[3], i1[3];
        float f[3];
        for (int a = 0; a < 3; ++a) {
            i0[a] = int(p[a]);
            i1[a] = imin(i0[a] + 1, s.dims[a] - 1);
            f[a] = p[a] - float(i0[a]);
        }
        float sum = 0, wsum = 0;
        for (int corner = 0; corner < 8; ++corner) {
            const int i = corner & 1 ? i1[0] : i0[0], j = corner & 2 ? i1[1] : i0[1], k = corner & 4 ? i1[2] : i0[2];
            // The voxel's block is one of the cell's: bit a is its block index less lo[a].
            const int bx = (i >> 4) - lo[0], by = (j >> 4) - lo[1], bz = (k >> 4) - lo[2];
            const KernelBlock& e = (bx | by | bz) >> 1 ? block_at(s, i >> 4, j >> 4, k >> 4)
                                                       : *blk[bx | by << 1 | bz << 2];
            const float w = (corner & 1 ? f[0] : 1 - f[0]) * (corner & 2 ? f[1] : 1 - f[1]) * (corner & 4 ? f[2] : 1 - f[2]);
            sum += w * (e.level == 0 ? e.mean_stored
                                     : float(static_cast<const T*>(
                                           e.samples)[((k & 15) * 16 + (j & 15)) * 16 + (i & 15)]));
            wsum += w;
        }
        if (wsum > 0) return sum / wsum;
    }
    if (dc.uniform) return uniform_value<T>(p, dc);
    // Edge weights of the upper block of each pair along each axis; the pair index is the
    // corner's bits on the other two axes. An axis with one block has weight 0 for its upper
    // corners, so they drop out.
    float edge[3][4];
    for (int a = 0; a < 3; ++a) {
        const float x = p[a] - (float(lo[a] + 1) * 16.0f - 0.5f);
        for (int pair = 0; pair < 4; ++pair) {
            const float e = dc.m[a][pair] + x * (x < 0 ? dc.k_lo[a][pair] : dc.k_hi[a][pair]);
            edge[a][pair] = e < 0 ? 0.0f : (e > 1 ? 1.0f : e);
        }
    }
    float sum = 0, wsum = 0;
    for (int corner = 0; corner < 8; ++corner) {
        const int bx = corner & 1, by = (corner >> 1) & 1, bz = corner >> 2;
        const float ex = edge[0][by | bz << 1], ey = edge[1][bz | bx << 1], ez = edge[2][bx | by << 1];
        const float w = (bx ? ex : 1.0f - ex) * (by ? ey : 1.0f - ey) * (bz ? ez : 1.0f - ez);
        if (w <= 0) continue;
        const KernelBlock& e = *blk[corner];
        // block_value gives a block not resident its mean.
        const float v = e.level == 1 ? float(*static_cast<const T*>(e.samples))
                                     : block_value<T>(e, p[0] - float((lo[0] + bx) * 16),
                                                      p[1] - float((lo[1] + by) * 16),
                                                      p[2] - float((lo[2] + bz) * 16));
        sum += w * v;
        wsum += w;
    }
    if (wsum > 0) return sum / wsum;
    return block_value<T>(block_at(s, home[0], home[1], home[2]), p[0] - float(home[0] * 16),
                          p[1] - float(home[1] * 16), p[2] - float(home[2] * 16));
}

/// Trilinear over the voxel grid at clamped p, where every block the cell touches is at level
/// 16 or not resident: the latter count as their mean, as the general paths do there.
template <class T> float full_resolution_value(const KernelScene& s, const float p[3]) {
    int i0[3], b0[3], b1[3], o0[3], o1[3];
    float f[3];
    for (int a = 0; a < 3; ++a) {
        i0[a] = int(p[a]);
        const int i1 = imin(i0[a] + 1, s.dims[a] - 1);
        f[a] = p[a] - float(i0[a]);
        b0[a] = i0[a] >> 4;
        b1[a] = i1 >> 4;
        o0[a] = i0[a] & 15;
        o1[a] = i1 & 15;
    }
    const size_t sy = size_t(s.blocks_dim[0]), sz = sy * size_t(s.blocks_dim[1]);
    float sum = 0, wsum = 0;
    for (int corner = 0; corner < 8; ++corner) {
        const bool hx = corner & 1, hy = corner & 2, hz = corner & 4;
        const KernelBlock& e = s.blocks[size_t(hz ? b1[2] : b0[2]) * sz + size_t(hy ? b1[1] : b0[1]) * sy +
                                        size_t(hx ? b1[0] : b0[0])];
        const float w = (hx ? f[0] : 1 - f[0]) * (hy ? f[1] : 1 - f[1]) * (hz ? f[2] : 1 - f[2]);
        if (e.level == 0) {
            sum += w * e.mean_stored;
            wsum += w;
            continue;
        }
        const int x = hx ? o1[0] : o0[0], y = hy ? o1[1] : o0[1], z = hz ? o1[2] : o0[2];
        sum += w * float(static_cast<const T*>(e.samples)[(z * 16 + y) * 16 + x]);
        wsum += w;
    }
    return wsum > 0 ? sum / wsum : 0.0f;
}

/// Corner values and fractions of every masked lane; lanes near a face that needs neighbours
/// get their final value in all eight corners with zero fractions.
template <class T, int W> struct Corners {
    alignas(64) float c[8][W];
    alignas(64) float f[3][W];
};

/// Lane l's corners at (x, y, z), each path as the block's position asks. With `defer`, a lane
/// that needs interblock_value is not blended here: it returns false, writing nothing but its
/// clamped position and home block to defer (p[3], home[3]), for interblock_lanes.
struct DeferredLane {
    float p[3];
    int home[3];
};
template <class T, int W>
bool fetch_lane(const KernelScene& s, float x, float y, float z, Corners<T, W>& k, int l,
                uint64_t& slow, DualCell* cell = nullptr, DeferredLane* defer = nullptr,
                bool marched = false) {
    const float p[3] = {fclamp(x, 0.0f, float(s.dims[0] - 1)), fclamp(y, 0.0f, float(s.dims[1] - 1)),
                        fclamp(z, 0.0f, float(s.dims[2] - 1))};
    int home[3];
    float local[3];
    for (int a = 0; a < 3; ++a) {
        home[a] = imin(int((p[a] + 0.5f) * 0.0625f), s.blocks_dim[a] - 1);
        local[a] = p[a] - float(home[a] * 16);
    }
    const KernelBlock& e = block_at(s, home[0], home[1], home[2]);
    bool fast = true;
    for (int a = 0; a < 3; ++a) fast = fast && local[a] >= e.fast_lo[a] && local[a] <= e.fast_hi[a];
    if (!fast || e.level == 0) {
        float v;
        // A ray marches a block that is not resident as its mean (as the pooled reference
        // does; only MIP and hand-filled pools march one); gradients take the blend that
        // reaches half a voxel into it.
        if (fast || (marched && e.level == 0)) {
            v = e.mean_stored;
        } else {
            ++slow;
            if (e.full_neighbourhood) {
                v = full_resolution_value<T>(s, p);
            } else if (s.interp == 0) {
                v = voxel_trilinear<T>(s, p[0], p[1], p[2]);
            } else if (defer) {
                for (int a = 0; a < 3; ++a) {
                    defer->p[a] = p[a];
                    defer->home[a] = home[a];
                }
                return false;
            } else {
                v = interblock_value<T>(s, p, home, cell);
            }
        }
        for (int c = 0; c < 8; ++c) k.c[c][l] = v;
        k.f[0][l] = k.f[1][l] = k.f[2][l] = 0;
        return true;
    }
    float c[8], f[3];
    block_corners<T>(e, local, c, f);
    for (int i = 0; i < 8; ++i) k.c[i][l] = c[i];
    for (int a = 0; a < 3; ++a) k.f[a][l] = f[a];
    return true;
}

/// Zeroes `rows` rows of W ints (the corner rows of lanes that load nothing).
template <class L, int W> void zero_rows(int32_t (*row)[W], int rows) {
    for (int c = 0; c < rows; ++c)
        for (int i = 0; i < W; i += L::size) L::zero_int(&row[c][i]);
}

/// Rows of 32-bit words that hold a cell's corners: four x-neighbour pairs of 16-bit samples,
/// or the eight samples of other types.
template <class T> constexpr int kCornerRows = sizeof(T) == 2 ? 4 : 8;

/// The corner words of lanes `bits` into rows (others get 0): lane l's cell starts at sample
/// base[l] of samples[l], its x, y and z neighbours dx[l], dy[l], dz[l] samples on (0 at a
/// block's last sample). 16-bit samples load as four 32-bit x-neighbour pairs.
template <class L, class T, int W>
void load_corner_rows(const void* const* samples, const int32_t* base, const int32_t* dx, const int32_t* dy,
                      const int32_t* dz, uint32_t bits, int32_t (*rows)[W]) {
    if (bits != (W >= 32 ? ~0u : (1u << W) - 1u)) zero_rows<L, W>(rows, kCornerRows<T>);
    for (uint32_t left = bits; left; left &= left - 1) {
        const int l = __builtin_ctz(left);
        const T* q = static_cast<const T*>(samples[l]) + base[l];
        if constexpr (sizeof(T) == 2) {
            // The pair at the block's last column repeats its sample.
            const int oy = dy[l], oz = dz[l];
            const T* row[4] = {q, q + oy, q + oz, q + oz + oy};
            if (dx[l]) {
                for (int c = 0; c < 4; ++c) std::memcpy(&rows[c][l], row[c], 4);
            } else {
                for (int c = 0; c < 4; ++c) rows[c][l] = int32_t(uint32_t(uint16_t(*row[c])) * 0x10001u);
            }
        } else {
            const int ox = dx[l], oy = dy[l], oz = dz[l];
            rows[0][l] = q[0];
            rows[1][l] = q[ox];
            rows[2][l] = q[oy];
            rows[3][l] = q[oy + ox];
            rows[4][l] = q[oz];
            rows[5][l] = q[oz + ox];
            rows[6][l] = q[oz + oy];
            rows[7][l] = q[oz + oy + ox];
        }
    }
}

/// The corner words of load_corner_rows as floats in k.c (16-bit pairs split in SIMD).
template <class L, class T, int W> void unpack_corner_rows(const int32_t (*rows)[W], Corners<T, W>& k) {
    if constexpr (sizeof(T) == 2) {
        constexpr bool is_signed = std::is_signed_v<T>;
        for (int c = 0; c < 4; ++c)
            for (int i = 0; i < W; i += L::size)
                L::split_pair(&rows[c][i], is_signed, &k.c[2 * c][i], &k.c[2 * c + 1][i]);
    } else {
        for (int c = 0; c < 8; ++c)
            for (int i = 0; i < W; i += L::size) L::store(&k.c[c][i], L::load_int(&rows[c][i]));
    }
}

/// The eight corners of lanes `bits` into k.c (others get 0); see load_corner_rows.
template <class L, class T, int W>
void load_corners(const void* const* samples, const int32_t* base, const int32_t* dx, const int32_t* dy,
                  const int32_t* dz, uint32_t bits, Corners<T, W>& k) {
    alignas(64) int32_t rows[kCornerRows<T>][W];
    load_corner_rows<L, T, W>(samples, base, dx, dy, dz, bits, rows);
    unpack_corner_rows<L, T, W>(rows, k);
}

/// load_corners for lanes `bits` that all march through level-16 bricks of 16-bit samples,
/// others getting 0: lane l's cell starts at sample at[l] of its thread's bricks (`arena`),
/// `row` samples apart (brick_row at level 16) and slabs its square, so the four x pairs of every
/// lane are one gather each, with no test per lane or axis. A cell on a brick's last sample of an
/// axis reads the next sample on it too, which weighs nothing (the fraction there is 0; the cache
/// is padded, kBrickPad).
template <class L, class T, int W>
void load_brick_corners(const void* arena, const int32_t* at, int32_t row, uint32_t bits,
                        Corners<T, W>& k) {
    alignas(64) int32_t rows[4][W];
    const int32_t offset[4] = {0, row, row * row, row * row + row};
    for (int r = 0; r < 4; ++r)
        for (int i = 0; i < W; i += L::size)
            L::gather_words(arena, at + i, offset[r], bits >> i, &rows[r][i]);
    unpack_corner_rows<L, T, W>(rows, k);
}

/// The trilinear blend of corners c (bit a of the index: the upper corner on axis a) at
/// fractions f, x first, in registers: the one order every SIMD blend uses.
template <class L, class F>
F trilinear_lanes(const F c[8], const F f[3]) {
    const F c00 = c[0] + (c[1] - c[0]) * f[0], c10 = c[2] + (c[3] - c[2]) * f[0];
    const F c01 = c[4] + (c[5] - c[4]) * f[0], c11 = c[6] + (c[7] - c[6]) * f[0];
    const F y0 = c00 + (c10 - c00) * f[1], y1 = c01 + (c11 - c01) * f[1];
    return y0 + (y1 - y0) * f[2];
}

/// The trilinear blend of k's corners for the lanes of chunk i (stored units).
template <class L, class T, int W> auto trilinear_at(const Corners<T, W>& k, int i) {
    using F = decltype(L::set(0.0f));
    F c[8];
    for (int corner = 0; corner < 8; ++corner) c[corner] = L::load(&k.c[corner][i]);
    const F f[3] = {L::load(&k.f[0][i]), L::load(&k.f[1][i]), L::load(&k.f[2][i])};
    return trilinear_lanes<L>(c, f);
}

/// Trilinear blend of gathered corners, then the rescale to physical units.
template <class L, class T, int W>
void blend_corners(const KernelScene& s, const Corners<T, W>& k, float* out) {
    const auto slope = L::set(s.slope), icpt = L::set(s.intercept);
    for (int i = 0; i < W; i += L::size) L::store(out + i, trilinear_at<L>(k, i) * slope + icpt);
}

/// Rescales value[l] (stored units) into out[l] for the lanes of `bits`: the lanes whose value
/// was found lane by lane, written after the SIMD blend so that no vector load of the corners
/// waits on their scalar stores.
inline void put_lanes(const KernelScene& s, uint32_t bits, const float* value, float* out) {
    for (; bits; bits &= bits - 1) {
        const int l = __builtin_ctz(bits);
        out[l] = value[l] * s.slope + s.intercept;
    }
}

template <class T, int W> void clear_lane(Corners<T, W>& k, int l) {
    for (int c = 0; c < 8; ++c) k.c[c][l] = 0;
    k.f[0][l] = k.f[1][l] = k.f[2][l] = 0;
}

}  // namespace fathom::detail::FATHOM_KERNEL_NS
