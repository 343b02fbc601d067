#pragma once
/// Run-time choice of the SIMD instruction set (STYLE.md item 4), shared by the ray-casting
/// kernels and the codec's decoder builds. Each ISA's code is compiled in its own translation
/// unit (or function) with its own flags; the binary itself needs only x86-64.
#include <string>
#include <vector>

namespace fathom {

enum class Isa { Scalar, Sse42, Avx2, Avx512 };

/// "scalar", "sse42", "avx2" or "avx512".
const char* isa_name(Isa isa);
/// Parses an ISA name; InvalidArgument naming `source` for anything else.
Isa parse_isa(const std::string& name, const char* source = "FATHOM_ISA");
/// Whether this CPU can run `isa`'s kernels.
bool isa_supported(Isa isa);
/// Every ISA this CPU can run, scalar first.
std::vector<Isa> supported_isas();
/// The ISA the renderers and the codec use: FATHOM_ISA when set (InvalidArgument when unknown, Unsupported
/// when this CPU lacks it), otherwise the best this CPU supports. Read once per call.
Isa active_isa();

}  // namespace fathom
