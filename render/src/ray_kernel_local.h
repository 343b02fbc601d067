#pragma once
// The packet ray-casting kernel, written once and compiled per ISA (STYLE.md items 4–5).
//
// Each including translation unit defines FATHOM_KERNEL_NS (scalar, sse42, avx2, avx512) and,
// for the SIMD builds, FATHOM_KERNEL_ARCH (the xsimd architecture of its widest batch).
// Everything here lives in that namespace, so inline code compiled under one ISA's flags is
// never merged by the linker with another's. The kernel calls only builtins, its own
// functions, xsimd (templated on the architecture) and out-of-line fathom functions.
#include "ray_brick_run_local.h"
#include "ray_march_local.h"
#include "ray_scene_local.h"
#include "ray_traverse_local.h"

#include <cstdint>
#include <cstring>

#include <type_traits>

#ifndef FATHOM_KERNEL_NS
#error "define FATHOM_KERNEL_NS before including ray_kernel_local.h"
#endif

namespace fathom::detail::FATHOM_KERNEL_NS {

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
    // Brick runs: not MIP, 16-bit samples (SIMD builds only). After a run stops at
    // a lane outside its fast range, the next is tried once a lane has changed block.
    constexpr bool has_runs = L::size > 1 && sizeof(T) == 2;
    // Lanes a run parks at their block's exit before it ends (ray_brick_run_local.h): with 16
    // lanes some lane leaves its block about every second step, and three block changes per
    // run's end were the fastest on the throughput scene (4-7 %; 8 lanes gain nothing), six
    // with 32 lanes (1-2 % over three or ten).
    constexpr int kParkLimit = W >= 32 ? 6 : (W >= 16 ? 3 : 1);
    // Shaded steps cost several unshaded ones, so parked lanes would idle too long: a shaded
    // run ends at its first flag (1-6 % faster than parking 2, 3 or 6 lanes on LIDC skin).
    constexpr int kShadeParkLimit = 1;
    // (A brick run's gathers take the bricks' apron from kShade: two samples when shading.)
    const bool runs = has_runs && !s.mip && s.brick_runs && P.bricks != nullptr &&
                      s.brick_apron == (s.shade ? 2 : 1);
    bool run_blocked = false;
    for (;;) {
        const uint32_t live_bits = lane_bits<L, W>(P.active);
        if (live_bits == 0) break;
        alignas(64) float check[W];
        bool any_check = false;
        if constexpr (has_runs) {
            if (runs && !run_blocked && (live_bits & ~brick16_lanes<L, W>(s, P)) == 0) {
                if (prof) t_start = cycles();
                if (s.shade)
                    brick_run<L, T, W, kShadeParkLimit, true>(s, P, live_bits, check, any_check, n);
                else
                    brick_run<L, T, W, kParkLimit, false>(s, P, live_bits, check, any_check, n);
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
            sample_march<L, T, W, true>(s, P, px, py, pz, P.active, v, n.slow_samples);
            if (s.mip) {
                for (int i = 0; i < W; i += L::size) {
                    const auto act = L::load(P.active + i) != L::set(0.0f);
                    L::store(P.vmax + i, L::sel(act, L::max(L::load(P.vmax + i), L::load(v + i)),
                                                L::load(P.vmax + i)));
                }
            } else {
                classify<L, W>(s, v, P.table, P.active, r, g, b, a);
                if (s.shade) {
                    // Faint samples left unshaded, within kUnshadedWeight.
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
