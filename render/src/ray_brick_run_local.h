#pragma once
// Brick runs: whole march steps of a packet whose lanes all sample level-16 bricks, with the
// packet's state in registers. Part of the per-ISA kernel, included by ray_kernel_local.h
// under the including file's FATHOM_KERNEL_NS (see there).
#include "brick_cache_local.h"
#include "ray_march_local.h"
#include "ray_sampler_local.h"
#include "ray_scene_local.h"
#include "ray_traverse_local.h"

#include <cstdint>
#include <type_traits>

#ifndef FATHOM_KERNEL_NS
#error "define FATHOM_KERNEL_NS before including ray_brick_run_local.h"
#endif

namespace fathom::detail::FATHOM_KERNEL_NS {

/// A level-16 brick lane's cell on one axis at local coordinate `local`: its first sample c0
/// and fraction f (the position clamped to [first, last], sample_march's operations at level
/// 16, where blk_inv_f is 1), and whether `local` lies in the fast range [lo, hi].
template <class L, class F>
auto brick_axis(F local, F lo, F hi, F first, F last, F& c0, F& f) {
    const F c = L::min(L::max(local, first), last);
    c0 = L::floor(c);
    f = c - c0;
    return (local >= lo) & (local <= hi);
}

/// The physical value at the cells `at` (fractions f) of 16-bit bricks in the lanes where `on`
/// holds (others get the intercept): four x-pair gathers, then blend_corners's blend and
/// rescale. The bricks' apron is kApron samples (KernelScene::brick_apron).
template <class L, class T, int kApron, class F, class M>
F brick_value(const void* arena, F at, const F f[3], M on, F slope, F icpt) {
    constexpr int32_t R = kBrickRow<kApron>, S = kBrickSlab<kApron>;
    constexpr int32_t offset[4] = {0, R, S, S + R};
    F c[8];
    for (int r = 0; r < 4; ++r)
        L::gather_pair(arena, at, offset[r], on, std::is_signed_v<T>, c[2 * r], c[2 * r + 1]);
    return trilinear_lanes<L>(c, f) * slope + icpt;
}

/// The lanes of `on` whose step k lies in their bricks' bands (band_lanes): brick_run's test
/// where a lane left its fast range, out of the run's loop.
template <class L, int W, class F>
[[gnu::noinline]] uint32_t run_band_lanes(const RayPacket<W>& P, const F* k, const float* on,
                                          float step_mm) {
    const float* org[3] = {P.org_x, P.org_y, P.org_z};
    const float* dir[3] = {P.dir_x, P.dir_y, P.dir_z};
    uint32_t bits = 0;
    for (int b = 0; b < W / L::size; ++b) {
        const int i = b * L::size;
        const F t = k[b] * L::set(step_mm);
        const F x[3] = {L::load(org[0] + i) + L::load(dir[0] + i) * t,
                        L::load(org[1] + i) + L::load(dir[1] + i) * t,
                        L::load(org[2] + i) + L::load(dir[2] + i) * t};
        bits |= band_lanes<L, W>(P, i, x, L::load(on + i) != L::set(0.0f));
    }
    return bits;
}

/// The lanes a brick run's step shades, as shade_run_step reads them: the fields of their
/// blocks and positions, `batches` batches of them. Either the packet's own arrays, or copies
/// of the shading lanes' packed at the front (lane[j] the packet lane of copy j).
template <int W>
struct ShadeLanes {
    alignas(64) float org[3][W], lo[3][W], hi[3][W], first[3][W], last[3][W], pos[3][W];
    alignas(64) float row[W], at[W], on[W], brick[W], view[3][W], rgb[3][W];
    int lane[W];
};

/// The shading of a brick run's step (kShade), shade's for the lanes `on` (bits on_bits): the
/// gradients read from the bricks at once where they can be (brick_gradients); for the other
/// lanes each of the six positions read from their bricks where every such lane reads it in
/// its range (brick_run's gathers and blend, so the values sample_march gives there), else
/// through sample_march for those lanes; then light. rgb holds the lanes' TF colours and is
/// lit in place. When the shading lanes fill fewer batches than the packet, they are packed
/// first, so that the gathers and the lighting run for those batches only (the same
/// operations per lane, so the same values).
template <class L, class T, int W>
void shade_run_step(const KernelScene& s, RayPacket<W>& P, const float* const pos[3],
                    const float* on, uint32_t on_bits, float (*rgb)[W], uint64_t& slow) {
    using F = decltype(L::set(0.0f));
    constexpr int B = W / L::size;
    const auto zero = L::set(0.0f), slope = L::set(s.slope), icpt = L::set(s.intercept);
    const int count = __builtin_popcount(on_bits);
    const int batches = (count + L::size - 1) / L::size;
    // (A packet of one batch has nothing to pack; on_bits is never 0 here.)
    const bool packed = B > 1 && count > 0 && batches < B;
    // The layout the gathers read: the packet's arrays, or the packed copies.
    ShadeLanes<W> c;
    if (packed) {
        int j = 0;
        for (uint32_t left = on_bits; left; left &= left - 1, ++j) c.lane[j] = __builtin_ctz(left);
        const int pad = c.lane[0];
        for (; j < batches * L::size; ++j) c.lane[j] = pad;  // padding, masked off
        for (j = 0; j < batches * L::size; ++j) {
            const int l = c.lane[j];
            for (int a = 0; a < 3; ++a) {
                c.org[a][j] = P.blk_org[a][l];
                c.lo[a][j] = P.blk_lo[a][l];
                c.hi[a][j] = P.blk_hi[a][l];
                c.first[a][j] = P.blk_first[a][l];
                c.last[a][j] = P.blk_last[a][l];
                c.pos[a][j] = pos[a][l];
                c.rgb[a][j] = rgb[a][l];
            }
            c.view[0][j] = P.view_x[l];
            c.view[1][j] = P.view_y[l];
            c.view[2][j] = P.view_z[l];
            c.row[j] = P.blk_row[l];
            c.at[j] = P.blk_at[l];
            c.brick[j] = P.blk_in_brick[l];
            c.on[j] = j < count ? 1.0f : 0.0f;
        }
    }
    const float(*org)[W] = packed ? c.org : P.blk_org;
    const float(*first)[W] = packed ? c.first : P.blk_first;
    const float(*last)[W] = packed ? c.last : P.blk_last;
    const float* const at_pos[3] = {packed ? c.pos[0] : pos[0], packed ? c.pos[1] : pos[1],
                                    packed ? c.pos[2] : pos[2]};
    const float *at_of = packed ? c.at : P.blk_at, *row_of = packed ? c.row : P.blk_row,
                *on_of = packed ? c.on : on;
    const uint32_t bits = !packed ? on_bits : count >= 32 ? ~0u : (1u << count) - 1u;
    const int nb = packed ? batches : B;
    alignas(64) float glo[3][W], ghi[3][W], grad[3][W] = {};
    gradient_ranges<L, W>(packed ? c.lo : P.blk_lo, packed ? c.hi : P.blk_hi, first, last,
                          packed ? c.brick : P.blk_in_brick, nb, glo, ghi);
    const GradientLanes<W> lanes{org,    glo,  ghi, first, last, {at_pos[0], at_pos[1], at_pos[2]},
                                 row_of, at_of};
    const uint32_t rest =
        bits & ~brick_gradients<L, T, W>(s, P.bricks->data, lanes, on_of, nb, grad);
    if (rest != 0) {
        // The lanes left (beside a face that blends, or the volume's): their masks in the
        // layout and in the packet.
        alignas(64) float rest_of[W], rest_on[W] = {}, q[3][W], value[2][W];
        lane_flags<W>(rest, nb * L::size, rest_of);
        for (uint32_t left = rest; left; left &= left - 1) {
            const int j = __builtin_ctz(left);
            rest_on[packed ? c.lane[j] : j] = 1.0f;
        }
        for (int axis = 0; axis < 3; ++axis) {
            for (int side = 0; side < 2; ++side) {
                gradient_positions<W>(at_pos, axis, side, q);
                // The range test first: a position that some lane reads outside it goes to
                // sample_march for those lanes (its slow path for the lanes outside, its brick
                // gathers for the others: one pass, not two).
                F at[B], f[B][3];
                uint32_t ok_bits = 0;
                for (int b = 0; b < nb; ++b) {
                    const int i = b * L::size;
                    auto ok = L::load(rest_of + i) != zero;
                    F c0[3];
                    for (int a = 0; a < 3; ++a)
                        ok = ok & brick_axis<L>(L::load(&q[a][i]) - L::load(org[a] + i),
                                                L::load(&glo[a][i]), L::load(&ghi[a][i]),
                                                L::load(first[a] + i), L::load(last[a] + i), c0[a],
                                                f[b][a]);
                    at[b] = brick_at(c0, L::load(row_of + i), L::load(at_of + i));
                    ok_bits |= L::bits(ok) << i;
                }
                if (ok_bits != rest) {
                    alignas(64) float qp[3][W], v[W];
                    gradient_positions<W>(pos, axis, side, qp);
                    sample_march<L, T, W>(s, P, qp[0], qp[1], qp[2], rest_on, v, slow);
                    for (int j = 0; j < nb * L::size; ++j)
                        value[side][j] = v[packed ? c.lane[j] : j];
                    continue;
                }
                for (int b = 0; b < nb; ++b) {
                    const int i = b * L::size;
                    L::store(&value[side][i],
                             brick_value<L, T, 2>(P.bricks->data, at[b], f[b],
                                                  L::load(rest_of + i) != zero, slope, icpt));
                }
            }
            for (int i = 0; i < nb * L::size; i += L::size)
                L::store(&grad[axis][i],
                         L::sel(L::load(rest_of + i) != zero,
                                (L::load(&value[0][i]) - L::load(&value[1][i])) * L::set(0.5f),
                                L::load(&grad[axis][i])));
        }
    }
    float* const out[3] = {packed ? c.rgb[0] : rgb[0], packed ? c.rgb[1] : rgb[1],
                           packed ? c.rgb[2] : rgb[2]};
    const float* const view[3] = {packed ? c.view[0] : P.view_x, packed ? c.view[1] : P.view_y,
                                  packed ? c.view[2] : P.view_z};
    light_lanes<L, W>(s, grad, view, on_of, nb, out[0], out[1], out[2]);
    if (packed)
        for (int j = 0; j < count; ++j)
            for (int a = 0; a < 3; ++a) rgb[a][c.lane[j]] = c.rgb[a][j];
}

/// Whole march steps of a packet whose live lanes (`live_bits`) all march through level-16
/// bricks of 16-bit samples: sample_march's fast range test and brick gathers, classify, with
/// kShade the shading (shade_run_step), the compositing and the advance of trace_stream, with
/// the same operations in the same order (so each sample and colour is what the general step
/// gives), but with the packet's position and colour in registers and none of the general
/// step's lane sorting.
/// Only what is redundant here is left out: the box test (enter_block keeps the fast range
/// inside the box) and the scale by blk_inv_f (1 at level 16).
/// Stops before a step in which a marching lane leaves its fast range and its brick's band
/// (cache_block; the general step takes it). A lane whose advance flags it (opaque, or at its
/// block's exit) is marked in `check` and parks: it takes no further step, its state as the general
/// step would leave it. The run stops after the step at which kParkLimit lanes, or all, have
/// parked, and sets `flagged` when any has. Returns the steps taken; P.k and the colours are up to
/// date.
template <class L, class T, int W, int kParkLimit, bool kShade>
int brick_run(const KernelScene& s, RayPacket<W>& P, uint32_t live_bits, float* check,
              bool& flagged, KernelCounters& n) {
    using F = decltype(L::set(0.0f));
    constexpr int B = W / L::size;
    // Shaded frames' level-16 bricks have a two-sample apron (KernelScene::brick_apron).
    constexpr int kApron = kShade ? 2 : 1;
    const TfLanes<L> tf(s.tf);
    const auto zero = L::set(0.0f), one = L::set(1.0f), step = L::set(float(s.step_mm));
    const auto slope = L::set(s.slope), icpt = L::set(s.intercept),
               et = L::set(s.early_termination);
    const float* org[3] = {P.org_x, P.org_y, P.org_z};
    const float* dir[3] = {P.dir_x, P.dir_y, P.dir_z};
    uint64_t lane_samples = 0;  // lanes that took each step, summed
    F k[B], cr[B], cg[B], cb[B], ca[B];
    // Lanes still marching in this run: flagged lanes park (they wait, their state frozen)
    // until kParkLimit of them have, so that several block changes share one run's end.
    // With a limit of 1 the run ends at the first flag, and P.active serves.
    alignas(64) float parking[W];
    const float* on_run = kParkLimit > 1 ? parking : P.active;
    uint32_t parked = 0;
    for (int b = 0; b < B; ++b) {
        const int i = b * L::size;
        if constexpr (kParkLimit > 1) {
            L::store(parking + i, L::load(P.active + i));
            L::store(check + i, zero);
        }
        k[b] = L::load(P.k + i);
        cr[b] = L::load(P.r + i);
        cg[b] = L::load(P.g + i);
        cb[b] = L::load(P.b + i);
        ca[b] = L::load(P.a + i);
    }
    // With kShade: the step's sample positions, and its colours before shading.
    alignas(64) float pos[kShade ? 3 : 1][W], rgb[kShade ? 3 : 1][W], shade_on[kShade ? W : 1];
    int steps = 0;
    flagged = false;
    // Lanes whose bricks serve a band beside a closed side too (cache_block): a second box.
    const bool bands = P.band_bits & live_bits;
    while (!flagged) {
        F f[B][3], at[B];
        uint32_t ok_bits = 0;
        for (int b = 0; b < B; ++b) {
            const int i = b * L::size;
            const auto t = k[b] * step;
            auto ok = L::load(on_run + i) != zero;
            F c0[3];
            for (int a = 0; a < 3; ++a) {
                const auto x = L::load(org[a] + i) + L::load(dir[a] + i) * t;
                if constexpr (kShade) L::store(&pos[a][i], x);
                // The fast range, which lies in the block's box (enter_block).
                ok = ok & brick_axis<L>(x - L::load(&P.blk_org[a][i]), L::load(&P.blk_lo[a][i]),
                                        L::load(&P.blk_hi[a][i]), L::load(&P.blk_first[a][i]),
                                        L::load(&P.blk_last[a][i]), c0[a], f[b][a]);
            }
            at[b] = brick_at(c0, L::load(P.blk_row + i), L::load(P.blk_at + i));
            ok_bits |= L::bits(ok) << i;
        }
        const uint32_t marching = kParkLimit > 1 ? live_bits & ~parked : live_bits;
        // A lane outside the fast range may be in its brick's band (cache_block), tested only
        // then: the step's other work is the same either way.
        if (ok_bits != marching && bands)
            ok_bits |= run_band_lanes<L, W>(P, k, on_run, float(s.step_mm));
        if (ok_bits != marching) break;
        if constexpr (kParkLimit > 1)
            lane_samples += uint64_t(__builtin_popcount(live_bits & ~parked));
        alignas(64) float fr[W];
        alignas(64) int32_t entry[W];
        for (int b = 0; b < B; ++b) {
            const int i = b * L::size;
            const auto on = L::load(on_run + i) != zero;
            // blend_corners's blend and rescale, then classify's table position.
            const auto v = brick_value<L, T, kApron>(P.bricks->data, at[b], f[b], on, slope, icpt);
            F fraction, record;
            tf.position(v, L::load(P.table + i), on, fraction, record);
            L::store(fr + i, fraction);
            L::store_int(entry + i, record);
        }
        F alpha[kShade ? B : 1];
        if constexpr (kShade) {
            // classify's colours, and trace_stream's choice of the lanes to shade.
            uint32_t shade_bits = 0;
            for (int b = 0; b < B; ++b) {
                const int i = b * L::size;
                const auto act = L::load(on_run + i) != zero;
                F rgba[4];
                tf.colour(entry + i, L::load(fr + i), act, rgba);
                const auto w = (one - ca[b]) * rgba[3];
                const auto unshaded = L::load(P.unshaded + i);
                const auto skip = (rgba[3] <= L::set(s.shade_alpha_threshold)) &
                                  (unshaded + w <= L::set(kUnshadedWeight));
                L::store(P.unshaded + i, L::sel(act & skip, unshaded + w, unshaded));
                const auto on = act & !skip;
                L::store(shade_on + i, L::sel(on, one, zero));
                shade_bits |= L::bits(on) << i;
                for (int c = 0; c < 3; ++c) L::store(&rgb[c][i], rgba[c]);
                alpha[b] = rgba[3];
            }
            if (shade_bits) {
                const float* p[3] = {pos[0], pos[1], pos[2]};
                shade_run_step<L, T, W>(s, P, p, shade_on, shade_bits, rgb, n.slow_samples);
            }
        }
        for (int b = 0; b < B; ++b) {
            const int i = b * L::size;
            const auto act = L::load(on_run + i) != zero;
            F rgba[4];
            if constexpr (kShade) {
                for (int c = 0; c < 3; ++c) rgba[c] = L::load(&rgb[c][i]);
                rgba[3] = alpha[b];
            } else {
                tf.colour(entry + i, L::load(fr + i), act, rgba);
            }
            composite<L>(act, rgba, cr[b], cg[b], cb[b], ca[b]);
            const auto next = k[b] + L::load(P.kstep + i);
            k[b] = L::sel(act, next, k[b]);
            const auto flag = ((next * step >= L::load(P.t_exit_f + i)) | (ca[b] >= et)) & act;
            if constexpr (kParkLimit > 1) {
                L::store(check + i, L::sel(flag, one, L::load(check + i)));
                L::store(parking + i, L::sel(flag, zero, L::load(parking + i)));
                parked |= L::bits(flag) << i;
            } else {
                L::store(check + i, L::sel(flag, one, zero));
                flagged = flagged || L::any(flag);
            }
        }
        ++steps;
        if constexpr (kParkLimit > 1)
            flagged =
                parked != 0 && (__builtin_popcount(parked) >= kParkLimit || parked == live_bits);
    }
    if constexpr (kParkLimit > 1) flagged = parked != 0;
    for (int b = 0; b < B; ++b) {
        const int i = b * L::size;
        L::store(P.k + i, k[b]);
        L::store(P.r + i, cr[b]);
        L::store(P.g + i, cg[b]);
        L::store(P.b + i, cb[b]);
        L::store(P.a + i, ca[b]);
    }
    if constexpr (kParkLimit == 1)
        lane_samples = uint64_t(__builtin_popcount(live_bits)) * uint64_t(steps);
    n.lane_steps += lane_samples;
    n.packet_steps += uint64_t(W) * uint64_t(steps);
    n.samples += lane_samples;
    n.run_samples += lane_samples;
    return steps;
}

}  // namespace fathom::detail::FATHOM_KERNEL_NS
