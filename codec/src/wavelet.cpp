// 5/3 lifting with whole-sample symmetric extension, as in JPEG 2000 Part 1 (Annex F).
// The y and z passes lift whole rows at once (n contiguous x values), which the compiler
// vectorizes; the inverse x pass of 8- and 16-long lines is SSE2 (AVX2 for 16 in
// wavelet_avx2.cpp). Both transforms have an AVX2 build there, picked at run time.
#include "cpu_local.h"

#include <fathom/codec/wavelet.h>
#include <fathom/core/isa.h>

#include <emmintrin.h>

namespace fathom {

namespace detail::baseline {
constexpr bool kHasInverseX16 = false, kHasForwardX16 = false;
inline void inverse_x16(int32_t*) {}
inline void forward_x16(int32_t*) {}
#include "wavelet_inverse.inc"
// After the inverse templates, whose lifting steps it uses.
#include "wavelet_forward.inc"
}  // namespace detail::baseline

namespace detail {

void wavelet_inverse_53_baseline(int32_t* b, int n) {
    baseline::inverse_53(b, n);
}

void wavelet_forward_53_baseline(int32_t* b) {
    baseline::forward_53(b);
}

}  // namespace detail

void wavelet_forward_53(int32_t* b) {
    // Rows 8 wide where the CPU has AVX2 (wavelet_avx2.cpp).
    static void (*const forward)(int32_t*) = active_isa() >= Isa::Avx2
                                                 ? &detail::wavelet_forward_53_avx2
                                                 : &detail::wavelet_forward_53_baseline;
    forward(b);
}

void wavelet_inverse_53(int32_t* b, int target) {
    // 8-wide rows where the CPU has AVX2 (wavelet_avx2.cpp): 9 % off a full LIDC decode.
    static void (*const inverse)(int32_t*, int) =
        active_isa() >= Isa::Avx2
            ? &detail::wavelet_inverse_53_avx2
            : &detail::wavelet_inverse_53_baseline;
    inverse(b, target);
}

}  // namespace fathom
