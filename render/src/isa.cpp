#include <fathom/render/isa.h>

namespace fathom {

int default_packet_width(Isa isa) {
    switch (isa) {
    case Isa::Scalar: return 1;
    // Two batches per step for AVX-512: 1.05-1.18× the frame rate of one (BENCHMARKS.md,
    // "Session 22"). Four for AVX2: 1.11-1.16× on real CT at full resolution and 1.00-1.16× on
    // the full-body frames at 30:1 against two ("Session 24"). SSE4.2 at 16 was mixed.
    case Isa::Avx2:
        return 32;
    case Isa::Avx512:
        return 32;
    default: return 8;
    }
}

}  // namespace fathom
