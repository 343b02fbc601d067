#include <fathom/core/error.h>
#include <fathom/render/interblock.h>

#include <algorithm>
#include <cmath>

namespace fathom {

InterblockMode parse_interblock_mode(const std::string& name, const std::string& flag) {
    if (name == "nearest") return InterblockMode::Nearest;
    if (name == "min") return InterblockMode::Min;
    if (name == "split") return InterblockMode::Split;
    if (name == "max") return InterblockMode::Max;
    FATHOM_THROW(InvalidArgument, "%s '%s': use nearest, min, split or max", flag.c_str(),
                 name.c_str());
}

const char* interblock_mode_name(InterblockMode m) {
    switch (m) {
        case InterblockMode::Nearest:
            return "nearest";
        case InterblockMode::Min:
            return "min";
        case InterblockMode::Split:
            return "split";
        case InterblockMode::Max:
            return "max";
    }
    return "?";
}

// A one-voxel block (level 1) is constant, so its sample may as well sit at the block centre:
// δ = 8 on both sides keeps every interblock region within half a block of its face. At the far
// edge of the volume the last sample may sit further in; that face has no neighbour.
double sample_block(const BlockPool& pool, size_t b, const Vec3d& local) {
    const int n = pool.level(b);
    if (n == 0) return pool.mean(b);
    const int f = 16 / n;
    const Vec3i ext = pool.grid().extent(b);
    // Coarse samples that cover real voxels: ⌈extent / f⌉ per axis.
    const Vec3i m{(ext.x + f - 1) / f, (ext.y + f - 1) / f, (ext.z + f - 1) / f};
    return trilinear([&](int x, int y, int z) { return pool.sample(b, x, y, z); },
                     local / double(f), m);
}

namespace {

/// Weight of the upper block B for x measured from the face, between −δa and +δb.
double edge_weight(InterblockMode mode, double x, double da, double db) {
    switch (mode) {
        case InterblockMode::Max:
            return std::clamp((x + da) / (da + db), 0.0, 1.0);
        case InterblockMode::Split:
            return x < 0 ? std::clamp(0.5 * (x + da) / da, 0.0, 0.5)
                         : std::clamp(0.5 + 0.5 * x / db, 0.5, 1.0);
        case InterblockMode::Min: {
            const double d = std::min(da, db);
            return std::clamp((x + d) / (2 * d), 0.0, 1.0);
        }
        default:
            return x < 0 ? 0.0 : 1.0;
    }
}

}  // namespace

double pair_edge_weight(InterblockMode mode, int la, int lb, double x) {
    return edge_weight(pair_mode(mode, la, lb), x, interblock_delta_high(la),
                       interblock_delta_low(lb));
}

namespace {

/// Grid coordinates of corner `corner` of the dual cell at lo (bit a set: lo[a] + 1 along axis
/// a); false for a corner past the grid, along an axis without a pair.
bool dual_corner(const int (&lo)[3], const bool (&two)[3], int corner, int (&c)[3]) {
    bool inside = true;
    for (int a = 0; a < 3; ++a) {
        const int bit = (corner >> a) & 1;
        inside = inside && (!bit || two[a]);
        c[a] = lo[a] + bit;
    }
    return inside;
}

}  // namespace

Vec3i nearest_block(const BlockGrid& g, const Vec3d& p) {
    Vec3i home;
    for (int a = 0; a < 3; ++a)
        home[a] =
            std::min(g.blocks[a] - 1,
                     int(std::floor((std::clamp(p[a], 0.0, double(g.dims[a] - 1)) + 0.5) / 16.0)));
    return home;
}

double sample_interblock(const BlockPool& pool, const Vec3d& p_in, InterblockMode mode) {
    const BlockGrid& g = pool.grid();
    Vec3d p;
    for (int a = 0; a < 3; ++a) p[a] = std::clamp(p_in[a], 0.0, double(g.dims[a] - 1));
    const Vec3i home = nearest_block(g, p);
    const size_t hb = g.index(home[0], home[1], home[2]);
    const Vec3d local{p.x - home[0] * 16, p.y - home[1] * 16, p.z - home[2] * 16};
    if (mode == InterblockMode::Nearest) {
        // A full-resolution block interpolates between voxels, reading its neighbours' nearest
        // coarse samples across its faces; a coarse block clamps to its own samples. A block
        // that is not resident reads as a full-resolution block of its mean, so that within
        // half a voxel of a resident neighbour (where gradients sample) it blends toward it as
        // that neighbour blends toward it.
        if (pool.level(hb) == 16 || pool.level(hb) == 0)
            return trilinear([&](int i, int j, int k) { return pool.voxel(i, j, k); }, p, g.dims);
        return sample_block(pool, hb, local);
    }
    // A block that is not resident (empty under the TF) is never marched, but gradients sample
    // it. It takes part in every blend as its mean, within half a voxel of its faces
    // (pair_edge_weight), on both sides of them, so the blend stays C⁰ there: beside a
    // full-resolution block that is trilinear over the voxel grid, as nearest-block access
    // reads it. The volume's image blends toward its voxels there, which the pool does not hold.
    const int home_level = pool.level(hb);
    // The 2×2×2 blocks around p on the dual grid (block centres at 16k + 7.5): within one dual
    // cell the set of blocks and their pairings stay fixed, so every weight below moves
    // continuously with p; cells change only at block centres, deep inside a sample boundary,
    // where the far blocks' weights are 0.
    int lo[3];
    bool two[3];
    for (int a = 0; a < 3; ++a) {
        const int c = int(std::floor((p[a] - 7.5) / 16.0));
        two[a] = c >= 0 && c + 1 < g.blocks[a];
        lo[a] = std::clamp(c, 0, g.blocks[a] - 1);
        if (!two[a] && c + 1 >= g.blocks[a]) lo[a] = g.blocks[a] - 1;
    }
    double from_face[3];  // p from the face between the pair along each axis
    for (int a = 0; a < 3; ++a) from_face[a] = p[a] - ((lo[a] + 1) * 16.0 - 0.5);
    // Where every block of the dual cell is at the home block's level, every pair below has
    // the home block's δ; farther than that from each face, every mode then gives the home
    // block weight 1 and the others 0 (edge_weight clamps to exactly 0 or 1), and the blend
    // would return sample_block(hb) bit for bit: answer that directly. In a full-resolution
    // pool (the references' pool) that is most samples.
    bool interior = true;
    for (int a = 0; a < 3 && interior; ++a) {
        if (!two[a]) continue;
        interior = home[a] == lo[a] ? from_face[a] <= -interblock_delta_high(home_level)
                                    : from_face[a] >= interblock_delta_low(home_level);
    }
    for (int corner = 0; corner < 8 && interior; ++corner) {
        int c[3];
        if (dual_corner(lo, two, corner, c))
            interior = pool.level(g.index(c[0], c[1], c[2])) == home_level;
    }
    if (interior) return sample_block(pool, hb, local);
    double sum = 0, wsum = 0;
    for (int corner = 0; corner < 8; ++corner) {
        int c[3];
        if (!dual_corner(lo, two, corner, c)) continue;
        double w = 1;
        for (int a = 0; a < 3 && w > 0; ++a) {
            if (!two[a]) continue;
            // The pair of blocks along axis a at this corner's position on the other axes.
            int ca[3] = {c[0], c[1], c[2]}, cb[3] = {c[0], c[1], c[2]};
            ca[a] = lo[a];
            cb[a] = lo[a] + 1;
            const int la = pool.level(g.index(ca[0], ca[1], ca[2]));
            const int lb = pool.level(g.index(cb[0], cb[1], cb[2]));
            const double e = pair_edge_weight(mode, la, lb, from_face[a]);
            w *= ((corner >> a) & 1) ? e : 1.0 - e;
        }
        if (w <= 0) continue;
        sum += w * sample_block(pool, g.index(c[0], c[1], c[2]),
                                {p.x - c[0] * 16, p.y - c[1] * 16, p.z - c[2] * 16});
        wsum += w;
    }
    if (wsum > 0) return sum / wsum;
    // Pairs along different axes can disagree about who owns p (each weight 0 somewhere);
    // the block holding the nearest voxel then answers alone.
    return sample_block(pool, g.index(home[0], home[1], home[2]),
                        {p.x - home[0] * 16, p.y - home[1] * 16, p.z - home[2] * 16});
}

}  // namespace fathom
