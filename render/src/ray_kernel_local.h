#pragma once
// The packet ray-casting kernel, written once and compiled per ISA (STYLE.md items 4–5).
//
// Each including translation unit defines FATHOM_KERNEL_NS (scalar, sse42, avx2, avx512) and,
// for the SIMD builds, FATHOM_KERNEL_ARCH (the xsimd architecture of its widest batch).
// Everything here lives in that namespace, so inline code compiled under one ISA's flags is
// never merged by the linker with another's. The kernel calls only builtins, its own
// functions, xsimd (templated on the architecture) and out-of-line fathom functions.
#include "ray_brick_run_local.h"
#include "ray_interblock_local.h"
#include "ray_sampler_local.h"
#include "ray_scene_local.h"
#include "ray_traverse_local.h"

#include <cstdint>
#include <cstring>
#include <type_traits>

#ifndef FATHOM_KERNEL_NS
#error "define FATHOM_KERNEL_NS before including ray_kernel_local.h"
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

/// Bit l set where lane l's flag is non-zero (one compare and mask move per batch).
template <class L, int W>
inline uint32_t lane_bits(const float* flag) {
    uint32_t bits = 0;
    for (int i = 0; i < W; i += L::size) bits |= L::bits(L::load(flag + i) != L::set(0.0f)) << i;
    return bits;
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
/// position-based path. Positions need not be the march's own: gradients use it too (`marched`
/// false: a block that is not resident then blends toward its neighbours near its faces).
template <class L, class T, int W>
void sample_march(const KernelScene& s, RayPacket<W>& P, const float* px, const float* py,
                  const float* pz, const float* mask, float* out, uint64_t& slow,
                  bool marched = false) {
    alignas(64) int32_t base[W], dx[W], dy[W], dz[W], at[W];
    Corners<T, W> k;
    const float* pos[3] = {px, py, pz};
    const auto zero = L::set(0.0f), one = L::set(1.0f);
    uint32_t mask_bits = 0, fast_bits = 0, inbox_bits = 0, brick16_bits = 0;
    for (int i = 0; i < W; i += L::size) {
        auto ok = L::load(mask + i) != zero;
        mask_bits |= L::bits(ok) << i;
        // In the lane's block and the volume: where fetch_lane would find that block again.
        auto in = ok;
        // Samples per row: the block's n, or a brick's.
        const auto n = L::load(P.blk_row + i);
        const auto in_brick = L::load(P.blk_in_brick + i) != zero;
        brick16_bits |= L::bits(in_brick & (n == L::set(float(kBrickRow)))) << i;
        decltype(L::set(0.0f)) c0[3], next[3];
        for (int a = 0; a < 3; ++a) {
            const auto x = L::load(pos[a] + i);
            const auto local = x - L::load(&P.blk_org[a][i]);
            const auto box = (local >= L::set(-0.5f)) & (local < L::set(15.5f));
            in = in & box & (x >= zero) & (x <= L::set(float(s.dims[a] - 1)));
            ok = ok & box & (local >= L::load(&P.blk_lo[a][i])) &
                 (local <= L::load(&P.blk_hi[a][i]));
            const auto last = L::load(&P.blk_last[a][i]);
            const auto c =
                L::min(L::max(local * L::load(P.blk_inv_f + i), L::load(&P.blk_first[a][i])), last);
            c0[a] = L::floor(c);
            L::store(&k.f[a][i], c - c0[a]);
            next[a] = L::sel(c0[a] < last, one, zero);
        }
        // Offsets within ±18³: exact in float. In a brick a cell on the last sample of an axis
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
    const uint32_t slow_bits = mask_bits & ~fast_bits;
    if (sizeof(T) == 2 && fast_bits != 0 && (fast_bits & ~brick16_bits) == 0)
        load_brick_corners<L, T, W>(P.bricks->data, at, fast_bits, k);  // the common case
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
                                     marched)) {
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

/// Blinn–Phong with a headlight (L = V = −ray, H = L), from central-difference gradients one
/// voxel apart through the same sampler, for the lanes with α above the threshold.
template <class L, class T, int W>
void shade(const KernelScene& s, RayPacket<W>& P, const float* px, const float* py, const float* pz,
           const float* mask, float* r, float* g, float* b, uint64_t& slow) {
    alignas(64) float q[3][W], vp[W], vm[W], grad[3][W];
    const float* pos[3] = {px, py, pz};
    for (int axis = 0; axis < 3; ++axis) {
        for (int side = 0; side < 2; ++side) {
            for (int l = 0; l < W; ++l)
                for (int c = 0; c < 3; ++c)
                    q[c][l] = pos[c][l] + (c == axis ? (side ? -1.0f : 1.0f) : 0.0f);
            sample_march<L, T, W>(s, P, q[0], q[1], q[2], mask, side ? vm : vp, slow);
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
        // GradientFade (reference_renderer.h): lit as flat below rounding's gradients.
        const auto fade = L::min(L::max((L::sqrt(gx * gx + gy * gy + gz * gz) - L::set(s.fade_lo)) *
                                            L::set(s.fade_scale),
                                        L::set(0.0f)),
                                 L::set(1.0f));
        const auto w = L::sel(L::load(mask + i) != L::set(0.0f), fade, L::set(0.0f));
        const auto inv = L::set(1.0f) / L::max(len, L::set(1e-30f));
        const auto ndl = L::abs(
            (nx * L::load(P.view_x + i) + ny * L::load(P.view_y + i) + nz * L::load(P.view_z + i)) *
            inv);
        const auto diffuse = L::set(1.0f) + w * (ndl - L::set(1.0f));
        const auto spec = w * L::pow(ndl, L::set(s.shininess));
        const auto k = L::set(s.ambient) + L::set(s.diffuse) * diffuse;
        const auto add = L::set(s.specular) * spec;
        L::store(r + i, L::load(r + i) * k + add);
        L::store(g + i, L::load(g + i) * k + add);
        L::store(b + i, L::load(b + i) * k + add);
    }
}

/// Clears lane l for a new ray.
template <int W>
void reset_lane(RayPacket<W>& P, int l) {
    P.r[l] = P.g[l] = P.b[l] = P.a[l] = 0;
    P.vmax[l] = -3.0e38f;
    P.unshaded[l] = 0;
    P.k[l] = P.kstep[l] = P.table[l] = 0;
    P.t_exit_f[l] = 0;
    P.dual[l].invalidate();
    P.active[l] = 0;
    P.blk_in_brick[l] = 0;
    P.blk_at[l] = 0;
    brick_release(P, l);
    P.org_x[l] = P.org_y[l] = P.org_z[l] = P.dir_x[l] = P.dir_y[l] = P.dir_z[l] = 0;
    P.view_x[l] = P.view_y[l] = P.view_z[l] = 0;
}

/// Writes the RGBA of the lanes in `bits` (finished) over the background: for MIP, the TF at
/// the largest value, uncorrected (table 5), as the reference does.
template <class L, int W>
void finish_lanes(const KernelScene& s, RayPacket<W>& P, uint32_t bits, const int* ray_of,
                  float* rgba) {
    if (s.mip) {
        alignas(64) float table[W], mask[W], r[W], g[W], b[W], a[W];
        for (int l = 0; l < W; ++l) {
            table[l] = 5;
            mask[l] = ((bits >> l) & 1) && P.vmax[l] > -1.0e38f ? 1.0f : 0.0f;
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
    for (; bits; bits &= bits - 1) {
        const int l = __builtin_ctz(bits);
        float* out = rgba + 4 * size_t(ray_of[l]);
        const float rest = 1.0f - P.a[l];
        out[0] = P.r[l] + s.background[0] * rest;
        out[1] = P.g[l] + s.background[1] * rest;
        out[2] = P.b[l] + s.background[2] * rest;
        out[3] = P.a[l];
    }
}

/// Marches `count` rays front to back (thesis eq. 1.2) through one packet of W lanes and
/// writes RGBA per ray. A lane that finishes takes the next ray at once, so the packet stays
/// full until the rays run out (the rays come in the caller's order: neighbours in a packet).
/// Each ray's result depends on that ray alone, whichever lane carries it.
template <class L, class T, int W>
void trace_stream(const KernelScene& s, const Ray* rays, int count, float* rgba,
                  KernelCounters& n) {
    RayPacket<W> P;
    int ray_of[W];
    int next_ray = 0;
    const bool prof = s.profile;
    uint64_t t_start = prof ? cycles() : 0;
    // Charges the time since the last lap to `phase` (profile only).
    const auto lap = [&](uint64_t& phase) {
        if (!prof) return;
        const uint64_t t1 = cycles();
        phase += t1 - t_start;
        t_start = t1;
    };
    // Puts new rays into the inactive lanes of `free_bits`; rays that meet nothing are
    // written at once. Returns the lanes it started.
    auto refill = [&](uint32_t free_bits) {
        uint32_t started = 0;
        while (free_bits && next_ray < count) {
            uint32_t want_bits = 0;
            for (uint32_t bits = free_bits; bits && next_ray < count; bits &= bits - 1) {
                const int l = __builtin_ctz(bits);
                const int r = next_ray++;
                reset_lane(P, l);
                ray_of[l] = r;
                free_bits &= ~(1u << l);
                if (start_lane(s, P, l, rays[r], n)) {
                    P.active[l] = 1;
                    want_bits |= 1u << l;
                } else {
                    finish_lanes<L, W>(s, P, 1u << l, ray_of, rgba);
                    free_bits |= 1u << l;
                }
            }
            if (s.embree && want_bits) {
                // The lanes' first Embree query finds their first block.
                bool want[W];
                for (int l = 0; l < W; ++l) {
                    want[l] = (want_bits >> l) & 1;
                    if (want[l]) P.t_query[l] = P.t_in[l];
                }
                embree_next(s, P, want, n);
                for (uint32_t bits = want_bits; bits; bits &= bits - 1) {
                    const int l = __builtin_ctz(bits);
                    if (P.active[l] != 0) continue;
                    finish_lanes<L, W>(s, P, 1u << l, ray_of, rgba);
                    want_bits &= ~(1u << l);
                    free_bits |= 1u << l;
                }
            }
            started |= want_bits;
        }
        for (uint32_t bits = started; bits; bits &= bits - 1) ++n.rays;
        return started;
    };
    P.bricks = s.brick_epoch ? &thread_bricks(s) : nullptr;
    P.cells.memo = s.table_epoch ? &thread_dual_cells(s.table_epoch) : nullptr;
    for (int l = 0; l < W; ++l) {
        P.blk_brick[l] = -1;
        reset_lane(P, l);
    }
    refill(W >= 32 ? ~0u : (1u << W) - 1u);
    if (prof) n.skip_cycles += cycles() - t_start;
    alignas(64) float px[W], py[W], pz[W], v[W], r[W], g[W], b[W], a[W], shade_mask[W];
    const float step = float(s.step_mm);
    const float et = s.early_termination;
    // Brick runs: unshaded, not MIP, 16-bit samples (SIMD builds only). After a run stops at
    // a lane outside its fast range, the next is tried once a lane has changed block.
    constexpr bool has_runs = L::size > 1 && sizeof(T) == 2;
    // Lanes a run parks at their block's exit before it ends (ray_brick_run_local.h): with 16
    // lanes some lane leaves its block about every second step, and three block changes per
    // run's end were the fastest on the throughput scene (4-7 %; 8 lanes gain nothing), six
    // with 32 lanes (1-2 % over three or ten).
    constexpr int kParkLimit = W >= 32 ? 6 : (W >= 16 ? 3 : 1);
    const bool runs = has_runs && !s.mip && !s.shade && s.brick_runs && P.bricks != nullptr;
    bool run_blocked = false;
    for (;;) {
        const uint32_t live_bits = lane_bits<L, W>(P.active);
        if (live_bits == 0) break;
        alignas(64) float check[W];
        bool any_check = false;
        if constexpr (has_runs) {
            if (runs && !run_blocked && (live_bits & ~brick16_lanes<L, W>(P)) == 0) {
                if (prof) t_start = cycles();
                brick_run<L, T, W, kParkLimit>(s, P, live_bits, check, any_check, n);
                lap(n.sample_cycles);
                run_blocked = !any_check;
            }
        }
        // The general step: packets with a lane outside a level-16 brick, shaded or MIP
        // frames, and the step a run stopped before. A run that ended on a flag goes straight
        // to the check below.
        if (!any_check) {
            const uint64_t live = uint64_t(__builtin_popcount(live_bits));
            n.lane_steps += live;
            n.packet_steps += uint64_t(W);
            n.samples += live;
            if (prof) t_start = cycles();
            for (int i = 0; i < W; i += L::size) {
                const auto t = L::load(P.k + i) * L::set(step);
                L::store(px + i, L::load(P.org_x + i) + L::load(P.dir_x + i) * t);
                L::store(py + i, L::load(P.org_y + i) + L::load(P.dir_y + i) * t);
                L::store(pz + i, L::load(P.org_z + i) + L::load(P.dir_z + i) * t);
            }
            sample_march<L, T, W>(s, P, px, py, pz, P.active, v, n.slow_samples, true);
            if (s.mip) {
                for (int i = 0; i < W; i += L::size) {
                    const auto act = L::load(P.active + i) != L::set(0.0f);
                    L::store(P.vmax + i, L::sel(act, L::max(L::load(P.vmax + i), L::load(v + i)),
                                                L::load(P.vmax + i)));
                }
            } else {
                classify<L, W>(s, v, P.table, P.active, r, g, b, a);
                if (s.shade) {
                    // A sample of α at or below the threshold is left unshaded (lit as if it
                    // faced the light) only while the weight such samples add to the pixel
                    // stays within kUnshadedWeight; then the lane shades every sample. So
                    // faint samples cannot add up: a TF with a faint floor left thousands of
                    // them unshaded along each ray (dE_RMS 1.2-1.8 against the reference).
                    constexpr float kUnshadedWeight = 1.0f / 1024;
                    bool any = false;
                    for (int l = 0; l < W; ++l) {
                        const bool on = P.active[l] != 0;
                        const float w = (1.0f - P.a[l]) * a[l];
                        const bool skip =
                            a[l] <= s.shade_alpha_threshold && P.unshaded[l] + w <= kUnshadedWeight;
                        if (on && skip) P.unshaded[l] += w;
                        shade_mask[l] = on && !skip ? 1.0f : 0.0f;
                        any = any || shade_mask[l] != 0;
                    }
                    lap(n.sample_cycles);
                    if (any) shade<L, T, W>(s, P, px, py, pz, shade_mask, r, g, b, n.slow_samples);
                    lap(n.shade_cycles);
                }
                for (int i = 0; i < W; i += L::size) {
                    const decltype(L::set(0.0f)) rgba[4] = {L::load(r + i), L::load(g + i),
                                                            L::load(b + i), L::load(a + i)};
                    auto R = L::load(P.r + i), G = L::load(P.g + i), B = L::load(P.b + i),
                         A = L::load(P.a + i);
                    composite<L>(L::load(P.active + i) != L::set(0.0f), rgba, R, G, B, A);
                    L::store(P.r + i, R);
                    L::store(P.g + i, G);
                    L::store(P.b + i, B);
                    L::store(P.a + i, A);
                }
            }
            lap(n.sample_cycles);
            // Advance, and find the lanes that finished (opacity) or left their block: a float
            // test with a margin picks candidates, the exact test is in double.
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
        }
        if (any_check) {
            run_blocked = false;
            bool want[W] = {};
            bool any_want = false;
            for (uint32_t bits = lane_bits<L, W>(check); bits; bits &= bits - 1) {
                const int l = __builtin_ctz(bits);
                if (!s.mip && P.a[l] >= et) {
                    P.active[l] = 0;
                } else if (double(P.k[l]) * s.step_mm >= P.t_exit[l]) {
                    if (s.embree) {
                        // Ask from just past the block: Embree's float tnear must not find it
                        // again.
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
            const uint32_t done = live_bits & ~lane_bits<L, W>(P.active);
            if (done) {
                finish_lanes<L, W>(s, P, done, ray_of, rgba);
                refill(done);
            }
        }
        if (prof) n.skip_cycles += cycles() - t_start;
    }
    for (int l = 0; l < W; ++l) brick_release(P, l);
}

/// Traces `count` rays through one refilling packet of W lanes.
template <class L, int W>
void trace(const KernelScene& s, const Ray* rays, int count, float* rgba, KernelCounters& n) {
    switch (s.stored_type) {
        case 0:
            trace_stream<L, uint8_t, W>(s, rays, count, rgba, n);
            break;
        case 1:
            trace_stream<L, int16_t, W>(s, rays, count, rgba, n);
            break;
        default:
            trace_stream<L, uint16_t, W>(s, rays, count, rgba, n);
            break;
    }
}

}  // namespace fathom::detail::FATHOM_KERNEL_NS
