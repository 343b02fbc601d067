#pragma once
// The packet ray-casting kernel, written once and compiled per ISA (STYLE.md items 4–5).
//
// Each including translation unit defines FATHOM_KERNEL_NS (scalar, sse42, avx2, avx512) and,
// for the SIMD builds, FATHOM_KERNEL_ARCH (the xsimd architecture of its widest batch).
// Everything here lives in that namespace, so inline code compiled under one ISA's flags is
// never merged by the linker with another's. The kernel calls only builtins, its own
// functions, xsimd (templated on the architecture) and out-of-line fathom functions.
#include "ray_scene_local.h"

#include <embree3/rtcore.h>

#include <cstdint>
#include <x86intrin.h>

#ifdef FATHOM_KERNEL_ARCH
#include <xsimd/xsimd.hpp>
#endif

#ifndef FATHOM_KERNEL_NS
#error "define FATHOM_KERNEL_NS before including ray_kernel_local.h"
#endif

namespace fathom::detail::FATHOM_KERNEL_NS {

inline int imin(int a, int b) { return a < b ? a : b; }
inline int imax(int a, int b) { return a > b ? a : b; }
inline float fclamp(float v, float lo, float hi) { return v < lo ? lo : (v > hi ? hi : v); }
inline double dmin(double a, double b) { return a < b ? a : b; }
inline double dmax(double a, double b) { return a > b ? a : b; }
inline float flerp(float a, float b, float t) { return a + (b - a) * t; }

/// One lane: the scalar build's "batch".
struct ScalarLanes {
    using F = float;
    using M = bool;
    static constexpr int size = 1;
    static F load(const float* p) { return *p; }
    static void store(float* p, F v) { *p = v; }
    static F set(float v) { return v; }
    static F sel(M m, F a, F b) { return m ? a : b; }
    static F min(F a, F b) { return a < b ? a : b; }
    static F max(F a, F b) { return a > b ? a : b; }
    static F abs(F a) { return __builtin_fabsf(a); }
    static F floor(F a) { return __builtin_floorf(a); }
    static F sqrt(F a) { return __builtin_sqrtf(a); }
    static F pow(F a, F b) { return __builtin_powf(a, b); }
    static bool any(M m) { return m; }
};

#ifdef FATHOM_KERNEL_ARCH
/// xsimd batches of architecture A.
template <class A> struct XsimdLanes {
    using F = xsimd::batch<float, A>;
    using M = xsimd::batch_bool<float, A>;
    static constexpr int size = int(F::size);
    static F load(const float* p) { return F::load_aligned(p); }
    static void store(float* p, F v) { v.store_aligned(p); }
    static F set(float v) { return F(v); }
    static F sel(M m, F a, F b) { return xsimd::select(m, a, b); }
    static F min(F a, F b) { return xsimd::min(a, b); }
    static F max(F a, F b) { return xsimd::max(a, b); }
    static F abs(F a) { return xsimd::abs(a); }
    static F floor(F a) { return xsimd::floor(a); }
    static F sqrt(F a) { return xsimd::sqrt(a); }
    static F pow(F a, F b) { return xsimd::pow(a, b); }
    static bool any(M m) { return xsimd::any(m); }
};
#endif

inline uint64_t cycles() { return __rdtsc(); }

// ---------------------------------------------------------------------------------------
// Sampling (stored units). Mirrors render/src/interblock.cpp and the pooled reference sampler
// in float, over the kernel's block table.

/// Block b's own clamped trilinear value at local voxel coordinates (sample s on voxel s·f).
template <class T> float block_value(const KernelBlock& e, float lx, float ly, float lz) {
    if (e.level == 0) return e.mean_stored;
    const int n = e.level;
    const float s[3] = {lx * e.inv_f, ly * e.inv_f, lz * e.inv_f};
    int i0[3], o[3];
    float f[3];
    const int stride[3] = {1, n, n * n};
    for (int a = 0; a < 3; ++a) {
        const float c = fclamp(s[a], 0.0f, float(e.last[a]));
        i0[a] = int(c);
        if (i0[a] >= e.last[a]) {
            i0[a] = e.last[a];
            o[a] = 0;
            f[a] = 0;
        } else {
            o[a] = stride[a];
            f[a] = c - float(i0[a]);
        }
    }
    const T* p = static_cast<const T*>(e.samples) + (i0[2] * n + i0[1]) * n + i0[0];
    const float c00 = flerp(float(p[0]), float(p[o[0]]), f[0]);
    const float c10 = flerp(float(p[o[1]]), float(p[o[1] + o[0]]), f[0]);
    const float c01 = flerp(float(p[o[2]]), float(p[o[2] + o[0]]), f[0]);
    const float c11 = flerp(float(p[o[2] + o[1]]), float(p[o[2] + o[1] + o[0]]), f[0]);
    return flerp(flerp(c00, c10, f[1]), flerp(c01, c11, f[1]), f[2]);
}

inline const KernelBlock& block_at(const KernelScene& s, int bx, int by, int bz) {
    return s.blocks[(size_t(bz) * size_t(s.blocks_dim[1]) + size_t(by)) * size_t(s.blocks_dim[0]) +
                    size_t(bx)];
}

/// Nearest-block voxel (i, j, k): the nearest coarse sample of the block holding it.
template <class T> float pool_voxel(const KernelScene& s, int i, int j, int k) {
    const KernelBlock& e = block_at(s, i >> 4, j >> 4, k >> 4);
    if (e.level == 0) return e.mean_stored;
    const int n = e.level, half = (16 / n) / 2;
    const int x = imin(n - 1, ((i & 15) + half) >> e.shift);
    const int y = imin(n - 1, ((j & 15) + half) >> e.shift);
    const int z = imin(n - 1, ((k & 15) + half) >> e.shift);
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

inline float delta_low(int level) { return level == 1 ? 8.0f : 0.5f; }
inline float delta_high(int level) {
    return level == 1 ? 8.0f : (level == 0 ? 0.5f : 16.0f / float(level) - 0.5f);
}

/// Weight of the upper block for x from the face between −δa and +δb (DESIGN.md).
inline float edge_weight(int mode, float x, float da, float db) {
    switch (mode) {
    case 3: return fclamp((x + da) / (da + db), 0.0f, 1.0f);
    case 2: return x < 0 ? fclamp(0.5f * (x + da) / da, 0.0f, 0.5f) : fclamp(0.5f + 0.5f * x / db, 0.5f, 1.0f);
    case 1: {
        const float d = da < db ? da : db;
        return fclamp((x + d) / (2 * d), 0.0f, 1.0f);
    }
    default: return x < 0 ? 0.0f : 1.0f;
    }
}

/// Interblock interpolation at clamped index position p (thesis §3.1.4): the dual-grid
/// blend of up to 8 blocks, each at the nearest point of its own sample box. The 8 blocks and
/// the 12 edge weights (4 pairs per axis) are looked up once.
template <class T> float interblock_value(const KernelScene& s, const float p[3], const int home[3]) {
    int lo[3];
    bool two[3];
    for (int a = 0; a < 3; ++a) {
        const int c = int(__builtin_floorf((p[a] - 7.5f) * 0.0625f));
        two[a] = c >= 0 && c + 1 < s.blocks_dim[a];
        lo[a] = imax(0, imin(c, s.blocks_dim[a] - 1));
        if (!two[a] && c + 1 >= s.blocks_dim[a]) lo[a] = s.blocks_dim[a] - 1;
    }
    const KernelBlock* blk[8];
    bool full = true;
    for (int corner = 0; corner < 8; ++corner) {
        const int c[3] = {lo[0] + (two[0] ? corner & 1 : 0), lo[1] + (two[1] ? (corner >> 1) & 1 : 0),
                          lo[2] + (two[2] ? (corner >> 2) & 1 : 0)};
        blk[corner] = &block_at(s, c[0], c[1], c[2]);
        full = full && (blk[corner]->level == 16 || blk[corner]->level == 0);
    }
    // Where every block of the dual cell is at full resolution or not resident, all δ are 0.5
    // and the blend is exactly trilinear over the voxel grid, renormalized over the voxels of
    // resident blocks.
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
            const KernelBlock& e = block_at(s, i >> 4, j >> 4, k >> 4);
            if (e.level == 0) continue;
            const float w = (corner & 1 ? f[0] : 1 - f[0]) * (corner & 2 ? f[1] : 1 - f[1]) * (corner & 4 ? f[2] : 1 - f[2]);
            sum += w * float(static_cast<const T*>(e.samples)[((k & 15) * 16 + (j & 15)) * 16 + (i & 15)]);
            wsum += w;
        }
        if (wsum > 0) return sum / wsum;
    }
    // Edge weights of the upper block of each pair along each axis; the pair index is the
    // corner's bits on the other two axes.
    float edge[3][4];
    for (int a = 0; a < 3; ++a) {
        if (!two[a]) continue;
        const float x = p[a] - (float(lo[a] + 1) * 16.0f - 0.5f);
        for (int pair = 0; pair < 4; ++pair) {
            // Corner index of the pair's lower block: bit a clear, the other bits from `pair`.
            const int u = (a + 1) % 3, v = (a + 2) % 3;
            const int corner = ((pair & 1) << u) | (((pair >> 1) & 1) << v);
            const int la = blk[corner]->level, lb = blk[corner | (1 << a)]->level;
            edge[a][pair] = edge_weight(s.interp, x, delta_high(la), delta_low(lb));
        }
    }
    float sum = 0, wsum = 0;
    for (int corner = 0; corner < 8; ++corner) {
        if ((corner & 1 && !two[0]) || (corner & 2 && !two[1]) || (corner & 4 && !two[2])) continue;
        const KernelBlock& e = *blk[corner];
        if (e.level == 0) continue;
        float w = 1;
        for (int a = 0; a < 3 && w > 0; ++a) {
            if (!two[a]) continue;
            const int u = (a + 1) % 3, v = (a + 2) % 3;
            const float ea = edge[a][((corner >> u) & 1) | (((corner >> v) & 1) << 1)];
            w *= ((corner >> a) & 1) ? ea : 1.0f - ea;
        }
        if (w <= 0) continue;
        const int c[3] = {lo[0] + (corner & 1), lo[1] + ((corner >> 1) & 1), lo[2] + ((corner >> 2) & 1)};
        const float v = e.level == 1 ? float(*static_cast<const T*>(e.samples))
                                     : block_value<T>(e, p[0] - float(c[0] * 16), p[1] - float(c[1] * 16),
                                                      p[2] - float(c[2] * 16));
        sum += w * v;
        wsum += w;
    }
    if (wsum > 0) return sum / wsum;
    return block_value<T>(block_at(s, home[0], home[1], home[2]), p[0] - float(home[0] * 16),
                          p[1] - float(home[1] * 16), p[2] - float(home[2] * 16));
}

/// Trilinear over the voxel grid at clamped p, where every block the cell touches is at level
/// 16 or not resident: the latter count as their mean for nearest-block access and are left
/// out (renormalized) for interblock interpolation, as the general paths would do there.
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
            if (s.interp == 0) {
                sum += w * e.mean_stored;
                wsum += w;
            }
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

template <class T, int W>
void fetch_lane(const KernelScene& s, float x, float y, float z, Corners<T, W>& k, int l,
                uint64_t& slow) {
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
        if (fast) {
            v = e.mean_stored;
        } else {
            ++slow;
            if (e.full_neighbourhood)
                v = full_resolution_value<T>(s, p);
            else
                v = s.interp == 0 ? voxel_trilinear<T>(s, p[0], p[1], p[2]) : interblock_value<T>(s, p, home);
        }
        for (int c = 0; c < 8; ++c) k.c[c][l] = v;
        k.f[0][l] = k.f[1][l] = k.f[2][l] = 0;
        return;
    }
    const int n = e.level;
    const int stride[3] = {1, n, n * n};
    int i0[3], o[3];
    for (int a = 0; a < 3; ++a) {
        const float c = fclamp(local[a] * e.inv_f, 0.0f, float(e.last[a]));
        i0[a] = int(c);
        if (i0[a] >= e.last[a]) {
            i0[a] = e.last[a];
            o[a] = 0;
            k.f[a][l] = 0;
        } else {
            o[a] = stride[a];
            k.f[a][l] = c - float(i0[a]);
        }
    }
    const T* q = static_cast<const T*>(e.samples) + (i0[2] * n + i0[1]) * n + i0[0];
    k.c[0][l] = float(q[0]);
    k.c[1][l] = float(q[o[0]]);
    k.c[2][l] = float(q[o[1]]);
    k.c[3][l] = float(q[o[1] + o[0]]);
    k.c[4][l] = float(q[o[2]]);
    k.c[5][l] = float(q[o[2] + o[0]]);
    k.c[6][l] = float(q[o[2] + o[1]]);
    k.c[7][l] = float(q[o[2] + o[1] + o[0]]);
}

/// Trilinear blend of gathered corners, then the rescale to physical units.
template <class L, class T, int W>
void blend_corners(const KernelScene& s, const Corners<T, W>& k, float* out) {
    const auto slope = L::set(s.slope), icpt = L::set(s.intercept);
    for (int i = 0; i < W; i += L::size) {
        const auto fx = L::load(&k.f[0][i]), fy = L::load(&k.f[1][i]), fz = L::load(&k.f[2][i]);
        auto c0 = L::load(&k.c[0][i]), c1 = L::load(&k.c[1][i]);
        const auto c00 = c0 + (c1 - c0) * fx;
        c0 = L::load(&k.c[2][i]);
        c1 = L::load(&k.c[3][i]);
        const auto c10 = c0 + (c1 - c0) * fx;
        c0 = L::load(&k.c[4][i]);
        c1 = L::load(&k.c[5][i]);
        const auto c01 = c0 + (c1 - c0) * fx;
        c0 = L::load(&k.c[6][i]);
        c1 = L::load(&k.c[7][i]);
        const auto c11 = c0 + (c1 - c0) * fx;
        const auto y0 = c00 + (c10 - c00) * fy, y1 = c01 + (c11 - c01) * fy;
        L::store(out + i, (y0 + (y1 - y0) * fz) * slope + icpt);
    }
}

template <class T, int W> void clear_lane(Corners<T, W>& k, int l) {
    for (int c = 0; c < 8; ++c) k.c[c][l] = 0;
    k.f[0][l] = k.f[1][l] = k.f[2][l] = 0;
}

/// Physical values at W index-space positions for the masked lanes (others get 0), each lane
/// finding its block from its position (used for gradients and by tests).
template <class L, class T, int W>
void sample_packet(const KernelScene& s, const float* px, const float* py, const float* pz,
                   const float* mask, float* out, uint64_t& slow) {
    Corners<T, W> k;
    for (int l = 0; l < W; ++l) {
        if (mask[l] != 0)
            fetch_lane<T, W>(s, px[l], py[l], pz[l], k, l, slow);
        else
            clear_lane(k, l);
    }
    blend_corners<L, T, W>(s, k, out);
}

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
    // The block each lane marches through, cached when it enters (SoA).
    alignas(64) float blk_org[3][W];   ///< index of the block's first voxel
    alignas(64) float blk_lo[3][W], blk_hi[3][W];  ///< fast range, local voxel coordinates
    alignas(64) float blk_last[3][W];  ///< last sample index per axis
    alignas(64) float blk_inv_f[W];
    const void* blk_samples[W];
    int blk_n[W];
    // Per-lane DDA over the block grid (index space, double precision).
    int cell[W][3], step[W][3];
    double tmax[W][3], tdelta[W][3];
    double o[W][3], d[W][3];
    double t_in[W], t_exit[W], t_end[W];
    double t_query[W];  ///< Embree: where the next query starts (just past t_in)
    alignas(64) float t_exit_f[W];  ///< t_exit a little low, for the vector test
};

/// Ray/box overlap in index space; the volume spans voxel faces [−0.5, n − 0.5].
inline bool clip_ray(const double o[3], const double d[3], const int dims[3], double& t0, double& t1) {
    t0 = -1e300;
    t1 = 1e300;
    for (int a = 0; a < 3; ++a) {
        const double lo = -0.5, hi = double(dims[a]) - 0.5;
        if (__builtin_fabs(d[a]) < 1e-300) {
            if (o[a] < lo || o[a] > hi) return false;
            continue;
        }
        double ta = (lo - o[a]) / d[a], tb = (hi - o[a]) / d[a];
        if (ta > tb) {
            const double t = ta;
            ta = tb;
            tb = t;
        }
        t0 = dmax(t0, ta);
        t1 = dmin(t1, tb);
    }
    return t0 <= t1;
}

template <int W> bool enter_block(const KernelScene& s, RayPacket<W>& P, int l, const KernelBlock& e,
                                  double t_exit, KernelCounters& n);

/// Moves lane l to the next needed block whose interval holds a sample; false when the ray
/// leaves the volume (3-D DDA, Amanatides & Woo, over 16³ blocks).
template <int W> bool next_block(const KernelScene& s, RayPacket<W>& P, int l, bool first,
                                 KernelCounters& n) {
    for (;;) {
        if (!first) {
            int a = 0;
            if (P.tmax[l][1] < P.tmax[l][a]) a = 1;
            if (P.tmax[l][2] < P.tmax[l][a]) a = 2;
            P.t_in[l] = P.tmax[l][a];
            if (P.t_in[l] >= P.t_end[l]) return false;
            P.cell[l][a] += P.step[l][a];
            if (P.cell[l][a] < 0 || P.cell[l][a] >= s.blocks_dim[a]) return false;
            P.tmax[l][a] += P.tdelta[l][a];
        }
        first = false;
        const KernelBlock& e = block_at(s, P.cell[l][0], P.cell[l][1], P.cell[l][2]);
        if (!e.needed) continue;
        const double t_exit = dmin(dmin(P.tmax[l][0], P.tmax[l][1]), dmin(P.tmax[l][2], P.t_end[l]));
        if (enter_block(s, P, l, e, t_exit, n)) return true;
    }
}

/// Puts lane l at the first sample of block e (its cell already set) in [t_in, t_exit); false
/// when no sample of the block's step falls there.
template <int W> bool enter_block(const KernelScene& s, RayPacket<W>& P, int l, const KernelBlock& e,
                                  double t_exit, KernelCounters& n) {
    {
        const double ks = double(1 << e.step_table);
        const double k = __builtin_ceil(P.t_in[l] / (s.step_mm * ks)) * ks;
        if (k * s.step_mm >= t_exit) return false;
        P.t_exit[l] = t_exit;
        P.t_exit_f[l] = float(t_exit * (1 - 1e-6) - 1e-6);
        P.k[l] = float(k);
        P.kstep[l] = float(ks);
        P.table[l] = float(e.step_table);
        for (int a = 0; a < 3; ++a) {
            P.blk_org[a][l] = float(P.cell[l][a] * 16);
            P.blk_last[a][l] = float(e.last[a]);
            // A block that is not resident (visible mean, hand-made pools only) takes the
            // position-based path.
            P.blk_lo[a][l] = e.level ? e.fast_lo[a] : 1e30f;
            P.blk_hi[a][l] = e.level ? e.fast_hi[a] : -1e30f;
        }
        P.blk_inv_f[l] = e.inv_f;
        P.blk_samples[l] = e.samples;
        P.blk_n[l] = e.level;
        ++n.blocks_visited;
        return true;
    }
}

/// Finds, for every lane in `want`, the next needed block from its t_in with one Embree
/// packet query (rtcIntersect1/8/16), entering it; lanes whose block holds no sample of its
/// step ask again from its exit. Lanes that find none are deactivated.
template <int W> void embree_next(const KernelScene& s, RayPacket<W>& P, bool* want, KernelCounters& n) {
    RTCScene scene = static_cast<RTCScene>(s.embree_scene);
    for (;;) {
        bool any = false;
        for (int l = 0; l < W; ++l) any = any || want[l];
        if (!any) return;
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        unsigned prim[W];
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
            prim[0] = rh.hit.primID;
        } else {
            using RayHit = std::conditional_t<W == 8, RTCRayHit8, RTCRayHit16>;
            alignas(64) RayHit rh;
            alignas(64) int valid[W];
            for (int l = 0; l < W; ++l) {
                valid[l] = want[l] ? -1 : 0;
                rh.ray.org_x[l] = P.org_x[l];
                rh.ray.org_y[l] = P.org_y[l];
                rh.ray.org_z[l] = P.org_z[l];
                rh.ray.dir_x[l] = P.dir_x[l];
                rh.ray.dir_y[l] = P.dir_y[l];
                rh.ray.dir_z[l] = P.dir_z[l];
                rh.ray.tnear[l] = want[l] ? float(P.t_query[l]) : 0.0f;
                rh.ray.tfar[l] = want[l] ? float(P.t_end[l]) : -1.0f;
                rh.ray.time[l] = 0;
                rh.ray.mask[l] = ~0u;
                rh.ray.flags[l] = 0;
                rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
            }
            if constexpr (W == 8)
                rtcIntersect8(valid, scene, &ctx, &rh);
            else
                rtcIntersect16(valid, scene, &ctx, &rh);
            for (int l = 0; l < W; ++l) {
                hit[l] = rh.hit.geomID[l] != RTC_INVALID_GEOMETRY_ID;
                prim[l] = rh.hit.primID[l];
            }
        }
        for (int l = 0; l < W; ++l) {
            if (!want[l]) continue;
            want[l] = false;
            if (!hit[l]) {
                P.active[l] = 0;
                continue;
            }
            const uint32_t b = s.prim_block[prim[l]];
            const int bx = int(b % uint32_t(s.blocks_dim[0]));
            const int by = int((b / uint32_t(s.blocks_dim[0])) % uint32_t(s.blocks_dim[1]));
            const int bz = int(b / (uint32_t(s.blocks_dim[0]) * uint32_t(s.blocks_dim[1])));
            P.cell[l][0] = bx;
            P.cell[l][1] = by;
            P.cell[l][2] = bz;
            // The block's interval in double precision: its box is [16c − 0.5, 16c + 15.5].
            double t0 = P.t_in[l], t1 = P.t_end[l];
            for (int a = 0; a < 3; ++a) {
                const double d = P.d[l][a];
                const double lo = P.cell[l][a] * 16.0 - 0.5, hi = P.cell[l][a] * 16.0 + 15.5;
                if (__builtin_fabs(d) < 1e-300) continue;
                double ta = (lo - P.o[l][a]) / d, tb = (hi - P.o[l][a]) / d;
                if (ta > tb) {
                    const double t = ta;
                    ta = tb;
                    tb = t;
                }
                t0 = dmax(t0, ta);
                t1 = dmin(t1, tb);
            }
            P.t_in[l] = t0;
            if (t1 > t0 && enter_block(s, P, l, block_at(s, bx, by, bz), t1, n)) {
                P.active[l] = 1;
                continue;
            }
            // No sample here: ask again from just past this block.
            // Strictly forward in float, so Embree cannot return the same block.
            P.t_in[l] = dmax(t1, t0);
            P.t_query[l] = dmax(P.t_in[l], P.t_query[l]) * (1 + 1e-6) + 1e-6;
            if (P.t_query[l] < P.t_end[l])
                want[l] = true;
            else
                P.active[l] = 0;
        }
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
    double t0, t1;
    if (!clip_ray(P.o[l], P.d[l], s.dims, t0, t1)) return false;
    t0 = dmax(t0, 0.0);
    if (t1 < t0) return false;
    P.t_in[l] = t0;
    P.t_end[l] = t1;
    if (s.embree) return true;  // the packet's first Embree query finds its block
    for (int a = 0; a < 3; ++a) {
        const double p = P.o[l][a] + P.d[l][a] * t0;
        const int c = imax(0, imin(int(__builtin_floor((p + 0.5) / 16.0)), s.blocks_dim[a] - 1));
        P.cell[l][a] = c;
        const double d = P.d[l][a];
        if (d > 1e-300) {
            P.step[l][a] = 1;
            P.tmax[l][a] = ((c + 1) * 16.0 - 0.5 - P.o[l][a]) / d;
            P.tdelta[l][a] = 16.0 / d;
        } else if (d < -1e-300) {
            P.step[l][a] = -1;
            P.tmax[l][a] = (c * 16.0 - 0.5 - P.o[l][a]) / d;
            P.tdelta[l][a] = -16.0 / d;
        } else {
            P.step[l][a] = 0;
            P.tmax[l][a] = 1e300;
            P.tdelta[l][a] = 1e300;
        }
    }
    return next_block(s, P, l, true, n);
}

/// Physical values at the lanes' sample positions, from the block each lane is marching
/// through: local coordinates, the fast-range test and the trilinear indices in SIMD, the
/// eight loads per lane, then the SIMD blend. (AVX2/AVX-512 gathers relative to a slab base
/// were tried here and measured no faster on this machine's Zen 4 cores; BENCHMARKS.md.) Lanes outside their block's fast range (near a
/// face that blends) take the position-based path.
template <class L, class T, int W>
void sample_march(const KernelScene& s, const RayPacket<W>& P, const float* px, const float* py,
                  const float* pz, float* out, uint64_t& slow) {
    alignas(64) float fast[W], idx[3][W], next[3][W];
    Corners<T, W> k;
    const float* pos[3] = {px, py, pz};
    const auto zero = L::set(0.0f), one = L::set(1.0f);
    for (int i = 0; i < W; i += L::size) {
        auto ok = L::load(P.active + i) != zero;
        for (int a = 0; a < 3; ++a) {
            const auto local = L::load(pos[a] + i) - L::load(&P.blk_org[a][i]);
            ok = ok & (local >= L::load(&P.blk_lo[a][i])) & (local <= L::load(&P.blk_hi[a][i]));
            const auto last = L::load(&P.blk_last[a][i]);
            const auto c = L::min(L::max(local * L::load(P.blk_inv_f + i), zero), last);
            const auto c0 = L::floor(c);
            L::store(&idx[a][i], c0);
            L::store(&k.f[a][i], c - c0);
            L::store(&next[a][i], L::sel(c0 < last, one, zero));
        }
        L::store(fast + i, L::sel(ok, one, zero));
    }
    for (int l = 0; l < W; ++l) {
        if (fast[l] == 0) {
            if (P.active[l] != 0)
                fetch_lane<T, W>(s, px[l], py[l], pz[l], k, l, slow);
            else
                clear_lane(k, l);
            continue;
        }
        const int n = P.blk_n[l];
        const T* q = static_cast<const T*>(P.blk_samples[l]) +
                     (int(idx[2][l]) * n + int(idx[1][l])) * n + int(idx[0][l]);
        const int dx = int(next[0][l]), dy = int(next[1][l]) * n, dz = int(next[2][l]) * n * n;
        k.c[0][l] = float(q[0]);
        k.c[1][l] = float(q[dx]);
        k.c[2][l] = float(q[dy]);
        k.c[3][l] = float(q[dy + dx]);
        k.c[4][l] = float(q[dz]);
        k.c[5][l] = float(q[dz + dx]);
        k.c[6][l] = float(q[dz + dy]);
        k.c[7][l] = float(q[dz + dy + dx]);
    }
    blend_corners<L, T, W>(s, k, out);
}

/// TF colour and α (per the lane's step) at physical values v: linear between table entries.
template <class L, int W>
void classify(const KernelScene& s, const float* v, const float* table, const float* mask,
              float* r, float* g, float* b, float* a) {
    alignas(64) float e0[4][W], e1[4][W], fr[W], entry[W];
    const KernelTf& tf = s.tf;
    const auto lo = L::set(tf.lo), inv_dx = L::set(tf.inv_dx), last = L::set(float(tf.entries - 1));
    const auto zero = L::set(0.0f), entries = L::set(float(tf.entries));
    for (int i = 0; i < W; i += L::size) {
        const auto u = L::min(L::max((L::load(v + i) - lo) * inv_dx, zero), last);
        const auto i0 = L::floor(u);
        L::store(fr + i, L::sel(L::load(mask + i) != zero, u - i0, zero));
        L::store(entry + i, L::load(table + i) * entries + i0);  // exact: < 2^24
    }
    for (int l = 0; l < W; ++l) {
        const float* t = tf.table + size_t(entry[l]) * 8;
        for (int c = 0; c < 4; ++c) {
            e0[c][l] = t[c];
            e1[c][l] = t[4 + c];
        }
    }
    float* out[4] = {r, g, b, a};
    for (int i = 0; i < W; i += L::size) {
        const auto f = L::load(fr + i);
        for (int c = 0; c < 4; ++c) {
            const auto x0 = L::load(&e0[c][i]), x1 = L::load(&e1[c][i]);
            L::store(out[c] + i, x0 + (x1 - x0) * f);
        }
    }
}

/// Blinn–Phong with a headlight (L = V = −ray, H = L), from central-difference gradients one
/// voxel apart through the same sampler, for the lanes with α above the threshold.
template <class L, class T, int W>
void shade(const KernelScene& s, const RayPacket<W>& P, const float* px, const float* py,
           const float* pz, const float* mask, float* r, float* g, float* b, uint64_t& slow) {
    alignas(64) float q[3][W], vp[W], vm[W], grad[3][W];
    const float* pos[3] = {px, py, pz};
    for (int axis = 0; axis < 3; ++axis) {
        for (int side = 0; side < 2; ++side) {
            for (int l = 0; l < W; ++l)
                for (int c = 0; c < 3; ++c) q[c][l] = pos[c][l] + (c == axis ? (side ? -1.0f : 1.0f) : 0.0f);
            sample_packet<L, T, W>(s, q[0], q[1], q[2], mask, side ? vm : vp, slow);
        }
        for (int i = 0; i < W; i += L::size)
            L::store(&grad[axis][i], (L::load(vp + i) - L::load(vm + i)) * L::set(0.5f));
    }
    const double* G = s.grad_to_patient;
    const float g00 = float(G[0]), g01 = float(G[1]), g02 = float(G[2]), g10 = float(G[3]),
                g11 = float(G[4]), g12 = float(G[5]), g20 = float(G[6]), g21 = float(G[7]),
                g22 = float(G[8]);
    for (int i = 0; i < W; i += L::size) {
        const auto gx = L::load(&grad[0][i]), gy = L::load(&grad[1][i]), gz = L::load(&grad[2][i]);
        // The samples are physical; grad_to_patient holds 1/spacing and the direction cosines.
        const auto nx = gx * L::set(g00) + gy * L::set(g01) + gz * L::set(g02);
        const auto ny = gx * L::set(g10) + gy * L::set(g11) + gz * L::set(g12);
        const auto nz = gx * L::set(g20) + gy * L::set(g21) + gz * L::set(g22);
        const auto len = L::sqrt(nx * nx + ny * ny + nz * nz);
        const auto ok = (len > L::set(1e-9f)) & (L::load(mask + i) != L::set(0.0f));
        const auto inv = L::set(1.0f) / L::max(len, L::set(1e-9f));
        const auto ndl = L::abs((nx * L::load(P.view_x + i) + ny * L::load(P.view_y + i) +
                                 nz * L::load(P.view_z + i)) * inv);
        const auto diffuse = L::sel(ok, ndl, L::set(1.0f));
        const auto spec = L::sel(ok, L::pow(ndl, L::set(s.shininess)), L::set(0.0f));
        const auto k = L::set(s.ambient) + L::set(s.diffuse) * diffuse;
        const auto add = L::set(s.specular) * spec;
        L::store(r + i, L::load(r + i) * k + add);
        L::store(g + i, L::load(g + i) * k + add);
        L::store(b + i, L::load(b + i) * k + add);
    }
}

/// Marches one packet of `count` ≤ W rays front to back (thesis eq. 1.2) and writes RGBA.
template <class L, class T, int W>
void trace_packet(const KernelScene& s, const Ray* rays, int count, float* rgba, KernelCounters& n) {
    RayPacket<W> P;
    const bool prof = s.profile;
    uint64_t t_start = prof ? cycles() : 0;
    for (int l = 0; l < W; ++l) {
        P.r[l] = P.g[l] = P.b[l] = P.a[l] = 0;
        P.vmax[l] = -3.0e38f;
        P.k[l] = P.kstep[l] = P.table[l] = 0;
        P.t_exit_f[l] = 0;
        P.active[l] = 0;
        P.org_x[l] = P.org_y[l] = P.org_z[l] = P.dir_x[l] = P.dir_y[l] = P.dir_z[l] = 0;
        P.view_x[l] = P.view_y[l] = P.view_z[l] = 0;
        if (l < count && start_lane(s, P, l, rays[l], n)) P.active[l] = 1;
    }
    if (s.embree) {
        bool want[W];
        for (int l = 0; l < W; ++l) {
            want[l] = P.active[l] != 0;
            P.t_query[l] = P.t_in[l];
        }
        embree_next(s, P, want, n);
    }
    for (int l = 0; l < W; ++l) n.rays += P.active[l] != 0;
    if (prof) n.skip_cycles += cycles() - t_start;
    alignas(64) float px[W], py[W], pz[W], v[W], r[W], g[W], b[W], a[W], shade_mask[W];
    const float step = float(s.step_mm);
    const float et = s.early_termination;
    for (;;) {
        int live = 0;
        for (int l = 0; l < W; ++l) live += P.active[l] != 0;
        if (live == 0) break;
        n.lane_steps += uint64_t(live);
        n.packet_steps += uint64_t(W);
        n.samples += uint64_t(live);
        if (prof) t_start = cycles();
        for (int i = 0; i < W; i += L::size) {
            const auto t = L::load(P.k + i) * L::set(step);
            L::store(px + i, L::load(P.org_x + i) + L::load(P.dir_x + i) * t);
            L::store(py + i, L::load(P.org_y + i) + L::load(P.dir_y + i) * t);
            L::store(pz + i, L::load(P.org_z + i) + L::load(P.dir_z + i) * t);
        }
        sample_march<L, T, W>(s, P, px, py, pz, v, n.slow_samples);
        if (s.mip) {
            for (int i = 0; i < W; i += L::size) {
                const auto act = L::load(P.active + i) != L::set(0.0f);
                L::store(P.vmax + i, L::sel(act, L::max(L::load(P.vmax + i), L::load(v + i)), L::load(P.vmax + i)));
            }
        } else {
            classify<L, W>(s, v, P.table, P.active, r, g, b, a);
            if (s.shade) {
                bool any = false;
                for (int l = 0; l < W; ++l) {
                    shade_mask[l] = (P.active[l] != 0 && a[l] > s.shade_alpha_threshold) ? 1.0f : 0.0f;
                    any = any || shade_mask[l] != 0;
                }
                if (prof) {
                    const uint64_t t1 = cycles();
                    n.sample_cycles += t1 - t_start;
                    t_start = t1;
                }
                if (any) shade<L, T, W>(s, P, px, py, pz, shade_mask, r, g, b, n.slow_samples);
                if (prof) {
                    const uint64_t t1 = cycles();
                    n.shade_cycles += t1 - t_start;
                    t_start = t1;
                }
            }
            for (int i = 0; i < W; i += L::size) {
                const auto act = L::load(P.active + i) != L::set(0.0f);
                const auto A = L::load(P.a + i);
                const auto w = L::sel(act, (L::set(1.0f) - A) * L::load(a + i), L::set(0.0f));
                L::store(P.r + i, L::load(P.r + i) + w * L::load(r + i));
                L::store(P.g + i, L::load(P.g + i) + w * L::load(g + i));
                L::store(P.b + i, L::load(P.b + i) + w * L::load(b + i));
                L::store(P.a + i, A + w);
            }
        }
        if (prof) {
            const uint64_t t1 = cycles();
            n.sample_cycles += t1 - t_start;
            t_start = t1;
        }
        // Advance, and find the lanes that finished (opacity) or left their block: a float
        // test with a margin picks candidates, the exact test is in double.
        alignas(64) float check[W];
        bool any_check = false;
        for (int i = 0; i < W; i += L::size) {
            const auto act = L::load(P.active + i) != L::set(0.0f);
            const auto k = L::load(P.k + i) + L::load(P.kstep + i);
            L::store(P.k + i, L::sel(act, k, L::load(P.k + i)));
            auto flag = k * L::set(step) >= L::load(P.t_exit_f + i);
            if (!s.mip) flag = flag | (L::load(P.a + i) >= L::set(et));
            flag = flag & act;
            L::store(check + i, L::sel(flag, L::set(1.0f), L::set(0.0f)));
            any_check = any_check || L::any(flag);
        }
        if (any_check) {
            bool want[W] = {};
            bool any_want = false;
            for (int l = 0; l < W; ++l) {
                if (check[l] == 0) continue;
                if (!s.mip && P.a[l] >= et) {
                    P.active[l] = 0;
                } else if (double(P.k[l]) * s.step_mm >= P.t_exit[l]) {
                    if (s.embree) {
                        // Ask from just past the block: Embree's float tnear must not find it again.
                        P.t_in[l] = P.t_exit[l];
                        P.t_query[l] = P.t_exit[l] * (1 + 1e-6) + 1e-6;
                        want[l] = P.t_query[l] < P.t_end[l];
                        if (!want[l]) P.active[l] = 0;
                        any_want = any_want || want[l];
                    } else if (!next_block(s, P, l, false, n)) {
                        P.active[l] = 0;
                    }
                }
            }
            if (any_want) embree_next(s, P, want, n);
        }
        if (prof) n.skip_cycles += cycles() - t_start;
    }
    if (s.mip) {
        // The TF at the largest value, uncorrected (table 5), as the reference does.
        alignas(64) float table[W], mask[W];
        for (int l = 0; l < W; ++l) {
            table[l] = 5;
            mask[l] = P.vmax[l] > -1.0e38f ? 1.0f : 0.0f;
        }
        classify<L, W>(s, P.vmax, table, mask, r, g, b, a);
        for (int l = 0; l < W; ++l) {
            if (mask[l] == 0) continue;
            const float al = fclamp(a[l], 0.0f, 1.0f);
            P.r[l] = r[l] * al;
            P.g[l] = g[l] * al;
            P.b[l] = b[l] * al;
            P.a[l] = al;
        }
    }
    for (int l = 0; l < count; ++l) {
        const float rest = 1.0f - P.a[l];
        rgba[4 * l + 0] = P.r[l] + s.background[0] * rest;
        rgba[4 * l + 1] = P.g[l] + s.background[1] * rest;
        rgba[4 * l + 2] = P.b[l] + s.background[2] * rest;
        rgba[4 * l + 3] = P.a[l];
    }
}

/// Traces `count` rays in packets of W.
template <class L, int W>
void trace(const KernelScene& s, const Ray* rays, int count, float* rgba, KernelCounters& n) {
    for (int i = 0; i < count; i += W) {
        const int m = imin(W, count - i);
        switch (s.stored_type) {
        case 0: trace_packet<L, uint8_t, W>(s, rays + i, m, rgba + 4 * i, n); break;
        case 1: trace_packet<L, int16_t, W>(s, rays + i, m, rgba + 4 * i, n); break;
        default: trace_packet<L, uint16_t, W>(s, rays + i, m, rgba + 4 * i, n); break;
        }
    }
}

}  // namespace fathom::detail::FATHOM_KERNEL_NS
