// 5/3 lifting with whole-sample symmetric extension, as in JPEG 2000 Part 1 (Annex F).
#include <fathom/codec/wavelet.h>

#include <algorithm>

namespace fathom {

namespace {

constexpr int S = kBlockSize;

inline int32_t floor_div2(int32_t v) { return v >> 1; }  // arithmetic shift = floor
inline int32_t floor_div4(int32_t v) { return v >> 2; }

/// One level on a line of even length n (stride apart): low-pass to the first n/2 slots,
/// high-pass to the last n/2.
void forward_line(int32_t* x, int n, int stride, int32_t* tmp) {
    const int h = n / 2;
    for (int i = 0; i < n; ++i) tmp[i] = x[i * stride];
    int32_t* lo = tmp + n;
    int32_t* hi = tmp + n + h;
    for (int i = 0; i < h; ++i) {
        const int32_t right = (2 * i + 2 < n) ? tmp[2 * i + 2] : tmp[2 * i];  // mirror
        hi[i] = tmp[2 * i + 1] - floor_div2(tmp[2 * i] + right);
    }
    for (int i = 0; i < h; ++i) {
        const int32_t left = i > 0 ? hi[i - 1] : hi[0];
        lo[i] = tmp[2 * i] + floor_div4(left + hi[i] + 2);
    }
    for (int i = 0; i < h; ++i) {
        x[i * stride] = lo[i];
        x[(h + i) * stride] = hi[i];
    }
}

void inverse_line(int32_t* x, int n, int stride, int32_t* tmp) {
    const int h = n / 2;
    const int32_t* src_lo = tmp + n;
    int32_t* lo = tmp + n;
    int32_t* hi = tmp + n + h;
    for (int i = 0; i < h; ++i) {
        lo[i] = x[i * stride];
        hi[i] = x[(h + i) * stride];
    }
    (void)src_lo;
    for (int i = 0; i < h; ++i) {
        const int32_t left = i > 0 ? hi[i - 1] : hi[0];
        tmp[2 * i] = lo[i] - floor_div4(left + hi[i] + 2);
    }
    for (int i = 0; i < h; ++i) {
        const int32_t right = (2 * i + 2 < n) ? tmp[2 * i + 2] : tmp[2 * i];
        tmp[2 * i + 1] = hi[i] + floor_div2(tmp[2 * i] + right);
    }
    for (int i = 0; i < n; ++i) x[i * stride] = tmp[i];
}

}  // namespace

void wavelet_forward_53(int32_t* b) {
    int32_t tmp[3 * S];
    for (int n = S; n >= 2; n /= 2) {
        for (int z = 0; z < n; ++z)
            for (int y = 0; y < n; ++y) forward_line(b + (z * S + y) * S, n, 1, tmp);
        for (int z = 0; z < n; ++z)
            for (int x = 0; x < n; ++x) forward_line(b + z * S * S + x, n, S, tmp);
        for (int y = 0; y < n; ++y)
            for (int x = 0; x < n; ++x) forward_line(b + y * S + x, n, S * S, tmp);
    }
}

void wavelet_inverse_53(int32_t* b, int target) {
    int32_t tmp[3 * S];
    for (int n = 2; n <= std::min(target, S); n *= 2) {
        for (int y = 0; y < n; ++y)
            for (int x = 0; x < n; ++x) inverse_line(b + y * S + x, n, S * S, tmp);
        for (int z = 0; z < n; ++z)
            for (int x = 0; x < n; ++x) inverse_line(b + z * S * S + x, n, S, tmp);
        for (int z = 0; z < n; ++z)
            for (int y = 0; y < n; ++y) inverse_line(b + (z * S + y) * S, n, 1, tmp);
    }
}

}  // namespace fathom
