// fathom render FILE: a volume rendering of a CT/MR volume to PNG, EXR or TIFF.
#include "commands.h"
#include "options.h"
#include "progress.h"
#include "temp_pack.h"

#include <fathom/core/image.h>
#include <fathom/core/parallel.h>
#include <fathom/core/text_file.h>
#include <fathom/core/transfer_function.h>
#include <fathom/core/volume_io.h>
#include <fathom/codec/fvb.h>
#include <fathom/render/block_pool.h>
#include <fathom/render/fast_renderer.h>
#include <fathom/render/isa.h>
#include <fathom/render/interblock.h>
#include <fathom/render/lod.h>
#include <fathom/render/reference_renderer.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <future>
#include <memory>

#include <unistd.h>

namespace fathom::cli {

namespace {
/// The farthest an explicit camera's eye or target may lie from the patient origin, in mm (a
/// kilometre: any view of a scan, with room for numerics that stay finite).
constexpr double kMaxCameraMm = 1e6;

/// One of --tf's transfer functions, and what its images' names carry when there are several.
struct RenderTf {
    std::string spec;  ///< as given: a preset name or a .json path
    TransferFunction tf;
    std::string suffix;  ///< "_bone", or "_" and the JSON file's stem; empty for a single TF
};

/// --tf's transfer functions: one (a preset, or a JSON file, even one whose path holds a
/// comma), or several separated by commas, each a preset or a JSON file. Each is loaded (and
/// refused) here, before any work; two whose images would have the same names are refused.
std::vector<RenderTf> load_render_tfs(const std::string& arg) {
    std::error_code ec;
    if (arg.find(',') == std::string::npos || TransferFunction::is_preset(arg) ||
        std::filesystem::exists(arg, ec))
        return {{arg, TransferFunction::load(arg), ""}};
    std::vector<RenderTf> tfs;
    for (const std::string& part : split_list(arg)) {
        FATHOM_THROW_IF(part.empty(), InvalidArgument,
                        "--tf '%s': an empty entry; give presets or .json files separated by "
                        "commas",
                        arg.c_str());
        const std::string suffix =
            "_" + (TransferFunction::is_preset(part) ? part
                                                     : std::filesystem::path(part).stem().string());
        for (const RenderTf& t : tfs)
            FATHOM_THROW_IF(t.suffix == suffix, InvalidArgument,
                            "--tf '%s': '%s' and '%s' would both write the images named *%s; "
                            "give each TF once, in files of different names",
                            arg.c_str(), t.spec.c_str(), part.c_str(), suffix.c_str());
        tfs.push_back({part, TransferFunction::load(part), suffix});
    }
    return tfs;
}

/// OUT with `suffix` and, in an orbit, the frame's number before its extension:
/// out_bone_007.png.
std::string image_path(const std::string& out, const std::string& suffix, int frame, int frames) {
    std::string tail = suffix;
    if (frames > 1) tail += detail::format("_%03d", frame);
    const auto dot = out.find_last_of('.');
    const auto slash = out.find_last_of('/');
    if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return out + tail;
    return out.substr(0, dot) + tail + out.substr(dot);
}

/// A pooled frame's statistics for --stats: the selection, the pool's update and, for the
/// fast renderer (`fs` not null), its counters.
nlohmann::json pooled_frame_json(const LodSelection& sel, const BlockPool::Update& up,
                                 const BlockPool& pool, bool budgeted, LodStrategy strategy,
                                 InterblockMode interp, const FastStats* fs,
                                 const FastOptions& fo) {
    nlohmann::json fj = {{"select_ms", sel.select_ms},
                         {"decode_ms", up.decode_ms},
                         {"blocks_decoded", up.decoded_blocks},
                         {"voxels_decoded", up.voxels_decoded},
                         {"budget_bytes", budgeted ? sel.budget_bytes : 0},
                         {"resident_bytes", pool.resident_bytes()},
                         {"blocks_per_level",
                          {{"1", sel.blocks_per_level[0]},
                           {"2", sel.blocks_per_level[1]},
                           {"4", sel.blocks_per_level[2]},
                           {"8", sel.blocks_per_level[3]},
                           {"16", sel.blocks_per_level[4]}}},
                         {"empty_blocks", sel.empty_blocks},
                         {"flat_blocks", sel.flat_blocks},
                         {"lod", lod_strategy_name(strategy)},
                         {"interp", interblock_mode_name(interp)}};
    if (fs) {
        fj["isa"] = isa_name(fs->isa);
        fj["packet_width"] = fs->packet_width;
        fj["per_block_step"] = fo.per_block_step;
        fj["skip"] = skip_method_name(fo.skip);
        fj["samples_per_second_per_core"] = fs->samples_per_second_per_core;
        fj["lane_utilization"] = fs->lane_utilization;
        fj["blocks_visited"] = fs->blocks_visited;
        fj["interblock_samples"] = fs->slow_samples;
        fj["bricks"] = fo.bricks;
        fj["brick_builds"] = fs->brick_builds;
        fj["culled_pixels"] = fs->culled_pixels;
        fj["brick_ms"] = fs->brick_ms;
        fj["skip_ms"] = fs->skip_ms;
        fj["sample_ms"] = fs->sample_ms;
        fj["shade_ms"] = fs->shade_ms;
        fj["prepare_ms"] = fs->prepare_ms;
    }
    return fj;
}
}  // namespace

Command add_render(CLI::App& app) {
    struct Opts {
        std::string file, tf = "bone", out, size = "512x512", stats, step = "0.5vox";
        std::string eye, target, up = "0,0,1", background = "black";
        std::string budget, lod = "tf", frames, interp = "max", skip = "dda";
        InputOptions input;
        int threads = 0;
        double azimuth = 0, elevation = 0, zoom = 1, perspective = 0, early = 0.99;
        bool shade = false, mip = false, reference = false, view_lod = false, fixed_step = false,
             no_bricks = false;
    };
    auto o = std::make_shared<Opts>();
    CLI::App* sub = app.add_subcommand("render", "Render a volume with a transfer function");
    sub->add_option("FILE", o->file, "Volume file, DICOM folder or .fvb")->required();
    add_input_options(*sub, o->input);
    sub->add_option("--tf", o->tf,
                    "Transfer function: a preset (bodybag, skin, bone, vessels, soft) or a "
                    ".json file; several separated by commas (bodybag,skin,bone) render one "
                    "after another from the same block pool, into OUT_bodybag.png, "
                    "OUT_skin.png, ... (a JSON file's stem names its images)")
        ->capture_default_str();
    sub->add_option("-o,--output", o->out, "Output image: .png, .exr, .tif")->required();
    sub->add_option("--size", o->size, "Image size WIDTHxHEIGHT")->capture_default_str();
    sub->add_option("--threads", o->threads, "Worker threads (default: all cores)")
        ->check(CLI::Range(0, 4096));
    sub->add_option("--stats", o->stats, "Write frame statistics as JSON to this file");
    sub->add_option("--azimuth", o->azimuth,
                    "Orbit angle about the patient's long axis, degrees (0 anterior, 90 left)")
        ->check(finite_number())
        ->capture_default_str();
    sub->add_option("--elevation", o->elevation, "Orbit elevation, degrees (90 = from above)")
        ->check(finite_number())
        ->check(CLI::Range(-90.0, 90.0))
        ->capture_default_str();
    sub->add_option("--zoom", o->zoom, "Zoom (1 fits the volume)")
        ->check(positive_number())
        ->capture_default_str();
    sub->add_option("--perspective", o->perspective,
                    "Perspective projection with this vertical field of view, degrees")
        ->check(finite_number())
        ->check(CLI::Range(1.0, 160.0));
    sub->add_option("--eye", o->eye, "Explicit camera position x,y,z (mm, LPS)");
    sub->add_option("--target", o->target, "Explicit camera target x,y,z (mm, LPS)");
    sub->add_option("--up", o->up, "Explicit camera up vector x,y,z")->capture_default_str();
    sub->add_option("--step", o->step, "Ray step: 0.5mm, or 0.5vox (× smallest spacing)")
        ->capture_default_str();
    sub->add_option("--early-termination", o->early, "Stop a ray at this opacity")
        ->check(CLI::Range(0.01, 1.0))
        ->capture_default_str();
    sub->add_option("--background", o->background, "Background sRGB r,g,b in 0..1 or #rrggbb")
        ->capture_default_str();
    sub->add_flag("--shade", o->shade, "Gradient Blinn-Phong shading with a headlight");
    sub->add_flag("--mip", o->mip, "Maximum intensity projection");
    sub->add_flag("--reference", o->reference,
                  "Use the reference renderer (scalar, double precision: the oracle) instead of "
                  "the fast packet renderer");
    sub->add_option("--budget", o->budget,
                    "Render from a block pool of at most this many voxel bytes (e.g. 64MiB), each "
                    "block at the level the LOD selection picks (default: no limit)");
    sub->add_option("--lod", o->lod, "LOD strategy with --budget: tf, rece or uni")
        ->capture_default_str();
    sub->add_option("--interp", o->interp,
                    "Interblock interpolation between blocks at different levels: nearest, min, "
                    "split or max")
        ->capture_default_str();
    sub->add_option("--skip", o->skip,
                    "Fast renderer: empty-space skipping with the block DDA (dda) or an Embree "
                    "BVH (embree)")
        ->capture_default_str();
    sub->add_flag("--fixed-step", o->fixed_step,
                  "Fast renderer: keep the base step in every block instead of step x 16/n in a "
                  "block at level n");
    sub->add_flag("--no-bricks", o->no_bricks,
                  "Fast renderer: sample near block faces through the face and interblock "
                  "paths instead of per-thread bricks (block copies with an apron of one or, "
                  "when shading, two samples from neighbours at the same level, or with "
                  "--interp nearest at any level); the same image up to float rounding, for A/B "
                  "timing");
    sub->add_flag("--view-lod", o->view_lod,
                  "With --budget: select the levels for this view: down-weight upgrades finer "
                  "than a pixel, skip blocks outside the view and (--lod tf) weigh each block by "
                  "the light that reaches it past what the TF makes opaque");
    sub->add_option("--frames", o->frames,
                    "Render a camera orbit, e.g. orbit:36, reusing the block pool between frames; "
                    "images are written as OUT_000.png, OUT_001.png, ...");
    return {sub, [o, sub]() {
                // Options that would be ignored without a word are refused instead.
                if (o->reference) {
                    for (const char* f : {"--skip", "--no-bricks", "--fixed-step"})
                        FATHOM_THROW_IF(sub->count(f) > 0, InvalidArgument,
                                        "%s applies to the fast renderer; leave it out with "
                                        "--reference",
                                        f);
                    FATHOM_THROW_IF(
                        sub->count("--interp") > 0 && o->budget.empty(), InvalidArgument,
                        "--interp with --reference needs --budget (the oracle reads the "
                        "volume itself, with no blocks to blend, unless it renders a "
                        "block pool)");
                }
                FATHOM_THROW_IF(o->mip && o->shade, InvalidArgument,
                                "--mip and --shade: a maximum intensity projection is not shaded; "
                                "choose one");
                FATHOM_THROW_IF(o->eye.empty() && sub->count("--up") > 0, InvalidArgument,
                                "--up goes with --eye and --target (the orbit camera keeps the "
                                "patient's head up)");
                RenderSettings s;
                parse_size(o->size, s.width, s.height);
                s.step = StepSize::parse(o->step);
                s.early_termination = o->early;
                s.shade = o->shade;
                s.mode = o->mip ? RenderMode::Mip : RenderMode::Composite;
                s.background = parse_srgb_color(o->background, "--background");
                s.validate();
                FATHOM_THROW_IF(o->eye.empty() != o->target.empty(), InvalidArgument,
                                "--eye and --target go together");
                const std::vector<RenderTf> tfs = load_render_tfs(o->tf);
                int frames = 1;
                if (!o->frames.empty()) {
                    FATHOM_THROW_IF(o->frames.rfind("orbit:", 0) != 0, InvalidArgument,
                                    "--frames '%s': expected orbit:N", o->frames.c_str());
                    const std::string n = o->frames.substr(6);
                    FATHOM_THROW_IF(
                        n.empty() || n.find_first_not_of("0123456789") != std::string::npos ||
                            n.size() > 6,
                        InvalidArgument, "--frames '%s': expected orbit:N, N a whole number",
                        o->frames.c_str());
                    frames = std::atoi(n.c_str());
                    FATHOM_THROW_IF(frames < 1 || frames > 100000, InvalidArgument,
                                    "--frames '%s': N must be in 1..100000", o->frames.c_str());
                }
                // Explicit cameras: finite, within reach of the patient, and an up that is a
                // direction (scaled, so that no product of huge components overflows).
                Vec3d eye, target, up;
                if (!o->eye.empty()) {
                    eye = parse_vec3(o->eye, "--eye");
                    target = parse_vec3(o->target, "--target");
                    up = parse_vec3(o->up, "--up");
                    for (const auto& [v, flag] :
                         {std::pair{eye, "--eye"}, std::pair{target, "--target"}})
                        for (int a = 0; a < 3; ++a)
                            FATHOM_THROW_IF(std::abs(v[a]) > kMaxCameraMm, InvalidArgument,
                                            "%s: %g mm is beyond the %g mm fathom accepts; give "
                                            "patient coordinates in mm",
                                            flag, v[a], kMaxCameraMm);
                    const double big = std::max({std::abs(up.x), std::abs(up.y), std::abs(up.z)});
                    FATHOM_THROW_IF(big == 0, InvalidArgument, "--up: give a direction, not 0,0,0");
                    up = up * (1.0 / big);
                    FATHOM_THROW_IF(length(target - eye) < 1e-9, InvalidArgument,
                                    "--eye and --target: they are the same point; give a target "
                                    "away from the eye");
                    FATHOM_THROW_IF(length(cross(normalize(target - eye), normalize(up))) < 1e-9,
                                    InvalidArgument,
                                    "--eye, --target and --up: the view direction must not be "
                                    "parallel to up");
                }
                o->input.check(o->file);
                // Every output is checked before any work: a mistyped folder costs no render.
                check_image_path(o->out);
                if (!o->stats.empty()) {
                    check_output_path(o->stats);
                    check_not_input(o->stats, o->file, "--stats");
                    for (const RenderTf& t : tfs) check_not_input(o->stats, t.spec, "--stats");
                    std::error_code ec;
                    FATHOM_THROW_IF(std::filesystem::weakly_canonical(o->stats, ec) ==
                                        std::filesystem::weakly_canonical(o->out, ec),
                                    InvalidArgument,
                                    "--stats '%s' is the image's file too; give it its own",
                                    o->stats.c_str());
                }
                check_not_input(o->out, o->file, "-o");
                // The fast renderer always reads a block pool: a .fvb as it is, any other
                // volume packed losslessly into a temporary .fvb first. The reference renderer
                // reads the pool only with --budget.
                const bool fast = !o->reference;

                const bool pooled = fast || !o->budget.empty();
                const LodStrategy strategy = parse_lod_strategy(o->lod);
                const InterblockMode interp = parse_interblock_mode(o->interp);
                const size_t budget = o->budget.empty() ? size_t(1) << 50 : parse_budget(o->budget);
                ThreadLimit limit(o->threads);
                FastOptions fo;
                fo.interp = interp;
                fo.per_block_step = !o->fixed_step;
                fo.bricks = !o->no_bricks;
                fo.skip = parse_skip_method(o->skip);
                fo.profile = !o->stats.empty();
                // A bad FATHOM_ISA or FATHOM_PACKET_WIDTH is refused before any work.
                if (fast) FastRenderer::check_options(fo);

                const auto t_load = std::chrono::steady_clock::now();
                std::unique_ptr<TempPack> temp;
                std::unique_ptr<FvbReader> fvb;
                std::unique_ptr<Volume> vol;
                const bool is_fvb = o->input.raw.empty() && is_fvb_file(o->file);
                if (pooled) {
                    if (!is_fvb) temp = std::make_unique<TempPack>(o->file, o->input);
                    fvb = std::make_unique<FvbReader>(temp ? temp->path : o->file);
                } else {
                    vol = std::make_unique<Volume>(load_volume(o->file, o->input));
                }
                const VolumeGeometry& geom = pooled ? fvb->geometry() : vol->geometry();
                {
                    const auto [lo, hi] = pooled ? fvb->value_range() : vol->physical_range();
                    std::vector<std::string> presets;
                    for (const RenderTf& t : tfs)
                        if (TransferFunction::is_preset(t.spec)) presets.push_back(t.spec);
                    warn_if_not_hounsfield("render", o->file, presets,
                                           pooled ? fvb->modality() : vol->modality,
                                           pooled ? fvb->units() : vol->units, lo, hi,
                                           "give a TF in the volume's own values with --tf "
                                           "FILE.json ('fathom info' shows their histogram)");
                }
                const double load_ms = std::chrono::duration<double, std::milli>(
                                           std::chrono::steady_clock::now() - t_load)
                                           .count();
                std::unique_ptr<BlockPool> pool;
                std::unique_ptr<FastRenderer> renderer;
                if (pooled) pool = std::make_unique<BlockPool>(*fvb);
                if (fast) renderer = std::make_unique<FastRenderer>(*pool);

                // Every TF's frames, one TF after another: `total` images.
                const int total = frames * int(tfs.size());
                // Frames show progress on a terminal's stderr when stdout, where each frame's
                // line goes, is not that terminal (batch mode: stdout to a file).
                std::unique_ptr<Progress> progress;
                if (total > 1 && ::isatty(1) != 1) progress = std::make_unique<Progress>("frames");
                // Frame g is written while frame g + 1 renders (an image's encoding is one
                // thread's work, rendering is every thread's): two images take turns, and a
                // frame's line is printed once its file is in place.
                Image images[2];            // reused between the frames
                LodSelection sel;           // likewise
                std::future<void> writing;  // the previous frame's write
                std::string written;        // its line
                int written_frames = 0;     // frames whose files are in place, that one too
                const auto finish_write = [&] {
                    if (!writing.valid()) return;
                    writing.get();  // its error, if any, ends the command here
                    std::fputs(written.c_str(), stdout);
                    std::fflush(stdout);  // a log file follows the frames one by one
                    if (progress) progress->update(double(written_frames), double(total));
                };
                nlohmann::json per_tf = nlohmann::json::array();
                for (size_t t = 0; t < tfs.size(); ++t) {
                    const TransferFunction& tf = tfs[t].tf;
                    nlohmann::json frame_stats = nlohmann::json::array();
                    nlohmann::json j;
                    for (int f = 0; f < frames; ++f) {
                        const int g = int(t) * frames + f;  // the frame's place among all
                        const double az = o->azimuth + 360.0 * f / frames;
                        Camera cam;
                        if (!o->eye.empty()) {
                            cam.eye = eye;
                            cam.target = target;
                            cam.up = up;
                            cam.perspective = o->perspective > 0;
                            cam.fov_deg = o->perspective > 0 ? o->perspective : 30;
                            cam.view_height_mm = 2.0 * geom.radius() / o->zoom;
                        } else {
                            cam = Camera::orbit(geom, az, o->elevation, o->zoom, o->perspective > 0,
                                                o->perspective > 0 ? o->perspective : 30,
                                                double(s.width) / double(s.height));
                        }
                        Image& img = images[g & 1];
                        RenderStats stats;
                        FastStats fs;
                        nlohmann::json fj;
                        if (pooled) {
                            LodOptions lo;
                            lo.strategy = strategy;
                            lo.budget_bytes = budget;
                            if (o->view_lod) {
                                lo.camera = &cam;
                                lo.width = s.width;
                                lo.height = s.height;
                            }
                            select_lod(*fvb, tf, lo, sel);
                            const BlockPool::Update up = pool->apply(sel);
                            if (fast)
                                renderer->render_into(img, tf, cam, s, fo, &stats, &fs);
                            else
                                img = render_reference(*pool, tf, cam, s, &stats, nullptr, interp);
                            fj = pooled_frame_json(sel, up, *pool, !o->budget.empty(), strategy,
                                                   interp, fast ? &fs : nullptr, fo);
                        } else {
                            img = render_reference(*vol, tf, cam, s, &stats);
                        }
                        stats.threads = limit.threads();
                        const std::string out = image_path(o->out, tfs[t].suffix, f, frames);
                        fj["wall_ms"] = stats.wall_ms;
                        fj["samples"] = stats.samples;
                        fj["rays"] = stats.rays;
                        fj["azimuth"] = az;
                        if (f == 0) {
                            j = fj;
                            j["renderer"] =
                                fast ? "fast" : (pooled ? "reference-pool" : "reference");
                            j["load_ms"] = load_ms;
                            j["width"] = stats.width;
                            j["height"] = stats.height;
                            j["threads"] = stats.threads;
                            j["step_mm"] = s.step.resolve_mm(geom);
                            j["tf"] = tf.name();
                        }
                        frame_stats.push_back(fj);
                        std::string line = detail::format(
                            "%s: %dx%d, %s, %.1f ms, %llu samples", out.c_str(), s.width, s.height,
                            tf.name().c_str(), stats.wall_ms, (unsigned long long)stats.samples);
                        if (fast)
                            line += detail::format(", %s x%d", isa_name(fs.isa), fs.packet_width);
                        if (pooled)
                            line += detail::format(
                                ", select %.2f ms, decoded %zu blocks in %.1f ms, resident %.1f "
                                "MiB",
                                fj["select_ms"].get<double>(), fj["blocks_decoded"].get<size_t>(),
                                fj["decode_ms"].get<double>(),
                                double(pool->resident_bytes()) / (1 << 20));
                        line += "\n";
                        finish_write();  // frame g − 1's, which used the other image
                        written = std::move(line);
                        written_frames = g + 1;
                        // One frame is written right away, in this thread (finish_write below).
                        writing = std::async(total > 1 ? std::launch::async : std::launch::deferred,
                                             [out, &img] { write_image(out, img); });
                    }
                    if (frames > 1) j["frames"] = frame_stats;
                    per_tf.push_back(std::move(j));
                }
                finish_write();
                // One TF's statistics as they always were; several TFs' in a list, each as one
                // TF's would be.
                const nlohmann::json stats_json =
                    tfs.size() == 1 ? per_tf[0] : nlohmann::json{{"tfs", per_tf}};
                if (!o->stats.empty()) write_text_atomic(o->stats, stats_json.dump(2) + "\n");
                return 0;
            }};
}

}  // namespace fathom::cli
