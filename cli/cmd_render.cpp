// fathom render FILE: a volume rendering of a CT/MR volume to PNG, EXR or TIFF.
#include "commands.h"
#include "options.h"

#include <fathom/core/image.h>
#include <fathom/core/parallel.h>
#include <fathom/core/transfer_function.h>
#include <fathom/core/volume_io.h>
#include <fathom/render/reference_renderer.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <memory>

namespace fathom::cli {

Command add_render(CLI::App& app) {
    struct Opts {
        std::string file, tf = "bone", out, size = "512x512", stats, step = "0.5vox";
        std::string eye, target, up = "0,0,1", background = "black";
        InputOptions input;
        int threads = 0;
        double azimuth = 0, elevation = 0, zoom = 1, perspective = 0, early = 0.99;
        bool shade = false, mip = false, reference = false;
    };
    auto o = std::make_shared<Opts>();
    CLI::App* sub = app.add_subcommand("render", "Render a volume with a transfer function");
    sub->add_option("FILE", o->file, "Volume file, DICOM folder or .fvb")->required();
    add_input_options(*sub, o->input);
    sub->add_option("--tf", o->tf,
                    "Transfer function: a preset (bodybag, skin, bone, vessels, soft) or a "
                    ".json file")
        ->capture_default_str();
    sub->add_option("-o,--output", o->out, "Output image: .png, .exr, .tif")->required();
    sub->add_option("--size", o->size, "Image size WIDTHxHEIGHT")->capture_default_str();
    sub->add_option("--threads", o->threads, "Worker threads (default: all cores)")
        ->check(CLI::Range(0, 4096));
    sub->add_option("--stats", o->stats, "Write frame statistics as JSON to this file");
    sub->add_option("--azimuth", o->azimuth,
                    "Orbit angle about the patient's long axis, degrees (0 anterior, 90 left)")
        ->capture_default_str();
    sub->add_option("--elevation", o->elevation, "Orbit elevation, degrees (90 = from above)")
        ->check(CLI::Range(-90.0, 90.0))
        ->capture_default_str();
    sub->add_option("--zoom", o->zoom, "Zoom (1 fits the volume)")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    sub->add_option("--perspective", o->perspective,
                    "Perspective projection with this vertical field of view, degrees")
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
                  "Use the reference renderer (the only renderer in this version)");
    return {sub, [o]() {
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
                const TransferFunction tf = TransferFunction::load(o->tf);

                const auto t_load = std::chrono::steady_clock::now();
                const Volume vol = load_volume(o->file, o->input);
                const double load_ms = std::chrono::duration<double, std::milli>(
                                           std::chrono::steady_clock::now() - t_load)
                                           .count();
                Camera cam;
                if (!o->eye.empty()) {
                    cam.eye = parse_vec3(o->eye, "--eye");
                    cam.target = parse_vec3(o->target, "--target");
                    cam.up = parse_vec3(o->up, "--up");
                    FATHOM_THROW_IF(length(cross(cam.target - cam.eye, cam.up)) < 1e-9,
                                    InvalidArgument,
                                    "--eye, --target and --up: the view direction must not be "
                                    "parallel to up");
                    cam.perspective = o->perspective > 0;
                    cam.fov_deg = o->perspective > 0 ? o->perspective : 30;
                    cam.view_height_mm = 2.0 * vol.geometry().radius() / o->zoom;
                } else {
                    cam = Camera::orbit(vol.geometry(), o->azimuth, o->elevation, o->zoom,
                                        o->perspective > 0, o->perspective > 0 ? o->perspective : 30);
                }
                ThreadLimit limit(o->threads);
                RenderStats stats;
                const Image img = render_reference(vol, tf, cam, s, &stats);
                stats.threads = limit.threads();
                write_image(o->out, img);
                if (!o->stats.empty()) {
                    nlohmann::json j = {{"renderer", "reference"},
                                        {"wall_ms", stats.wall_ms},
                                        {"load_ms", load_ms},
                                        {"samples", stats.samples},
                                        {"rays", stats.rays},
                                        {"width", stats.width},
                                        {"height", stats.height},
                                        {"threads", stats.threads},
                                        {"step_mm", s.step.resolve_mm(vol.geometry())},
                                        {"tf", tf.name()}};
                    write_text_file(o->stats, j.dump(2) + "\n");
                }
                std::printf("%s: %dx%d, %s, %.1f ms, %llu samples\n", o->out.c_str(), s.width,
                            s.height, tf.name().c_str(), stats.wall_ms,
                            (unsigned long long)stats.samples);
                return 0;
            }};
}

}  // namespace fathom::cli
