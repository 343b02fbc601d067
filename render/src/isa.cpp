#include <fathom/render/isa.h>

namespace fathom {

int default_packet_width(Isa isa) {
    switch (isa) {
    case Isa::Scalar: return 1;
    // AVX2 too: two 8-lane batches per step gave 1.05-1.24× the frame rate of one
    // (BENCHMARKS.md, "Session 22"); SSE4.2 at 16 was mixed.
    case Isa::Avx2:
    case Isa::Avx512: return 16;
    default: return 8;
    }
}

}  // namespace fathom
