// The occlusion term of the view-dependent LOD selection (beyond the thesis): blocks behind
// what the TF makes opaque earn resolution only for the light that still reaches them.
#include "lod_occlusion_local.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <utility>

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

/// e^−d and the mean transmittance over a path of optical depth d, (1 − e^−d)/d, tabulated
/// over d in [0, kMaxDepth] at kPerUnit entries per unit and read linearly (to 8e-6): the
/// march's two transcendental functions per block become one table read. Beyond kMaxDepth
/// nothing is let through (e^−16 < 1.2e-7) and the mean is 1/d.
class DepthTable {
  public:
    static constexpr int kPerUnit = 128;
    static constexpr double kMaxDepth = 16.0;
    DepthTable() {
        for (size_t i = 0; i < m_entry.size(); ++i) {
            const double d = double(i) / kPerUnit;
            m_entry[i] = {std::exp(-d), i == 0 ? 1.0 : -std::expm1(-d) / d};
        }
    }
    /// {e^−d, (1 − e^−d)/d} for d ≥ 0.
    std::pair<double, double> at(double d) const {
        if (!(d < kMaxDepth)) return {0.0, 1.0 / d};
        const double x = d * kPerUnit;
        const size_t i = size_t(x);
        const double f = x - double(i);
        const Entry& a = m_entry[i];
        const Entry& b = m_entry[i + 1];
        return {a.pass + f * (b.pass - a.pass), a.mean + f * (b.mean - a.mean)};
    }

  private:
    struct Entry {
        double pass, mean;
    };
    std::array<Entry, size_t(kMaxDepth) * kPerUnit + 2> m_entry;
};

/// A ray direction in block units (u = (index + ½)/16) per mm, with what the march divides
/// by worked out once: for an orthographic view, once per view.
struct GridDir {
    double du[3], inv[3];  ///< inv = 1/du, 0 along an axis the ray does not move on
    bool moves[3];
};
GridDir grid_dir(const VolumeGeometry& g, const Vec3d& dir_mm) {
    const Vec3d d = g.patient_to_index(g.origin + dir_mm);  // index units per mm
    GridDir r;
    for (int a = 0; a < 3; ++a) {
        r.du[a] = d[a] / 16.0;
        r.moves[a] = std::abs(r.du[a]) >= 1e-12;
        r.inv[a] = r.moves[a] ? 1.0 / r.du[a] : 0.0;
    }
    return r;
}

/// Marches one ray, from `origin` (patient mm) along `dir`, through the block grid (block b
/// covers [b, b + 1) in u), adding the mean transmittance along its path through each
/// non-empty block it enters to the block's seen and counting the ray there.
void march(const Vec3d& origin, const GridDir& dir, const VolumeGeometry& g, const BlockGrid& grid,
           const DepthTable& depths, std::vector<BlockLight>& light) {
    const Vec3d o = g.patient_to_index(origin);
    const double u0[3] = {(o.x + 0.5) / 16.0, (o.y + 0.5) / 16.0, (o.z + 0.5) / 16.0};
    const double* du = dir.du;
    const double top[3] = {grid.dims.x / 16.0, grid.dims.y / 16.0, grid.dims.z / 16.0};
    const int n[3] = {grid.blocks.x, grid.blocks.y, grid.blocks.z};
    const ptrdiff_t stride[3] = {1, ptrdiff_t(n[0]), ptrdiff_t(n[0]) * n[1]};
    double t0 = 0, t1 = 1e300;
    for (int a = 0; a < 3; ++a) {
        if (!dir.moves[a]) {
            if (u0[a] < 0 || u0[a] >= top[a]) return;
            continue;
        }
        const double ta = -u0[a] * dir.inv[a], tb = (top[a] - u0[a]) * dir.inv[a];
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
        next[a] = dir.moves[a] ? (double(c[a] + (du[a] > 0 ? 1 : 0)) - u0[a]) * dir.inv[a] : 1e300;
        delta[a] = dir.moves[a] ? std::abs(dir.inv[a]) : 1e300;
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
        // The block's voxels lie along the whole path through it, each seen through what lies
        // in front of it: the mean of the transmittance over the path, T·(1 − e^−d)/d for an
        // optical depth d. Below 1e-4 nothing behind is worth a byte; the ray still counts the
        // blocks it passes, so that they are known to be hidden, not unseen. Empty blocks
        // (τ < 0) are passed untouched: writing their lines too made the pass 1.4× slower.
        if (block->tau >= 0) {
            const auto [pass, mean] = depths.at(double(block->tau) * (tn - t));
            block->seen += float(transmittance * mean);
            ++block->rays;
            transmittance = transmittance > 1e-4 ? transmittance * pass : 0.0;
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
    static thread_local std::vector<uint32_t> occupied;  // the non-empty blocks
    static thread_local uint64_t light_classes = 0;
    if (light_classes != classes || light.size() != nb) {
        // Per mm, from what crosses a block's depth (depth_steps reference steps).
        light.assign(nb, {-1.0f, 0.0f, 0});
        occupied.clear();
        const double depth_mm = tstar.depth_steps() * reference_step_mm;
        for (size_t b = 0; b < nb; ++b)
            if (klass[b] != BlockClass::Empty) {
                light[b].tau =
                    float(-std::log(std::max(double(tstar.transmittance(fvb.meta(b))), 1e-30)) /
                          depth_mm);
                occupied.push_back(uint32_t(b));
            }
        visibility.assign(nb, 1.0f);
        light_classes = classes;
    } else {
        for (const uint32_t b : occupied) light[b].seen = 0.0f, light[b].rays = 0;
    }
    // A ray per block side along each image axis, at the view's target distance: along an
    // image axis, the shortest block side among the volume axes within 60° of it (where a
    // block's sides are not alike, as in a full-body CT's 0.98 × 0.98 × 0.6 mm voxels, fewer
    // rays than the smallest side everywhere). On LIDC one ray per smallest side gave the
    // same figures as two (session 12's scan in BENCHMARKS.md); half a ray per block, and one
    // per block's whole projected width at 45°, missed blocks and lost much of the gain.
    const Vec3d fwd = normalize(camera.target - camera.eye),
                right = normalize(cross(fwd, camera.up)), up = cross(right, fwd);
    double across_mm = 1e300, along_mm = 1e300;  // ray spacing along right and up
    for (int a = 0; a < 3; ++a) {
        Vec3d axis;
        axis[a] = 1.0;
        const Vec3d dir = g.direction * axis;
        const double side_mm = 16.0 * g.spacing[a];
        if (std::abs(dot(dir, right)) >= 0.5) across_mm = std::min(across_mm, side_mm);
        if (std::abs(dot(dir, up)) >= 0.5) along_mm = std::min(along_mm, side_mm);
    }
    const double view_mm = camera.perspective
                               ? 2.0 * length(camera.target - camera.eye) *
                                     std::tan(0.5 * camera.fov_deg * std::numbers::pi / 180.0)
                               : camera.view_height_mm;
    const double aspect = double(std::max(1, width)) / double(std::max(1, height));
    const int h = std::clamp(int(std::ceil(view_mm / along_mm)), 1, std::max(1, height));
    const int w = std::clamp(int(std::ceil(view_mm * aspect / across_mm)), 1, std::max(1, width));
    // The image's rays at the centres of a w × h grid over it.
    const CameraRays image_rays(camera, std::max(1, width), std::max(1, height));
    const double px = double(std::max(1, width)) / w, py = double(std::max(1, height)) / h;
    static const DepthTable depths;
    const GridDir parallel = grid_dir(g, fwd);  // every ray's, for an orthographic view
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const Ray r = image_rays.ray((x + 0.5) * px - 0.5, (y + 0.5) * py - 0.5);
            march(r.origin, camera.perspective ? grid_dir(g, r.dir) : parallel, g, fvb.grid(),
                  depths, light);
        }
    visibility.resize(nb, 1.0f);
    for (const uint32_t b : occupied)
        visibility[b] = light[b].rays ? light[b].seen / float(light[b].rays) : 1.0f;
}

}  // namespace fathom
