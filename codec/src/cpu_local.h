#pragma once
// Run-time CPU checks for the codec's builds beyond baseline x86-64. Private to codec/.

#include <cstdint>

namespace fathom::detail {

bool cpu_has_bmi2();  ///< BMI1, BMI2 and LZCNT
bool cpu_has_avx2();
/// False when FATHOM_ISA names scalar or sse42 (the renderer's variable, so one setting forces
/// the baseline code everywhere, for testing and for comparing paths).
bool extended_isa_allowed();

/// The two builds of the inverse transform (wavelet_inverse_53 picks one), for tests.
void wavelet_inverse_53_baseline(int32_t* block, int n);
void wavelet_inverse_53_avx2(int32_t* block, int n);

}  // namespace fathom::detail
