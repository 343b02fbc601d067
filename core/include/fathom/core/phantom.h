#pragma once
/// Procedural CT phantoms in HU: the full-body default scene and the small hard cases.
#include <fathom/core/volume.h>

#include <cstdint>
#include <functional>
#include <string>

namespace fathom {

/// Parameters of the full-body CT phantom.
struct PhantomSpec {
    Vec3i dims{256, 256, 640};
    Vec3d spacing{1.8, 1.8, 3.0};  ///< mm
    uint64_t seed = 1;
    double noise_hu = 20;  ///< standard deviation of the additive noise
    /// z-slices per slab handed to the callback; 0 picks about 16 MiB per slab. The voxels
    /// never depend on it.
    int slab_slices = 0;
};

/// Calls `slab(k0, k1, voxels)` in increasing k with int16 HU values for z-slices
/// [k0, k1), x fastest. Each slab is generated in parallel; memory is bounded by one
/// slab group, not the whole volume. The result depends only on the spec (not on
/// threads or slab size). `progress(done, total)` is called after each slab.
void generate_body_phantom(const PhantomSpec& spec,
                           const std::function<void(int, int, const int16_t*)>& slab,
                           const std::function<void(int, int)>& progress = {});

/// The phantom's geometry: identity direction, centred on the patient origin, feet at k=0.
VolumeGeometry body_phantom_geometry(const PhantomSpec& spec);

/// The whole phantom in memory (int16, rescale 1/0, modality CT, units HU).
Volume make_body_phantom(const PhantomSpec& spec);

/// Writes the phantom to NRRD slab by slab (temp file + rename).
void write_body_phantom(const std::string& path, const PhantomSpec& spec,
                        const std::function<void(int, int)>& progress = {});

// ---- small hard cases for tests (DESIGN.md, testing model) ----

/// A ball of `inside` HU in `outside` HU, radius in mm, centred in the volume; float32 with a
/// linear edge ramp ±2 voxels wide, so that trilinear interpolation reproduces it and the
/// iso-surface at the mid value is the analytic sphere.
Volume make_sphere_phantom(Vec3i dims, Vec3d spacing, double radius_mm, double inside = 1000,
                           double outside = -1000);

/// A cube of `value` HU filling the corner that is patient-left, anterior and superior
/// (i.e. max x, min y, max z of an identity-direction volume), in a −1000 HU field.
Volume make_corner_marker_phantom(Vec3i dims, Vec3d spacing, double value = 1000);

/// Random-ish smooth field of int16 values spanning the full int16 range (extremes included).
Volume make_extremes_phantom(Vec3i dims, uint64_t seed);

}  // namespace fathom
