#include <fathom/render/isa.h>

namespace fathom {

int default_packet_width(Isa isa) {
    switch (isa) {
    case Isa::Scalar: return 1;
    // Two batches per step: 1.05-1.24× the frame rate of one for AVX2 and 1.05-1.18× for
    // AVX-512 (BENCHMARKS.md, "Session 22"); SSE4.2 at 16 and AVX2 at 32 were mixed.
    case Isa::Avx2:
        return 16;
    case Isa::Avx512:
        return 32;
    default: return 8;
    }
}

}  // namespace fathom
