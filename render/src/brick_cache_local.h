#pragma once
// Bricks: per-thread copies of full-resolution blocks with a one-voxel apron from their
// neighbours, so that the fast path samples all the way to a block's faces. Plain code (no
// ISA flags); the kernels call it when a lane enters a block.
#include "ray_scene_local.h"

#include <cstdint>

namespace fathom::detail {

/// Samples per brick row and slab: 16 voxels and one apron voxel on each side.
constexpr int kBrickRow = 18, kBrickSlab = kBrickRow * kBrickRow;

/// Bit of KernelBlock::brick_open for the side of axis a toward −1 (high = false) or +1.
constexpr uint8_t brick_side(int a, bool high) {
    return uint8_t(1u << (2 * a + (high ? 1 : 0)));
}

/// The brick of block `block` (level 16, brick_open ≠ 0) in this thread's cache, built on a
/// miss, and pinned until brick_release: *origin is its voxel (0, 0, 0), rows kBrickRow samples
/// apart, slabs kBrickSlab; the apron holds the neighbours' voxels on the block's open sides
/// (elsewhere it is never read). Returns the pin's id. A brick's content depends only on the
/// pool, never on what the cache held before, so images do not depend on the thread that
/// renders a tile. Counts builds (and, when profiling, their cycles) in n.
int brick_acquire(const KernelScene& s, uint32_t block, const void** origin, KernelCounters& n);
/// Unpins what brick_acquire returned.
void brick_release(int id);

}  // namespace fathom::detail
