#pragma once
/// The renderers' side of the ISA choice (fathom/core/isa.h): packet widths.
#include <fathom/core/isa.h>

#include <vector>

namespace fathom {

/// Packet width (rays per packet) the kernels default to for `isa`: 1 for scalar, 8 for SSE4.2,
/// 16 for AVX2 and 32 for AVX-512 (two register batches per step).
int default_packet_width(Isa isa);
/// The packet widths the kernels of `isa` are built for, ascending: 1, 8 and 16 for scalar;
/// 8 and 16 for SSE4.2 and AVX2; 8, 16 and 32 for AVX-512.
std::vector<int> packet_widths(Isa isa);

}  // namespace fathom
