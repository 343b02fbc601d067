// The ray-casting kernels built for avx2 (flags in render/CMakeLists.txt).
#define FATHOM_KERNEL_NS avx2
#define FATHOM_KERNEL_ARCH xsimd::fma3<xsimd::avx2>
#include "ray_kernel_local.h"

namespace fathom::detail {

KernelTable kernels_avx2() {
    KernelTable t;
    t.trace[1] = &avx2::trace<avx2::XsimdLanes<xsimd::fma3<xsimd::avx2>>, 8>;
    t.trace[2] = &avx2::trace<avx2::XsimdLanes<xsimd::fma3<xsimd::avx2>>, 16>;
    t.trace[3] = &avx2::trace<avx2::XsimdLanes<xsimd::fma3<xsimd::avx2>>, 32>;
    return t;
}

}  // namespace fathom::detail
