// The occlusion term of the view-dependent LOD selection (beyond the thesis): blocks behind
// what the TF makes opaque earn resolution only for the light that still reaches them.
#include "lod_occlusion_local.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace fathom {

namespace {

/// What a ray needs of a block and leaves there, in one place (one cache line a visit):
/// its extinction per mm (negative: empty, neither occluding nor scored), the sum over the
/// rays that met it of the mean transmittance along their paths through it, and their count.
struct BlockLight {
    float tau;
    float seen;
    uint32_t rays;
};

/// Marches one ray through the block grid (block b covers [b, b + 1) in u = (index + ½)/16),
/// adding the mean transmittance along its path through each non-empty block it enters to the
/// block's seen and counting the ray there.
void march(const Ray& r, const VolumeGeometry& g, const BlockGrid& grid,
           std::vector<BlockLight>& light) {
    const Vec3d o = g.patient_to_index(r.origin);
    const Vec3d d = g.patient_to_index(r.origin + r.dir) - o;  // index units per mm
    const double u0[3] = {(o.x + 0.5) / 16.0, (o.y + 0.5) / 16.0, (o.z + 0.5) / 16.0};
    const double du[3] = {d.x / 16.0, d.y / 16.0, d.z / 16.0};
    const double top[3] = {grid.dims.x / 16.0, grid.dims.y / 16.0, grid.dims.z / 16.0};
    const int n[3] = {grid.blocks.x, grid.blocks.y, grid.blocks.z};
    const ptrdiff_t stride[3] = {1, ptrdiff_t(n[0]), ptrdiff_t(n[0]) * n[1]};
    double t0 = 0, t1 = 1e300;
    for (int a = 0; a < 3; ++a) {
        if (std::abs(du[a]) < 1e-12) {
            if (u0[a] < 0 || u0[a] >= top[a]) return;
            continue;
        }
        const double ta = -u0[a] / du[a], tb = (top[a] - u0[a]) / du[a];
        t0 = std::max(t0, std::min(ta, tb));
        t1 = std::min(t1, std::max(ta, tb));
    }
    if (!(t0 < t1)) return;
    // The cell the ray starts in, and per axis the t of its next face, the t between faces
    // and the step through the grid; in scalars, so that they stay in registers.
    int c[3];
    double next[3], delta[3];
    for (int a = 0; a < 3; ++a) {
        const double u = u0[a] + du[a] * (0.5 * (t0 + std::min(t1, t0 + 1e-6)));
        c[a] = std::clamp(int(std::floor(u)), 0, n[a] - 1);
        const bool moves = std::abs(du[a]) >= 1e-12;
        next[a] = moves ? (double(c[a] + (du[a] > 0 ? 1 : 0)) - u0[a]) / du[a] : 1e300;
        delta[a] = moves ? 1.0 / std::abs(du[a]) : 1e300;
    }
    double nx = next[0], ny = next[1], nz = next[2];
    const double dx = delta[0], dy = delta[1], dz = delta[2];
    // Cells left before the ray leaves the grid along each axis.
    int left_x = du[0] > 0 ? n[0] - 1 - c[0] : c[0], left_y = du[1] > 0 ? n[1] - 1 - c[1] : c[1],
        left_z = du[2] > 0 ? n[2] - 1 - c[2] : c[2];
    const ptrdiff_t sx = du[0] > 0 ? stride[0] : -stride[0],
                    sy = du[1] > 0 ? stride[1] : -stride[1],
                    sz = du[2] > 0 ? stride[2] : -stride[2];
    BlockLight* block = light.data() + (c[2] * stride[2] + c[1] * stride[1] + c[0]);
    double transmittance = 1.0;
    double t = t0;
    for (;;) {
        const double tn = std::min(std::min(nx, ny), std::min(nz, t1));
        if (block->tau >= 0) {
            // The block's voxels lie along the whole path through it, each seen through what
            // lies in front of it: the mean of the transmittance over the path, T·(1 − e^−d)/d
            // for an optical depth d. Below 1e-4 nothing behind is worth a byte; the ray still
            // counts the blocks it passes, so that they are known to be hidden, not unseen.
            const double depth = double(block->tau) * (tn - t);
            const double after = transmittance > 1e-4 ? transmittance * std::exp(-depth) : 0.0;
            block->seen += float(depth > 1e-9 ? (transmittance - after) / depth : transmittance);
            ++block->rays;
            transmittance = after;
        }
        t = tn;
        if (t >= t1) break;
        if (nx == tn) {
            if (left_x-- == 0) break;
            nx += dx;
            block += sx;
        } else if (ny == tn) {
            if (left_y-- == 0) break;
            ny += dy;
            block += sy;
        } else {
            if (left_z-- == 0) break;
            nz += dz;
            block += sz;
        }
    }
}

}  // namespace

void block_visibility(const FvbReader& fvb, const std::vector<BlockClass>& klass, uint64_t classes,
                      const PerceptualTf& tstar, double reference_step_mm, const Camera& camera,
                      int width, int height, std::vector<float>& visibility) {
    const size_t nb = fvb.block_count();
    const VolumeGeometry& g = fvb.geometry();
    // The blocks' extinctions are kept while the classes (and the TF behind them) are the same.
    static thread_local std::vector<BlockLight> light;
    static thread_local uint64_t light_classes = 0;
    if (light_classes != classes || light.size() != nb) {
        // Per mm, from what crosses a block's depth (depth_steps reference steps).
        light.assign(nb, {-1.0f, 0.0f, 0});
        const double depth_mm = tstar.depth_steps() * reference_step_mm;
        for (size_t b = 0; b < nb; ++b)
            if (klass[b] != BlockClass::Empty)
                light[b].tau =
                    float(-std::log(std::max(double(tstar.transmittance(fvb.meta(b))), 1e-30)) /
                          depth_mm);
        light_classes = classes;
    } else {
        for (BlockLight& l : light) l.seen = 0.0f, l.rays = 0;
    }
    // A ray per block's projected width (its smallest side) at the view's target distance:
    // on LIDC the same figures as two (session 12's scan in BENCHMARKS.md), for a quarter
    // of the rays; half a ray per block misses blocks and loses most of the gain.
    const double block_mm = 16.0 * g.min_spacing();
    const double view_mm = camera.perspective
                               ? 2.0 * length(camera.target - camera.eye) *
                                     std::tan(0.5 * camera.fov_deg * std::numbers::pi / 180.0)
                               : camera.view_height_mm;
    const int h = std::clamp(int(std::ceil(view_mm / block_mm)), 1, std::max(1, height));
    const int w = std::clamp(int(std::lround(double(h) * width / std::max(1, height))), 1,
                             std::max(1, width));
    const CameraRays grid_rays(camera, w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) march(grid_rays.ray(x, y), g, fvb.grid(), light);
    visibility.resize(nb);
    for (size_t b = 0; b < nb; ++b)
        visibility[b] = light[b].rays ? light[b].seen / float(light[b].rays) : 1.0f;
}

}  // namespace fathom
