// The ray-casting kernels built for avx512 (flags in render/CMakeLists.txt).
#define FATHOM_KERNEL_NS avx512
#define FATHOM_KERNEL_ARCH xsimd::avx512bw
#include "ray_kernel_local.h"

namespace fathom::detail {

KernelTable kernels_avx512() {
    KernelTable t;
    t.trace[1] = &avx512::trace<avx512::XsimdLanes<xsimd::fma3<xsimd::avx2>>, 8>;
    t.trace[2] = &avx512::trace<avx512::XsimdLanes<xsimd::avx512bw>, 16>;
    t.trace[3] = &avx512::trace<avx512::XsimdLanes<xsimd::avx512bw>, 32>;
    return t;
}

}  // namespace fathom::detail
