#pragma once
// Interblock interpolation for many lanes at once: interblock_value (ray_sampler_local.h)
// with the edge weights, the corner weights, each corner block's cell and the trilinear
// blends in SIMD, and only the sample loads per lane. Its operations are interblock_value's,
// in the same order, so a lane gets the same float whichever of the two blends it (bit for
// bit where the compiler contracts no multiply-add into an FMA, as in the baseline build the
// test checks; the AVX2/AVX-512 builds may differ in the last bits). Which path a lane takes
// depends on its own cell alone, so images do not depend on how rays share packets. Included
// by ray_kernel_local.h under the including file's FATHOM_KERNEL_NS (see there).
#include "ray_sampler_local.h"
#include "ray_scene_local.h"

#include <cstdint>
#include <cstring>

#ifndef FATHOM_KERNEL_NS
#error "define FATHOM_KERNEL_NS before including ray_interblock_local.h"
#endif

namespace fathom::detail::FATHOM_KERNEL_NS {

/// The lanes' dual cells (DualCell), struct of arrays, each lane's copied when its cell changes.
template <int W>
struct DualCellLanes {
    alignas(64) float cell[3][W];  ///< floor((p − 7.5)/16) of the cell lane l holds
    alignas(64) float full[W];     ///< 1 when that cell is wholly at 16 or not resident
    alignas(64) float uniform[W];  ///< 1 when that cell is uniform (DualCell::uniform)
    alignas(64) float m[3][4][W], k_lo[3][4][W], k_hi[3][4][W];  ///< edge lines (DualCell)
    alignas(64) float face[3][W];   ///< the face between the cell's blocks: 16(lo + 1) − 0.5
    alignas(64) float level[8][W];  ///< per corner block; 0 = not resident
    alignas(64) float mean[8][W];   ///< per corner block: what it stands for when not resident
    alignas(64) float inv_f[8][W], last[8][3][W], org[8][3][W];
    alignas(64) float uniform_last[3][W];  ///< uniform_last when the cell is uniform
    const void* samples[8][W];
    DualCellMemo* memo = nullptr;  ///< this thread's (trace_stream), or none
    DualCellLanes() {
        std::memset(static_cast<void*>(this), 0, sizeof *this);  // idle lanes compute on zeros
        for (int a = 0; a < 3; ++a)
            for (int l = 0; l < W; ++l) cell[a][l] = -1e30f;  // no cell
    }
};

/// Copies lane l's cell dc, whose floor((p − 7.5)/16) is cell[3].
template <int W>
void copy_cell(const DualCell& dc, const float cell[3], DualCellLanes<W>& C, int l) {
    for (int a = 0; a < 3; ++a) C.cell[a][l] = cell[a];
    C.full[l] = dc.full ? 1.0f : 0.0f;
    C.uniform[l] = dc.uniform ? 1.0f : 0.0f;
    if (dc.uniform) {  // what uniform_lanes reads, no more
        const KernelBlock& e = *dc.blk[0];
        C.level[0][l] = float(e.level);
        C.inv_f[0][l] = e.inv_f;
        for (int a = 0; a < 3; ++a) {
            C.uniform_last[a][l] = float(uniform_last(dc, a));
            C.org[0][a][l] = float(dc.lo[a] * 16);
        }
        for (int corner = 0; corner < 8; ++corner) C.samples[corner][l] = dc.blk[corner]->samples;
        return;
    }
    for (int a = 0; a < 3; ++a) {
        C.face[a][l] = float(dc.lo[a] + 1) * 16.0f - 0.5f;
        for (int pair = 0; pair < 4; ++pair) {
            C.m[a][pair][l] = dc.m[a][pair];
            C.k_lo[a][pair][l] = dc.k_lo[a][pair];
            C.k_hi[a][pair][l] = dc.k_hi[a][pair];
        }
    }
    for (int corner = 0; corner < 8; ++corner) {
        const KernelBlock& e = *dc.blk[corner];
        C.level[corner][l] = float(e.level);
        C.mean[corner][l] = e.mean_stored;
        C.inv_f[corner][l] = e.inv_f;
        C.samples[corner][l] = e.samples;
        for (int a = 0; a < 3; ++a) {
            C.last[corner][a][l] = float(e.last[a]);
            C.org[corner][a][l] = float((dc.lo[a] + ((corner >> a) & 1)) * 16);
        }
    }
}

/// uniform_value for the lanes of `bits` (whose cells in C are uniform) at positions p, in
/// value[l]: its operations in its order, the sample coordinates in SIMD and only the loads
/// per lane.
template <class L, class T, int W>
void uniform_lanes(const DualCellLanes<W>& C, const float (&p)[3][W], uint32_t bits, float* value) {
    using F = decltype(L::set(0.0f));
    const F zero = L::set(0.0f), one = L::set(1.0f);
    alignas(64) int32_t block[8][W], offset[8][W];  // per corner: which cell block, which sample
    Corners<T, W> cell{};                           // lanes outside `bits` blend zeros
    for (int i = 0; i < W; i += L::size) {
        const F n = L::load(&C.level[0][i]), inv_f = L::load(&C.inv_f[0][i]);
        const F origin = L::sel(n == one, L::set(7.5f), zero);
        // Per axis, the two sample indices within their blocks, and whether each lies in
        // the upper block (1) or the lower (0).
        F lo[3], hi[3], lo_up[3], hi_up[3];
        for (int a = 0; a < 3; ++a) {
            const F last = L::load(&C.uniform_last[a][i]);
            const F x = L::min(
                L::max((L::load(&p[a][i]) - L::load(&C.org[0][a][i]) - origin) * inv_f, zero),
                last);
            const F i0 = L::floor(x);
            const auto at_last = i0 >= last;
            const F j0 = L::sel(at_last, last, i0), j1 = L::sel(at_last, last, i0 + one);
            L::store(&cell.f[a][i], L::sel(at_last, zero, x - i0));
            lo_up[a] = L::sel(j0 >= n, one, zero);
            hi_up[a] = L::sel(j1 >= n, one, zero);
            lo[a] = j0 - lo_up[a] * n;
            hi[a] = j1 - hi_up[a] * n;
        }
        for (int corner = 0; corner < 8; ++corner) {
            F c[3], up[3];
            for (int a = 0; a < 3; ++a) {
                const bool upper = (corner >> a) & 1;
                c[a] = upper ? hi[a] : lo[a];
                up[a] = upper ? hi_up[a] : lo_up[a];
            }
            // Offsets below n³ ≤ 512 and block bits below 8: exact in float.
            L::store_int(&offset[corner][i], (c[2] * n + c[1]) * n + c[0]);
            L::store_int(&block[corner][i], up[0] + up[1] * L::set(2.0f) + up[2] * L::set(4.0f));
        }
    }
    for (uint32_t left = bits; left; left &= left - 1) {
        const int l = __builtin_ctz(left);
        for (int corner = 0; corner < 8; ++corner)
            cell.c[corner][l] =
                float(static_cast<const T*>(C.samples[block[corner][l]][l])[offset[corner][l]]);
    }
    alignas(64) float out[W];
    for (int i = 0; i < W; i += L::size) L::store(out + i, trilinear_at<L>(cell, i));
    for (uint32_t left = bits; left; left &= left - 1) {
        const int l = __builtin_ctz(left);
        value[l] = out[l];
    }
}

/// interblock_value for the lanes of `bits` at clamped positions p, in value[l] (stored
/// units; see put_lanes). `dual` holds each lane's DualCell and C its copy; cells wholly at
/// full resolution take interblock_value itself.
template <class L, class T, int W>
void interblock_lanes(const KernelScene& s, const DeferredLane* lanes, uint32_t bits,
                      DualCell* dual, DualCellLanes<W>& C, float* value) {
    using F = decltype(L::set(0.0f));
    alignas(64) float p[3][W], key[3][W], changed[W];
    for (int a = 0; a < 3; ++a)
        for (int i = 0; i < W; i += L::size) L::store(&p[a][i], L::set(0.0f));
    for (uint32_t left = bits; left; left &= left - 1) {
        const int l = __builtin_ctz(left);
        for (int a = 0; a < 3; ++a) p[a][l] = lanes[l].p[a];
    }
    // The lanes whose dual cell is not the one they hold a copy of (update_dual_cell's test).
    for (int i = 0; i < W; i += L::size) {
        auto moved = L::set(0.0f) != L::set(0.0f);
        for (int a = 0; a < 3; ++a) {
            const F c = L::floor((L::load(&p[a][i]) - L::set(7.5f)) * L::set(0.0625f));
            L::store(&key[a][i], c);
            moved = moved | (c != L::load(&C.cell[a][i]));
        }
        L::store(changed + i, L::sel(moved, L::set(1.0f), L::set(0.0f)));
    }
    uint32_t simd_bits = 0, uniform_bits = 0;
    for (uint32_t left = bits; left; left &= left - 1) {
        const int l = __builtin_ctz(left);
        const DeferredLane& d = lanes[l];
        if (changed[l] != 0) {
            update_dual_cell(s, d.p, dual[l], C.memo);
            const float c[3] = {key[0][l], key[1][l], key[2][l]};
            copy_cell(dual[l], c, C, l);
        }
        if (C.full[l] != 0) {
            value[l] = interblock_value<T>(s, d.p, d.home, &dual[l]);
            continue;
        }
        // By the copy, which is this position's cell: the lane's DualCell may since have
        // served another of its positions (fetch_lane, gradient samples).
        if (C.uniform[l] != 0)
            uniform_bits |= 1u << l;
        else
            simd_bits |= 1u << l;
    }
    if (uniform_bits) uniform_lanes<L, T, W>(C, p, uniform_bits, value);
    if (!simd_bits) return;

    const F zero = L::set(0.0f), one = L::set(1.0f);
    alignas(64) float edge[3][4][W], sum[W], wsum[W], on[W];
    for (int l = 0; l < W; ++l) on[l] = (simd_bits >> l) & 1 ? 1.0f : 0.0f;
    for (int i = 0; i < W; i += L::size) {
        for (int a = 0; a < 3; ++a) {
            const F x = L::load(&p[a][i]) - L::load(&C.face[a][i]);
            const auto below = x < zero;
            for (int pair = 0; pair < 4; ++pair) {
                const F e =
                    L::load(&C.m[a][pair][i]) +
                    x * L::sel(below, L::load(&C.k_lo[a][pair][i]), L::load(&C.k_hi[a][pair][i]));
                L::store(&edge[a][pair][i], L::min(L::max(e, zero), one));
            }
        }
        L::store(sum + i, zero);
        L::store(wsum + i, zero);
    }
    // Three passes, so that the loads of all corners are in flight together and each vector
    // reload of a corner's words comes long after the scalar stores that wrote them.
    alignas(64) float w[8][W], frac[8][3][W];
    alignas(64) int32_t rows[8][kCornerRows<T>][W];
    // Per corner: the lanes that load its cell, and the lanes that take its block's mean.
    uint32_t use_bits[8], mean_bits[8];
    for (int corner = 0; corner < 8; ++corner) {
        const int bx = corner & 1, by = (corner >> 1) & 1, bz = corner >> 2;
        const int pair[3] = {by | bz << 1, bz | bx << 1, bx | by << 1};
        const int bit[3] = {bx, by, bz};
        alignas(64) int32_t base[W], dx[W], dy[W], dz[W];
        use_bits[corner] = mean_bits[corner] = 0;
        for (int i = 0; i < W; i += L::size) {
            F wc = one;
            for (int a = 0; a < 3; ++a) {
                const F e = L::load(&edge[a][pair[a]][i]);
                wc = a == 0 ? (bit[a] ? e : one - e) : wc * (bit[a] ? e : one - e);
            }
            const F n = L::load(&C.level[corner][i]);
            const auto weighed = (wc > zero) & (L::load(on + i) != zero);
            L::store(&w[corner][i], L::sel(weighed, wc, zero));
            // A block that is not resident stands for its mean: no cell to load.
            mean_bits[corner] |= L::bits(weighed & (n == zero)) << i;
            const auto use = weighed & (n > zero);
            // A corner that no lane of the batch weighs (most samples blend across one face,
            // so two of the eight corners) needs no cell.
            if (!L::any(use)) continue;
            // The corner block's own clamped trilinear cell (block_corners).
            F c0[3], next[3];
            const F inv_f = L::load(&C.inv_f[corner][i]);
            for (int a = 0; a < 3; ++a) {
                const F last = L::load(&C.last[corner][a][i]);
                const F x = L::min(
                    L::max((L::load(&p[a][i]) - L::load(&C.org[corner][a][i])) * inv_f, zero),
                    last);
                const F i0 = L::floor(x);
                const auto at_last = i0 >= last;
                c0[a] = L::sel(at_last, last, i0);
                L::store(&frac[corner][a][i], L::sel(at_last, zero, x - i0));
                next[a] = L::sel(at_last, zero, one);
            }
            // Offsets below n³ ≤ 4096: exact in float.
            L::store_int(base + i, (c0[2] * n + c0[1]) * n + c0[0]);
            L::store_int(dx + i, next[0]);
            L::store_int(dy + i, next[1] * n);
            L::store_int(dz + i, next[2] * n * n);
            use_bits[corner] |= L::bits(use) << i;
        }
        if (use_bits[corner])
            load_corner_rows<L, T, W>(C.samples[corner], base, dx, dy, dz, use_bits[corner],
                                      rows[corner]);
    }
    Corners<T, W> cell;
    for (int corner = 0; corner < 8; ++corner) {
        if (!(use_bits[corner] | mean_bits[corner])) continue;
        const bool loads = use_bits[corner] != 0;
        if (loads) {
            unpack_corner_rows<L, T, W>(rows[corner], cell);
            for (int a = 0; a < 3; ++a)
                for (int i = 0; i < W; i += L::size)
                    L::store(&cell.f[a][i], L::load(&frac[corner][a][i]));
        }
        const bool means = mean_bits[corner] != 0;
        for (int i = 0; i < W; i += L::size) {
            const F t = loads ? trilinear_at<L>(cell, i) : zero;
            const F v =
                means ? L::sel(L::load(&C.level[corner][i]) == zero, L::load(&C.mean[corner][i]), t)
                      : t;
            const F wc = L::load(&w[corner][i]);
            const auto use = wc > zero;
            L::store(sum + i, L::load(sum + i) + L::sel(use, wc * v, zero));
            L::store(wsum + i, L::load(wsum + i) + wc);
        }
    }
    for (uint32_t left = simd_bits; left; left &= left - 1) {
        const int l = __builtin_ctz(left);
        const DeferredLane& d = lanes[l];
        value[l] = wsum[l] > 0 ? sum[l] / wsum[l]
                               : block_value<T>(block_at(s, d.home[0], d.home[1], d.home[2]),
                                                d.p[0] - float(d.home[0] * 16),
                                                d.p[1] - float(d.home[1] * 16),
                                                d.p[2] - float(d.home[2] * 16));
    }
}

/// Physical values at W index-space positions for the masked lanes (others get 0), each lane
/// finding its block from its position (used by tests).
template <class L, class T, int W>
void sample_packet(const KernelScene& s, const float* px, const float* py, const float* pz,
                   const float* mask, float* out, uint64_t& slow) {
    Corners<T, W> k;
    DeferredLane deferred[W];
    DualCell dual[W];
    DualCellLanes<W> cells;
    uint32_t ib_bits = 0;
    for (int l = 0; l < W; ++l) {
        dual[l].invalidate();
        if (mask[l] == 0)
            clear_lane(k, l);
        else if (!fetch_lane<T, W>(s, px[l], py[l], pz[l], k, l, slow, nullptr, &deferred[l]))
            ib_bits |= 1u << l;
    }
    alignas(64) float value[W];
    if (ib_bits) interblock_lanes<L, T, W>(s, deferred, ib_bits, dual, cells, value);
    blend_corners<L, T, W>(s, k, out);
    put_lanes(s, ib_bits, value, out);
}

}  // namespace fathom::detail::FATHOM_KERNEL_NS
