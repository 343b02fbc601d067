// 5/3 lifting with whole-sample symmetric extension, as in JPEG 2000 Part 1 (Annex F).
// The y and z passes lift whole rows at once (n contiguous x values), which the compiler
// vectorizes; only the x pass works along single short lines.
#include <fathom/codec/wavelet.h>

#include <algorithm>
#include <cstring>

namespace fathom {

namespace {

constexpr int S = kBlockSize;

// Lifting in wrapping arithmetic: real data never comes near 2³¹, but a hostile stream can,
// and wrapping keeps that defined (C++20 integer conversions are modular).
inline int32_t add(int32_t a, int32_t b) { return int32_t(uint32_t(a) + uint32_t(b)); }
inline int32_t sub(int32_t a, int32_t b) { return int32_t(uint32_t(a) - uint32_t(b)); }
/// ⌊(a + b) / 2⌋ and ⌊(a + b + 2) / 4⌋, wrapping.
inline int32_t half(int32_t a, int32_t b) { return add(a, b) >> 1; }
inline int32_t quarter(int32_t a, int32_t b) { return add(add(a, b), 2) >> 2; }

/// One forward level along x of a contiguous line of even length n.
void forward_x(int32_t* x, int n) {
    const int h = n / 2;
    int32_t lo[S / 2], hi[S / 2];
    for (int i = 0; i < h; ++i) {
        const int32_t right = (2 * i + 2 < n) ? x[2 * i + 2] : x[2 * i];  // mirror
        hi[i] = sub(x[2 * i + 1], half(x[2 * i], right));
    }
    for (int i = 0; i < h; ++i) lo[i] = add(x[2 * i], quarter(i > 0 ? hi[i - 1] : hi[0], hi[i]));
    std::memcpy(x, lo, sizeof(int32_t) * size_t(h));
    std::memcpy(x + h, hi, sizeof(int32_t) * size_t(h));
}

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

/// One forward level across n rows (row i at base + i·stride), each n values long.
void forward_rows(int32_t* base, int n, int stride) {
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
        std::memcpy(row(i), lo[i], sizeof(int32_t) * size_t(n));
        std::memcpy(row(h + i), hi[i], sizeof(int32_t) * size_t(n));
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
        std::memcpy(row(2 * i), ev[i], sizeof(int32_t) * size_t(n));
        std::memcpy(row(2 * i + 1), od[i], sizeof(int32_t) * size_t(n));
    }
}

}  // namespace

void wavelet_forward_53(int32_t* b) {
    for (int n = S; n >= 2; n /= 2) {
        for (int z = 0; z < n; ++z)
            for (int y = 0; y < n; ++y) forward_x(b + (z * S + y) * S, n);
        for (int z = 0; z < n; ++z) forward_rows(b + z * S * S, n, S);       // along y
        for (int y = 0; y < n; ++y) forward_rows(b + y * S, n, S * S);       // along z
    }
}

namespace {

/// One inverse level from n/2 to n, with n a constant so the row copies and loops unroll
/// instead of calling memmove for a few dozen bytes.
template <int n>
void inverse_level(int32_t* b) {
    for (int y = 0; y < n; ++y) inverse_rows<n>(b + y * S, S * S);       // along z
    for (int z = 0; z < n; ++z) inverse_rows<n>(b + z * S * S, S);       // along y
    for (int z = 0; z < n; ++z)
        for (int y = 0; y < n; ++y) inverse_x<n>(b + (z * S + y) * S);
}

}  // namespace

void wavelet_inverse_53(int32_t* b, int target) {
    if (target >= 2) inverse_level<2>(b);
    if (target >= 4) inverse_level<4>(b);
    if (target >= 8) inverse_level<8>(b);
    if (target >= 16) inverse_level<16>(b);
}

}  // namespace fathom
