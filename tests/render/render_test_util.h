#pragma once
// Helpers shared by the render tests: packed volumes, LOD selections and frame settings.
#include "test_util.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/phantom.h>
#include <fathom/core/volume.h>
#include <fathom/render/lod.h>
#include <fathom/render/reference_renderer.h>

#include <cmath>
#include <functional>
#include <string>

namespace fathom::test {

/// The body phantom of these dimensions and spacing, packed losslessly to `path`; returns it.
inline std::string packed_phantom(const Vec3i& dims, const Vec3d& spacing, const std::string& path) {
    PhantomSpec spec;
    spec.dims = dims;
    spec.spacing = spacing;
    pack_volume(make_body_phantom(spec), path);
    return path;
}

/// A frame of w × h pixels with a step of `step_vox` × the smallest spacing.
inline RenderSettings settings(int w, int h, double step_vox = 0.5) {
    RenderSettings s;
    s.width = w;
    s.height = h;
    s.step = {step_vox, true};
    return s;
}

/// select_lod with one strategy and budget.
inline LodSelection select(const FvbReader& r, const TransferFunction& tf, LodStrategy s, size_t budget) {
    LodOptions o;
    o.strategy = s;
    o.budget_bytes = budget;
    return select_lod(r, tf, o);
}

/// A hand-made selection: block b at level_of(b) (0, 1, 2, 4, 8 or 16), under a huge budget.
inline LodSelection fixed_levels(const FvbReader& r, const std::function<int(size_t)>& level_of) {
    LodSelection sel;
    sel.level.resize(r.block_count());
    sel.klass.assign(r.block_count(), BlockClass::Varying);
    sel.budget_bytes = size_t(1) << 40;
    const size_t bpv = voxel_bytes(r.stored_type());
    for (size_t b = 0; b < r.block_count(); ++b) {
        sel.level[b] = uint8_t(level_of(b));
        sel.resident_bytes += size_t(sel.level[b]) * sel.level[b] * sel.level[b] * bpv;
    }
    return sel;
}

/// A smooth int16 field over 2×2×2 blocks (32³ voxels), for continuity tests.
inline Volume smooth_volume() {
    VolumeGeometry g;
    g.dims = {32, 32, 32};
    Volume v(g, VoxelType::Int16);
    for (int k = 0; k < 32; ++k)
        for (int j = 0; j < 32; ++j)
            for (int i = 0; i < 32; ++i)
                v.data<int16_t>()[v.index(i, j, k)] =
                    int16_t(500 + 300 * std::sin(i / 3.0) * std::cos(j / 4.0) + 8 * k + 50 * std::sin((i + k) / 5.0));
    return v;
}

}  // namespace fathom::test
