#include <fathom/core/error.h>
#include <fathom/core/isa.h>

#include <cstdlib>

namespace fathom {

const char* isa_name(Isa isa) {
    switch (isa) {
    case Isa::Scalar: return "scalar";
    case Isa::Sse42: return "sse42";
    case Isa::Avx2: return "avx2";
    case Isa::Avx512: return "avx512";
    }
    return "?";
}

Isa parse_isa(const std::string& name, const char* source) {
    for (Isa i : {Isa::Scalar, Isa::Sse42, Isa::Avx2, Isa::Avx512})
        if (name == isa_name(i)) return i;
    FATHOM_THROW(InvalidArgument, "%s='%s': use scalar, sse42, avx2 or avx512", source,
                 name.c_str());
}

bool isa_supported(Isa isa) {
    __builtin_cpu_init();
    switch (isa) {
    case Isa::Scalar: return true;
    case Isa::Sse42: return __builtin_cpu_supports("sse4.2");
    case Isa::Avx2: return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    case Isa::Avx512:
        return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
               __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
    }
    return false;
}

std::vector<Isa> supported_isas() {
    std::vector<Isa> out;
    for (Isa i : {Isa::Scalar, Isa::Sse42, Isa::Avx2, Isa::Avx512})
        if (isa_supported(i)) out.push_back(i);
    return out;
}

Isa active_isa() {
    if (const char* env = std::getenv("FATHOM_ISA"); env && *env) {
        const Isa isa = parse_isa(env);
        FATHOM_THROW_IF(!isa_supported(isa), Unsupported,
                        "FATHOM_ISA=%s: this CPU lacks that instruction set; unset FATHOM_ISA or "
                        "choose a lower one",
                        env);
        return isa;
    }
    return supported_isas().back();
}

}  // namespace fathom
