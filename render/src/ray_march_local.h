#pragma once
// One step of the packet's samples, through the general path: the march's values (the fast
// range, bricks and the face and interblock paths), the TF lookup and the shading. Part of
// the per-ISA kernel, included by ray_brick_run_local.h and ray_kernel_local.h under the
// including file's FATHOM_KERNEL_NS (see ray_kernel_local.h).
#include "ray_interblock_local.h"
#include "ray_sampler_local.h"
#include "ray_scene_local.h"
#include "ray_traverse_local.h"

#include <cstdint>
#include <type_traits>

#ifndef FATHOM_KERNEL_NS
#error "define FATHOM_KERNEL_NS before including ray_march_local.h"
#endif

namespace fathom::detail::FATHOM_KERNEL_NS {

// ---------------------------------------------------------------------------------------
// Sampling, classification, shading and compositing.

/// The values near a face of their block of lanes `bits`, whose blocks are
/// full_neighbourhood: trilinear over the voxel grid, the corners read from the block and its
/// neighbours by index offset (what full_resolution_value computes from the position alone),
/// in value[l] (stored units; see put_lanes). Each corner's block and voxel offsets are
/// computed in SIMD; only its loads and the blend are per lane. When a corner's block is not
/// resident, its mean stands for the voxel (every mode). Returns the lanes it wrote: not those
/// whose cell is not next to their block (gradient positions far outside it).
template <class L, class T, int W>
uint32_t face_lanes(const KernelScene& s, const RayPacket<W>& P, uint32_t bits,
                    const float* const pos[3], float* value) {
    alignas(64) int32_t block_off[8][W], voxel_off[8][W];
    alignas(64) float frac[3][W];
    const float block_stride[3] = {1.0f, float(s.blocks_dim[0]),
                                   float(s.blocks_dim[0]) * float(s.blocks_dim[1])};
    const float voxel_stride[3] = {1.0f, 16.0f, 256.0f};
    const auto zero = L::set(0.0f), one = L::set(1.0f), fifteen = L::set(15.0f);
    uint32_t near_bits = 0;
    for (int i = 0; i < W; i += L::size) {
        if (L::size == 1 && !((bits >> i) & 1)) continue;  // one lane per batch: only those asked
        decltype(L::set(0.0f)) b[2][3], v[2][3];
        auto near = zero == zero;
        for (int a = 0; a < 3; ++a) {
            const auto top = L::set(float(s.dims[a] - 1));
            const auto x = L::min(L::max(L::load(pos[a] + i), zero), top);
            const auto i0 = L::floor(x), i1 = L::min(i0 + one, top);
            const auto org = L::load(&P.blk_org[a][i]);
            const auto l0 = i0 - org, l1 = i1 - org;
            near = near & (l0 >= L::set(-1.0f)) & (l1 <= L::set(16.0f));
            L::store(&frac[a][i], x - i0);
            // Below the block: the lower neighbour's last voxel; above: the upper's first.
            b[0][a] = L::sel(l0 < zero, L::set(-block_stride[a]), zero);
            b[1][a] = L::sel(l1 > fifteen, L::set(block_stride[a]), zero);
            v[0][a] = L::sel(l0 < zero, fifteen, l0) * L::set(voxel_stride[a]);
            v[1][a] = L::sel(l1 > fifteen, zero, l1) * L::set(voxel_stride[a]);
        }
        near_bits |= L::bits(near) << i;
        for (int corner = 0; corner < 8; ++corner) {
            const int hx = corner & 1, hy = (corner >> 1) & 1, hz = corner >> 2;
            L::store_int(&block_off[corner][i], b[hx][0] + b[hy][1] + b[hz][2]);
            L::store_int(&voxel_off[corner][i], v[hx][0] + v[hy][1] + v[hz][2]);
        }
    }
    const uint32_t done = bits & near_bits;
    const ptrdiff_t sy = s.blocks_dim[0], sz = sy * ptrdiff_t(s.blocks_dim[1]);
    for (uint32_t left = done; left; left &= left - 1) {
        const int l = __builtin_ctz(left);
        const KernelBlock* home = s.blocks + (P.cell[l][2] * sz + P.cell[l][1] * sy + P.cell[l][0]);
        float c[8];
        for (int corner = 0; corner < 8; ++corner) {
            const KernelBlock& e = home[block_off[corner][l]];
            if (e.level == 0) {
                c[corner] = e.mean_stored;
            } else {
                c[corner] = float(static_cast<const T*>(e.samples)[voxel_off[corner][l]]);
            }
        }
        const float f[3] = {frac[0][l], frac[1][l], frac[2][l]};
        value[l] = trilinear(c, f);
    }
    return done;
}

/// flag[l] = 1 where bit l of `bits` is set, else 0, for the first `count` lanes.
template <int W>
inline void lane_flags(uint32_t bits, int count, float* flag) {
    for (int l = 0; l < count; ++l) flag[l] = (bits >> l) & 1 ? 1.0f : 0.0f;
}

/// Lanes marching through a level-16 brick of 16-bit samples (load_brick_corners's lanes).
template <class L, int W>
uint32_t brick16_lanes(const KernelScene& s, const RayPacket<W>& P) {
    const auto row16 = L::set(float(brick_row(16, s.brick_apron)));
    uint32_t bits = 0;
    for (int i = 0; i < W; i += L::size)
        bits |= L::bits((L::load(P.blk_in_brick + i) != L::set(0.0f)) &
                        (L::load(P.blk_row + i) == row16))
                << i;
    return bits;
}

/// Bit l set where lane l's flag is non-zero (one compare and mask move per batch).
template <class L, int W>
inline uint32_t lane_bits(const float* flag) {
    uint32_t bits = 0;
    for (int i = 0; i < W; i += L::size) bits |= L::bits(L::load(flag + i) != L::set(0.0f)) << i;
    return bits;
}

/// The range [lo, hi] of gradient positions (shade's, one voxel from a sample in the block's
/// box) on one axis, from the fast range (lo, hi on entry), widened in the lanes of `reach`
/// (blk_in_brick 2): a level-16 brick with a two-sample apron whose neighbours are all at
/// level 16 or not resident (full_neighbourhood, in a shaded frame), every mode is trilinear
/// over the voxel grid within 1.5 voxels of the block (face_lanes' function), which the apron
/// holds on each open side (first < 0, last > 15.5); on the volume's own faces the brick clamps
/// to its last sample, as face_lanes clamps to the volume.
template <class L, class F, class M>
void gradient_range(M reach, F first, F last, F& lo, F& hi) {
    lo = L::sel(reach, L::sel(first < L::set(0.0f), L::set(-1.5f), L::set(-1e30f)), lo);
    hi = L::sel(reach, L::sel(last > L::set(15.5f), L::set(16.5f), L::set(1e30f)), hi);
}

/// The lanes of `on` in batch i whose positions x (index space) lie in their bricks' bands
/// (cache_block), P.band_bits among them: the fast path's second box.
template <class L, int W, class F, class M>
uint32_t band_lanes(const RayPacket<W>& P, int i, const F (&x)[3], M on) {
    for (int a = 0; a < 3; ++a) {
        const F local = x[a] - L::load(&P.blk_org[a][i]);
        on = on & (local >= L::load(&P.blk_band_lo[a][i])) &
             (local <= L::load(&P.blk_band_hi[a][i]));
    }
    return (L::bits(on) << i) & P.band_bits;
}

/// Physical values at the lanes' sample positions, from the block each lane is marching
/// through: local coordinates, the fast-range test, the trilinear fractions and the corners'
/// sample offsets in SIMD, then only the loads per fast lane (four 32-bit pairs for 16-bit
/// samples), then the SIMD conversion and blend. When every fast lane marches through a
/// level-16 brick (the common case at full resolution), the pairs are four gathers from the
/// thread's bricks instead (load_brick_corners); elsewhere the loads are per lane, as gathers
/// relative to a slab base measured no faster than those on the project's machine
/// (BENCHMARKS.md).
/// Lanes outside their block, or outside its fast range (near a face that blends), take the
/// position-based path. Positions need not be the march's own: gradients use it too (kMarched
/// false: a block that is not resident then blends toward its neighbours near its faces).
template <class L, class T, int W, bool kMarched = false>
void sample_march(const KernelScene& s, RayPacket<W>& P, const float* px, const float* py,
                  const float* pz, const float* mask, float* out, uint64_t& slow) {
    alignas(64) int32_t base[W], dx[W], dy[W], dz[W], at[W];
    Corners<T, W> k;
    const float* pos[3] = {px, py, pz};
    const auto zero = L::set(0.0f), one = L::set(1.0f);
    const int32_t row16 = brick_row(16, s.brick_apron);
    uint32_t mask_bits = 0, fast_bits = 0, inbox_bits = 0, brick16_bits = 0;
    // Lanes whose bricks serve a band beside a closed side too (cache_block): a second box.
    const bool bands = P.band_bits != 0;
    for (int i = 0; i < W; i += L::size) {
        auto ok = L::load(mask + i) != zero;
        mask_bits |= L::bits(ok) << i;
        // In the lane's block and the volume: where fetch_lane would find that block again.
        auto in = ok;
        // Samples per row: the block's n, or a brick's.
        const auto n = L::load(P.blk_row + i);
        const auto brick = L::load(P.blk_in_brick + i), in_brick = brick != zero;
        // Gradient positions reaching beyond the box (gradient_range); coarse frames have none.
        const auto reach = brick == L::set(2.0f);
        const bool any_reach = !kMarched && L::any(reach);
        brick16_bits |= L::bits(in_brick & (n == L::set(float(row16)))) << i;
        decltype(L::set(0.0f)) c0[3], next[3];
        for (int a = 0; a < 3; ++a) {
            const auto x = L::load(pos[a] + i);
            const auto local = x - L::load(&P.blk_org[a][i]);
            const auto box = (local >= L::set(-0.5f)) & (local < L::set(15.5f));
            in = in & box & (x >= zero) & (x <= L::set(float(s.dims[a] - 1)));
            const auto last = L::load(&P.blk_last[a][i]), first = L::load(&P.blk_first[a][i]);
            // The march's own positions lie in their block's box and its fast range; gradient
            // positions may reach beyond the box (gradient_range).
            auto lo = L::load(&P.blk_lo[a][i]), hi = L::load(&P.blk_hi[a][i]);
            if constexpr (kMarched)
                ok = ok & box;
            else if (any_reach)
                gradient_range<L>(reach, first, last, lo, hi);
            ok = ok & (local >= lo) & (local <= hi);
            const auto c = L::min(L::max(local * L::load(P.blk_inv_f + i), first), last);
            c0[a] = L::floor(c);
            L::store(&k.f[a][i], c - c0[a]);
            next[a] = L::sel(c0[a] < last, one, zero);
        }
        // Offsets within ±20³: exact in float. In a brick a cell on the last sample of an axis
        // reads the next sample too: its fraction there is 0, and the cache is padded.
        const auto cell = (c0[2] * n + c0[1]) * n + c0[0];
        L::store_int(base + i, cell);
        L::store_int(at + i, cell + L::load(P.blk_at + i));
        L::store_int(dx + i, L::sel(in_brick, one, next[0]));
        L::store_int(dy + i, L::sel(in_brick, one, next[1]) * n);
        L::store_int(dz + i, L::sel(in_brick, one, next[2]) * n * n);
        fast_bits |= L::bits(ok) << i;
        inbox_bits |= L::bits(in) << i;
    }
    if (bands && (mask_bits & ~fast_bits)) {
        // Lanes outside the fast range may be in their bricks' bands: the same cells.
        for (int i = 0; i < W; i += L::size) {
            const decltype(zero) x[3] = {L::load(px + i), L::load(py + i), L::load(pz + i)};
            fast_bits |= band_lanes<L, W>(P, i, x, L::load(mask + i) != zero);
        }
    }
    const uint32_t slow_bits = mask_bits & ~fast_bits;
    if (sizeof(T) == 2 && fast_bits != 0 && (fast_bits & ~brick16_bits) == 0)
        load_brick_corners<L, T, W>(P.bricks->data, at, row16, fast_bits, k);  // the common case
    else
        load_corners<L, T, W>(P.blk_samples, base, dx, dy, dz, fast_bits, k);
    uint32_t full_bits = 0;
    for (uint32_t bits = slow_bits; bits; bits &= bits - 1) {
        const int l = __builtin_ctz(bits);
        full_bits |= uint32_t(P.blk_full[l]) << l;
    }
    alignas(64) float value[W];
    const uint32_t face_bits = full_bits ? face_lanes<L, T, W>(s, P, full_bits, pos, value) : 0;
    slow += uint64_t(__builtin_popcount(face_bits));
    DeferredLane deferred[W];
    uint32_t ib_bits = 0;
    for (uint32_t bits = slow_bits & ~face_bits; bits; bits &= bits - 1) {
        const int l = __builtin_ctz(bits);
        if (s.interp != 0 && ((inbox_bits >> l) & 1) && !P.blk_full[l] && P.blk_n[l] != 0) {
            // What fetch_lane would decide, known here: the position is in the volume and in
            // the lane's own resident block, outside its fast range, and that block is not
            // full_neighbourhood, so the lane blends with interblock_value. (Routing these
            // lanes through fetch_lane, even with their block passed in, made skin and bodybag
            // frames 8-15 % slower: its per-lane range test and call.)
            for (int a = 0; a < 3; ++a) {
                deferred[l].p[a] = pos[a][l];
                deferred[l].home[a] = P.cell[l][a];
            }
            ++slow;
            ib_bits |= 1u << l;
        } else if (!fetch_lane<T, W>(s, px[l], py[l], pz[l], k, l, slow, &P.dual[l], &deferred[l],
                                     kMarched)) {
            ib_bits |= 1u << l;
        }
    }
    if (ib_bits) interblock_lanes<L, T, W>(s, deferred, ib_bits, P.dual, P.cells, value);
    blend_corners<L, T, W>(s, k, out);
    put_lanes(s, face_bits | ib_bits, value, out);
}

/// TF colour and α (per the lane's step) at physical values v: linear between table entries,
/// each lane's record of two entries loaded whole and the batch transposed in registers
/// (load_records). Masked-off lanes read entry 0 and get 0. (Gathers for the entries were
/// tried and measured slower than these loads on the project's machine.)
template <class L, int W>
void classify(const KernelScene& s, const float* v, const float* table, const float* mask, float* r,
              float* g, float* b, float* a) {
    alignas(64) float fr[W];
    alignas(64) int32_t entry[W];
    const TfLanes<L> tf(s.tf);
    const auto zero = L::set(0.0f);
    for (int i = 0; i < W; i += L::size) {
        decltype(L::set(0.0f)) fraction, record;
        tf.position(L::load(v + i), L::load(table + i), L::load(mask + i) != zero, fraction,
                    record);
        L::store(fr + i, fraction);
        L::store_int(entry + i, record);
    }
    float* out[4] = {r, g, b, a};
    for (int i = 0; i < W; i += L::size) {
        decltype(L::set(0.0f)) rgba[4];
        tf.colour(entry + i, L::load(fr + i), L::load(mask + i) != zero, rgba);
        for (int c = 0; c < 4; ++c) L::store(out[c] + i, rgba[c]);
    }
}

/// Samples of α at or below KernelScene::shade_alpha_threshold are left unshaded (lit as if
/// they faced the light) only while the weight (1 − A)·α such samples add to the pixel stays
/// within this; then the lane shades every sample. So faint samples cannot add up: a TF with a
/// faint floor left thousands of them unshaded along each ray (dE_RMS 1.2-1.8 against the
/// reference).
constexpr float kUnshadedWeight = 1.0f / 1024;

/// x^shininess for x in [0, 1]: by squarings when the power is a whole number (a few
/// multiplications instead of pow's logarithm and exponential; within float rounding of pow).
template <class L, class F>
F specular_power(const KernelScene& s, F x) {
    int n = s.shininess_whole;
    if (n == 0) return L::pow(x, L::set(s.shininess));
    F result = L::set(1.0f);
    for (F base = x;; base = base * base) {
        if (n & 1) result = result * base;
        n >>= 1;
        if (n == 0) return result;
    }
}

/// Blinn–Phong with a headlight (L = V = −ray, H = L) of the colours r, g, b, from gradients
/// g (in stored-sample physical units per voxel, see shade) in the lanes where `on` holds;
/// others keep their colour.
template <class L, class F, class M>
void light(const KernelScene& s, const F g[3], M on, const F view[3], F& r, F& gr, F& b) {
    const double* G = s.grad_to_patient;
    const float g00 = float(G[0]), g01 = float(G[1]), g02 = float(G[2]), g10 = float(G[3]),
                g11 = float(G[4]), g12 = float(G[5]), g20 = float(G[6]), g21 = float(G[7]),
                g22 = float(G[8]);
    const auto gx = g[0], gy = g[1], gz = g[2];
    // The samples are physical; grad_to_patient holds 1/spacing and the direction cosines.
    const auto nx = gx * L::set(g00) + gy * L::set(g01) + gz * L::set(g02);
    const auto ny = gx * L::set(g10) + gy * L::set(g11) + gz * L::set(g12);
    const auto nz = gx * L::set(g20) + gy * L::set(g21) + gz * L::set(g22);
    const auto len = L::sqrt(nx * nx + ny * ny + nz * nz);
    // GradientFade (reference_renderer.h): lit as flat below rounding's gradients.
    const auto fade = L::min(
        L::max((L::sqrt(gx * gx + gy * gy + gz * gz) - L::set(s.fade_lo)) * L::set(s.fade_scale),
               L::set(0.0f)),
        L::set(1.0f));
    const auto w = L::sel(on, fade, L::set(0.0f));
    const auto inv = L::set(1.0f) / L::max(len, L::set(1e-30f));
    const auto ndl = L::abs((nx * view[0] + ny * view[1] + nz * view[2]) * inv);
    const auto diffuse = L::set(1.0f) + w * (ndl - L::set(1.0f));
    const auto spec = w * specular_power<L>(s, ndl);
    const auto k = L::set(s.ambient) + L::set(s.diffuse) * diffuse;
    const auto add = L::set(s.specular) * spec;
    r = r * k + add;
    gr = gr * k + add;
    b = b * k + add;
}

/// The positions one voxel from p along `axis`, above (side 0) or below (side 1): where the
/// central differences sample.
template <int W>
void gradient_positions(const float* const pos[3], int axis, int side, float (*q)[W]) {
    for (int l = 0; l < W; ++l)
        for (int c = 0; c < 3; ++c)
            q[c][l] = pos[c][l] + (c == axis ? (side ? -1.0f : 1.0f) : 0.0f);
}

/// The index in the thread's bricks of the cell at c0 of a brick whose sample (0, 0, 0) is at
/// `base`, rows `row` samples apart (exact in float).
template <class F>
F brick_at(const F c0[3], F row, F base) {
    return (c0[2] * row + c0[1]) * row + c0[0] + base;
}

/// The ranges of gradient positions (gradient_range) of the first `batches` batches of lanes,
/// from their fast ranges lo, hi, their first and last samples and blk_in_brick (`brick`).
template <class L, int W>
void gradient_ranges(const float (*lo)[W], const float (*hi)[W], const float (*first)[W],
                     const float (*last)[W], const float* brick, int batches, float (*glo)[W],
                     float (*ghi)[W]) {
    for (int i = 0; i < batches * L::size; i += L::size)
        for (int a = 0; a < 3; ++a) {
            auto range_lo = L::load(&lo[a][i]), range_hi = L::load(&hi[a][i]);
            gradient_range<L>(L::load(brick + i) == L::set(2.0f), L::load(&first[a][i]),
                              L::load(&last[a][i]), range_lo, range_hi);
            L::store(&glo[a][i], range_lo);
            L::store(&ghi[a][i], range_hi);
        }
}

/// The fields of the lanes whose gradients brick_gradients reads, as the step lays them out:
/// the packet's own arrays, or copies of a brick run's shading lanes packed at the front
/// (shade_run_step). lo and hi are the ranges of gradient positions (gradient_ranges).
template <int W>
struct GradientLanes {
    const float (*org)[W], (*lo)[W], (*hi)[W], (*first)[W], (*last)[W];
    const float* pos[3];
    const float *row, *at;
};

/// shade's central differences for the lanes of `on` (which must march through level-16
/// bricks of 16-bit samples with a two-sample apron, a shaded frame's) whose six positions
/// p ± e_a all lie in their range of gradient positions and need no clamp there: read from
/// the brick at once, as the blend at p's own cell of its corners' differences (the samples
/// one voxel beyond and before each corner). That is the difference of the blends at p ± e_a,
/// whose cells are p's shifted by one sample with the same fractions, up to float rounding
/// (the differences of integer samples are exact): sixteen x-pair gathers and three blends a
/// lane instead of six cells' 24 and six blends. Writes grad (physical units per voxel, as
/// shade) for those lanes of the first `batches` batches and returns their bits.
template <class L, class T, int W>
uint32_t brick_gradients(const KernelScene& s, const void* arena, const GradientLanes<W>& g,
                         const float* on, int batches, float (*grad)[W]) {
    using F = decltype(L::set(0.0f));
    constexpr int32_t R = kBrickRow<2>, S = kBrickSlab<2>;
    constexpr int32_t row_off[4] = {0, R, S, S + R};
    constexpr bool sg = std::is_signed_v<T>;
    const auto zero = L::set(0.0f), one = L::set(1.0f), scale = L::set(0.5f * s.slope);
    uint32_t done = 0;
    for (int b = 0; b < batches; ++b) {
        const int i = b * L::size;
        auto ok = L::load(on + i) != zero;
        F c0[3], f[3];
        for (int a = 0; a < 3; ++a) {
            const auto local = L::load(g.pos[a] + i) - L::load(&g.org[a][i]);
            const auto lower = L::max(L::load(&g.lo[a][i]), L::load(&g.first[a][i]));
            const auto upper = L::min(L::load(&g.hi[a][i]), L::load(&g.last[a][i]));
            ok = ok & (local - one >= lower) & (local + one <= upper);
            c0[a] = L::floor(local);
            f[a] = local - c0[a];
        }
        const uint32_t bits = L::bits(ok);
        if (bits == 0) continue;
        done |= bits << i;
        const F at = brick_at(c0, L::load(g.row + i), L::load(g.at + i));
        // x[r][j]: sample x − 1 + j of the cell's row r (r = y + 2 z corner bits); ym/yp the
        // rows before and after the cell in y ([z][x]), zm/zp the slabs before and after in z
        // ([y][x]). Every read lies in the brick: the ranges keep c0 in [−1, 15].
        F x[4][4], ym[2][2], yp[2][2], zm[2][2], zp[2][2];
        for (int r = 0; r < 4; ++r) {
            L::gather_pair(arena, at, row_off[r] - 1, ok, sg, x[r][0], x[r][1]);
            L::gather_pair(arena, at, row_off[r] + 1, ok, sg, x[r][2], x[r][3]);
        }
        for (int h = 0; h < 2; ++h) {
            L::gather_pair(arena, at, h * S - R, ok, sg, ym[h][0], ym[h][1]);
            L::gather_pair(arena, at, h * S + 2 * R, ok, sg, yp[h][0], yp[h][1]);
            L::gather_pair(arena, at, h * R - S, ok, sg, zm[h][0], zm[h][1]);
            L::gather_pair(arena, at, h * R + 2 * S, ok, sg, zp[h][0], zp[h][1]);
        }
        F d[3][8];
        for (int c = 0; c < 8; ++c) {
            const int hx = c & 1, hy = (c >> 1) & 1, hz = c >> 2, r = c >> 1;
            d[0][c] = x[r][2 + hx] - x[r][hx];
            d[1][c] = hy ? yp[hz][hx] - x[r - 1][1 + hx] : x[r + 1][1 + hx] - ym[hz][hx];
            d[2][c] = hz ? zp[hy][hx] - x[r - 2][1 + hx] : x[r + 2][1 + hx] - zm[hy][hx];
        }
        for (int a = 0; a < 3; ++a) L::store(&grad[a][i], trilinear_lanes<L>(d[a], f) * scale);
    }
    return done;
}

/// Lights the colours r, g, b of the first `batches` batches of lanes from their gradients,
/// in the lanes where `mask` is set (light).
template <class L, int W>
void light_lanes(const KernelScene& s, const float (*grad)[W], const float* const view[3],
                 const float* mask, int batches, float* r, float* g, float* b) {
    for (int i = 0; i < batches * L::size; i += L::size) {
        const decltype(L::set(
            0.0f)) gv[3] = {L::load(&grad[0][i]), L::load(&grad[1][i]), L::load(&grad[2][i])},
                   v[3] = {L::load(view[0] + i), L::load(view[1] + i), L::load(view[2] + i)};
        auto R = L::load(r + i), G = L::load(g + i), B = L::load(b + i);
        light<L>(s, gv, L::load(mask + i) != L::set(0.0f), v, R, G, B);
        L::store(r + i, R);
        L::store(g + i, G);
        L::store(b + i, B);
    }
}

/// Blinn–Phong with a headlight (light), from central-difference gradients one voxel apart
/// through the same sampler, for the lanes with α above the threshold: read from their bricks
/// at once where they can be (brick_gradients), else through sample_march.
template <class L, class T, int W>
void shade(const KernelScene& s, RayPacket<W>& P, const float* px, const float* py, const float* pz,
           const float* mask, float* r, float* g, float* b, uint64_t& slow) {
    alignas(64) float q[3][W], vp[W], vm[W], grad[3][W] = {};
    const float* pos[3] = {px, py, pz};
    uint32_t done = 0;
    if constexpr (sizeof(T) == 2) {
        // (brick_gradients reads a shaded frame's two-sample-apron bricks.)
        if (P.bricks && s.brick_apron == 2) {
            alignas(64) float on[W], glo[3][W], ghi[3][W];
            const uint32_t on_bits = lane_bits<L, W>(mask) & brick16_lanes<L, W>(s, P);
            if (on_bits != 0) {
                lane_flags<W>(on_bits, W, on);
                gradient_ranges<L, W>(P.blk_lo, P.blk_hi, P.blk_first, P.blk_last, P.blk_in_brick,
                                      W / L::size, glo, ghi);
                const GradientLanes<W> lanes{P.blk_org,  glo,          ghi,       P.blk_first,
                                             P.blk_last, {px, py, pz}, P.blk_row, P.blk_at};
                done = brick_gradients<L, T, W>(s, P.bricks->data, lanes, on, W / L::size, grad);
            }
        }
    }
    // The others through sample_march: every shading lane when no brick served one (frames of
    // coarse blocks), without a mask of their own.
    alignas(64) float rest_mask[W];
    const float* rest = mask;
    if (done != 0) {
        const uint32_t rest_bits = lane_bits<L, W>(mask) & ~done;
        lane_flags<W>(rest_bits, W, rest_mask);
        rest = rest_bits != 0 ? rest_mask : nullptr;
    }
    if (rest != nullptr) {
        for (int axis = 0; axis < 3; ++axis) {
            for (int side = 0; side < 2; ++side) {
                gradient_positions<W>(pos, axis, side, q);
                sample_march<L, T, W>(s, P, q[0], q[1], q[2], rest, side ? vm : vp, slow);
            }
            // (Lanes brick_gradients served keep their gradient.)
            for (int i = 0; i < W; i += L::size)
                L::store(&grad[axis][i], L::sel(L::load(rest + i) != L::set(0.0f),
                                                (L::load(vp + i) - L::load(vm + i)) * L::set(0.5f),
                                                L::load(&grad[axis][i])));
        }
    }
    const float* const view[3] = {P.view_x, P.view_y, P.view_z};
    light_lanes<L, W>(s, grad, view, mask, W / L::size, r, g, b);
}

}  // namespace fathom::detail::FATHOM_KERNEL_NS
