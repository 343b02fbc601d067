#pragma once
// Bricks: per-thread copies of resident blocks with an apron from their neighbours
// at the same level (KernelBlock::brick_open says across which faces), so that the fast path
// samples all the way to those faces. Plain data and out-of-line functions (no ISA flags); the
// kernels' inline lookup is in ray_traverse_local.h.
#include "ray_scene_local.h"

#include <cstddef>
#include <cstdint>

namespace fathom::detail {

/// Samples of apron on each side of a level-16 brick (KernelScene::brick_apron): one, which the
/// march's cells need; in shaded frames two, for the gradient positions of a brick in a full
/// neighbourhood (gradient_range). Coarser bricks keep one. (Unshaded frames keep one: the
/// larger bricks cost 12-28 % of the throughput scenes' time; coarse bricks of two cost the
/// full body's shaded 30:1 skin frames 2-4 %.)
constexpr int kApronMax = 2;
/// Samples per row of a level-n brick with an apron of `apron` samples (n inside, the apron
/// on each side), and of a level-16 brick's rows and slabs.
constexpr int brick_row(int n, int apron) {
    return n + 2 * apron;
}
template <int kApron>
constexpr int kBrickRow = brick_row(16, kApron);
template <int kApron>
constexpr int kBrickSlab = brick_row(16, kApron) * brick_row(16, kApron);
/// Bricks per thread: far more than the lanes of a packet (at most 16 pinned at once), and
/// enough for the blocks a tile's rays cross with its neighbours' (3 MiB of 16-bit bricks,
/// 4 MiB in shaded frames).
constexpr int kBricks = 256;
/// Slots of the block → brick hint table (a power of two, 2^kHintBits).
constexpr int kHintBits = 10;
/// Bytes per brick: its samples, at most 2 bytes each, rounded up to a cache line.
constexpr size_t brick_bytes(int apron) {
    return (size_t(brick_row(16, apron)) * brick_row(16, apron) * brick_row(16, apron) * 2 + 63) /
           64 * 64;
}
/// Bytes after the last brick of a cache that loads may read: a cell on a brick's last sample
/// of an axis loads the next sample too (load_brick_corners): one slab and row on at most.
constexpr size_t kBrickPad = size_t(kBrickSlab<kApronMax> + kBrickRow<kApronMax> + 2) * 2;
/// Offset of sample (0, 0, 0) in a level-n brick, in samples.
constexpr size_t brick_centre(int n, int apron) {
    const size_t row = size_t(brick_row(n, apron));
    return size_t(apron) * (row * row + row + 1);
}

/// The apron of s's bricks at `level`.
inline int brick_apron_at(const KernelScene& s, int level) {
    return level == 16 ? s.brick_apron : 1;
}

/// Sets s's level-16 brick apron (1, or 2 in shaded frames, which reach further:
/// gradient_range) and the geometry that follows from it.
inline void set_brick_apron(KernelScene& s, int apron) {
    s.brick_apron = apron;
    s.brick_stride = brick_bytes(apron);
    for (int level = 0; level <= 16; ++level)
        s.brick_centre_at[level] = uint32_t(brick_centre(level, brick_apron_at(s, level)));
}

/// Bit of KernelBlock::brick_open for the side of axis a toward −1 (high = false) or +1.
constexpr uint8_t brick_side(int a, bool high) {
    return uint8_t(1u << (2 * a + (high ? 1 : 0)));
}

/// Where block `block`'s brick may be: a hint only, checked against BrickSlot::block.
constexpr uint32_t brick_hint(uint32_t block) {
    return (block * 2654435761u) >> (32 - kHintBits);
}

struct BrickSlot {
    uint32_t block = UINT32_MAX;  ///< the block it copies (UINT32_MAX: none)
    uint32_t users = 0;           ///< pins by lanes now marching through it
    uint32_t recent = 0;          ///< used since the clock hand last passed
};

/// One thread's bricks, valid for one scene epoch (a rebuild of the block table).
struct BrickCache {
    uint64_t epoch = 0;
    /// kBricks × brick_bytes(kApronMax), then kBrickPad bytes of zeros; bricks lie
    /// brick_bytes(s.brick_apron) apart.
    unsigned char* data = nullptr;
    int hand = 0;                   ///< the clock's next candidate
    BrickSlot slots[kBricks];
    uint16_t hint[size_t(1) << kHintBits] = {};
};

/// This thread's cache, emptied when it last served another epoch than s.brick_epoch
/// (which must be non-zero). A brick's content depends only on the pool, never on what the
/// cache held before, so images do not depend on the thread that renders a tile.
BrickCache& thread_bricks(const KernelScene& s);
/// Builds block `block`'s brick (level n, brick_open ≠ 0) in a slot no lane holds and returns
/// the slot: sample (0, 0, 0) at s.brick_centre_at[n], rows brick_row(n, brick_apron_at(s, n))
/// samples apart, slabs their square; the apron holds the neighbours' samples on the block's open
/// sides (elsewhere it is never read). Counts the build (and, when profiling, its cycles) in n.
int brick_build(BrickCache& c, const KernelScene& s, uint32_t block, KernelCounters& n);

}  // namespace fathom::detail
