#include "cpu_local.h"

#include <cpuid.h>

namespace fathom::detail {

bool cpu_has_bmi2() {
    __builtin_cpu_init();
    // LZCNT is CPUID 0x80000001 ECX bit 5; clang's __builtin_cpu_supports has no name for it.
    unsigned a = 0, b = 0, c = 0, d = 0;
    const bool lzcnt = __get_cpuid(0x80000001u, &a, &b, &c, &d) && (c & (1u << 5));
    return __builtin_cpu_supports("bmi") && __builtin_cpu_supports("bmi2") && lzcnt;
}

}  // namespace fathom::detail
