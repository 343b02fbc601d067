// The coefficient decoder, built twice: for baseline x86-64 and, under a function-level target
// pragma rather than file-wide flags, with BMI1/BMI2/LZCNT. The templates in block_decode.inc
// land in a separate namespace for each build, so nothing compiled with the extra instructions
// is shared with the baseline path; the standard library's inline helpers keep their default
// target and are inlined into both.
#include "block_decode_local.h"

#include "bitstream_local.h"
#include "block_model_local.h"
#include "cpu_local.h"

#include <fathom/core/isa.h>

#include <cstdlib>
#include <cstring>

namespace fathom::detail {

namespace baseline {
#include "block_decode.inc"
}  // namespace baseline

#pragma GCC push_options
#pragma GCC target("bmi,bmi2,lzcnt")
namespace bmi2 {
#include "block_decode.inc"
}  // namespace bmi2
#pragma GCC pop_options

bool decode_levels_baseline(const uint8_t* data, const LevelEnds& ends, int qstep, int top,
                            int32_t* c) {
    return baseline::decode_levels(data, ends, qstep, top, c);
}

#pragma GCC push_options
#pragma GCC target("bmi,bmi2,lzcnt")
bool decode_levels_bmi2(const uint8_t* data, const LevelEnds& ends, int qstep, int top,
                        int32_t* c) {
    return bmi2::decode_levels(data, ends, qstep, top, c);
}
#pragma GCC pop_options

DecodeLevelsFn active_decode_levels() {
    static const DecodeLevelsFn fn = [] {
        return active_isa() >= Isa::Avx2 && cpu_has_bmi2() ? &decode_levels_bmi2
                                                        : &decode_levels_baseline;
    }();
    return fn;
}

}  // namespace fathom::detail
