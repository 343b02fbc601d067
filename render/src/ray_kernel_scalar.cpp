// The ray-casting kernels built for scalar (flags in render/CMakeLists.txt).
#define FATHOM_KERNEL_NS scalar
#include "ray_kernel_local.h"

namespace fathom::detail {

KernelTable kernels_scalar() {
    KernelTable t;
    t.trace[0] = &scalar::trace<scalar::ScalarLanes, 1>;
    t.trace[1] = &scalar::trace<scalar::ScalarLanes, 8>;
    t.trace[2] = &scalar::trace<scalar::ScalarLanes, 16>;
    return t;
}

}  // namespace fathom::detail
