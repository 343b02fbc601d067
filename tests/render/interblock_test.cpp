// Interblock interpolation: C⁰ continuity across faces at every pair of levels, agreement
// with trilinear at full resolution, and fewer seams than nearest-block access.
#include "render_test_util.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/phantom.h>
#include <fathom/render/block_pool.h>
#include <fathom/render/compare.h>
#include <fathom/render/interblock.h>
#include <fathom/render/reference_renderer.h>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace fathom {

namespace {

/// A smooth field over 2×2×2 blocks, packed once.
const std::string& smooth_fvb() {
    static const std::string path = [] {
        const std::string p = test::scratch_dir("ib") + "/smooth.fvb";
        pack_volume(test::smooth_volume(), p);
        return p;
    }();
    return path;
}

LodSelection levels(const FvbReader& r, const std::vector<int>& lv) {
    return test::fixed_levels(r, [&](size_t b) { return lv[b % lv.size()]; });
}

/// Largest jump between samples ε apart along a line through p0 in direction axis.
double max_jump(const BlockPool& pool, InterblockMode mode, Vec3d p0, int axis, double eps) {
    double worst = 0;
    Vec3d p = p0;
    p[axis] = 0;
    double prev = sample_interblock(pool, p, mode);
    for (double t = eps; t <= 31.0; t += eps) {
        p[axis] = t;
        const double v = sample_interblock(pool, p, mode);
        worst = std::max(worst, std::abs(v - prev));
        prev = v;
    }
    return worst;
}

}  // namespace

TEST(Interblock, ParsesModes) {
    EXPECT_EQ(parse_interblock_mode("max"), InterblockMode::Max);
    EXPECT_THROW(parse_interblock_mode("cubic"), Error);
}

TEST(Interblock, ContinuousAcrossFacesAtEveryPairOfLevels) {
    const FvbReader r(smooth_fvb());
    const int lv[] = {1, 2, 4, 8, 16};
    const double eps = 2e-3;
    for (int la : lv)
        for (int lb : lv) {
            // Blocks alternate between the two levels along x; y and z neighbours too.
            BlockPool pool(r);
            pool.apply(levels(r, {la, lb, lb, la, lb, la, la, lb}));
            for (InterblockMode mode : {InterblockMode::Min, InterblockMode::Split, InterblockMode::Max}) {
                for (int axis = 0; axis < 3; ++axis)
                    for (const Vec3d& p0 : {Vec3d(5.3, 7.1, 9.7), Vec3d(15.6, 15.4, 15.7), Vec3d(3.2, 15.5, 22.9)}) {
                        // A C⁰ field moves by at most (range / smallest gap) · ε between samples.
                        const double jump = max_jump(pool, mode, p0, axis, eps);
                        ASSERT_LT(jump, 2000.0 * eps / 0.5 + 1e-6)
                            << interblock_mode_name(mode) << " levels " << la << "/" << lb << " axis " << axis;
                    }
            }
        }
}

TEST(Interblock, ContinuousBesideABlockNotResident) {
    // A block that is not resident blends in as its mean within half a voxel of its faces, on
    // both sides: along lines through the resident blocks that pass within that distance of
    // its faces and edges, and along lines that enter it (gradients sample there), every mode
    // stays C⁰ at every pair of levels around it.
    const FvbReader r(smooth_fvb());
    const int lv[] = {1, 2, 4, 8, 16};
    const double eps = 2e-3;
    const std::pair<int, Vec3d> lines[] = {
        {0, {0, 15.3, 15.2}}, {0, {0, 22.0, 15.4}}, {1, {20.1, 0, 15.3}}, {2, {15.2, 22.4, 0}},
        {0, {0, 20.0, 20.0}}, {1, {23.4, 0, 19.1}}, {2, {15.7, 21.3, 0}}};
    for (int la : lv)
        for (int lb : lv) {
            BlockPool pool(r);
            pool.apply(levels(r, {la, lb, lb, la, lb, la, la, 0}));  // block (1, 1, 1) out
            ASSERT_EQ(pool.level(7), 0);
            for (InterblockMode mode :
                 {InterblockMode::Min, InterblockMode::Split, InterblockMode::Max})
                for (const auto& [axis, p0] : lines) {
                    const double jump = max_jump(pool, mode, p0, axis, eps);
                    ASSERT_LT(jump, 2000.0 * eps / 0.5 + 1e-6)
                        << interblock_mode_name(mode) << " levels " << la << "/" << lb << " axis "
                        << axis;
                }
        }
}

TEST(Interblock, NearestBlockJumpsAtMixedLevels) {
    // The property above can fail: nearest-block access has seams.
    const FvbReader r(smooth_fvb());
    BlockPool pool(r);
    pool.apply(levels(r, {1, 16, 16, 1, 16, 1, 1, 16}));
    EXPECT_GT(max_jump(pool, InterblockMode::Nearest, {5.3, 7.1, 9.7}, 0, 1e-3), 10.0);
}

TEST(Interblock, AllModesAreTrilinearAtFullResolution) {
    const FvbReader r(smooth_fvb());
    BlockPool pool(r);
    pool.apply(levels(r, {16}));
    const Volume full = r.decode_volume(16);
    std::mt19937 rng(3);
    for (int i = 0; i < 2000; ++i) {
        const Vec3d p{double(rng() % 31000) / 1000, double(rng() % 31000) / 1000, double(rng() % 31000) / 1000};
        // Trilinear on the full volume.
        const int x0 = int(p.x), y0 = int(p.y), z0 = int(p.z);
        const double fx = p.x - x0, fy = p.y - y0, fz = p.z - z0;
        auto v = [&](int x, int y, int z) { return full.physical(std::min(x, 31), std::min(y, 31), std::min(z, 31)); };
        const double ref = lerp(lerp(lerp(v(x0, y0, z0), v(x0 + 1, y0, z0), fx), lerp(v(x0, y0 + 1, z0), v(x0 + 1, y0 + 1, z0), fx), fy),
                                lerp(lerp(v(x0, y0, z0 + 1), v(x0 + 1, y0, z0 + 1), fx), lerp(v(x0, y0 + 1, z0 + 1), v(x0 + 1, y0 + 1, z0 + 1), fx), fy), fz);
        for (InterblockMode mode : {InterblockMode::Min, InterblockMode::Split, InterblockMode::Max})
            ASSERT_NEAR(sample_interblock(pool, p, mode), ref, 1e-9) << interblock_mode_name(mode);
    }
}

TEST(Interblock, MaxRemovesSeamsBetterThanNearest) {
    PhantomSpec spec;
    spec.dims = {96, 80, 200};
    spec.spacing = {5, 5, 9};
    const Volume v = make_body_phantom(spec);
    const std::string path = test::scratch_dir("ib") + "/body.fvb";
    pack_volume(v, path);
    const FvbReader r(path);
    BlockPool pool(r);
    pool.apply(levels(r, {16, 4, 8, 2, 16, 8}));  // mixed levels everywhere
    const TransferFunction tf = TransferFunction::preset("skin");
    RenderSettings s;
    s.width = 64;
    s.height = 128;
    const Camera cam = Camera::orbit(r.geometry(), 20, 10);
    const Image ref = render_reference(v, tf, cam, s);
    const double nearest = compare_images(render_reference(pool, tf, cam, s, nullptr, nullptr, InterblockMode::Nearest), ref).delta_e_rms;
    const double max = compare_images(render_reference(pool, tf, cam, s, nullptr, nullptr, InterblockMode::Max), ref).delta_e_rms;
    EXPECT_LT(max, nearest) << "max " << max << " nearest " << nearest;
}

}  // namespace fathom
