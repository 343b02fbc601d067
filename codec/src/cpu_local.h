#pragma once
// Run-time CPU checks for the codec's builds beyond baseline x86-64. Private to codec/.

#include <cstdint>

namespace fathom::detail {

/// BMI1, BMI2 and LZCNT. The codec's extended builds are taken only where active_isa()
/// (fathom/core/isa.h) is AVX2 or above, so FATHOM_ISA=scalar or sse42 forces the baseline
/// code in the renderer and the codec alike.
bool cpu_has_bmi2();

/// The two builds of the inverse transform (wavelet_inverse_53 picks one), for tests.
void wavelet_inverse_53_baseline(int32_t* block, int n);
void wavelet_inverse_53_avx2(int32_t* block, int n);
/// The two builds of the forward transform (wavelet_forward_53 picks one), for tests.
void wavelet_forward_53_baseline(int32_t* block);
void wavelet_forward_53_avx2(int32_t* block);

}  // namespace fathom::detail
