#pragma once
// Building the kernels' block table from a pool (not included by the per-ISA kernel files).
#include "ray_scene_local.h"

#include <fathom/core/transfer_function.h>
#include <fathom/render/block_pool.h>
#include <fathom/render/interblock.h>

#include <vector>

namespace fathom::detail {

/// The block table of a pool for an interpolation mode (levels, samples, fast ranges).
std::vector<KernelBlock> build_kernel_blocks(const BlockPool& pool, InterblockMode interp);
/// Sets each block's `needed` flag and step table for a TF (every block is needed for MIP).
void mark_needed_blocks(std::vector<KernelBlock>& blocks, const BlockPool& pool,
                        const TransferFunction& tf, bool mip, bool per_block_step);

}  // namespace fathom::detail
