#include <fathom/core/error.h>
#include <fathom/core/parallel.h>
#include <fathom/render/block_pool.h>
#include <fathom/render/interblock.h>
#include <fathom/render/reference_renderer.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

namespace fathom {

double StepSize::resolve_mm(const VolumeGeometry& g) const {
    const double mm = in_voxels ? value * g.min_spacing() : value;
    FATHOM_THROW_IF(!(mm > 0) || !std::isfinite(mm), InvalidArgument,
                    "--step must be positive, got %g%s", value, in_voxels ? "vox" : "mm");
    FATHOM_THROW_IF(mm < 1e-4 * g.min_spacing(), InvalidArgument,
                    "--step %g mm is below 1/10000 of a voxel; use a larger step", mm);
    // Samples sit on multiples of the step along each ray: one longer than the volume is
    // across would leave every ray without a sample, and the image blank.
    const double across = 2 * g.radius();
    FATHOM_THROW_IF(mm > across, InvalidArgument,
                    "--step %g mm is longer than the volume is across (%.1f mm); use a smaller "
                    "step",
                    mm, across);
    return mm;
}

StepSize StepSize::parse(const std::string& text) {
    StepSize s;
    std::string num = text;
    s.in_voxels = false;
    if (num.size() > 3 && num.compare(num.size() - 3, 3, "vox") == 0) {
        s.in_voxels = true;
        num.resize(num.size() - 3);
    } else if (num.size() > 2 && num.compare(num.size() - 2, 2, "mm") == 0) {
        num.resize(num.size() - 2);
    }
    size_t used = 0;
    try {
        s.value = std::stod(num, &used);
    } catch (...) {
        used = 0;
    }
    FATHOM_THROW_IF(used == 0 || used != num.size() || !(s.value > 0), InvalidArgument,
                    "--step '%s': give a positive length such as 0.5mm or 0.5vox", text.c_str());
    return s;
}

GradientFade gradient_fade(double lo, double hi, const Rescale& rescale) {
    const double scale = std::max(std::abs(lo), std::abs(hi)) + std::abs(rescale.intercept);
    if (!std::isfinite(scale)) return {};
    return {scale * 0x1p-17, scale * 0x1p-14};
}

namespace {

GradientFade gradient_fade(const FvbReader& fvb, const Rescale& rescale) {
    const auto [lo, hi] = fvb.value_range();
    return gradient_fade(lo, hi, rescale);
}

}  // namespace

void RenderSettings::validate() const {
    FATHOM_THROW_IF(width < 1 || height < 1 || width > 32768 || height > 32768, InvalidArgument,
                    "--size %dx%d: width and height must be in 1..32768", width, height);
    FATHOM_THROW_IF(!(early_termination > 0 && early_termination <= 1), InvalidArgument,
                    "--early-termination must be in (0, 1], got %g", early_termination);
    for (int c = 0; c < 3; ++c)
        FATHOM_THROW_IF(!(background[c] >= 0 && background[c] <= 1), InvalidArgument,
                        "--background components must be in [0, 1]");
}

namespace {

/// Trilinear interpolation of stored values at a continuous index, clamped to the voxel
/// centres at the border (the outer half voxel repeats the edge value).
template <class T> struct TrilinearSampler {
    const T* data;
    int nx, ny, nz;
    size_t sx, sxy;

    double fetch(int i, int j, int k) const { return double(data[size_t(k) * sxy + size_t(j) * sx + size_t(i)]); }

    double operator()(const Vec3d& p) const {
        return trilinear([this](int i, int j, int k) { return fetch(i, j, k); }, p, {nx, ny, nz});
    }
    double marched(const Vec3d& p) const { return (*this)(p); }
};

/// TrilinearSampler over a pool that holds every block at level 16: the voxel (i, j, k)
/// read in place from its block's slot.
template <class T>
struct PoolVoxelSampler {
    const std::vector<const T*>& blocks;  ///< per block, its 16³ stored samples
    size_t bx, bxy;                       ///< blocks per row, per slice
    int nx, ny, nz;
    double fetch(int i, int j, int k) const {
        const T* b = blocks[size_t(k >> 4) * bxy + size_t(j >> 4) * bx + size_t(i >> 4)];
        return double(b[(size_t(k & 15) << 8) | (size_t(j & 15) << 4) | size_t(i & 15)]);
    }
    double operator()(const Vec3d& p) const {
        return trilinear([this](int i, int j, int k) { return fetch(i, j, k); }, p, {nx, ny, nz});
    }
    double marched(const Vec3d& p) const { return (*this)(p); }
};

/// Nearest-block access or interblock interpolation over the pool (thesis §3.1.4). A ray is
/// not marched through a block that is not resident (the TF leaves it out, so its mean, all
/// the pool holds of it, is transparent), as the fast renderer's skipping never enters one:
/// marched() answers that mean there. Gradients take the blend itself, which reaches half a
/// voxel into such a block from a resident neighbour.
struct InterblockSampler {
    const BlockPool& pool;
    InterblockMode mode;
    double operator()(const Vec3d& p) const { return sample_interblock(pool, p, mode); }
    double marched(const Vec3d& p) const {
        const Vec3i home = nearest_block(pool.grid(), p);
        const size_t b = pool.grid().index(home.x, home.y, home.z);
        return pool.level(b) == 0 ? pool.mean(b) : (*this)(p);
    }
};

/// Ray/box overlap in index space; the box spans voxel faces [-0.5, n-0.5]. False also for a
/// ray with a NaN or infinite part or without a direction, which would never leave the box.
bool clip_ray(const Vec3d& o, const Vec3d& d, const Vec3i& n, double& t0, double& t1) {
    t0 = -std::numeric_limits<double>::infinity();
    t1 = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
        const double lo = -0.5, hi = double(n[a]) - 0.5;
        if (!std::isfinite(o[a]) || !std::isfinite(d[a])) return false;
        if (std::abs(d[a]) < 1e-300) {
            if (o[a] < lo || o[a] > hi) return false;
            continue;
        }
        double ta = (lo - o[a]) / d[a], tb = (hi - o[a]) / d[a];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    return t0 <= t1 && std::isfinite(t1);
}

struct RayResult {
    Vec3d color;      // premultiplied, linear
    double alpha = 0;
    uint64_t samples = 0;
    double depth = std::numeric_limits<double>::infinity();
};

template <class Sampler>
RayResult march(const Sampler& sampler, const VolumeGeometry& g, const Rescale& rs,
                const GradientFade& fade, const Mat3& to_index, const TransferFunction& tf,
                const RenderSettings& s, double step_mm, const Ray& ray) {
    RayResult r;
    const Vec3d o = to_index * (ray.origin - g.origin);
    const Vec3d d = to_index * ray.dir;  // index units per mm
    double t0, t1;
    if (!clip_ray(o, d, g.dims, t0, t1)) return r;
    t0 = std::max(t0, 0.0);
    if (t1 < t0) return r;
    r.samples = 0;
    // Sample positions are anchored at multiples of the step from the ray origin, so that
    // renderers and volumes agree on where samples fall.
    const long long k_begin = (long long)std::ceil(t0 / step_mm);
    const long long k_end = (long long)std::floor(t1 / step_mm);
    const double exponent = step_mm / tf.reference_step_mm();
    const Mat3 grad_to_patient = g.direction;  // applied to per-mm index gradients
    const Vec3d inv_spacing{1.0 / g.spacing.x, 1.0 / g.spacing.y, 1.0 / g.spacing.z};
    double max_value = -std::numeric_limits<double>::infinity();
    bool any = false;
    for (long long k = k_begin; k <= k_end; ++k) {
        const double t = double(k) * step_mm;
        const Vec3d p = o + d * t;
        const double v = rs.to_physical(sampler.marched(p));
        ++r.samples;
        if (s.mode == RenderMode::Mip) {
            max_value = std::max(max_value, v);
            any = true;
            continue;
        }
        const Rgba c = tf.evaluate(v);
        if (c.a <= 0) continue;
        const double a = c.a >= 1 ? 1.0 : 1.0 - std::pow(1.0 - c.a, exponent);  // opacity correction
        if (!std::isfinite(r.depth)) r.depth = t - 0.5 * step_mm;
        Vec3d rgb{c.r, c.g, c.b};
        if (s.shade) {
            // Central differences one voxel apart, converted to a patient-space gradient.
            Vec3d gi;
            for (int ax = 0; ax < 3; ++ax) {
                Vec3d e{0, 0, 0};
                e[ax] = 1.0;
                gi[ax] = 0.5 * (sampler(p + e) - sampler(p - e)) * rs.slope;
            }
            const Vec3d grad = grad_to_patient * (gi * inv_spacing);
            const double len = length(grad), w = fade.weight(length(gi));
            double diffuse = 1.0, spec = 0.0;
            if (w > 0) {
                // Headlight: the light comes from the eye, so L = V = −ray direction, H = L.
                const double ndl = std::abs(dot(grad / len, ray.dir));
                diffuse = 1.0 + w * (ndl - 1.0);
                spec = w * std::pow(ndl, s.shininess);
            }
            rgb = rgb * (s.ambient + s.diffuse * diffuse) + Vec3d(1, 1, 1) * (s.specular * spec);
        }
        r.color += rgb * ((1.0 - r.alpha) * a);  // thesis eq. 1.2, front to back
        r.alpha += (1.0 - r.alpha) * a;
        if (r.alpha >= s.early_termination) break;
    }
    if (s.mode == RenderMode::Mip && any) {
        const Rgba c = tf.evaluate(max_value);
        r.alpha = std::clamp(c.a, 0.0, 1.0);
        r.color = Vec3d(c.r, c.g, c.b) * r.alpha;
        if (r.alpha > 0) r.depth = 0;
    }
    return r;
}

}  // namespace

namespace {

template <class Sampler>
Image render_with(const Sampler& sampler, const VolumeGeometry& g, const Rescale& rescale,
                  const GradientFade& fade, const TransferFunction& tf, const Camera& camera,
                  const RenderSettings& settings, RenderStats* stats, std::vector<double>* depth) {
    settings.validate();
    const auto start = std::chrono::steady_clock::now();
    const double step_mm = settings.step.resolve_mm(g);
    const Vec3d inv_s{1.0 / g.spacing.x, 1.0 / g.spacing.y, 1.0 / g.spacing.z};
    Mat3 to_index = g.direction.inverse();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) to_index(r, c) *= inv_s[r];

    Image img(settings.width, settings.height);
    if (depth) depth->assign(size_t(settings.width) * size_t(settings.height),
                             std::numeric_limits<double>::infinity());
    std::atomic<uint64_t> samples{0}, rays{0};
    const CameraRays camera_rays(camera, settings.width, settings.height);
    parallel_for_2d(settings.width, settings.height, 16, [&](int x0, int x1, int y0, int y1) {
        uint64_t tile_samples = 0, tile_rays = 0;
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) {
                const Ray ray = camera_rays.ray(x, y);
                const RayResult r =
                    march(sampler, g, rescale, fade, to_index, tf, settings, step_mm, ray);
                tile_samples += r.samples;
                tile_rays += r.samples > 0;
                const Vec3d c = r.color + settings.background * (1.0 - r.alpha);
                float* px = img.pixel(x, y);
                px[0] = float(c.x);
                px[1] = float(c.y);
                px[2] = float(c.z);
                px[3] = float(r.alpha);
                if (depth) (*depth)[size_t(y) * size_t(settings.width) + size_t(x)] = r.depth;
            }
        samples += tile_samples;
        rays += tile_rays;
    });
    if (stats) {
        stats->wall_ms =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
        stats->samples = samples;
        stats->rays = rays;
        stats->width = settings.width;
        stats->height = settings.height;
    }
    return img;
}

}  // namespace

Image render_reference(const Volume& volume, const TransferFunction& tf, const Camera& camera,
                       const RenderSettings& settings, RenderStats* stats,
                       std::vector<double>* depth) {
    const VolumeGeometry& g = volume.geometry();
    return visit_voxels(volume, [&](const auto* data) {
        using T = std::remove_const_t<std::remove_pointer_t<decltype(data)>>;
        const TrilinearSampler<T> sampler{data, g.dims.x, g.dims.y, g.dims.z, size_t(g.dims.x),
                                          size_t(g.dims.x) * size_t(g.dims.y)};
        const auto [lo, hi] = volume.physical_range();
        return render_with(sampler, g, volume.rescale, gradient_fade(lo, hi, volume.rescale), tf,
                           camera, settings, stats, depth);
    });
}

Image render_reference_full(const BlockPool& pool, const TransferFunction& tf, const Camera& camera,
                            const RenderSettings& settings, RenderStats* stats,
                            std::vector<double>* depth) {
    const FvbReader& fvb = pool.fvb();
    const VolumeGeometry& g = fvb.geometry();
    const BlockGrid& grid = pool.grid();
    for (size_t b = 0; b < grid.count(); ++b)
        FATHOM_THROW_IF(pool.level(b) != 16, InvalidArgument,
                        "%s: block %zu is at level %d; the full-resolution reference needs every "
                        "block at 16 (an unlimited budget with --lod uni)",
                        fvb.path().c_str(), b, pool.level(b));
    auto render = [&](auto tag) {
        using T = decltype(tag);
        std::vector<const T*> blocks(grid.count());
        for (size_t b = 0; b < blocks.size(); ++b)
            blocks[b] = static_cast<const T*>(pool.block_samples(b));
        const PoolVoxelSampler<T> sampler{blocks,
                                          size_t(grid.blocks.x),
                                          size_t(grid.blocks.x) * size_t(grid.blocks.y),
                                          g.dims.x,
                                          g.dims.y,
                                          g.dims.z};
        return render_with(sampler, g, pool.rescale(), gradient_fade(fvb, pool.rescale()), tf,
                           camera, settings, stats, depth);
    };
    switch (fvb.stored_type()) {
        case VoxelType::UInt8:
            return render(uint8_t{});
        case VoxelType::UInt16:
            return render(uint16_t{});
        case VoxelType::Int16:
            return render(int16_t{});
        default:
            FATHOM_THROW(Unsupported, "%s: stored voxel type %d has no integer samples",
                         fvb.path().c_str(), int(fvb.stored_type()));
    }
}

Image render_reference(const BlockPool& pool, const TransferFunction& tf, const Camera& camera,
                       const RenderSettings& settings, RenderStats* stats,
                       std::vector<double>* depth, InterblockMode interp) {
    const VolumeGeometry& g = pool.fvb().geometry();
    const InterblockSampler sampler{pool, interp};
    return render_with(sampler, g, Rescale{}, gradient_fade(pool.fvb(), pool.rescale()), tf, camera,
                       settings, stats, depth);
}

}  // namespace fathom
