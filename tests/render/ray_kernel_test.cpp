// White-box: the kernels' float sampler is the same function as the double-precision one the
// reference renderer uses (interblock.cpp), at every interpolation mode and mix of levels.
#define FATHOM_KERNEL_NS kernel_test
#include "../../render/src/ray_interblock_local.h"
#include "../../render/src/kernel_tables_local.h"

#include "render_test_util.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/phantom.h>
#include <fathom/render/interblock.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace fathom {

namespace {

/// A kernel scene over a pool, as the fast renderer builds it.
struct KernelView {
    detail::KernelBlockTable blocks;
    detail::KernelScene scene;
    KernelView(const FvbReader& r, const BlockPool& pool, InterblockMode mode) {
        detail::build_kernel_blocks(pool, mode, blocks);
        scene.blocks = blocks.data();
        for (int a = 0; a < 3; ++a) {
            scene.blocks_dim[a] = r.grid().blocks[a];
            scene.dims[a] = r.geometry().dims[a];
        }
        scene.stored_type = 1;
        scene.slope = float(pool.rescale().slope);
        scene.intercept = float(pool.rescale().intercept);
        scene.interp = int(mode);
    }
    float operator()(float x, float y, float z) const {
        const float mask = 1;
        float out = 0;
        uint64_t slow = 0;
        detail::kernel_test::sample_packet<detail::kernel_test::ScalarLanes, int16_t, 1>(scene, &x, &y, &z, &mask,
                                                                                       &out, slow);
        return out;
    }
    /// Eight positions at once through the same sampler (the lanes blend together).
    void packet(const float* x, const float* y, const float* z, float* out) const {
        const float mask[8] = {1, 1, 1, 1, 1, 1, 1, 1};
        uint64_t slow = 0;
        detail::kernel_test::sample_packet<detail::kernel_test::ScalarLanes, int16_t, 8>(scene, x, y, z, mask, out,
                                                                                       slow);
    }
    /// One lane through interblock_value itself, not the lane-parallel blend.
    float one_by_one(float x, float y, float z) const {
        detail::kernel_test::Corners<int16_t, 1> k;
        uint64_t slow = 0;
        detail::kernel_test::fetch_lane<int16_t, 1>(scene, x, y, z, k, 0, slow);
        float out = 0;
        detail::kernel_test::blend_corners<detail::kernel_test::ScalarLanes, int16_t, 1>(scene, k, &out);
        return out;
    }
};

}  // namespace

TEST(RayKernel, SamplerIsContinuousAcrossFacesAtEveryPairOfLevels) {
    // The kernel's float sampler, C⁰ as the reference's: sampled ε apart along lines that cross
    // block faces, it moves by at most (value range / smallest blend gap) · ε, plus float noise.
    const std::string path = test::scratch_dir("kernel") + "/smooth.fvb";
    pack_volume(test::smooth_volume(), path);
    const FvbReader r(path);
    const float eps = 2e-3f;
    for (int la : {1, 2, 4, 8, 16})
        for (int lb : {1, 2, 4, 8, 16}) {
            const int lv[8] = {la, lb, lb, la, lb, la, la, lb};
            BlockPool pool(r);
            pool.apply(test::fixed_levels(r, [&](size_t b) { return lv[b % 8]; }));
            for (InterblockMode mode : {InterblockMode::Min, InterblockMode::Split, InterblockMode::Max}) {
                const KernelView sample(r, pool, mode);
                for (int axis = 0; axis < 3; ++axis)
                    for (const Vec3d& p0 : {Vec3d(5.3, 7.1, 9.7), Vec3d(15.6, 15.4, 15.7), Vec3d(3.2, 15.5, 22.9)}) {
                        float p[3] = {float(p0.x), float(p0.y), float(p0.z)};
                        p[axis] = 0;
                        float prev = sample(p[0], p[1], p[2]), worst = 0;
                        for (float t = eps; t <= 31.0f; t += eps) {
                            p[axis] = t;
                            const float cur = sample(p[0], p[1], p[2]);
                            worst = std::max(worst, std::abs(cur - prev));
                            prev = cur;
                        }
                        ASSERT_LT(worst, 2000.0f * eps / 0.5f + 0.05f)
                            << interblock_mode_name(mode) << " levels " << la << "/" << lb << " axis " << axis;
                    }
            }
        }
}

TEST(RayKernel, SamplerIsTheInterblockFunction) {
    const FvbReader r(test::packed_phantom({40, 36, 50}, {8, 8, 8}, test::scratch_dir("kernel") + "/body.fvb"));
    const int lv[] = {0, 1, 2, 4, 8, 16, 16};
    BlockPool pool(r);
    pool.apply(test::fixed_levels(r, [&](size_t b) { return lv[(b * 5 + b / 3) % 7]; }));
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> ux(-1, 40), uy(-1, 36), uz(-1, 50);
    for (InterblockMode mode : {InterblockMode::Nearest, InterblockMode::Min, InterblockMode::Split,
                                InterblockMode::Max}) {
        const KernelView sample(r, pool, mode);
        double worst = 0;
        for (int i = 0; i < 20000; ++i) {
            const Vec3d p{ux(rng), uy(rng), uz(rng)};
            const float px = float(p.x), py = float(p.y), pz = float(p.z);
            const float got = sample(px, py, pz);
            const double want = sample_interblock(pool, Vec3d{px, py, pz}, mode);
            worst = std::max(worst, std::abs(got - want));
            // The lane-parallel blend is interblock_value's arithmetic in its order: bit for bit.
            ASSERT_EQ(got, sample.one_by_one(px, py, pz)) << interblock_mode_name(mode) << " at " << px << "," << py << "," << pz;
        }
        EXPECT_LT(worst, 0.05) << interblock_mode_name(mode);
        // Eight lanes at mixed positions (some blending, some not) give each lane's own value.
        for (int i = 0; i < 2000; ++i) {
            float x[8], y[8], z[8], out[8];
            for (int l = 0; l < 8; ++l) {
                x[l] = float(ux(rng));
                y[l] = float(uy(rng));
                z[l] = float(uz(rng));
            }
            sample.packet(x, y, z, out);
            for (int l = 0; l < 8; ++l) ASSERT_EQ(out[l], sample(x[l], y[l], z[l])) << interblock_mode_name(mode);
        }
    }
}

}  // namespace fathom

namespace fathom {

TEST(RayKernel, UniformLevelCellsAreTheInterblockFunction) {
    // Every block at one level: each dual cell takes uniform_value (one trilinear sample over
    // the blocks' common sample grid), which must be the general max blend (the reference's,
    // in double) up to float rounding, on a volume whose y and z edge blocks are cut short.
    const FvbReader r(test::packed_phantom({40, 36, 50}, {8, 8, 8},
                                           test::scratch_dir("kernel") + "/uniform.fvb"));
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> ux(-1, 40), uy(-1, 36), uz(-1, 50);
    for (int level : {1, 2, 4, 8}) {
        BlockPool pool(r);
        pool.apply(test::fixed_levels(r, [&](size_t) { return level; }));
        const KernelView sample(r, pool, InterblockMode::Max);
        double worst = 0;
        for (int i = 0; i < 20000; ++i) {
            const float px = float(ux(rng)), py = float(uy(rng)), pz = float(uz(rng));
            const double want = sample_interblock(pool, Vec3d{px, py, pz}, InterblockMode::Max);
            worst = std::max(worst, std::abs(sample(px, py, pz) - want));
            ASSERT_EQ(sample(px, py, pz), sample.one_by_one(px, py, pz)) << "level " << level;
        }
        EXPECT_LT(worst, 0.05) << "level " << level;
    }
}

}  // namespace fathom

namespace fathom {

TEST(RayKernel, InterblockLanesFollowTheirCopyOfTheCell) {
    // A lane's DualCell may serve another of its positions between two blends (fetch_lane,
    // gradient samples) while its struct-of-arrays copy still holds the cell of the next one.
    // The blend must take the path of that cell: uniform (z blocks 0 and 1 at level 4) or
    // general (z blocks 1 and 2 at levels 4 and 8), whatever the DualCell last held.
    const FvbReader r(
        test::packed_phantom({40, 36, 50}, {8, 8, 8}, test::scratch_dir("kernel") + "/stale.fvb"));
    BlockPool pool(r);
    pool.apply(test::fixed_levels(r, [&](size_t b) { return r.grid().coord(b).z >= 2 ? 8 : 4; }));
    const KernelView view(r, pool, InterblockMode::Max);
    namespace k = detail::kernel_test;
    const float uniform_p[3] = {15.8f, 15.9f, 15.7f}, mixed_p[3] = {15.8f, 15.9f, 31.7f};
    for (const auto& [first, other] :
         {std::pair{uniform_p, mixed_p}, std::pair{mixed_p, uniform_p}}) {
        k::DualCell dual[1];
        dual[0].invalidate();
        k::DualCellLanes<1> cells;
        k::DeferredLane lane[1];
        auto blend = [&](const float* p) {
            for (int a = 0; a < 3; ++a) {
                lane[0].p[a] = p[a];
                lane[0].home[a] = int(p[a]) / 16;
            }
            float value = 0;
            k::interblock_lanes<k::ScalarLanes, int16_t, 1>(view.scene, lane, 1u, dual, cells,
                                                            &value);
            return value;
        };
        const double want =
            sample_interblock(pool, Vec3d{first[0], first[1], first[2]}, InterblockMode::Max);
        EXPECT_NEAR(blend(first), want, 0.05);
        k::update_dual_cell(view.scene, other,
                            dual[0]);  // the DualCell moves on; the copy does not
        EXPECT_NEAR(blend(first), want, 0.05) << "after the lane's DualCell held another cell";
    }
}

TEST(RayKernel, OctantRunsAreTheLargestEmptyCubesAheadOfEachBlock) {
    // Against the definition: for each octant of directions, the side of the largest cube
    // with the block as its first corner and reaching along the octant that holds no needed
    // block, capped at 255. Grids one block thin, longer than the cap, with no needed block at
    // all, and random ones.
    std::mt19937 rng(5);
    struct Case {
        int nx, ny, nz;
        double density;
    };
    for (const Case c :
         {Case{1, 1, 1, 0.0}, Case{1, 1, 1, 1.0}, Case{300, 1, 1, 0.0}, Case{300, 1, 2, 0.002},
          Case{1, 7, 9, 0.1}, Case{2, 3, 1, 0.3}, Case{9, 8, 7, 0.0}, Case{9, 8, 7, 0.01},
          Case{32, 32, 40, 0.002}, Case{17, 5, 23, 0.05}, Case{6, 6, 6, 0.5}}) {
        const size_t n = size_t(c.nx) * size_t(c.ny) * size_t(c.nz);
        std::vector<uint8_t> need(n), run;
        std::vector<int> needed;
        for (size_t b = 0; b < n; ++b) {
            need[b] = std::uniform_real_distribution<double>(0, 1)(rng) < c.density;
            if (need[b]) needed.push_back(int(b));
        }
        if (c.nx == 300 && c.nz == 1) {
            need[0] = 1;  // distances past the cap along one row
            needed.push_back(0);
        }
        detail::octant_runs(need, c.nx, c.ny, c.nz, run);
        ASSERT_EQ(run.size(), 8 * n);
        for (int o = 0; o < 8; ++o) {
            const int sign[3] = {(o & 1) ? -1 : 1, (o & 2) ? -1 : 1, (o & 4) ? -1 : 1};
            for (size_t b = 0; b < n; ++b) {
                const int p[3] = {int(b) % c.nx, int(b) / c.nx % c.ny, int(b) / (c.nx * c.ny)};
                int want = 255;  // a cube of side h + 1 holds q ahead when its reach is h
                for (int q : needed) {
                    const int d[3] = {sign[0] * (q % c.nx - p[0]),
                                      sign[1] * (q / c.nx % c.ny - p[1]),
                                      sign[2] * (q / (c.nx * c.ny) - p[2])};
                    if (d[0] >= 0 && d[1] >= 0 && d[2] >= 0)
                        want = std::min(want, std::max({d[0], d[1], d[2]}));
                }
                ASSERT_EQ(int(run[size_t(o) * n + b]), want)
                    << c.nx << "x" << c.ny << "x" << c.nz << " octant " << o << " block " << p[0]
                    << "," << p[1] << "," << p[2];
            }
        }
    }
}

}  // namespace fathom
