#pragma once
// The coefficient decoder in two builds, chosen at run time. Private to codec/.
#include "cpu_local.h"

#include <fathom/codec/block_codec.h>

#include <cstdint>

namespace fathom::detail {

/// Decodes the detail levels 1 … top (an index into kBlockLevels) of a block stream into c
/// (Mallat layout); the DC and the inverse wavelet are the caller's. False on a corrupt stream.
using DecodeLevelsFn = bool (*)(const uint8_t* data, const LevelEnds& ends, int qstep, int top,
                                int32_t* c);

/// Baseline x86-64.
bool decode_levels_baseline(const uint8_t* data, const LevelEnds& ends, int qstep, int top,
                            int32_t* c);
/// Compiled with BMI1, BMI2 and LZCNT (flag-free shifts, bit counts without the zero test):
/// only for CPUs that have all three.
bool decode_levels_bmi2(const uint8_t* data, const LevelEnds& ends, int qstep, int top, int32_t* c);

/// The build decode_block uses: BMI2 where the CPU has it and active_isa() is AVX2 or above
/// (so FATHOM_ISA=scalar or sse42 forces the baseline here as in the renderer).
DecodeLevelsFn active_decode_levels();

}  // namespace fathom::detail
