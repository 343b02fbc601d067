#include <fathom/render/isa.h>

namespace fathom {

int default_packet_width(Isa isa) {
    switch (isa) {
    case Isa::Scalar: return 1;
    case Isa::Avx512: return 16;
    default: return 8;
    }
}

}  // namespace fathom
