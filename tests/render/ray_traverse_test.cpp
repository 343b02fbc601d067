// White-box: the block DDA's leaps over empty space enter exactly the blocks, at exactly the
// first samples, that stepping block by block enters.
#define FATHOM_KERNEL_NS traverse_test
#include "../../render/src/kernel_tables_local.h"
#include "../../render/src/ray_traverse_local.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

namespace fathom {

namespace {

namespace k = detail::traverse_test;

/// A grid of level-16 blocks, some needed, for the traversal alone (no samples are read).
struct Grid {
    int n[3];
    std::vector<detail::KernelBlock> blocks;
    detail::KernelScene scene;

    /// need[b]: 1 for the blocks rays must sample (x fastest).
    Grid(int nx, int ny, int nz, const std::vector<uint8_t>& need, bool leaps) : n{nx, ny, nz} {
        const size_t count = need.size();
        blocks.resize(count);
        std::vector<uint8_t> run;
        detail::octant_runs(need, nx, ny, nz, run);
        for (size_t b = 0; b < count; ++b) {
            detail::KernelBlock& e = blocks[b];
            e.level = 16;
            e.needed = need[b];
            for (int a = 0; a < 3; ++a) {
                e.last[a] = 15;
                e.fast_hi[a] = 15;
            }
            // Without leaps every unneeded block is stepped through one by one.
            for (int o = 0; o < 8; ++o) e.octant_run[o] = leaps ? run[size_t(o) * count + b] : 1;
        }
        scene.blocks = blocks.data();
        for (int a = 0; a < 3; ++a) {
            scene.blocks_dim[a] = n[a];
            scene.dims[a] = 16 * n[a];
            scene.needed_hi[a] = 16.0 * n[a] - 0.5;
        }
        scene.step_mm = 0.37;
    }

    /// The blocks a ray enters, in order, with the first sample index in each.
    std::vector<std::array<double, 4>> entered(const Ray& ray) const {
        auto P = std::make_unique<k::RayPacket<1>>();
        P->blk_brick[0] = -1;
        detail::KernelCounters c;
        std::vector<std::array<double, 4>> out;
        bool in = k::start_lane(scene, *P, 0, ray, c);
        while (in) {
            out.push_back({double(P->cell[0][0]), double(P->cell[0][1]), double(P->cell[0][2]),
                           double(P->k[0])});
            in = k::next_block(scene, *P, 0, false, c);
        }
        return out;
    }
};

}  // namespace

TEST(RayTraverse, LeapsEnterTheBlocksThatSteppingEnters) {
    std::mt19937 rng(3);
    struct Case {
        int nx, ny, nz;
        double density;
    };
    int rays = 0, entries = 0;
    for (const Case c : {Case{13, 11, 17, 0.03}, Case{9, 20, 7, 0.1}, Case{24, 24, 6, 0.01},
                         Case{5, 5, 40, 0.2}}) {
        std::vector<uint8_t> need(size_t(c.nx) * size_t(c.ny) * size_t(c.nz));
        for (uint8_t& b : need) b = std::uniform_real_distribution<double>(0, 1)(rng) < c.density;
        const Grid leaping(c.nx, c.ny, c.nz, need, true);
        const Grid stepping(c.nx, c.ny, c.nz, need, false);
        const double size[3] = {16.0 * c.nx, 16.0 * c.ny, 16.0 * c.nz};
        std::uniform_real_distribution<double> u(-0.2, 1.2), dir(-1, 1);
        for (int i = 0; i < 3000; ++i) {
            Ray ray;
            ray.origin = Vec3d(u(rng) * size[0], u(rng) * size[1], u(rng) * size[2]);
            ray.dir = Vec3d(dir(rng), dir(rng), dir(rng));
            // Rays along an axis or a face diagonal, whose other components are 0.
            if (i % 7 == 0) ray.dir[i % 3] = 0;
            if (i % 11 == 0) ray.dir[(i + 1) % 3] = 0;
            if (length(ray.dir) < 1e-3) continue;
            ray.dir = ray.dir / length(ray.dir);
            const auto want = stepping.entered(ray);
            ASSERT_EQ(leaping.entered(ray), want)
                << c.nx << "x" << c.ny << "x" << c.nz << " ray " << i;
            ++rays;
            entries += int(want.size());
        }
    }
    // The test means something only if rays meet blocks past empty space.
    EXPECT_GT(rays, 10000);
    EXPECT_GT(entries, 3000);
}

}  // namespace fathom
