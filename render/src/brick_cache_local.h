#pragma once
// Bricks: per-thread copies of resident blocks with a one-sample apron from their neighbours
// at the same level (KernelBlock::brick_open says across which faces), so that the fast path
// samples all the way to those faces. Plain data and out-of-line functions (no ISA flags); the
// kernels' inline lookup is in ray_traverse_local.h.
#include "ray_scene_local.h"

#include <cstddef>
#include <cstdint>

namespace fathom::detail {

/// Samples per row of a level-16 brick (16 voxels and one apron voxel on each side), and of
/// its slab; a level-n brick has rows of n + 2.
constexpr int kBrickRow = 18, kBrickSlab = kBrickRow * kBrickRow;
/// Bricks per thread: far more than the lanes of a packet (at most 16 pinned at once), and
/// enough for the blocks a tile's rays cross with its neighbours' (3 MiB of 16-bit bricks).
constexpr int kBricks = 256;
/// Slots of the block → brick hint table (a power of two, 2^kHintBits).
constexpr int kHintBits = 10;
/// Bytes per brick: 18³ samples of at most 2 bytes, rounded up to a cache line.
constexpr size_t kBrickBytes = (size_t(kBrickSlab) * kBrickRow * 2 + 63) / 64 * 64;
/// Bytes after the last brick of a cache that loads may read: a cell on a brick's last sample
/// of an axis loads the next sample too (load_brick_corners): one slab and row on at most.
constexpr size_t kBrickPad = size_t(kBrickSlab + kBrickRow + 2) * 2;
/// Offset of sample (0, 0, 0) in a level-n brick, in samples.
constexpr size_t brick_centre(int n) {
    return size_t((n + 2) * (n + 2) + (n + 2) + 1);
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
    unsigned char* data = nullptr;  ///< kBricks × kBrickBytes, then kBrickPad bytes of zeros
    int hand = 0;                   ///< the clock's next candidate
    BrickSlot slots[kBricks];
    uint16_t hint[size_t(1) << kHintBits] = {};
};

/// This thread's cache, emptied when it last served another epoch than s.brick_epoch
/// (which must be non-zero). A brick's content depends only on the pool, never on what the
/// cache held before, so images do not depend on the thread that renders a tile.
BrickCache& thread_bricks(const KernelScene& s);
/// Builds block `block`'s brick (level n, brick_open ≠ 0) in a slot no lane holds and returns
/// the slot: sample (0, 0, 0) at brick_centre(n), rows n + 2 samples apart, slabs (n + 2)²;
/// the apron holds the neighbours' samples on the block's open sides (elsewhere it is never
/// read). Counts the build (and, when profiling, its cycles) in n.
int brick_build(BrickCache& c, const KernelScene& s, uint32_t block, KernelCounters& n);

}  // namespace fathom::detail
