#include "brick_cache_local.h"
#include "embree_skip_local.h"
#include "kernel_tables_local.h"

#include <fathom/core/error.h>
#include <fathom/core/parallel.h>
#include <fathom/render/fast_renderer.h>

#include <x86intrin.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>

namespace fathom {

using detail::KernelBlock;
using detail::KernelCounters;
using detail::KernelScene;

namespace {

detail::KernelTable kernels_for(Isa isa) {
    switch (isa) {
    case Isa::Sse42: return detail::kernels_sse42();
    case Isa::Avx2: return detail::kernels_avx2();
    case Isa::Avx512: return detail::kernels_avx512();
    default: return detail::kernels_scalar();
    }
}

/// The packet width of each slot of KernelTable::trace.
constexpr int kSlotWidths[4] = {1, 8, 16, 32};

/// The slot of KernelTable::trace for packet width w; −1 when no kernel has that width.
int width_slot(int w) {
    for (int i = 0; i < 4; ++i)
        if (kSlotWidths[i] == w) return i;
    return -1;
}

}  // namespace

std::vector<int> packet_widths(Isa isa) {
    const detail::KernelTable table = kernels_for(isa);
    std::vector<int> widths;
    for (int i = 0; i < 4; ++i)
        if (table.trace[i]) widths.push_back(kSlotWidths[i]);
    return widths;
}

namespace {

/// The kernel for the options' ISA and packet width (FATHOM_ISA, FATHOM_PACKET_WIDTH).
detail::TraceFn choose_kernel(const FastOptions& o, Isa& isa, int& width) {
    isa = o.isa ? *o.isa : active_isa();
    FATHOM_THROW_IF(!isa_supported(isa), Unsupported, "this CPU cannot run the %s kernels",
                    isa_name(isa));
    width = o.packet_width;
    const char* env = o.packet_width ? nullptr : std::getenv("FATHOM_PACKET_WIDTH");
    if (env && *env) {
        // FATHOM_PACKET_WIDTH overrides the ISA's default, as FATHOM_ISA does the ISA.
        const std::string text = env;
        width = -1;
        for (const int w : kSlotWidths)
            if (text == std::to_string(w)) width = w;
        FATHOM_THROW_IF(width < 0, InvalidArgument, "FATHOM_PACKET_WIDTH='%s': use 1, 8, 16 or 32",
                        env);
    } else if (width == 0) {
        width = default_packet_width(isa);
    }
    const int slot = width_slot(width);
    FATHOM_THROW_IF(slot < 0, InvalidArgument, "packet width %d: use 1, 8, 16 or 32", width);
    const detail::KernelTable table = kernels_for(isa);
    const detail::TraceFn fn = table.trace[slot];
    if (!fn) {
        std::string built;  // the widths this ISA's kernels have
        for (const int w : packet_widths(isa))
            built += (built.empty() ? "" : ", ") + std::to_string(w);
        FATHOM_THROW(InvalidArgument, "packet width %d is not built for the %s kernels; use %s",
                     width, isa_name(isa), built.c_str());
    }
    return fn;
}

}  // namespace

namespace detail {

/// One frame's start: its clocks, the rebuilt tables' cost and the kernel chosen.
struct Frame {
    std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
    uint64_t tsc0 = __rdtsc();
    double prepare_ms = 0;
    Isa isa = Isa::Scalar;
    int width = 1;
    detail::TraceFn fn = nullptr;
    double elapsed_ms() const {
        return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    }
};

}  // namespace detail

using detail::Frame;

SkipMethod parse_skip_method(const std::string& name) {
    if (name == "dda") return SkipMethod::Dda;
    if (name == "embree") return SkipMethod::Embree;
    FATHOM_THROW(InvalidArgument, "--skip '%s': use dda or embree", name.c_str());
}

const char* skip_method_name(SkipMethod m) { return m == SkipMethod::Embree ? "embree" : "dda"; }

struct FastRenderer::Impl {
    const BlockPool& pool;
    std::unique_ptr<detail::EmbreeSkip> embree;
    bool embree_valid = false;
    detail::KernelBlockTable blocks;
    std::vector<float> tf_table;
    KernelScene scene;
    // What the cached tables were built for.
    uint64_t blocks_generation = UINT64_MAX;
    /// Identifies this block table, new on each rebuild: its bricks (brick_cache_local.h)
    /// and dual cells (DualCellMemo) in every thread's caches.
    uint64_t table_epoch = 0;
    int blocks_interp = -1;
    bool needed_valid = false, needed_per_block_step = false, needed_mip = false;
    std::vector<TfPoint> tf_points;
    double tf_reference_step = 0, tf_step_mm = 0;

    double box_lo[3] = {0, 0, 0}, box_hi[3] = {-1, -1, -1};  ///< the needed blocks' box

    explicit Impl(const BlockPool& p) : pool(p) {}

    /// The index-space box of the needed blocks (empty when none is).
    void needed_box() {
        const BlockGrid& grid = pool.grid();
        int lo[3] = {INT32_MAX, INT32_MAX, INT32_MAX}, hi[3] = {-1, -1, -1};
        for (int k = 0; k < grid.blocks.z; ++k)
            for (int j = 0; j < grid.blocks.y; ++j) {
                const KernelBlock* row = blocks.data() + grid.index(0, j, k);
                for (int i = 0; i < grid.blocks.x; ++i) {
                    if (!row[i].needed) continue;
                    const int c[3] = {i, j, k};
                    for (int a = 0; a < 3; ++a) {
                        lo[a] = std::min(lo[a], c[a]);
                        hi[a] = std::max(hi[a], c[a]);
                    }
                }
            }
        for (int a = 0; a < 3; ++a) {
            box_lo[a] = hi[a] < 0 ? 1.0 : lo[a] * 16.0 - 0.5;
            box_hi[a] = hi[a] < 0 ? 0.0 : hi[a] * 16.0 + 15.5;
        }
    }

    /// Pixel bounds (CameraRays::pixel_bounds) of the box that start_lane clips each ray to:
    /// the needed blocks' box within the volume. An empty bound when no block is needed;
    /// false when there is no bound (every tile is traced).
    bool needed_pixel_bounds(const CameraRays& rays, double bounds[4]) const {
        const VolumeGeometry& g = pool.fvb().geometry();
        double lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::max(-0.5, scene.needed_lo[a]);
            hi[a] = std::min(g.dims[a] - 0.5, scene.needed_hi[a]);
            if (lo[a] > hi[a]) {
                bounds[0] = bounds[2] = 1e300;
                bounds[1] = bounds[3] = -1e300;
                return true;
            }
        }
        Vec3d corner[8];
        for (int c = 0; c < 8; ++c)
            corner[c] = g.index_to_patient(
                Vec3d((c & 1) ? hi[0] : lo[0], (c & 2) ? hi[1] : lo[1], (c & 4) ? hi[2] : lo[2]));
        return rays.pixel_bounds(corner, 8, bounds);
    }

    void build_tf(const TransferFunction& tf, double step_mm);
    /// Rebuilds what changed; returns the ms it took.
    double prepare(const TransferFunction& tf, const RenderSettings& s, const FastOptions& o);
    Frame begin(const TransferFunction& tf, const RenderSettings& s, const FastOptions& o) {
        Frame f;
        f.prepare_ms = prepare(tf, s, o);
        f.fn = choose_kernel(o, f.isa, f.width);
        return f;
    }
};

void FastRenderer::Impl::build_tf(const TransferFunction& tf, double step_mm) {
    const auto& pts = tf.points();
    // Over the TF's span cut to the data's (tf_span): no sample takes values far beyond it.
    auto [lo, hi] = tf_span(tf, pool.fvb().value_range());
    // One entry per stored unit (at most 8192), on a grid through 0 so that TF points at whole
    // data values fall on entries. Each entry holds the TF at x_i and its left limit at
    // x_{i+1}: linear interpolation between them then follows the piecewise-linear TF, and an
    // opacity step at a grid point stays a step instead of a one-unit ramp.
    double dx = std::abs(pool.rescale().slope);
    if ((hi - lo) / dx + 2 > 8192) dx = (hi - lo) / 8190;
    lo = std::floor(lo / dx) * dx;
    const int entries = int(std::ceil((hi - lo) / dx)) + 2;
    const auto corrected = [&](const Rgba& c, int t) {
        if (t == 5) return std::clamp(c.a, 0.0, 1.0);  // MIP: uncorrected
        const double exponent = step_mm * double(1 << t) / tf.reference_step_mm();
        return c.a >= 1 ? 1.0 : (c.a <= 0 ? 0.0 : 1.0 - std::pow(1.0 - c.a, exponent));
    };
    tf_table.assign(size_t(6) * size_t(entries) * 8, 0.0f);
    for (int i = 0; i < entries; ++i) {
        const double x0 = lo + dx * i, x1 = lo + dx * (i + 1);
        const Rgba right = tf.evaluate(x0);
        const Rgba left = tf.evaluate(x1 - 1e-9 * std::max(1.0, std::abs(x1)));
        for (int t = 0; t < 6; ++t) {
            float* e = &tf_table[(size_t(t) * size_t(entries) + size_t(i)) * 8];
            const Rgba* c[2] = {&right, &left};
            for (int k = 0; k < 2; ++k) {
                e[4 * k + 0] = float(c[k]->r);
                e[4 * k + 1] = float(c[k]->g);
                e[4 * k + 2] = float(c[k]->b);
                e[4 * k + 3] = float(corrected(*c[k], t));
            }
        }
    }
    scene.tf.table = tf_table.data();
    scene.tf.entries = entries;
    scene.tf.lo = float(lo);
    scene.tf.inv_dx = float(1.0 / dx);
    tf_points = pts;
    tf_reference_step = tf.reference_step_mm();
    tf_step_mm = step_mm;
}

double FastRenderer::Impl::prepare(const TransferFunction& tf, const RenderSettings& s,
                                   const FastOptions& o) {
    s.validate();
    FATHOM_THROW_IF(!(o.shade_alpha_threshold >= 0 && o.shade_alpha_threshold < 1), InvalidArgument,
                    "the shading threshold must be in [0, 1), got %g", o.shade_alpha_threshold);
    const auto t0 = std::chrono::steady_clock::now();
    const VolumeGeometry& g = pool.fvb().geometry();
    const double step_mm = s.step.resolve_mm(g);
    const bool mip = s.mode == RenderMode::Mip;
    bool rebuilt = false;
    if (blocks_generation != pool.generation() || blocks_interp != int(o.interp)) {
        detail::build_kernel_blocks(pool, o.interp, blocks);
        // Bricks built from the previous table are stale now, in every thread's cache.
        static std::atomic<uint64_t> epochs{0};
        table_epoch = ++epochs;
        blocks_generation = pool.generation();
        blocks_interp = int(o.interp);
        rebuilt = true;
    }
    const auto& pts = tf.points();
    const bool same_tf = tf_points.size() == pts.size() && tf_reference_step == tf.reference_step_mm() &&
                         tf_step_mm == step_mm &&
                         std::equal(pts.begin(), pts.end(), tf_points.begin(), [](const TfPoint& a, const TfPoint& b) {
                             return a.value == b.value && a.rgb.x == b.rgb.x && a.rgb.y == b.rgb.y &&
                                    a.rgb.z == b.rgb.z && a.alpha == b.alpha;
                         });
    if (!same_tf) build_tf(tf, step_mm);
    if (rebuilt || !same_tf || !needed_valid || needed_per_block_step != o.per_block_step ||
        needed_mip != mip) {
        detail::mark_needed_blocks(blocks, pool, tf, mip, o.per_block_step);
        needed_box();
        embree_valid = false;
        needed_valid = true;
        needed_per_block_step = o.per_block_step;
        needed_mip = mip;
    }

    KernelScene& sc = scene;
    sc.blocks = blocks.data();
    for (int a = 0; a < 3; ++a) {
        sc.needed_lo[a] = box_lo[a];
        sc.needed_hi[a] = box_hi[a];
    }
    for (int a = 0; a < 3; ++a) {
        sc.blocks_dim[a] = pool.grid().blocks[a];
        sc.dims[a] = g.dims[a];
    }
    const VoxelType vt = pool.fvb().stored_type();
    sc.stored_type = vt == VoxelType::UInt8 ? 0 : (vt == VoxelType::Int16 ? 1 : 2);
    sc.slope = float(pool.rescale().slope);
    sc.intercept = float(pool.rescale().intercept);
    sc.interp = int(o.interp);
    sc.step_mm = step_mm;
    const Vec3d inv_s{1.0 / g.spacing.x, 1.0 / g.spacing.y, 1.0 / g.spacing.z};
    const Mat3 dir_inv = g.direction.inverse();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
            sc.to_index[r * 3 + c] = dir_inv(r, c) * inv_s[r];
            sc.grad_to_patient[r * 3 + c] = g.direction(r, c) * inv_s[c];
        }
    for (int a = 0; a < 3; ++a) {
        sc.origin[a] = g.origin[a];
        sc.background[a] = float(s.background[a]);
    }
    sc.mip = mip;
    sc.shade = s.shade && !mip;
    sc.early_termination = float(s.early_termination);
    sc.shade_alpha_threshold = float(o.shade_alpha_threshold);
    sc.ambient = float(s.ambient);
    sc.diffuse = float(s.diffuse);
    sc.specular = float(s.specular);
    sc.shininess = float(s.shininess);
    sc.shininess_whole =
        s.shininess >= 1 && s.shininess <= 256 && s.shininess == std::floor(s.shininess)
            ? int(s.shininess)
            : 0;
    const auto [value_lo, value_hi] = pool.fvb().value_range();
    const GradientFade fade = gradient_fade(value_lo, value_hi, pool.rescale());
    sc.fade_lo = float(fade.lo);
    sc.fade_scale = fade.hi > fade.lo ? float(1.0 / (fade.hi - fade.lo)) : 1e30f;
    sc.profile = o.profile;
    // Shaded frames' bricks carry a second apron sample (gradient_range): another epoch.
    detail::set_brick_apron(sc, sc.shade ? 2 : 1);
    sc.brick_epoch = o.bricks ? 2 * table_epoch + uint64_t(sc.brick_apron - 1) : 0;
    sc.table_epoch = table_epoch;
    sc.brick_runs = o.brick_runs;
    sc.embree = o.skip == SkipMethod::Embree;
    if (sc.embree && !embree_valid) {
        // The BVH follows the needed blocks: rebuilt when the TF or the LOD changes only.
        if (!embree) embree = std::make_unique<detail::EmbreeSkip>();
        embree->build(blocks.data(), blocks.size(), sc.blocks_dim, sc.dims);
        embree_valid = true;
    }
    sc.embree_scene = sc.embree ? embree->scene() : nullptr;
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}


void FastRenderer::check_options(const FastOptions& options) {
    Isa isa;
    int width;
    (void)choose_kernel(options, isa, width);
}

namespace {

void fill_stats(const KernelCounters& n, const Frame& fr, double wall_ms, int threads, FastStats* fs) {
    if (!fs) return;
    const double cycles_per_ms = wall_ms > 0 ? double(__rdtsc() - fr.tsc0) / wall_ms : 0.0;
    fs->isa = fr.isa;
    fs->packet_width = fr.width;
    fs->blocks_visited = n.blocks_visited;
    fs->slow_samples = n.slow_samples;
    fs->lane_utilization = n.packet_steps ? double(n.lane_steps) / double(n.packet_steps) : 0.0;
    fs->samples_per_second_per_core =
        wall_ms > 0 ? double(n.samples) / (wall_ms * 1e-3 * std::max(1, threads)) : 0.0;
    // Building bricks is sampling work done when a lane enters a block: it counts in the
    // sample phase, not in the skip phase whose clock it ran under.
    fs->skip_ms = cycles_per_ms > 0 ? double(n.skip_cycles - n.brick_cycles) / cycles_per_ms : 0.0;
    fs->sample_ms =
        cycles_per_ms > 0 ? double(n.sample_cycles + n.brick_cycles) / cycles_per_ms : 0.0;
    fs->brick_ms = cycles_per_ms > 0 ? double(n.brick_cycles) / cycles_per_ms : 0.0;
    fs->brick_builds = n.brick_builds;
    fs->run_samples = n.run_samples;
    fs->culled_pixels = n.culled_pixels;
    fs->shade_ms = cycles_per_ms > 0 ? double(n.shade_cycles) / cycles_per_ms : 0.0;
    fs->prepare_ms = fr.prepare_ms;
}

}  // namespace

FastRenderer::FastRenderer(const BlockPool& pool) : m(std::make_unique<Impl>(pool)) {}
FastRenderer::~FastRenderer() = default;

Image FastRenderer::render(const TransferFunction& tf, const Camera& camera,
                           const RenderSettings& settings, const FastOptions& options,
                           RenderStats* stats, FastStats* fast_stats) {
    Image img;
    render_into(img, tf, camera, settings, options, stats, fast_stats);
    return img;
}

void FastRenderer::render_into(Image& img, const TransferFunction& tf, const Camera& camera,
                               const RenderSettings& settings, const FastOptions& options,
                               RenderStats* stats, FastStats* fast_stats) {
    const Frame fr = m->begin(tf, settings, options);
    const int w = settings.width, h = settings.height;
    constexpr int kTile = 16;
    const int tiles_x = (w + kTile - 1) / kTile, tiles_y = (h + kTile - 1) / kTile;
    std::vector<KernelCounters> per_tile(size_t(tiles_x) * size_t(tiles_y));
    if (img.width != w || img.height != h || img.rgba.size() != size_t(w) * size_t(h) * 4) img = Image(w, h);
    const KernelScene& scene = m->scene;
    const CameraRays camera_rays(camera, w, h);
    double bounds[4];
    const bool cull = options.tile_culling && m->needed_pixel_bounds(camera_rays, bounds);
    parallel_for_2d(w, h, kTile, [&](int x0, int x1, int y0, int y1) {
        // A pixel's ray meets the needed box only inside the bounds; one pixel of margin
        // covers their rounding.
        if (cull && (x1 - 1 < bounds[0] - 1 || x0 > bounds[1] + 1 || y1 - 1 < bounds[2] - 1 ||
                     y0 > bounds[3] + 1)) {
            // What the kernel writes for a ray that meets nothing.
            const float bg[4] = {scene.background[0], scene.background[1], scene.background[2], 0};
            for (int y = y0; y < y1; ++y)
                for (int x = x0; x < x1; ++x) std::copy_n(bg, 4, img.pixel(x, y));
            per_tile[size_t(y0 / kTile) * size_t(tiles_x) + size_t(x0 / kTile)].culled_pixels =
                uint64_t(x1 - x0) * uint64_t(y1 - y0);
            return;
        }
        // Rays in 4×4 squares, so that the rays side by side in a packet are neighbours on
        // both image axes (the kernel refills lanes from this order).
        Ray rays[kTile * kTile];
        int pixel[kTile * kTile];
        float rgba[kTile * kTile * 4];
        int count = 0;
        for (int sy = y0; sy < y1; sy += 4)
            for (int sx = x0; sx < x1; sx += 4)
                for (int y = sy; y < std::min(sy + 4, y1); ++y)
                    for (int x = sx; x < std::min(sx + 4, x1); ++x) {
                        pixel[count] = (y - y0) * kTile + (x - x0);
                        rays[count++] = camera_rays.ray(x, y);
                    }
        KernelCounters& n = per_tile[size_t(y0 / kTile) * size_t(tiles_x) + size_t(x0 / kTile)];
        fr.fn(scene, rays, count, rgba, n);
        for (int i = 0; i < count; ++i) {
            const int x = x0 + pixel[i] % kTile, y = y0 + pixel[i] / kTile;
            std::copy_n(rgba + size_t(i) * 4, 4, img.pixel(x, y));
        }
    });
    KernelCounters total;
    for (const KernelCounters& n : per_tile) total.add(n);
    const double wall_ms = fr.elapsed_ms();
    const int threads = active_threads();
    if (stats) {
        stats->wall_ms = wall_ms;
        stats->samples = total.samples;
        stats->rays = total.rays;
        stats->width = w;
        stats->height = h;
        stats->threads = threads;
    }
    fill_stats(total, fr, wall_ms, threads, fast_stats);
}

std::vector<float> FastRenderer::trace(const std::vector<Ray>& rays, const TransferFunction& tf,
                                       const RenderSettings& settings, const FastOptions& options,
                                       FastStats* fast_stats) {
    const Frame fr = m->begin(tf, settings, options);
    std::vector<float> rgba(rays.size() * 4);
    KernelCounters n;
    FATHOM_THROW_IF(rays.size() > size_t(INT32_MAX), InvalidArgument, "too many rays");
    fr.fn(m->scene, rays.data(), int(rays.size()), rgba.data(), n);
    fill_stats(n, fr, fr.elapsed_ms(), 1, fast_stats);
    return rgba;
}

}  // namespace fathom
