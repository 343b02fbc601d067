// 5/3 lifting with whole-sample symmetric extension, as in JPEG 2000 Part 1 (Annex F).
// The y and z passes lift whole rows at once (n contiguous x values), which the compiler
// vectorizes; the x pass of 8- and 16-long lines is SSE2 (AVX2 for 16 in wavelet_avx2.cpp).
#include "cpu_local.h"

#include <fathom/codec/wavelet.h>
#include <fathom/core/isa.h>

#include <emmintrin.h>

#include <algorithm>
#include <cstring>

namespace fathom {

namespace detail::baseline {
constexpr bool kHasInverseX16 = false;
inline void inverse_x16(int32_t*) {}
#include "wavelet_inverse.inc"
}  // namespace detail::baseline

namespace {

using namespace detail::baseline;  // S and the wrapping lifting steps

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

}  // namespace

void wavelet_forward_53(int32_t* b) {
    for (int n = S; n >= 2; n /= 2) {
        for (int z = 0; z < n; ++z)
            for (int y = 0; y < n; ++y) forward_x(b + (z * S + y) * S, n);
        for (int z = 0; z < n; ++z) forward_rows(b + z * S * S, n, S);  // along y
        for (int y = 0; y < n; ++y) forward_rows(b + y * S, n, S * S);  // along z
    }
}

namespace detail {

void wavelet_inverse_53_baseline(int32_t* b, int n) {
    baseline::inverse_53(b, n);
}

}  // namespace detail

void wavelet_inverse_53(int32_t* b, int target) {
    // 8-wide rows where the CPU has AVX2 (wavelet_avx2.cpp): 9 % off a full LIDC decode.
    static void (*const inverse)(int32_t*, int) =
        active_isa() >= Isa::Avx2
            ? &detail::wavelet_inverse_53_avx2
            : &detail::wavelet_inverse_53_baseline;
    inverse(b, target);
}

}  // namespace fathom
