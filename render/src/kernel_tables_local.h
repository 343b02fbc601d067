#pragma once
// Building the kernels' block table from a pool (not included by the per-ISA kernel files).
#include "ray_scene_local.h"

#include <fathom/core/transfer_function.h>
#include <fathom/render/block_pool.h>
#include <fathom/render/interblock.h>

#include <array>
#include <vector>

namespace fathom::detail {

/// The block table of a pool for an interpolation mode (levels, samples, fast ranges).
std::vector<KernelBlock> build_kernel_blocks(const BlockPool& pool, InterblockMode interp);
/// Physical {min, max} of each resident block's decoded samples (a coarse level's
/// approximation may leave the block's metadata range); {+inf, -inf} when not resident.
std::vector<std::array<float, 2>> block_sample_ranges(const BlockPool& pool);
/// Sets each block's `needed` flag and step table for a TF (every block is needed for MIP).
/// A resident block is needed unless the TF is transparent over the sample range of it and
/// its resident neighbours, which bounds every value a sample inside it can take.
void mark_needed_blocks(std::vector<KernelBlock>& blocks, const BlockPool& pool,
                        const std::vector<std::array<float, 2>>& ranges,
                        const TransferFunction& tf, bool mip, bool per_block_step);

}  // namespace fathom::detail
