#pragma once
// Empty-space skipping with Embree 3: a BVH over the boxes of the blocks rays must sample,
// queried with ray packets for each lane's next block (the alternative to the block DDA).
#include "ray_scene_local.h"

#include <cstdint>
#include <vector>

namespace fathom::detail {

class EmbreeSkip {
  public:
    EmbreeSkip();
    ~EmbreeSkip();
    EmbreeSkip(const EmbreeSkip&) = delete;
    EmbreeSkip& operator=(const EmbreeSkip&) = delete;
    /// Rebuilds the BVH over the needed blocks: index-space boxes clipped to the volume and
    /// grown by 1/64 voxel, so that a float ray within rounding of a block is told of it.
    void build(const KernelBlock* blocks, size_t count, const int blocks_dim[3], const int dims[3]);
    /// The committed scene (RTCScene).
    void* scene() const { return m_scene; }
    /// Whether this Embree build traces 16-wide packets natively (else two 8-wide calls).
    bool native16() const { return m_native16; }

  private:
    void* m_device = nullptr;
    void* m_scene = nullptr;
    bool m_native16 = false;
    std::vector<float> m_boxes;  ///< 6 floats per primitive: lo xyz, hi xyz
};

}  // namespace fathom::detail
