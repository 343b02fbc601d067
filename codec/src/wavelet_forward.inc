// The forward 5/3 transform's templates, included after wavelet_inverse.inc (whose S and
// wrapping lifting steps they use) by wavelet.cpp (baseline x86-64) and wavelet_avx2.cpp
// (built with -mavx2), each inside its own namespace, under the same rules as that file: no
// includes, no standard-library templates. The includer declares kHasForwardX16 and, where it
// is true, forward_x16: a wider x step for 16-long lines. The y and z passes lift whole rows of n values,
// n a constant, which the compiler vectorizes to the build's width.

/// One forward level along x of a contiguous line of n values.
template <int n>
void forward_x(int32_t* x) {
    const int h = n / 2;
    int32_t lo[S / 2], hi[S / 2];
    for (int i = 0; i < h; ++i) {
        const int32_t right = (2 * i + 2 < n) ? x[2 * i + 2] : x[2 * i];  // mirror
        hi[i] = sub(x[2 * i + 1], half(x[2 * i], right));
    }
    for (int i = 0; i < h; ++i) lo[i] = add(x[2 * i], quarter(i > 0 ? hi[i - 1] : hi[0], hi[i]));
    __builtin_memcpy(x, lo, sizeof(int32_t) * h);
    __builtin_memcpy(x + h, hi, sizeof(int32_t) * h);
}

/// One forward level across n rows (row i at base + i·stride), each n values long.
template <int n>
void forward_rows(int32_t* base, int stride) {
    const int h = n / 2;
    int32_t lo[S / 2][S], hi[S / 2][S];
    auto row = [&](int i) { return base + i * stride; };
    for (int i = 0; i < h; ++i) {
        const int32_t* e = row(2 * i);
        const int32_t* o = row(2 * i + 1);
        const int32_t* r = row(2 * i + 2 < n ? 2 * i + 2 : 2 * i);
        for (int x = 0; x < n; ++x) hi[i][x] = sub(o[x], half(e[x], r[x]));
    }
    for (int i = 0; i < h; ++i) {
        const int32_t* e = row(2 * i);
        const int32_t* hp = hi[i > 0 ? i - 1 : 0];
        for (int x = 0; x < n; ++x) lo[i][x] = add(e[x], quarter(hp[x], hi[i][x]));
    }
    for (int i = 0; i < h; ++i) {
        __builtin_memcpy(row(i), lo[i], sizeof(int32_t) * n);
        __builtin_memcpy(row(h + i), hi[i], sizeof(int32_t) * n);
    }
}

/// One forward level from n to n/2: along x, then y, then z.
template <int n>
void forward_level(int32_t* b) {
    for (int z = 0; z < n; ++z)
        for (int y = 0; y < n; ++y) {
            if constexpr (n == 16 && kHasForwardX16) {
                forward_x16(b + (z * S + y) * S);  // the includer's wider line
            } else {
                forward_x<n>(b + (z * S + y) * S);
            }
        }
    for (int z = 0; z < n; ++z) forward_rows<n>(b + z * S * S, S);  // along y
    for (int y = 0; y < n; ++y) forward_rows<n>(b + y * S, S * S);  // along z
}

inline void forward_53(int32_t* b) {
    forward_level<16>(b);
    forward_level<8>(b);
    forward_level<4>(b);
    forward_level<2>(b);
}
