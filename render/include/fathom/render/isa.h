#pragma once
/// The renderers' side of the ISA choice (fathom/core/isa.h): packet widths.
#include <fathom/core/isa.h>

namespace fathom {

/// Packet width (rays per packet) the kernels default to for `isa`: 1 for scalar, 8 for SSE4.2,
/// 16 for AVX2 (two 8-lane batches per step) and AVX-512.
int default_packet_width(Isa isa);

}  // namespace fathom
