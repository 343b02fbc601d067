// The inverse 5/3 transform's templates. Included by wavelet.cpp (baseline x86-64) and by
// wavelet_avx2.cpp (built with -mavx2), each inside its own namespace, so nothing compiled
// for AVX2 is shared with the baseline path; no includes, no standard-library templates.
// The includer declares kHasInverseX16 and, where it is true, inverse_x16: one inverse x step
// of a 16-long line in SIMD.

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
            if constexpr (n == 16 && kHasInverseX16) {
                inverse_x16(b + (z * S + y) * S);  // the includer's SIMD line
            } else {
                inverse_x<n>(b + (z * S + y) * S);
            }
        }
}

inline void inverse_53(int32_t* b, int target) {
    if (target >= 2) inverse_level<2>(b);
    if (target >= 4) inverse_level<4>(b);
    if (target >= 8) inverse_level<8>(b);
    if (target >= 16) inverse_level<16>(b);
}
