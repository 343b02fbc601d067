#pragma once
/// Reversible integer 5/3 lifting (JPEG 2000 Part 1) over a 16³ block, 4 dyadic levels.
///
/// After the forward transform the block is in Mallat layout: the approximation of level n
/// (n ∈ {8, 4, 2, 1}) occupies the corner [0,n)³, and the seven detail subbands of the step
/// from n to 2n occupy the octants of [0,2n)³ other than that corner. The approximation is
/// in data units (the 5/3 low-pass has unit DC gain), so a level-n decode is a coarse block.
#include <cstdint>

namespace fathom {

inline constexpr int kBlockSize = 16;
inline constexpr int kBlockVoxels = kBlockSize * kBlockSize * kBlockSize;
/// Resolutions a block can be decoded at, coarse to fine.
inline constexpr int kBlockLevels[5] = {1, 2, 4, 8, 16};

/// Forward 3-D 5/3 transform of a 16³ block (x fastest), in place, down to 1³.
void wavelet_forward_53(int32_t* block);

/// Inverse transform from the 1³ approximation up to resolution `n` (1, 2, 4, 8 or 16).
/// Only [0,n)³ of the block is read and written; the result is the level-n approximation.
void wavelet_inverse_53(int32_t* block, int n);

}  // namespace fathom
