// fathom compare A.png B.png: perceptual distortion of A against reference B (thesis §3.1.3).
#include "commands.h"
#include "options.h"

#include <fathom/core/image.h>
#include <fathom/core/text_file.h>
#include <fathom/render/compare.h>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <memory>

namespace fathom::cli {

Command add_compare(CLI::App& app) {
    struct Opts {
        std::string a, b, heatmap;
        bool json = false;
        double heat_max = 12;
    };
    auto o = std::make_shared<Opts>();
    CLI::App* sub = app.add_subcommand(
        "compare", "Perceptual difference (CIELUV ΔE) of image A against reference image B");
    sub->add_option("A", o->a, "Image to judge")->required();
    sub->add_option("B", o->b, "Reference image")->required();
    sub->add_option("--heatmap", o->heatmap, "Write a ΔE heat map image (PNG/EXR/TIFF)");
    sub->add_option("--heatmap-max", o->heat_max, "ΔE shown as white in the heat map")
        ->check(positive_number());
    sub->add_flag("--json", o->json, "Print JSON: delta_e_rms, delta_e6, delta_e_max");
    return {sub, [o]() {
                if (!o->heatmap.empty()) {
                    check_not_input(o->heatmap, o->a, "--heatmap");
                    check_not_input(o->heatmap, o->b, "--heatmap");
                    check_image_path(o->heatmap);
                }
                const Image a = read_image(o->a), b = read_image(o->b);
                const ImageDiff d = compare_images(a, b);
                if (!o->heatmap.empty()) write_image(o->heatmap, delta_e_heatmap(d, o->heat_max));
                if (o->json) {
                    nlohmann::json j = {{"delta_e_rms", d.delta_e_rms},
                                        {"delta_e6", d.delta_e6},
                                        {"delta_e_max", d.delta_e_max},
                                        {"width", d.width},
                                        {"height", d.height}};
                    std::printf("%s\n", j.dump(2).c_str());
                } else {
                    std::printf("delta_e_rms %.4f\ndelta_e6 %.6f (%.3f%% of pixels above 6)\n"
                                "delta_e_max %.4f\n",
                                d.delta_e_rms, d.delta_e6, 100 * d.delta_e6, d.delta_e_max);
                }
                return 0;
            }};
}

}  // namespace fathom::cli
