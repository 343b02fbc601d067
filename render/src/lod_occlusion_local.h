#pragma once
/// The occlusion part of the view-dependent LOD: how much of a view's light reaches a block.
#include <fathom/codec/fvb.h>
#include <fathom/core/camera.h>
#include <fathom/render/lod.h>

#include <vector>

namespace fathom {

/// Per block, the mean transmittance along the view's rays through it (what lies in front of
/// each point of their paths in it, the block's own share included): a coarse grid of
/// them (one per block's projected width, never more than the image's pixels) marched
/// through the block grid, each block letting through per mm what PerceptualTf::transmittance
/// says crosses its depth. An error in a block reaches the image scaled by that
/// transmittance, so the queue's keys are scaled by it. 1 for a block no ray meets (kept as
/// if seen); empty blocks (class Empty) neither occlude nor are scored. The blocks'
/// transmittances are kept while `classes` (a tag of klass and the TF behind it) is the same.
void block_visibility(const FvbReader& fvb, const std::vector<BlockClass>& klass, uint64_t classes,
                      const PerceptualTf& tstar, double reference_step_mm, const Camera& camera,
                      int width, int height, std::vector<float>& visibility);

}  // namespace fathom
