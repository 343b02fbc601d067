#pragma once
/// The reference renderer: scalar, double precision, full resolution. It is the oracle
/// every faster path is measured against (DESIGN.md, testing model).
#include <fathom/core/camera.h>
#include <fathom/core/image.h>
#include <fathom/core/transfer_function.h>
#include <fathom/core/volume.h>
#include <fathom/render/interblock.h>

#include <cstdint>
#include <string>
#include <vector>

namespace fathom {

/// A ray step, in mm or as a fraction of the smallest voxel spacing.
struct StepSize {
    double value = 0.5;
    bool in_voxels = true;  ///< true: value × smallest spacing; false: value in mm
    /// The step in mm for a geometry; throws InvalidArgument when not positive, below 1/10000
    /// of a voxel or longer than the volume is across.
    double resolve_mm(const VolumeGeometry& g) const;
    /// Parses "0.5mm", "0.5vox" or a plain number (mm).
    static StepSize parse(const std::string& text);
};

enum class RenderMode { Composite, Mip };

/// Everything about a frame that is not the volume, the TF or the camera.
struct RenderSettings {
    int width = 512;
    int height = 512;
    StepSize step;
    double early_termination = 0.99;  ///< stop a ray once its opacity reaches this
    bool shade = false;               ///< gradient Blinn–Phong with a headlight
    RenderMode mode = RenderMode::Composite;
    Vec3d background{0, 0, 0};        ///< linear RGB
    double ambient = 0.3, diffuse = 0.7, specular = 0.25, shininess = 32;

    /// Throws InvalidArgument for sizes or thresholds that make no sense.
    void validate() const;
};

/// Where shading fades in with the gradient's magnitude g (physical units per voxel): a sample
/// is lit as flat (diffuse 1, no specular) for g ≤ lo, fully by its normal for g ≥ hi, and by
/// the blend w = (g − lo)/(hi − lo) between. Below lo a gradient is as small as the renderers'
/// rounding (the fast renderer's 32-bit floats) can make of a flat field, so its direction is
/// noise: lo = S·2^-17 and hi = S·2^-14, S the largest |physical value| of the volume plus
/// |intercept| (the size of the numbers the samples' float arithmetic rounds: about 0.02 to
/// 0.17 HU per voxel for CT). Only a field flat to within that is lit as flat.
struct GradientFade {
    double lo = 0, hi = 0;
    /// w for magnitude g.
    double weight(double g) const {
        if (g >= hi) return g > 0 ? 1.0 : 0.0;
        return g <= lo ? 0.0 : (g - lo) / (hi - lo);
    }
};
/// The fade for a volume of physical values in [lo, hi] stored with `rescale`.
GradientFade gradient_fade(double lo, double hi, const Rescale& rescale);

/// What a frame cost.
struct RenderStats {
    double wall_ms = 0;
    uint64_t samples = 0;  ///< interpolations + TF lookups + compositing steps
    uint64_t rays = 0;     ///< rays that entered the volume
    int width = 0, height = 0, threads = 0;
};

/// Renders `volume` through `tf` from `camera`. Deterministic: each pixel depends only on
/// its own ray, so the image is bit-identical for any thread count. When `depth` is given
/// it receives, per pixel, the distance (mm from the ray origin) to the middle of the step
/// in which the ray first met non-zero opacity, or +inf.
Image render_reference(const Volume& volume, const TransferFunction& tf, const Camera& camera,
                       const RenderSettings& settings, RenderStats* stats = nullptr,
                       std::vector<double>* depth = nullptr);


/// Renders the blocks a pool holds, each at its level. With InterblockMode::Nearest (the
/// default) access is nearest-block: the block holding the nearest voxel answers, a coarse
/// block interpolating between its own samples and a full-resolution block between voxels
/// (reading its neighbours' nearest coarse samples across its faces), so that with every block
/// at level 16 this is exactly render_reference on the full volume. Min, Split and Max blend
/// across faces with interblock interpolation (fathom/render/interblock.h).
Image render_reference(const BlockPool& pool, const TransferFunction& tf, const Camera& camera,
                       const RenderSettings& settings, RenderStats* stats = nullptr,
                       std::vector<double>* depth = nullptr,
                       InterblockMode interp = InterblockMode::Nearest);

/// render_reference on the full volume, for a pool that holds every block at level 16: the
/// voxels are read in place from the pool's blocks (no second copy of the volume) and
/// interpolated as render_reference(volume) does, without the interblock sampler's work per
/// sample, so the image is render_reference(volume)'s and, at level 16, the pool overload's.
/// InvalidArgument names the first block at another level.
Image render_reference_full(const BlockPool& pool, const TransferFunction& tf, const Camera& camera,
                            const RenderSettings& settings, RenderStats* stats = nullptr,
                            std::vector<double>* depth = nullptr);

}  // namespace fathom
