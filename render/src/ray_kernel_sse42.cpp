// The ray-casting kernels built for sse42 (flags in render/CMakeLists.txt).
#define FATHOM_KERNEL_NS sse42
#define FATHOM_KERNEL_ARCH xsimd::sse4_2
#include "ray_kernel_local.h"

namespace fathom::detail {

KernelTable kernels_sse42() {
    KernelTable t;
    t.trace[1] = &sse42::trace<sse42::XsimdLanes<xsimd::sse4_2>, 8>;
    t.trace[2] = &sse42::trace<sse42::XsimdLanes<xsimd::sse4_2>, 16>;
    return t;
}

}  // namespace fathom::detail
