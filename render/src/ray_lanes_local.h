#pragma once
// The kernels' lanes: one scalar lane or xsimd batches of the including file's architecture,
// with the TF lookup and the compositing written once on them. Included by
// ray_sampler_local.h, under the including file's FATHOM_KERNEL_NS (see ray_kernel_local.h).
#include "ray_scene_local.h"

#include <x86intrin.h>
#include <cstdint>
#include <cstring>
#include <type_traits>

#ifdef FATHOM_KERNEL_ARCH
#include <xsimd/xsimd.hpp>
#endif

#ifndef FATHOM_KERNEL_NS
#error "define FATHOM_KERNEL_NS before including ray_lanes_local.h"
#endif

namespace fathom::detail::FATHOM_KERNEL_NS {

inline int imin(int a, int b) {
    return a < b ? a : b;
}
inline int imax(int a, int b) {
    return a > b ? a : b;
}
inline float fclamp(float v, float lo, float hi) {
    return v < lo ? lo : (v > hi ? hi : v);
}
inline double dmin(double a, double b) {
    return a < b ? a : b;
}
inline double dmax(double a, double b) {
    return a > b ? a : b;
}
inline float flerp(float a, float b, float t) {
    return a + (b - a) * t;
}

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
    /// Bit i set where lane i of m is true.
    static uint32_t bits(M m) { return m ? 1u : 0u; }
    /// base[idx] for each lane; idx holds exact non-negative integers.
    static F gather(const float* base, F idx) { return base[int(idx)]; }
    static void store_int(int32_t* p, F v) { *p = int32_t(v); }
    static F load_int(const int32_t* p) { return float(*p); }
    static void zero_int(int32_t* p) { *p = 0; }
    /// The two rgba quads of the 8-float record at rec + idx[0], per channel.
    static void load_records(const float* rec, const int32_t* idx, F lo[4], F hi[4]) {
        for (int c = 0; c < 4; ++c) {
            lo[c] = rec[idx[0] + c];
            hi[c] = rec[idx[0] + 4 + c];
        }
    }
    /// The 32-bit word at 16-bit sample idx[0] + off of base where bit 0 of `bits` is set, else 0.
    static void gather_words(const void* base, const int32_t* idx, int32_t off, uint32_t bits,
                             int32_t* out) {
        *out = 0;
        if (bits & 1) std::memcpy(out, static_cast<const int16_t*>(base) + idx[0] + off, 4);
    }
    /// Two 16-bit samples packed in *p (little end first) as floats.
    static void split_pair(const int32_t* p, bool is_signed, float* lo, float* hi) {
        const uint32_t u = uint32_t(*p);
        *lo = is_signed ? float(int16_t(u & 0xffffu)) : float(u & 0xffffu);
        *hi = is_signed ? float(int16_t(u >> 16)) : float(u >> 16);
    }
    /// The two 16-bit samples at sample at + off of base as floats where m holds, else 0.
    static void gather_pair(const void* base, F at, int32_t off, M m, bool is_signed, F& lo,
                            F& hi) {
        int32_t w = 0;
        if (m) std::memcpy(&w, static_cast<const int16_t*>(base) + int32_t(at) + off, 4);
        split_pair(&w, is_signed, &lo, &hi);
    }
};

#ifdef FATHOM_KERNEL_ARCH
/// xsimd batches of architecture A.
template <class A>
struct XsimdLanes {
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
    /// Bit i set where lane i of m is true.
    static uint32_t bits(M m) {
        using R = typename M::register_type;  // an AVX-512 mask, __m256 or __m128
        if constexpr (sizeof(R) <= 8)
            return uint32_t(m.data);
        else if constexpr (sizeof(R) == 32)
            return uint32_t(_mm256_movemask_ps(m.data));
        else
            return uint32_t(_mm_movemask_ps(m.data));
    }
    /// base[idx] for each lane (a hardware gather on AVX2 and AVX-512); idx holds exact
    /// non-negative integers.
    static F gather(const float* base, F idx) { return F::gather(base, xsimd::to_int(idx)); }
    static void store_int(int32_t* p, F v) { xsimd::to_int(v).store_aligned(p); }
    static F load_int(const int32_t* p) {
        return xsimd::to_float(xsimd::batch<int32_t, A>::load_aligned(p));
    }
    static void zero_int(int32_t* p) { xsimd::batch<int32_t, A>(0).store_aligned(p); }
    /// For each lane j, the two rgba quads of the 8-float record at rec + idx[j], per channel:
    /// lo[c] lane j = rec[idx[j] + c], hi[c] lane j = rec[idx[j] + 4 + c]. The records are
    /// loaded whole and transposed in registers, 4×4 per 128 bits (row j of 128-bit part h
    /// holds lane 4h + j), so no lane's values go through memory.
    static void load_records(const float* rec, const int32_t* idx, F lo[4], F hi[4]) {
        using R = typename F::register_type;
        R l[4], h[4];
        if constexpr (sizeof(R) == 16) {
            for (int j = 0; j < 4; ++j) {
                l[j] = _mm_loadu_ps(rec + idx[j]);
                h[j] = _mm_loadu_ps(rec + idx[j] + 4);
            }
        } else {
            __m256 x[size];
            for (int j = 0; j < size; ++j) x[j] = _mm256_loadu_ps(rec + idx[j]);
            for (int j = 0; j < 4; ++j) {
                const __m256 l0 = _mm256_permute2f128_ps(x[j], x[j + 4], 0x20);
                const __m256 h0 = _mm256_permute2f128_ps(x[j], x[j + 4], 0x31);
                if constexpr (sizeof(R) == 32) {
                    l[j] = l0;
                    h[j] = h0;
                } else {
                    const __m256 l1 = _mm256_permute2f128_ps(x[j + 8], x[j + 12], 0x20);
                    const __m256 h1 = _mm256_permute2f128_ps(x[j + 8], x[j + 12], 0x31);
                    l[j] = _mm512_insertf32x8(_mm512_castps256_ps512(l0), l1, 1);
                    h[j] = _mm512_insertf32x8(_mm512_castps256_ps512(h0), h1, 1);
                }
            }
        }
        transpose_quads(l, lo);
        transpose_quads(h, hi);
    }
    /// Rows q[0..3] of each 128-bit part to its columns: out[c] holds element c of every row.
    static void transpose_quads(const typename F::register_type q[4], F out[4]) {
        using R = typename F::register_type;
        R t[4];
        if constexpr (sizeof(R) == 16) {
            t[0] = _mm_unpacklo_ps(q[0], q[1]);
            t[1] = _mm_unpacklo_ps(q[2], q[3]);
            t[2] = _mm_unpackhi_ps(q[0], q[1]);
            t[3] = _mm_unpackhi_ps(q[2], q[3]);
            for (int c = 0; c < 4; ++c)
                out[c] = c & 1 ? _mm_shuffle_ps(t[c & 2], t[(c & 2) + 1], 0xEE)
                               : _mm_shuffle_ps(t[c & 2], t[(c & 2) + 1], 0x44);
        } else if constexpr (sizeof(R) == 32) {
            t[0] = _mm256_unpacklo_ps(q[0], q[1]);
            t[1] = _mm256_unpacklo_ps(q[2], q[3]);
            t[2] = _mm256_unpackhi_ps(q[0], q[1]);
            t[3] = _mm256_unpackhi_ps(q[2], q[3]);
            for (int c = 0; c < 4; ++c)
                out[c] = c & 1 ? _mm256_shuffle_ps(t[c & 2], t[(c & 2) + 1], 0xEE)
                               : _mm256_shuffle_ps(t[c & 2], t[(c & 2) + 1], 0x44);
        } else {
            t[0] = _mm512_unpacklo_ps(q[0], q[1]);
            t[1] = _mm512_unpacklo_ps(q[2], q[3]);
            t[2] = _mm512_unpackhi_ps(q[0], q[1]);
            t[3] = _mm512_unpackhi_ps(q[2], q[3]);
            for (int c = 0; c < 4; ++c)
                out[c] = c & 1 ? _mm512_shuffle_ps(t[c & 2], t[(c & 2) + 1], 0xEE)
                               : _mm512_shuffle_ps(t[c & 2], t[(c & 2) + 1], 0x44);
        }
    }
    /// For each lane j whose bit is set in `bits`, the 32-bit word at 16-bit sample idx[j] + off
    /// of base (a hardware gather on AVX2 and AVX-512); 0 in the other lanes.
    static void gather_words(const void* base, const int32_t* idx, int32_t off, uint32_t bits,
                             int32_t* out) {
        using R = typename F::register_type;
        if constexpr (sizeof(R) == 64) {
            const __m512i v = _mm512_add_epi32(_mm512_load_si512(idx), _mm512_set1_epi32(off));
            _mm512_store_si512(out, _mm512_mask_i32gather_epi32(_mm512_setzero_si512(),
                                                                __mmask16(bits), v, base, 2));
        } else if constexpr (sizeof(R) == 32) {
            const __m256i v = _mm256_add_epi32(
                _mm256_load_si256(reinterpret_cast<const __m256i*>(idx)), _mm256_set1_epi32(off));
            const __m256i lane = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
            const __m256i on =
                _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(int(bits)), lane), lane);
            _mm256_store_si256(
                reinterpret_cast<__m256i*>(out),
                _mm256_mask_i32gather_epi32(_mm256_setzero_si256(), static_cast<const int*>(base),
                                            v, on, 2));
        } else {
            const __m128i lane = _mm_setr_epi32(1, 2, 4, 8);
            const __m128i on =
                _mm_cmpeq_epi32(_mm_and_si128(_mm_set1_epi32(int(bits)), lane), lane);
            const __m128i at = _mm_add_epi32(_mm_load_si128(reinterpret_cast<const __m128i*>(idx)),
                                             _mm_set1_epi32(off));
            _mm_store_si128(reinterpret_cast<__m128i*>(out), sse_gather_words(base, at, on));
        }
    }
    /// SSE4.2 has no gather: the 32-bit words at 16-bit samples at[j] of base where on[j] is
    /// all ones (else 0), four scalar loads inserted in a register. (Stored lane by lane and
    /// loaded back as a vector they stalled on store forwarding: SSE4.2 ran at a third of AVX2's
    /// rate; BENCHMARKS.md, "Session 24".) Lanes off read sample 0, a valid address.
    static __m128i sse_gather_words(const void* base, __m128i at, __m128i on) {
        const __m128i safe = _mm_and_si128(at, on);
        const int16_t* b = static_cast<const int16_t*>(base);
        int32_t w[4];
        std::memcpy(&w[0], b + _mm_cvtsi128_si32(safe), 4);
        std::memcpy(&w[1], b + _mm_extract_epi32(safe, 1), 4);
        std::memcpy(&w[2], b + _mm_extract_epi32(safe, 2), 4);
        std::memcpy(&w[3], b + _mm_extract_epi32(safe, 3), 4);
        __m128i v = _mm_cvtsi32_si128(w[0]);
        v = _mm_insert_epi32(v, w[1], 1);
        v = _mm_insert_epi32(v, w[2], 2);
        v = _mm_insert_epi32(v, w[3], 3);
        return _mm_and_si128(v, on);
    }
    /// For each lane where m holds, the two 16-bit samples at sample at + off of base (at
    /// holds exact non-negative integers) as floats, else 0: gather_words and split_pair in
    /// registers.
    static void gather_pair(const void* base, F at, int32_t off, M m, bool is_signed, F& lo,
                            F& hi) {
        using I = xsimd::batch<int32_t, A>;
        using R = typename F::register_type;
        const I idx = xsimd::to_int(at) + I(off);
        I w;
        if constexpr (sizeof(R) == 64) {
            w = _mm512_mask_i32gather_epi32(_mm512_setzero_si512(), m.data, idx, base, 2);
        } else if constexpr (sizeof(R) == 32) {
            w = _mm256_mask_i32gather_epi32(_mm256_setzero_si256(), static_cast<const int*>(base),
                                            idx, _mm256_castps_si256(m.data), 2);
        } else {
            w = sse_gather_words(base, idx, _mm_castps_si128(m.data));
        }
        const I l = is_signed ? (w << 16) >> 16 : (w & I(0xffff));
        const I h = is_signed ? (w >> 16) : ((w >> 16) & I(0xffff));
        lo = xsimd::to_float(l);
        hi = xsimd::to_float(h);
    }
    /// Two 16-bit samples packed in each int32 (little end first) as floats.
    static void split_pair(const int32_t* p, bool is_signed, float* lo, float* hi) {
        using I = xsimd::batch<int32_t, A>;
        const I v = I::load_aligned(p);
        const I mask(0xffff);
        const I l = is_signed ? (v << 16) >> 16 : (v & mask);
        const I h = is_signed ? (v >> 16) : ((v >> 16) & mask);
        xsimd::to_float(l).store_aligned(lo);
        xsimd::to_float(h).store_aligned(hi);
    }
};
#endif

/// The TF lookup in registers (KernelTf): where physical values fall in a TF table, and the
/// colour and α there. classify and brick runs share it, so both give the same colours.
template <class L>
struct TfLanes {
    using F = decltype(L::set(0.0f));
    const float* table;
    F lo, inv_dx, last, entries;
    explicit TfLanes(const KernelTf& tf)
        : table(tf.table),
          lo(L::set(tf.lo)),
          inv_dx(L::set(tf.inv_dx)),
          last(L::set(float(tf.entries - 1))),
          entries(L::set(float(tf.entries))) {}
    /// For values v in tables `which` (lanes where `on` holds; others entry 0, fraction 0):
    /// the fraction between entries and each lane's record (8 floats per entry; exact, < 2^24).
    template <class M>
    void position(F v, F which, M on, F& fraction, F& record) const {
        const F zero = L::set(0.0f);
        const F u = L::min(L::max((v - lo) * inv_dx, zero), last);
        const F i0 = L::floor(u);
        fraction = L::sel(on, u - i0, zero);
        record = L::sel(on, (which * entries + i0) * L::set(8.0f), zero);
    }
    /// rgba at the records (as ints) and fractions of position(), 0 where `on` does not hold.
    template <class M>
    void colour(const int32_t* record, F fraction, M on, F out[4]) const {
        F e0[4], e1[4];
        L::load_records(table, record, e0, e1);
        for (int c = 0; c < 4; ++c)
            out[c] = L::sel(on, e0[c] + (e1[c] - e0[c]) * fraction, L::set(0.0f));
    }
};

/// Front-to-back compositing of one sample of colour rgba (α per step) onto r, g, b, a in
/// the lanes where `on` holds (thesis eq. 1.2).
template <class L, class F, class M>
void composite(M on, const F rgba[4], F& r, F& g, F& b, F& a) {
    const F w = L::sel(on, (L::set(1.0f) - a) * rgba[3], L::set(0.0f));
    r = r + w * rgba[0];
    g = g + w * rgba[1];
    b = b + w * rgba[2];
    a = a + w;
}

inline uint64_t cycles() {
    return __rdtsc();
}

}  // namespace fathom::detail::FATHOM_KERNEL_NS
