// fathom phantom: the built-in procedural full-body CT (the default scene), in HU.
#include "commands.h"
#include "options.h"
#include "progress.h"

#include <fathom/core/parallel.h>
#include <fathom/core/phantom.h>

#include <chrono>
#include <cstdio>
#include <memory>

namespace fathom::cli {

Command add_phantom(CLI::App& app) {
    struct Opts {
        std::string dims = "256,256,640", spacing = "1.8,1.8,3.0", out;
        uint64_t seed = 1;
        double noise = 20;
        int threads = 0;
    };
    auto o = std::make_shared<Opts>();
    CLI::App* sub = app.add_subcommand(
        "phantom", "Write the procedural full-body CT phantom (int16 HU) as NRRD");
    sub->add_option("--dims", o->dims, "Voxels X,Y,Z (e.g. 512,512,3396)")->capture_default_str();
    sub->add_option("--spacing", o->spacing, "Voxel spacing sx,sy,sz in mm")->capture_default_str();
    sub->add_option("--seed", o->seed, "Noise seed")->capture_default_str();
    sub->add_option("--noise", o->noise, "Noise standard deviation in HU")
        ->check(CLI::Range(0.0, 1000.0))
        ->capture_default_str();
    sub->add_option("--threads", o->threads, "Worker threads (default: all cores)")
        ->check(non_negative_number());
    sub->add_option("-o,--output", o->out, "Output .nrrd")->required();
    return {sub, [o]() {
                check_output_extension(o->out, ".nrrd", "-o");
                PhantomSpec spec;
                spec.dims = parse_dims(o->dims, "--dims");
                spec.spacing = parse_vec3(o->spacing, "--spacing");
                for (int a = 0; a < 3; ++a)
                    FATHOM_THROW_IF(!(spec.spacing[a] > 0), InvalidArgument,
                                    "--spacing: every spacing must be positive");
                spec.seed = o->seed;
                spec.noise_hu = o->noise;
                ThreadLimit limit(o->threads);
                Progress progress("phantom");
                const auto t0 = std::chrono::steady_clock::now();
                write_body_phantom(o->out, spec,
                                   [&](int done, int total) { progress.update(done, total); });
                const double s =
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
                std::printf("%s: %d x %d x %d int16 HU phantom in %.2f s\n", o->out.c_str(),
                            spec.dims.x, spec.dims.y, spec.dims.z, s);
                return 0;
            }};
}

}  // namespace fathom::cli
