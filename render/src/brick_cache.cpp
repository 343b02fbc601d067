#include "brick_cache_local.h"

#include <fathom/core/error.h>
#include <fathom/core/huge_pages.h>

#include <x86intrin.h>

#include <algorithm>
#include <cstring>
#include <memory>

namespace fathom::detail {

namespace {

/// Owns this thread's cache and its bricks' memory (freed when the thread ends), on huge
/// pages: 3.1 MB that the first frame would otherwise fault in 4 KiB at a time (about 750
/// faults a thread, 9 us each on the project's VM: huge_pages.h).
struct BrickHolder {
    BrickCache cache;
    HugeVector<unsigned char> data;
};

thread_local BrickHolder t_bricks;

/// A slot no lane holds, not used lately if there is one (the clock algorithm).
int victim(BrickCache& c) {
    for (int tries = 0; tries < 2 * kBricks; ++tries) {
        BrickSlot& b = c.slots[c.hand];
        const int at = c.hand;
        c.hand = (c.hand + 1) % kBricks;
        if (b.users != 0) continue;
        if (b.recent) {
            b.recent = 0;
            continue;
        }
        return at;
    }
    FATHOM_CHECK(false);  // at most 16 of kBricks are pinned
    return 0;
}

/// Writes into `grid` (a 16³ block in level-16 layout) the voxels of coarse block e (level m <
/// 16) that a level-16 brick's apron reads across the side d (−1, 0, +1 per axis): per axis the
/// last `depth` voxels, all 16 or the first `depth`, each the nearest coarse sample of its
/// voxel (KernelBlock::nearest_sample, as pool_voxel reads it).
template <class T>
void expand_coarse(const KernelBlock& e, const int d[3], int depth, T* grid) {
    const int m = e.level;
    const T* src = static_cast<const T*>(e.samples);
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
        lo[a] = d[a] < 0 ? 16 - depth : 0;
        hi[a] = d[a] > 0 ? depth : 16;
    }
    for (int z = lo[2]; z < hi[2]; ++z)
        for (int y = lo[1]; y < hi[1]; ++y)
            for (int x = lo[0]; x < hi[0]; ++x)
                grid[(z * 16 + y) * 16 + x] =
                    src[(e.nearest_sample(z) * m + e.nearest_sample(y)) * m + e.nearest_sample(x)];
}

/// Fills `out` (origin at sample (0, 0, 0)) from block b (level n) and its neighbours across
/// the open sides: a neighbour's samples at the same level, or at level 16 a non-resident
/// neighbour's mean (a stored value, BlockPool::mean, so the apron holds it exactly) and, with
/// nearest-block access, a coarse neighbour's nearest samples (expand_coarse), kApron samples
/// deep (fewer for a block of fewer samples). Rows are n + 2 kApron samples apart.
template <class T, int n, int kApron>
void build(const KernelScene& s, uint32_t b, T* out) {
    const int bx = s.blocks_dim[0], by = s.blocks_dim[1];
    const int c[3] = {int(b % uint32_t(bx)), int((b / uint32_t(bx)) % uint32_t(by)),
                      int(b / (uint32_t(bx) * uint32_t(by)))};
    const KernelBlock& home = s.blocks[b];
    // And the band side's (KernelBlock::band_side): its face neighbour's plane only, since the
    // band keeps off the edges across it (their cells there have weight 0).
    const uint8_t open = home.brick_open | home.band_side;
    constexpr int depth = n < kApron ? n : kApron;
    constexpr int row_len = n + 2 * kApron, slab_len = row_len * row_len, nn = n * n;
    // The 27 sources, [dz + 1][dy + 1][dx + 1]: samples, or a fill value where fill[] is set.
    const T* src[3][3][3] = {};
    T value[3][3][3] = {};
    bool fill[3][3][3] = {};
    for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
                const int d[3] = {dx, dy, dz};
                const uint8_t sides =
                    (dx != 0) + (dy != 0) + (dz != 0) == 1 ? open : home.brick_open;
                bool needed = true;
                for (int a = 0; a < 3; ++a) {
                    if (d[a] != 0 && !(sides & brick_side(a, d[a] > 0))) needed = false;
                    if (c[a] + d[a] < 0 || c[a] + d[a] >= s.blocks_dim[a]) needed = false;
                }
                if (!needed) continue;
                const KernelBlock& e =
                    s.blocks[(size_t(c[2] + dz) * size_t(by) + size_t(c[1] + dy)) * size_t(bx) +
                             size_t(c[0] + dx)];
                if (e.level == n) {
                    src[dz + 1][dy + 1][dx + 1] = static_cast<const T*>(e.samples);
                } else if (e.level == 0) {
                    // A stored value already (BlockPool::mean): exact in T.
                    value[dz + 1][dy + 1][dx + 1] = T(e.mean_stored);
                    fill[dz + 1][dy + 1][dx + 1] = true;
                } else if constexpr (n == 16) {
                    // Only nearest-block access opens a level-16 side toward a coarse block
                    // (build_kernel_blocks): its apron holds that block's nearest samples.
                    static thread_local std::unique_ptr<T[]> expanded(new T[27 * 4096]());
                    T* grid = expanded.get() + size_t((dz + 1) * 9 + (dy + 1) * 3 + dx + 1) * 4096;
                    expand_coarse<T>(e, d, depth, grid);
                    src[dz + 1][dy + 1][dx + 1] = grid;
                }
            }
    // Every source line first, so that their misses overlap instead of each row waiting on
    // its own (an x neighbour gives `depth` samples per row, but every line of its block).
    for (int dz = 0; dz < 3; ++dz)
        for (int dy = 0; dy < 3; ++dy)
            for (int dx = 0; dx < 3; ++dx) {
                const T* q = src[dz][dy][dx];
                if (!q) continue;
                // Of a block across a y or z side only its facing rows or slabs are read.
                const int z0 = dz == 0 ? n - depth : 0, z1 = dz == 2 ? depth - 1 : n - 1;
                for (int z = z0; z <= z1; ++z) {
                    if (dy == 1) {
                        const char* slab = reinterpret_cast<const char*>(q + z * nn);
                        for (size_t off = 0; off < size_t(nn) * sizeof(T); off += 64)
                            __builtin_prefetch(slab + off);
                    } else {
                        __builtin_prefetch(q + z * nn + (dy == 0 ? n - 1 : 0) * n);
                        if constexpr (depth == 2)
                            __builtin_prefetch(q + z * nn + (dy == 0 ? n - 2 : 1) * n);
                    }
                }
            }
    const bool x_lo = open & brick_side(0, false), x_hi = open & brick_side(0, true);
    // One row of the brick: the middle source's n samples (or its fill value) and the x
    // apron's, from the sources of row (dz, dy) at sample offset `at` in each.
    const auto copy_row = [&](T* row, int dz, int dy, int at) {
        if (const T* mid = src[dz][dy][1])
            std::memcpy(row, mid + at, size_t(n) * sizeof(T));
        else if (fill[dz][dy][1])
            std::fill_n(row, n, value[dz][dy][1]);
        if (x_lo) row[-1] = src[dz][dy][0] ? src[dz][dy][0][at + n - 1] : value[dz][dy][0];
        if (x_hi) row[n] = src[dz][dy][2] ? src[dz][dy][2][at] : value[dz][dy][2];
        if constexpr (depth == 2) {
            if (x_lo) row[-2] = src[dz][dy][0] ? src[dz][dy][0][at + n - 2] : value[dz][dy][0];
            if (x_hi) row[n + 1] = src[dz][dy][2] ? src[dz][dy][2][at + 1] : value[dz][dy][2];
        }
    };
    const bool y_lo = open & brick_side(1, false), y_hi = open & brick_side(1, true);
    for (int z = -depth; z < n + depth; ++z) {
        const int dz = z < 0 ? 0 : (z >= n ? 2 : 1), sz = z < 0 ? n + z : (z >= n ? z - n : z);
        if (dz != 1 && !(open & brick_side(2, dz == 2))) continue;
        T* slab = out + z * slab_len;
        if (y_lo) copy_row(slab - row_len, dz, 0, sz * nn + (n - 1) * n);
        if (y_hi) copy_row(slab + n * row_len, dz, 2, sz * nn);
        if constexpr (depth == 2) {
            if (y_lo) copy_row(slab - 2 * row_len, dz, 0, sz * nn + (n - 2) * n);
            if (y_hi) copy_row(slab + (n + 1) * row_len, dz, 2, sz * nn + n);
        }
        // The n rows inside the block on y all take the sources of one (dz, 1) row of the 27.
        for (int y = 0; y < n; ++y) copy_row(slab + y * row_len, dz, 1, sz * nn + y * n);
    }
}

/// build at block b's level and apron (a compile-time row length for the copies).
template <class T>
void build_any(const KernelScene& s, uint32_t b, T* out) {
    switch (s.blocks[b].level) {
        case 1:
            build<T, 1, 1>(s, b, out);
            break;
        case 2:
            build<T, 2, 1>(s, b, out);
            break;
        case 4:
            build<T, 4, 1>(s, b, out);
            break;
        case 8:
            build<T, 8, 1>(s, b, out);
            break;
        default:
            if (s.brick_apron == 2)
                build<T, 16, 2>(s, b, out);
            else
                build<T, 16, 1>(s, b, out);
            break;
    }
}

}  // namespace

BrickCache& thread_bricks(const KernelScene& s) {
    BrickHolder& h = t_bricks;
    BrickCache& c = h.cache;
    if (c.epoch != s.brick_epoch) {
        if (h.data.empty()) {
            // Zeroed: loads may read a brick's unwritten apron and the pad (with weight 0).
            h.data.resize(size_t(kBricks) * brick_bytes(kApronMax) + kBrickPad);
            c.data = h.data.data();
        }
        for (BrickSlot& b : c.slots) {
            FATHOM_DCHECK(b.users == 0);
            b = BrickSlot{};
        }
        c.epoch = s.brick_epoch;
    }
    return c;
}

int brick_build(BrickCache& c, const KernelScene& s, uint32_t block, KernelCounters& n) {
    const uint64_t t0 = s.profile ? __rdtsc() : 0;
    const int id = victim(c);
    unsigned char* at = c.data + size_t(id) * s.brick_stride;
    const size_t centre = s.brick_centre_at[s.blocks[block].level];
    switch (s.stored_type) {
        case 0:
            build_any<uint8_t>(s, block, reinterpret_cast<uint8_t*>(at) + centre);
            break;
        case 1:
            build_any<int16_t>(s, block, reinterpret_cast<int16_t*>(at) + centre);
            break;
        default:
            build_any<uint16_t>(s, block, reinterpret_cast<uint16_t*>(at) + centre);
            break;
    }
    c.slots[id].block = block;
    c.hint[brick_hint(block)] = uint16_t(id);
    ++n.brick_builds;
    if (s.profile) n.brick_cycles += __rdtsc() - t0;
    return id;
}

}  // namespace fathom::detail
