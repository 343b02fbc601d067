// White-box: the kernels' float sampler is the same function as the double-precision one the
// reference renderer uses (interblock.cpp), at every interpolation mode and mix of levels.
#define FATHOM_KERNEL_NS kernel_test
#include "../../render/src/ray_kernel_local.h"
#include "../../render/src/kernel_tables_local.h"

#include "test_util.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/phantom.h>
#include <fathom/render/interblock.h>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace fathom {

TEST(RayKernel, SamplerIsTheInterblockFunction) {
    PhantomSpec spec;
    spec.dims = {40, 36, 50};
    spec.spacing = {8, 8, 8};
    const std::string path = test::scratch_dir("kernel") + "/body.fvb";
    pack_volume(make_body_phantom(spec), path);
    const FvbReader r(path);
    const int lv[] = {0, 1, 2, 4, 8, 16, 16};
    LodSelection sel;
    sel.level.resize(r.block_count());
    sel.klass.assign(r.block_count(), BlockClass::Varying);
    sel.budget_bytes = size_t(1) << 40;
    for (size_t b = 0; b < r.block_count(); ++b) sel.level[b] = uint8_t(lv[(b * 5 + b / 3) % 7]);
    BlockPool pool(r);
    pool.apply(sel);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> ux(-1, 40), uy(-1, 36), uz(-1, 50);
    for (InterblockMode mode : {InterblockMode::Nearest, InterblockMode::Min, InterblockMode::Split,
                                InterblockMode::Max}) {
        const std::vector<detail::KernelBlock> blocks = detail::build_kernel_blocks(pool, mode);
        detail::KernelScene s;
        s.blocks = blocks.data();
        for (int a = 0; a < 3; ++a) {
            s.blocks_dim[a] = r.grid().blocks[a];
            s.dims[a] = r.geometry().dims[a];
        }
        s.stored_type = 1;
        s.slope = float(pool.rescale().slope);
        s.intercept = float(pool.rescale().intercept);
        s.interp = int(mode);
        double worst = 0;
        for (int i = 0; i < 20000; ++i) {
            const Vec3d p{ux(rng), uy(rng), uz(rng)};
            const float px = float(p.x), py = float(p.y), pz = float(p.z), mask = 1;
            float got = 0;
            uint64_t slow = 0;
            detail::kernel_test::sample_packet<detail::kernel_test::ScalarLanes, int16_t, 1>(
                s, &px, &py, &pz, &mask, &got, slow);
            const double want = sample_interblock(pool, Vec3d{px, py, pz}, mode);
            worst = std::max(worst, std::abs(got - want));
        }
        EXPECT_LT(worst, 0.05) << interblock_mode_name(mode);
    }
}

}  // namespace fathom
