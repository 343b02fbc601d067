#pragma once
/// Interblock interpolation over a block pool (thesis §3.1.4, paper IV): blocks at different
/// levels blend across their faces without seams and without duplicated samples.
#include <fathom/core/math.h>
#include <fathom/render/block_pool.h>

#include <string>

namespace fathom {

/// How samples between two blocks' sample boundaries are weighted (DESIGN.md).
enum class InterblockMode {
    Nearest,  ///< no interblock interpolation: the block holding the nearest voxel answers
              ///< (a full-resolution block reads its neighbours' nearest samples across faces)
    Min,      ///< minimum distance: the coarser value extends toward the face
    Split,    ///< boundary split: each block owns the half up to the face
    Max,      ///< maximum distance: linear across the whole gap
};
InterblockMode parse_interblock_mode(const std::string& name, const std::string& flag = "--interp");
const char* interblock_mode_name(InterblockMode m);

/// How far (voxels) the sample boundary of a block at `level` lies inside its low and high
/// faces: 0.5 and 16/level − 0.5 (samples on voxels s·16/level); 8 for a one-voxel block; 0.5
/// for a block that is not resident (level 0), which blends in as its mean beside a
/// full-resolution block (pair_edge_weight).
inline double interblock_delta_low(int level) {
    return level == 1 ? 8.0 : 0.5;
}
inline double interblock_delta_high(int level) {
    return level == 1 ? 8.0 : (level == 0 ? 0.5 : 16.0 / level - 0.5);
}

/// Grid coordinates of the block holding the voxel nearest p (continuous voxel index, clamped
/// into the volume): the block nearest-block access reads, and the home of every blend.
Vec3i nearest_block(const BlockGrid& g, const Vec3d& p);

/// The physical value of block b alone at `local` voxel coordinates within it: trilinear
/// between its own samples (sample s on voxel s·16/n), clamped to its sample box; the block
/// mean when it is not resident.
double sample_block(const BlockPool& pool, size_t b, const Vec3d& local);

/// The physical value at continuous voxel index p (voxel centres at integers).
///
/// A block at level n has its n samples per axis on voxels s·16/n of the block (the 5/3
/// low-pass is centred on even samples), so its sample boundary lies 0.5 voxel inside its low
/// face and 16/n − 0.5 inside its high face; a one-voxel block is constant and takes δ = 8 on
/// both faces, as if its sample sat at the centre (DESIGN.md's δ = 8/n). Inside the home
/// block's boundary sampling is plain trilinear within that block. Between two facing boundaries,
/// −δ_A and +δ_B about the face, each of up to 8 blocks contributes its value at the nearest point
/// of its own sample box, weighted by the product over axes of the edge weights of `mode`
/// (pair_edge_weight). A block that is not resident (empty under the TF) stands for its mean:
/// deep inside it that is the value, and within half a voxel of its faces, on both sides, it
/// blends as a full-resolution block would (trilinear toward its mean beside a full-resolution
/// block, as nearest-block access reads it; a coarser block keeps its own samples up to half a
/// voxel from the face). Rays are not marched through it (the renderers read its mean there),
/// but gradients sample these bands. All modes but Nearest are C⁰ across every face at every
/// pair of levels.
double sample_interblock(const BlockPool& pool, const Vec3d& p, InterblockMode mode);

/// The mode a pair of blocks at levels la (lower) and lb (upper) blends by: `mode`, or minimum
/// distance when either is not resident (level 0, δ = ½), so that a block not resident
/// reaches half a voxel into its neighbour whatever the neighbour's level.
inline InterblockMode pair_mode(InterblockMode mode, int la, int lb) {
    return la == 0 || lb == 0 ? InterblockMode::Min : mode;
}

/// The weight of the upper block of such a pair for x voxels above their face: DESIGN.md's
/// edge weight of pair_mode between −δ_high(la) and +δ_low(lb) (clamp(x + ½, 0, 1) beside a
/// block not resident).
double pair_edge_weight(InterblockMode mode, int la, int lb, double x);

}  // namespace fathom
