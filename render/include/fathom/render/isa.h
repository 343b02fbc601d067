#pragma once
/// Run-time choice of the SIMD instruction set the ray-casting kernels use (STYLE.md item 4).
/// Each ISA's kernels are compiled in their own translation unit with their own flags; the
/// binary itself needs only x86-64.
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
/// The ISA the renderers use: FATHOM_ISA when set (InvalidArgument when unknown, Unsupported
/// when this CPU lacks it), otherwise the best this CPU supports. Read once per call.
Isa active_isa();
/// Packet width (rays per packet) the kernels default to for `isa`: 1 for scalar, 8 for SSE4.2
/// and AVX2, 16 for AVX-512.
int default_packet_width(Isa isa);

}  // namespace fathom
