#pragma once
// Building the kernels' block table from a pool (not included by the per-ISA kernel files).
#include "ray_scene_local.h"

#include <fathom/core/huge_pages.h>
#include <fathom/core/transfer_function.h>
#include <fathom/render/block_pool.h>
#include <fathom/render/interblock.h>

#include <array>
#include <vector>

namespace fathom::detail {

/// The block table, one entry per block of the grid (12 MB for the full-body phantom, in huge
/// pages so that it faults in quickly; see huge_pages.h).
using KernelBlockTable = HugeVector<KernelBlock>;

/// Fills `blocks` with the block table of a pool for an interpolation mode (levels, samples,
/// fast ranges), reusing its memory; in parallel, the same table for any thread count.
void build_kernel_blocks(const BlockPool& pool, InterblockMode interp, KernelBlockTable& blocks);
/// Sets each block's `needed` flag and step table for a TF (every block is needed for MIP).
/// A resident block is needed unless the TF is transparent over the sample range
/// (BlockPool::sample_ranges) of it and its resident neighbours, which bounds every value a
/// sample inside it can take.
void mark_needed_blocks(KernelBlockTable& blocks, const BlockPool& pool, const TransferFunction& tf,
                        bool mip, bool per_block_step);
/// On entry need[b] is 1 for the blocks rays must sample, over an nx × ny × nz grid (x
/// fastest); on return run[o · n + b] is, for each octant o of directions (bit a set: down axis
/// a), the side of the largest cube of blocks b + (±i, ±j, ±k), 0 ≤ i, j, k < side, signs by
/// o, with no needed block in the grid, capped at 255 (KernelBlock::octant_run).
void octant_runs(const std::vector<uint8_t>& need, int nx, int ny, int nz,
                 std::vector<uint8_t>& run);

}  // namespace fathom::detail
