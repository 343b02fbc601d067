#include "cpu_local.h"

#include <cstdlib>
#include <cstring>

namespace fathom::detail {

bool cpu_has_bmi2() {
    __builtin_cpu_init();
    return __builtin_cpu_supports("bmi") && __builtin_cpu_supports("bmi2") &&
           __builtin_cpu_supports("lzcnt");
}

bool cpu_has_avx2() {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2");
}

bool extended_isa_allowed() {
    const char* isa = std::getenv("FATHOM_ISA");
    return !(isa && (std::strcmp(isa, "scalar") == 0 || std::strcmp(isa, "sse42") == 0));
}

}  // namespace fathom::detail
