// The 5/3 transforms built with -mavx2 -O2; wavelet_inverse_53 and wavelet_forward_53 call them
// only where the CPU has AVX2. The y and z passes are the shared templates, vectorized 8 wide by
// the compiler; the x pass of the 16³ step, a scalar loop there, is one line per register pair
// here.
#include "cpu_local.h"

#include <fathom/codec/wavelet.h>

#include <immintrin.h>

#include <cstddef>

namespace fathom::detail {

namespace avx2 {

constexpr bool kHasInverseX16 = true, kHasForwardX16 = true;
void inverse_x16(int32_t* x);
void forward_x16(int32_t* x);

#include "wavelet_inverse.inc"
// After the inverse templates, whose lifting steps it uses.
#include "wavelet_forward.inc"

/// A line of 16 in Mallat order (lo[0..7] then hi[0..7]) back to samples, as inverse_x<16>:
/// even[i] = lo[i] − ⌊(hi[i−1] + hi[i] + 2)/4⌋ with hi[−1] = hi[0], then
/// odd[i] = hi[i] + ⌊(even[i] + even[i+1])/2⌋ with even[8] = even[7], interleaved.
/// Wrapping adds and arithmetic shifts, as the scalar steps.
void inverse_x16(int32_t* x) {
    const __m256i lo = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(x));
    const __m256i hi = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(x + 8));
    const __m256i hp = _mm256_permutevar8x32_epi32(hi, _mm256_setr_epi32(0, 0, 1, 2, 3, 4, 5, 6));
    const __m256i ev = _mm256_sub_epi32(
        lo, _mm256_srai_epi32(_mm256_add_epi32(_mm256_add_epi32(hp, hi), _mm256_set1_epi32(2)), 2));
    const __m256i en = _mm256_permutevar8x32_epi32(ev, _mm256_setr_epi32(1, 2, 3, 4, 5, 6, 7, 7));
    const __m256i od = _mm256_add_epi32(hi, _mm256_srai_epi32(_mm256_add_epi32(ev, en), 1));
    const __m256i a = _mm256_unpacklo_epi32(ev, od);  // e0 o0 e1 o1 | e4 o4 e5 o5
    const __m256i b = _mm256_unpackhi_epi32(ev, od);  // e2 o2 e3 o3 | e6 o6 e7 o7
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(x), _mm256_permute2x128_si256(a, b, 0x20));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(x + 8), _mm256_permute2x128_si256(a, b, 0x31));
}

/// A line of 16 samples to Mallat order (lo[0..7] then hi[0..7]), as forward_x<16>:
/// hi[i] = odd[i] − ⌊(even[i] + even[i+1])/2⌋ with even[8] = even[7], then
/// lo[i] = even[i] + ⌊(hi[i−1] + hi[i] + 2)/4⌋ with hi[−1] = hi[0].
void forward_x16(int32_t* x) {
    const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(x));      // s0..s7
    const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(x + 8));  // s8..s15
    const __m256i take_even = _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7);
    const __m256i pa = _mm256_permutevar8x32_epi32(a, take_even);  // e0..e3 | o0..o3
    const __m256i pb = _mm256_permutevar8x32_epi32(b, take_even);  // e4..e7 | o4..o7
    const __m256i ev = _mm256_permute2x128_si256(pa, pb, 0x20);
    const __m256i od = _mm256_permute2x128_si256(pa, pb, 0x31);
    const __m256i en = _mm256_permutevar8x32_epi32(ev, _mm256_setr_epi32(1, 2, 3, 4, 5, 6, 7, 7));
    const __m256i hi = _mm256_sub_epi32(od, _mm256_srai_epi32(_mm256_add_epi32(ev, en), 1));
    const __m256i hp = _mm256_permutevar8x32_epi32(hi, _mm256_setr_epi32(0, 0, 1, 2, 3, 4, 5, 6));
    const __m256i lo = _mm256_add_epi32(
        ev, _mm256_srai_epi32(_mm256_add_epi32(_mm256_add_epi32(hp, hi), _mm256_set1_epi32(2)), 2));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(x), lo);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(x + 8), hi);
}

}  // namespace avx2

void wavelet_inverse_53_avx2(int32_t* b, int n) {
    avx2::inverse_53(b, n);
}

void wavelet_forward_53_avx2(int32_t* b) {
    avx2::forward_53(b);
}

}  // namespace fathom::detail
