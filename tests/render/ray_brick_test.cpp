// White-box: what a lane reads while it marches through a block, through the block's brick
// (its copy with an apron from the neighbours) or without one, is the interblock function the
// reference renderer samples (interblock.cpp, in double), at the march's positions and at the
// gradients' (one voxel off, possibly outside the block).
#define FATHOM_KERNEL_NS brick_test
#include "../../render/src/kernel_tables_local.h"
#include "../../render/src/ray_kernel_local.h"

#include "render_test_util.h"

#include <fathom/codec/fvb.h>
#include <fathom/render/interblock.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <string>

namespace fathom {

namespace {

namespace k = detail::brick_test;

/// A kernel scene over a pool, with bricks of an apron of `apron` samples (2: a shaded
/// frame's, whose gradient positions reach further) or without (0), and one lane to march
/// with.
struct MarchView {
    detail::KernelBlockTable blocks;
    detail::KernelScene scene;
    std::unique_ptr<k::RayPacket<1>> P = std::make_unique<k::RayPacket<1>>();
    detail::KernelCounters counters;

    MarchView(const FvbReader& r, const BlockPool& pool, InterblockMode mode, int apron) {
        const bool bricks = apron > 0;
        detail::build_kernel_blocks(pool, mode, blocks);
        scene.blocks = blocks.data();
        for (int a = 0; a < 3; ++a) {
            scene.blocks_dim[a] = r.grid().blocks[a];
            scene.dims[a] = r.geometry().dims[a];
        }
        const VoxelType vt = r.stored_type();
        scene.stored_type = vt == VoxelType::UInt8 ? 0 : (vt == VoxelType::Int16 ? 1 : 2);
        scene.slope = float(pool.rescale().slope);
        scene.intercept = float(pool.rescale().intercept);
        scene.interp = int(mode);
        // A fresh epoch per view: a brick's content depends on the pool and the mode.
        static uint64_t epoch = 1000;
        scene.brick_epoch = bricks ? ++epoch : 0;
        scene.shade = apron == 2;
        detail::set_brick_apron(scene, bricks ? apron : 1);
        P->bricks = bricks ? &detail::thread_bricks(scene) : nullptr;
        P->blk_brick[0] = -1;
        P->dual[0].invalidate();
    }
    ~MarchView() { k::brick_release(*P, 0); }

    /// The lane enters the block at grid coordinates c.
    void enter(const Vec3i& c) {
        for (int a = 0; a < 3; ++a) P->cell[0][a] = c[a];
        const detail::KernelBlock& e =
            blocks[(size_t(c.z) * size_t(scene.blocks_dim[1]) + size_t(c.y)) *
                       size_t(scene.blocks_dim[0]) +
                   size_t(c.x)];
        k::cache_block(scene, *P, 0, e, counters);
    }
    /// The value the lane reads at p (index space) from the block it marches through.
    float operator()(const float p[3], bool marched) {
        const float mask = 1;
        float out = 0;
        uint64_t slow = 0;
        const auto run = [&](auto sample) {
            using T = decltype(sample);
            if (marched)
                k::sample_march<k::ScalarLanes, T, 1, true>(scene, *P, &p[0], &p[1], &p[2], &mask,
                                                            &out, slow);
            else
                k::sample_march<k::ScalarLanes, T, 1>(scene, *P, &p[0], &p[1], &p[2], &mask, &out,
                                                      slow);
        };
        if (scene.stored_type == 0)
            run(uint8_t{});
        else if (scene.stored_type == 1)
            run(int16_t{});
        else
            run(uint16_t{});
        return out;
    }
};

/// What the reference reads at p: the interblock function, but a ray marches a block that is
/// not resident as its mean (InterblockSampler::marched).
double expected(const BlockPool& pool, const Vec3d& p, InterblockMode mode, bool marched) {
    const Vec3i home = nearest_block(pool.grid(), p);
    const size_t b = pool.grid().index(home.x, home.y, home.z);
    if (marched && pool.level(b) == 0) return pool.mean(b);
    return sample_interblock(pool, p, mode);
}

/// Enters a lane into every resident block of `pool`, with its brick (of an apron of `apron`
/// samples, MarchView) and without, and checks
/// what it reads at `per_block` random march positions and at the gradients' positions one
/// voxel off on each axis against the reference, within `tolerance` (the float blend's
/// rounding: a left-out block stands for its mean rounded to a stored value, BlockPool::mean,
/// which a brick's apron holds exactly). Past the volume's last voxel, where the kernel and the
/// reference clamp a gradient's position differently, half a stored unit is allowed. Returns
/// the blocks whose bricks open a side, and in *banded those that serve a band beside a
/// closed side (KernelBlock::band_side).
int check_pool(const FvbReader& r, const BlockPool& pool, InterblockMode mode, int apron,
               int per_block, double tolerance, const std::string& what, std::mt19937& rng,
               int* banded = nullptr) {
    const BlockGrid& g = r.grid();
    // (One bricked view at a time: the views share this thread's brick cache.)
    MarchView bricked(r, pool, mode, apron), plain(r, pool, mode, 0);
    MarchView* views[2] = {&bricked, &plain};
    const char* view_name[2] = {apron == 2 ? " with shaded frames' bricks" : " with bricks",
                                " without bricks"};
    std::uniform_real_distribution<float> u(-0.5f, 15.5f);
    int opened = 0;
    for (size_t b = 0; b < g.count(); ++b) {
        if (pool.level(b) == 0) continue;
        opened += bricked.blocks[b].brick_open != 0;
        if (banded) *banded += bricked.blocks[b].band_side != 0;
        const Vec3i c = g.coord(b);
        for (MarchView* view : views) view->enter(c);
        for (int i = 0; i < per_block; ++i) {
            float p[3];
            for (int a = 0; a < 3; ++a)
                p[a] = std::min(float(c[a] * 16) + u(rng), float(g.dims[a] - 1));
            for (int q = 0; q < 7; ++q) {
                float s[3] = {p[0], p[1], p[2]};
                if (q > 0) s[(q - 1) / 2] += (q % 2) ? 1.0f : -1.0f;
                const bool marched = q == 0;
                const double want = expected(pool, Vec3d{s[0], s[1], s[2]}, mode, marched);
                const float got[2] = {bricked(s, marched), plain(s, marched)};
                bool inside = true;
                for (int a = 0; a < 3; ++a)
                    inside = inside && s[a] >= 0 && s[a] <= float(g.dims[a] - 1);
                const double allowed = inside ? tolerance : std::max(tolerance, 0.51);
                for (int v = 0; v < 2; ++v) {
                    EXPECT_NEAR(got[v], want, allowed)
                        << what << " " << interblock_mode_name(mode) << view_name[v] << ", block "
                        << c.x << "," << c.y << "," << c.z << " (level " << pool.level(b)
                        << ", open " << int(bricked.blocks[b].brick_open) << ") at " << s[0] << ","
                        << s[1] << "," << s[2] << (marched ? " marched" : " gradient");
                    if (std::abs(got[v] - want) > allowed) return opened;  // one report
                }
            }
        }
    }
    return opened;
}

}  // namespace

TEST(RayBrick, MarchAndGradientSamplesAreTheInterblockFunction) {
    // Blocks at mixed levels, some at one level over whole neighbourhoods (their bricks open
    // sides), some not resident; a volume whose edge blocks are cut short.
    const FvbReader r(
        test::packed_phantom({72, 68, 70}, {8, 8, 8}, test::scratch_dir("brick") + "/mixed.fvb"));
    const BlockGrid& g = r.grid();
    std::mt19937 rng(5);
    // Nearest-block access opens a level-16 brick's sides toward coarse blocks too, its apron
    // holding their nearest samples.
    for (InterblockMode mode : {InterblockMode::Nearest, InterblockMode::Min, InterblockMode::Split,
                                InterblockMode::Max}) {
        for (int pattern = 0; pattern < 4; ++pattern) {
            const int coarse[4] = {4, 2, 8, 1};
            BlockPool pool(r);
            pool.apply(test::fixed_levels(r, [&](size_t b) {
                const Vec3i c = g.coord(b);
                // Slabs of one level, with a few blocks not resident and a few at another level.
                const int h = (c.x * 7 + c.y * 3 + c.z * 5 + pattern) % 11;
                if (h == 0) return 0;
                if (h == 1) return 16;
                if (h == 2) return 1;
                return c.z < 2 ? coarse[pattern] : 16;
            }));
            for (int apron : {1, 2}) {
                int banded = 0;
                const int opened = check_pool(r, pool, mode, apron, 300, 0.05,
                                              "pattern " + std::to_string(pattern), rng, &banded);
                if (mode == InterblockMode::Max || mode == InterblockMode::Nearest) {
                    EXPECT_GT(opened, 0) << "no brick opened a side";
                }
                // Level-16 blocks beside coarse ones keep closed sides toward level-16 face
                // neighbours, which bands serve, in shaded frames' bricks too (nearest opens
                // every side instead).
                if (mode != InterblockMode::Nearest) {
                    EXPECT_GT(banded, 0) << "no brick served a band, pattern " << pattern;
                }
            }
        }
    }
}

TEST(RayBrick, CoarseRealCtPoolsReadTheInterblockFunction) {
    // The pools the LOD selection makes of a real CT at 64 KiB and 1 MiB: coarse blocks beside
    // blocks left out and blocks at other levels, where `max` bricks open sides beside air.
    FATHOM_REQUIRE_DATA(path, "lidc_chest_ct_dicom");
    const std::string fvb = test::scratch_dir("brick") + "/lidc.fvb";
    pack_volume(read_volume(path), fvb);
    const FvbReader r(fvb);
    std::mt19937 rng(9);
    for (const char* preset : {"skin", "bodybag"})
        for (size_t budget : {size_t(64) << 10, size_t(1) << 20}) {
            const TransferFunction tf = TransferFunction::preset(preset);
            BlockPool pool(r);
            pool.apply(test::select(r, tf, LodStrategy::Tf, budget));
            for (int apron : {1, 2}) {
                int banded = 0;
                const int opened =
                    check_pool(r, pool, InterblockMode::Max, apron, 20, 0.05,
                               std::string(preset) + " " + std::to_string(budget), rng, &banded);
                EXPECT_GT(opened, 1000) << preset << " " << budget;
                EXPECT_GT(banded, 100) << preset << " " << budget;
            }
        }
}

}  // namespace fathom
