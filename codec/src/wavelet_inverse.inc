// The inverse 5/3 transform's templates. Included by wavelet.cpp (baseline x86-64) and by
// wavelet_avx2.cpp (built with -mavx2), each inside its own namespace, so nothing compiled
// for AVX2 is shared with the baseline path; no includes (the includer brings <emmintrin.h>:
// SSE2 is baseline x86-64), no standard-library templates. The includer declares
// kHasInverseX16 and, where it is true, inverse_x16: a wider x step for 16-long lines.

inline constexpr int S = kBlockSize;

// Lifting in wrapping arithmetic: real data never comes near 2³¹, but a hostile stream can,
// and wrapping keeps that defined (C++20 integer conversions are modular).
inline int32_t add(int32_t a, int32_t b) { return int32_t(uint32_t(a) + uint32_t(b)); }
inline int32_t sub(int32_t a, int32_t b) { return int32_t(uint32_t(a) - uint32_t(b)); }
/// ⌊(a + b) / 2⌋ and ⌊(a + b + 2) / 4⌋, wrapping.
inline int32_t half(int32_t a, int32_t b) { return add(a, b) >> 1; }
inline int32_t quarter(int32_t a, int32_t b) { return add(add(a, b), 2) >> 2; }

template <int n>
void inverse_x(int32_t* x) {
    const int h = n / 2;
    int32_t ev[S / 2], od[S / 2];
    const int32_t* lo = x;
    const int32_t* hi = x + h;
    for (int i = 0; i < h; ++i) ev[i] = sub(lo[i], quarter(i > 0 ? hi[i - 1] : hi[0], hi[i]));
    for (int i = 0; i < h; ++i) od[i] = add(hi[i], half(ev[i], i + 1 < h ? ev[i + 1] : ev[i]));
    for (int i = 0; i < h; ++i) {
        x[2 * i] = ev[i];
        x[2 * i + 1] = od[i];
    }
}

/// The x step of an 8- or 16-long line in SSE2 registers of four, the same arithmetic as
/// inverse_x: even[i] = lo[i] − ⌊(hi[i−1] + hi[i] + 2)/4⌋ with hi[−1] = hi[0], then
/// odd[i] = hi[i] + ⌊(even[i] + even[i+1])/2⌋ with even[h] = even[h−1], interleaved.
inline __m128i even_step(__m128i lo, __m128i hi_prev, __m128i hi) {
    return _mm_sub_epi32(lo, _mm_srai_epi32(_mm_add_epi32(_mm_add_epi32(hi_prev, hi), _mm_set1_epi32(2)), 2));
}
inline __m128i odd_step(__m128i hi, __m128i ev, __m128i ev_next) {
    return _mm_add_epi32(hi, _mm_srai_epi32(_mm_add_epi32(ev, ev_next), 1));
}
inline __m128i load4(const int32_t* p) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p)); }
inline void store4(int32_t* p, __m128i v) { _mm_storeu_si128(reinterpret_cast<__m128i*>(p), v); }

inline void inverse_x8_sse2(int32_t* x) {
    const __m128i lo = load4(x), hi = load4(x + 4);
    const __m128i ev = even_step(lo, _mm_shuffle_epi32(hi, _MM_SHUFFLE(2, 1, 0, 0)), hi);
    const __m128i od = odd_step(hi, ev, _mm_shuffle_epi32(ev, _MM_SHUFFLE(3, 3, 2, 1)));
    store4(x, _mm_unpacklo_epi32(ev, od));
    store4(x + 4, _mm_unpackhi_epi32(ev, od));
}

inline void inverse_x16_sse2(int32_t* x) {
    const __m128i lo0 = load4(x), lo1 = load4(x + 4), hi0 = load4(x + 8), hi1 = load4(x + 12);
    // hi shifted one sample towards the end: [h0 h0 h1 h2], [h3 h4 h5 h6].
    const __m128i hp0 = _mm_shuffle_epi32(hi0, _MM_SHUFFLE(2, 1, 0, 0));
    const __m128i hp1 = _mm_or_si128(_mm_slli_si128(hi1, 4), _mm_srli_si128(hi0, 12));
    const __m128i ev0 = even_step(lo0, hp0, hi0), ev1 = even_step(lo1, hp1, hi1);
    // even shifted one sample towards the start: [e1 e2 e3 e4], [e5 e6 e7 e7].
    const __m128i en0 = _mm_or_si128(_mm_srli_si128(ev0, 4), _mm_slli_si128(ev1, 12));
    const __m128i en1 = _mm_shuffle_epi32(ev1, _MM_SHUFFLE(3, 3, 2, 1));
    const __m128i od0 = odd_step(hi0, ev0, en0), od1 = odd_step(hi1, ev1, en1);
    store4(x, _mm_unpacklo_epi32(ev0, od0));
    store4(x + 4, _mm_unpackhi_epi32(ev0, od0));
    store4(x + 8, _mm_unpacklo_epi32(ev1, od1));
    store4(x + 12, _mm_unpackhi_epi32(ev1, od1));
}

template <int n>
void inverse_rows(int32_t* base, int stride) {
    const int h = n / 2;
    int32_t ev[S / 2][S], od[S / 2][S];
    auto row = [&](int i) { return base + i * stride; };
    for (int i = 0; i < h; ++i) {
        const int32_t* l = row(i);
        const int32_t* hc = row(h + i);
        const int32_t* hp = row(h + (i > 0 ? i - 1 : 0));
        for (int x = 0; x < n; ++x) ev[i][x] = sub(l[x], quarter(hp[x], hc[x]));
    }
    for (int i = 0; i < h; ++i) {
        const int32_t* hc = row(h + i);
        const int32_t* en = ev[i + 1 < h ? i + 1 : i];
        for (int x = 0; x < n; ++x) od[i][x] = add(hc[x], half(ev[i][x], en[x]));
    }
    for (int i = 0; i < h; ++i) {
        __builtin_memcpy(row(2 * i), ev[i], sizeof(int32_t) * n);
        __builtin_memcpy(row(2 * i + 1), od[i], sizeof(int32_t) * n);
    }
}

/// One inverse level from n/2 to n, with n a constant so the row copies and loops unroll
/// instead of calling memmove for a few dozen bytes.
template <int n>
void inverse_level(int32_t* b) {
    for (int y = 0; y < n; ++y) inverse_rows<n>(b + y * S, S * S);       // along z
    for (int z = 0; z < n; ++z) inverse_rows<n>(b + z * S * S, S);       // along y
    for (int z = 0; z < n; ++z)
        for (int y = 0; y < n; ++y) {
            int32_t* line = b + (z * S + y) * S;
            if constexpr (n == 16 && kHasInverseX16) {
                inverse_x16(line);  // the includer's wider line
            } else if constexpr (n == 16) {
                inverse_x16_sse2(line);
            } else if constexpr (n == 8) {
                inverse_x8_sse2(line);
            } else {
                inverse_x<n>(line);
            }
        }
}

inline void inverse_53(int32_t* b, int target) {
    if (target >= 2) inverse_level<2>(b);
    if (target >= 4) inverse_level<4>(b);
    if (target >= 8) inverse_level<8>(b);
    if (target >= 16) inverse_level<16>(b);
}
