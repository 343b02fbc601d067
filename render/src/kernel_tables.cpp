// The kernels' block table (kernel_tables_local.h): each block's level, samples, fast ranges,
// brick sides and bands from the pool and the interpolation mode, the needed flags and step
// tables from the TF, and the empty-space runs the DDA leaps by.
#include "brick_cache_local.h"
#include "kernel_tables_local.h"

#include <fathom/core/error.h>
#include <fathom/core/parallel.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace fathom {
namespace detail {

namespace {

int log2i(int v) {
    int s = 0;
    while ((1 << s) < v) ++s;
    return s;
}

constexpr float kInf = std::numeric_limits<float>::infinity();

/// The levels of block c's 3×3×3 neighbourhood (0: not resident), read once: −1 outside the
/// grid. Called with grid coordinates within one block of c.
class NeighbourLevels {
  public:
    NeighbourLevels(const BlockPool& pool, const Vec3i& c) : m_c(c) {
        const BlockGrid& g = pool.grid();
        for (int dz = -1; dz <= 1; ++dz)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx) {
                    const int x = c.x + dx, y = c.y + dy, z = c.z + dz;
                    const bool in = x >= 0 && y >= 0 && z >= 0 && x < g.blocks.x &&
                                    y < g.blocks.y && z < g.blocks.z;
                    m_level[slot(dx, dy, dz)] = int8_t(in ? pool.level(g.index(x, y, z)) : -1);
                }
    }
    int operator()(const Vec3i& q) const {
        return m_level[slot(q.x - m_c.x, q.y - m_c.y, q.z - m_c.z)];
    }
    /// Whether every block of the neighbourhood in the grid is at c's level.
    bool uniform() const {
        const int lc = m_level[slot(0, 0, 0)];
        for (const int8_t l : m_level)
            if (l >= 0 && l != lc) return false;
        return true;
    }

  private:
    static int slot(int dx, int dy, int dz) { return (dx + 1) + 3 * (dy + 1) + 9 * (dz + 1); }
    Vec3i m_c;
    int8_t m_level[27];
};

/// How deep into block c, along axis w, reaches the blend zone of the pair that its neighbour
/// b (differing from c on w) forms with the block beside b toward c on that axis: that pair's
/// δ on c's side (with minimum distance, the pair's smaller δ). `level_at` holds c's
/// neighbourhood; a block not resident (0) stands for its mean, δ = ½ (pair_mode).
template <class LevelAt>
double zone_depth(InterblockMode mode, const Vec3i& c, const Vec3i& b, int w,
                  const LevelAt& level_at) {
    Vec3i near = b;
    near[w] = c[w];
    const int ln = level_at(near), lb = level_at(b);
    // The near block of the pair faces b across its high (b above c) or low face.
    const bool up = b[w] > c[w];
    double d = up ? interblock_delta_high(ln) : interblock_delta_low(ln);
    if (pair_mode(mode, ln, lb) == InterblockMode::Min)
        d = std::min(d, up ? interblock_delta_low(lb) : interblock_delta_high(lb));
    return d;
}

/// Keeps block c's fast range (depths `depth`) out of the blend zones of its neighbour b = c + s
/// on one of the axes b differs on, `skip` aside: nothing when b's zone on one of them lies
/// within the depth there already, else the axis where b's zone is shallowest deepens to it.
template <class LevelAt>
void exclude(InterblockMode mode, const Vec3i& c, const Vec3i& s, int skip, const LevelAt& level_at,
             double (&depth)[3][2]) {
    const Vec3i b{c.x + s.x, c.y + s.y, c.z + s.z};
    int best_axis = -1;
    double shallowest = 1e300;
    for (int w = 0; w < 3; ++w) {
        if (w == skip || s[w] == 0) continue;
        const double d = zone_depth(mode, c, b, w, level_at);
        if (d <= depth[w][s[w] > 0 ? 1 : 0]) return;  // excluded already
        if (d < shallowest) {
            shallowest = d;
            best_axis = w;
        }
    }
    if (best_axis >= 0) depth[best_axis][s[best_axis] > 0 ? 1 : 0] = shallowest;
}

/// Calls fn(s, b) for the eight blocks b = c + s across block c's side (a, sa) other than its
/// face neighbour (s[a] = sa), those in the grid (level_at ≥ 0).
template <class LevelAt, class Fn>
void across_side(const Vec3i& c, int a, int sa, const LevelAt& level_at, const Fn& fn) {
    const int u = (a + 1) % 3, v = (a + 2) % 3;
    for (int su = -1; su <= 1; ++su)
        for (int sv = -1; sv <= 1; ++sv) {
            if (su == 0 && sv == 0) continue;
            Vec3i s{0, 0, 0};
            s[a] = sa;
            s[u] = su;
            s[v] = sv;
            const Vec3i b{c.x + s.x, c.y + s.y, c.z + s.z};
            if (level_at(b) >= 0) fn(s, b);
        }
}

/// Per axis and side, how far from block c's faces its fast range must stay so that there the
/// interblock sum is exactly c's own value. A neighbour b = c + s (s ∈ {−1,0,1}³; one not
/// resident counts as its mean) has non-zero weight only where, along every axis a it differs on, p
/// lies within the blend zone of the pair (b − s_a·e_a, b): closer to the face than that pair's δ
/// on c's side (min distance: the pair's smaller δ). Keeping p out of that zone on any one of its
/// axes excludes b, so each neighbour that is not yet excluded shrinks the axis where its zone is
/// shallowest: face neighbours first (they fix c's own zones), then edges, then corners.
/// `level_at` holds c's neighbourhood.
void fast_depths(InterblockMode mode, const Vec3i& c, const NeighbourLevels& level_at,
                 double (&depth)[3][2]) {
    for (int a = 0; a < 3; ++a) depth[a][0] = depth[a][1] = 0;
    // Most blocks (air, and what the TF hides) lie among blocks at their own level. Then each
    // edge or corner neighbour's zone along its first differing axis is the face neighbour's
    // there, so it is excluded: only the face neighbours count, and the loop below is left
    // with them alone.
    // The 26 neighbours' offsets, faces first, then edges, then corners.
    static const auto offsets = [] {
        std::array<Vec3i, 26> o{};
        int i = 0;
        for (int order = 1; order <= 3; ++order)
            for (int code = 0; code < 27; ++code) {
                const Vec3i s{code % 3 - 1, (code / 3) % 3 - 1, code / 9 - 1};
                if (std::abs(s.x) + std::abs(s.y) + std::abs(s.z) == order) o[size_t(i++)] = s;
            }
        return o;
    }();
    const int count = level_at.uniform() ? 6 : 26;
    for (int i = 0; i < count; ++i) {
        const Vec3i& s = offsets[size_t(i)];
        if (level_at(Vec3i{c.x + s.x, c.y + s.y, c.z + s.z}) >= 0)  // in the grid
            exclude(mode, c, s, -1, level_at, depth);
    }
}

}  // namespace

/// The sides a coarse block's brick may open under `max` interpolation (level n < 16, not 1):
/// a side whose face neighbour is at level n, when every other block of the nine across it
/// either is at level n with every side it lies across open too (its samples are then in the
/// brick's apron, and the blend there is trilinear over the common grid), or weighs 0 wherever
/// the brick serves: excluded, as fast_depths excludes, on an axis other than the side's whose
/// sides toward it are not open (so the fast range there stays within the block's own depth
/// `depth`, from fast_depths). Opening a side can take such an exclusion away from another
/// side, so sides are closed until every open one holds; the sides of `nine` (all nine across at
/// level n) always hold. `level_at` gives a grid position's level, −1 outside the grid.
template <class LevelAt>
uint8_t max_brick_sides(const Vec3i& c, int n, uint8_t nine, uint8_t face,
                        const double (&depth)[3][2], const LevelAt& level_at) {
    const auto bit = [](int a, int s) { return detail::brick_side(a, s > 0); };
    uint8_t open = face | nine;
    for (bool changed = true; changed;) {
        changed = false;
        for (int a = 0; a < 3; ++a)
            for (int sa = -1; sa <= 1; sa += 2) {
                if (!(open & bit(a, sa)) || (nine & bit(a, sa))) continue;
                bool holds = true;
                across_side(c, a, sa, level_at, [&](const Vec3i& s, const Vec3i& b) {
                    if (!holds) return;
                    bool across_open = true, excluded = false;
                    for (int w = 0; w < 3; ++w) {
                        if (w == a || s[w] == 0 || (open & bit(w, s[w]))) continue;
                        across_open = false;
                        excluded = excluded || zone_depth(InterblockMode::Max, c, b, w, level_at) <=
                                                   depth[w][s[w] > 0 ? 1 : 0];
                    }
                    holds = excluded || (across_open && level_at(b) == n);
                });
                if (!holds) {
                    open &= uint8_t(~bit(a, sa));
                    changed = true;
                }
            }
    }
    return open;
}

/// The band beside one closed side that block c's brick (level n, sides `open` open) can serve
/// too (KernelBlock::band_side): a closed side whose face neighbour is at level n (at level 16,
/// or not resident), so that the blend across it is the two blocks' trilinear over their
/// common grid, which the brick's apron on that side holds. The band is the fast range (the
/// depths `depth`, fast_depths') reaching that face, its other two axes narrowed until every
/// other block across the side is excluded on one of them, as fast_depths excludes: then no
/// block but the two weighs anything there. Of the sides that have one, the largest band.
template <class LevelAt>
void brick_band(InterblockMode mode, const Vec3i& c, const Vec3i& blocks_dim, int n, uint8_t open,
                const double (&depth)[3][2], const LevelAt& level_at, KernelBlock& e) {
    double best_volume = 0;
    e.band_side = 0;
    for (int a = 0; a < 3; ++a)
        for (int sa = -1; sa <= 1; sa += 2) {
            const uint8_t side = detail::brick_side(a, sa > 0);
            if (open & side) continue;
            Vec3i f = c;
            f[a] += sa;
            const int lf = level_at(f);
            if (lf < 0 || !(lf == n || (n == 16 && lf == 0))) continue;
            double d2[3][2];
            for (int w = 0; w < 3; ++w)
                for (int h = 0; h < 2; ++h) d2[w][h] = depth[w][h];
            across_side(c, a, sa, level_at, [&](const Vec3i& s, const Vec3i&) {
                exclude(mode, c, s, a, level_at, d2);
            });
            // The ranges on the other axes (the volume's faces bound them at the box).
            double lo[2], hi[2], area = 1;
            int k = 0;
            for (int w = 0; w < 3; ++w) {
                if (w == a) continue;
                lo[k] = c[w] > 0 ? -0.5 + d2[w][0] : -0.5;
                hi[k] = c[w] + 1 < blocks_dim[w] ? 15.5 - d2[w][1] : 15.5;
                area *= std::max(0.0, hi[k] - lo[k]);
                ++k;
            }
            const double volume = depth[a][sa > 0 ? 1 : 0] * area;
            if (!(volume > best_volume)) continue;
            best_volume = volume;
            e.band_side = side;
            for (k = 0; k < 2; ++k) {
                // Halves of a voxel in [−0.5, 15.5]: exact.
                e.band_lo[k] = int8_t(std::lround(2 * lo[k]));
                e.band_hi[k] = int8_t(std::lround(2 * hi[k]));
            }
        }
}

void build_kernel_blocks(const BlockPool& pool, InterblockMode interp, KernelBlockTable& blocks) {
    const BlockGrid& g = pool.grid();
    const size_t nb = g.count();
    blocks.resize(nb);
    const Rescale& rs = pool.rescale();
    const bool nearest = interp == InterblockMode::Nearest;
    parallel_for(0, nb, 4096, [&](size_t b0, size_t b1) {
        for (size_t b = b0; b < b1; ++b) {
            KernelBlock& e = blocks[b];
            e = KernelBlock{};
            const int n = pool.level(b);
            e.level = uint8_t(n);
            e.samples = pool.block_samples(b);
            // A whole number (BlockPool::mean), recovered exactly from the rounded float.
            e.mean_stored = float(std::nearbyint(rs.to_stored(pool.mean(b))));
            const int f = n ? 16 / n : 16;
            e.inv_f = 1.0f / float(f);
            e.shift = uint8_t(log2i(f));
            const Vec3i ext = g.extent(b), c = g.coord(b);
            for (int a = 0; a < 3; ++a) {
                e.last[a] = uint8_t(n ? (ext[a] + f - 1) / f - 1 : 0);
                if (nearest) {
                    // Coarse blocks clamp to their own samples; full-resolution blocks, and
                    // blocks not resident (a full-resolution block of their mean, where
                    // gradients sample), read their neighbours' voxels across a face (the
                    // pooled reference's nearest-block access).
                    const bool voxels = n == 16 || n == 0;
                    e.fast_lo[a] = voxels && c[a] > 0 ? 0.0f : -kInf;
                    e.fast_hi[a] = voxels && c[a] + 1 < g.blocks[a] ? 15.0f : kInf;
                }
            }
            if (!nearest) {
                // A block that is not resident blends too (its mean, δ = ½): gradients sample
                // it within half a voxel of a resident neighbour.
                double depth[3][2];
                fast_depths(interp, c, NeighbourLevels(pool, c), depth);
                for (int a = 0; a < 3; ++a) {
                    e.fast_lo[a] = c[a] > 0 ? -0.5f + float(depth[a][0]) : -kInf;
                    e.fast_hi[a] = c[a] + 1 < g.blocks[a] ? 15.5f - float(depth[a][1]) : kInf;
                }
            }
        }
    });
    parallel_for(0, nb, 4096, [&](size_t b0, size_t b1) {
        for (size_t b = b0; b < b1; ++b) {
            const int level = blocks[b].level;
            if (level == 0) continue;
            const Vec3i c = g.coord(b);
            if (level == 16) {
                bool full = true;
                for (int dk = -1; dk <= 1 && full; ++dk)
                    for (int dj = -1; dj <= 1 && full; ++dj)
                        for (int di = -1; di <= 1 && full; ++di) {
                            const int x = c.x + di, y = c.y + dj, z = c.z + dk;
                            if (x < 0 || y < 0 || z < 0 || x >= g.blocks.x || y >= g.blocks.y ||
                                z >= g.blocks.z)
                                continue;
                            const int lv = blocks[g.index(x, y, z)].level;
                            full = lv == 16 || lv == 0;
                        }
                blocks[b].full_neighbourhood = uint8_t(full);
            }
            // A side opens for bricks when the nine blocks across it are at this block's level:
            // every mode is then trilinear over the voxel grid at level 16, and `max` over the
            // blocks' common sample grid at any level. At level 16 a non-resident neighbour
            // counts as its mean at full resolution in every mode, so it opens a side too. With
            // nearest-block access a level-16 block is trilinear over nearest-block voxels
            // whatever its neighbours' levels (voxel_trilinear), so every side opens, the
            // apron holding a coarse neighbour's nearest samples (brick_cache.cpp).
            // Below 16 (`max`) a side whose face neighbour is at the block's level may open too,
            // when each other block across it is in the apron or weighs nothing where the brick
            // serves (max_brick_sides).
            // A one-voxel block never does: its sample blends from the block's centre (δ = 8),
            // not from the voxel s·16/n = 0 where a brick's cells would put it.
            if ((level != 16 && interp != InterblockMode::Max) || level == 1) continue;
            const NeighbourLevels level_at(pool, c);
            uint8_t open = 0, face = 0;
            for (int a = 0; a < 3; ++a)
                for (int side = 0; side < 2; ++side) {
                    Vec3i q = c;
                    q[a] += side ? 1 : -1;
                    if (q[a] < 0 || q[a] >= g.blocks[a]) continue;
                    if (level_at(q) == level) face |= detail::brick_side(a, side == 1);
                    const int u = (a + 1) % 3, v = (a + 2) % 3;
                    bool all = true;
                    for (int du = -1; du <= 1 && all; ++du)
                        for (int dv = -1; dv <= 1 && all; ++dv) {
                            Vec3i r = q;
                            r[u] += du;
                            r[v] += dv;
                            const int lv = level_at(r);
                            if (lv < 0) continue;
                            all = lv == level || (level == 16 && (lv == 0 || nearest));
                        }
                    if (all) open |= detail::brick_side(a, side == 1);
                }
            // fast_depths' depths, as the first pass left them in the fast range (exact in
            // float: halves and 8); −∞ on the volume's faces, where no block lies across.
            double depth[3][2];
            for (int a = 0; a < 3; ++a) {
                depth[a][0] = double(blocks[b].fast_lo[a]) + 0.5;
                depth[a][1] = 15.5 - double(blocks[b].fast_hi[a]);
            }
            if (level != 16) open = max_brick_sides(c, level, open, face, depth, level_at);
            brick_band(interp, c, g.blocks, level, open, depth, level_at, blocks[b]);
            // A band where the block clamps to its own samples because the neighbours across
            // are not resident (the interblock modes renormalize over the others) would meet
            // another axis's open band at their common edge, where the blocks across the open
            // side take part: there the face path decides. The volume's own faces (unbounded
            // ranges) clamp in both paths.
            KernelBlock& e = blocks[b];
            const float top = 16.0f - float(16 / level);  // the last sample's local position
            uint8_t clip = 0;
            for (int a = 0; a < 3; ++a) {
                const uint8_t axis = detail::brick_side(a, false) | detail::brick_side(a, true);
                if (!(open & ~axis)) continue;
                if (!(open & detail::brick_side(a, false)) && e.fast_lo[a] < 0 && e.fast_lo[a] > -1)
                    clip |= detail::brick_side(a, false);
                if (!(open & detail::brick_side(a, true)) && e.fast_hi[a] > top &&
                    e.fast_hi[a] < 16)
                    clip |= detail::brick_side(a, true);
            }
            e.brick_open = open;
            e.brick_clip = clip;
        }
    });
}

void mark_needed_blocks(KernelBlockTable& blocks, const BlockPool& pool, const TransferFunction& tf,
                        bool mip, bool per_block_step) {
    // Rays sample the resident blocks only: a block that is not resident stands for its mean
    // (in its neighbours' blends too), so it is transparent unless its mean is visible
    // (possible only for a pool filled by hand, not by select_lod). MIP needs them all.
    // A resident block can be skipped too when every value a sample in it can take is
    // transparent: samples there blend (convexly) its own samples, its resident neighbours'
    // and the means of the others, so their joint range bounds them. RecE and Uni pools hold
    // many such blocks.
    const BlockGrid& grid = pool.grid();
    const auto& ranges = pool.sample_ranges();
    parallel_for(0, size_t(grid.blocks.z), 4, [&](size_t k0, size_t k1) {
        for (int k = int(k0); k < int(k1); ++k)
            for (int j = 0; j < grid.blocks.y; ++j)
                for (int i = 0; i < grid.blocks.x; ++i) {
                    const size_t b = grid.index(i, j, k);
                    KernelBlock& e = blocks[b];
                    e.step_table =
                        uint8_t(per_block_step ? log2i(16 / std::max(1, int(e.level))) : 0);
                    if (mip) {
                        e.needed = 1;
                        continue;
                    }
                    if (e.level == 0) {
                        e.needed = uint8_t(!tf.transparent_over(pool.mean(b), pool.mean(b)));
                        continue;
                    }
                    float lo = ranges[b][0], hi = ranges[b][1];
                    for (int dk = -1; dk <= 1; ++dk)
                        for (int dj = -1; dj <= 1; ++dj)
                            for (int di = -1; di <= 1; ++di) {
                                const int x = i + di, y = j + dj, z = k + dk;
                                if (x < 0 || y < 0 || z < 0 || x >= grid.blocks.x ||
                                    y >= grid.blocks.y || z >= grid.blocks.z)
                                    continue;
                                const size_t q = grid.index(x, y, z);
                                const auto& r = ranges[q];
                                // A neighbour that is not resident blends in as its mean.
                                const float m = float(pool.mean(q));
                                lo = std::min(lo, pool.level(q) ? r[0] : m);
                                hi = std::max(hi, pool.level(q) ? r[1] : m);
                            }
                    e.needed = uint8_t(!tf.transparent_over(lo, hi));
                }
    });
    const BlockGrid& g = pool.grid();
    std::vector<uint8_t> need(blocks.size()), run;
    for (size_t b = 0; b < blocks.size(); ++b) need[b] = blocks[b].needed;
    octant_runs(need, g.blocks.x, g.blocks.y, g.blocks.z, run);
    for (size_t b = 0; b < blocks.size(); ++b)
        for (int o = 0; o < 8; ++o) blocks[b].octant_run[o] = run[size_t(o) * blocks.size() + b];
}

void octant_runs(const std::vector<uint8_t>& need, int nx, int ny, int nz,
                 std::vector<uint8_t>& run) {
    // The largest empty cube with its first corner at b is one block more than the smallest of
    // those at its seven neighbours along the octant (the 3-D form of the largest-square
    // recurrence). The grid is visited against the octant, so that those come first, a row at
    // a time: the six neighbours in the row before and the two rows of the slice before are
    // taken for the whole row, then the row is scanned along itself. Outside the grid nothing
    // is needed (255).
    const size_t n = need.size(), row = size_t(nx);
    run.resize(8 * n);
    const std::vector<uint8_t> outside(row, 255);
    parallel_for(0, 8, 1, [&](size_t o0, size_t o1) {
        std::vector<uint8_t> ahead(row);
        for (size_t o = o0; o < o1; ++o) {
            uint8_t* r = run.data() + o * n;
            const int sx = (o & 1) ? -1 : 1, sy = (o & 2) ? -1 : 1, sz = (o & 4) ? -1 : 1;
            const auto row_at = [&](int y, int z) -> const uint8_t* {
                if (y < 0 || z < 0 || y >= ny || z >= nz) return outside.data();
                return r + (size_t(z) * size_t(ny) + size_t(y)) * row;
            };
            for (int kk = 0; kk < nz; ++kk)
                for (int jj = 0; jj < ny; ++jj) {
                    const int y = sy > 0 ? ny - 1 - jj : jj, z = sz > 0 ? nz - 1 - kk : kk;
                    const uint8_t *p = row_at(y + sy, z), *q = row_at(y, z + sz),
                                  *pq = row_at(y + sy, z + sz);
                    for (size_t x = 0; x < row; ++x) ahead[x] = std::min({p[x], q[x], pq[x]});
                    const size_t at = (size_t(z) * size_t(ny) + size_t(y)) * row;
                    uint8_t* out = r + at;
                    const uint8_t* nd = need.data() + at;
                    // The block ahead along x, and the rows' blocks beside that one.
                    unsigned before = 255, beside = 255;
                    const auto scan = [&](size_t x) {
                        const unsigned m = std::min(std::min(before, beside), unsigned(ahead[x]));
                        // 0 for a needed block (need is 0 or 1), without a branch.
                        before = (m + (m < 255)) & (unsigned(nd[x]) - 1u) & 255u;
                        out[x] = uint8_t(before);
                        beside = ahead[x];
                    };
                    if (sx > 0)
                        for (size_t x = row; x-- > 0;) scan(x);
                    else
                        for (size_t x = 0; x < row; ++x) scan(x);
                }
        }
    });
}

}  // namespace detail

}  // namespace fathom
