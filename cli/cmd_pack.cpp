// fathom pack / unpack: volumes to and from the .fvb block-wavelet container.
#include "commands.h"
#include "options.h"
#include "progress.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/parallel.h>
#include <fathom/core/text_file.h>

#include <cstdio>
#include <memory>

namespace fathom::cli {

Command add_pack(CLI::App& app) {
    struct Opts {
        std::string in, out;
        InputOptions input;
        bool lossy = false;
        double max_error = 0, ratio = 0;
        int threads = 0;
    };
    auto o = std::make_shared<Opts>();
    CLI::App* sub = app.add_subcommand(
        "pack", "Pack a volume into a .fvb file of 16^3 wavelet-coded blocks (lossless by default)");
    sub->add_option("IN", o->in,
                    "Volume file, DICOM folder, or a .fvb to repack (to this format, or lossy)")
        ->required();
    sub->add_option("-o,--output", o->out, "Output .fvb")->required();
    add_input_options(*sub, o->input);
    sub->add_flag("--lossy", o->lossy, "Quantize wavelet details (needs --max-error)");
    sub->add_option("--max-error", o->max_error,
                    "Lossy: the largest error allowed per voxel, in physical units (HU for CT)")
        ->check(positive_number());
    sub->add_option("--ratio", o->ratio, "Lossy: aim at this compression ratio")
        ->check(positive_number());
    sub->add_option("--threads", o->threads, "Worker threads (default: all cores)")
        ->check(CLI::Range(0, 4096));
    return {sub, [o]() {
                FATHOM_THROW_IF(!o->lossy && (o->max_error > 0 || o->ratio > 0), InvalidArgument,
                                "--max-error and --ratio need --lossy");
                FATHOM_THROW_IF(o->lossy && !(o->max_error > 0) && !(o->ratio > 0),
                                InvalidArgument, "--lossy needs --max-error E or --ratio R");
                o->input.check(o->in);
                // pack_file refuses it too; here first, so that `pack scan.nrrd -o scan.nrrd`
                // is told its input would go, not that the name lacks .fvb.
                check_not_input(o->out, o->in, "-o");
                check_output_extension(o->out, ".fvb", "-o");
                ThreadLimit limit(o->threads);
                Progress progress("pack");
                PackOptions p;
                p.lossy = o->lossy;
                p.max_error = o->max_error;
                p.ratio = o->ratio;
                p.progress = [&](size_t done, size_t total) { progress.update(double(done), double(total)); };
                const PackStats s = pack_file(o->in, o->input.resolve(), o->out, p);
                std::printf("%s: %.2f:1 (%zu -> %zu bytes) in %.2f s, %.1f MB/s, max error %g\n",
                            o->out.c_str(), double(s.raw_bytes) / double(s.packed_bytes),
                            s.raw_bytes, s.packed_bytes, s.seconds,
                            double(s.raw_bytes) / 1e6 / s.seconds, s.max_error);
                if (s.float_max_error > 0)
                    std::printf("float32 input quantized to 16 bits: max error %g (physical units)\n",
                                s.float_max_error);
                return 0;
            }};
}

Command add_unpack(CLI::App& app) {
    struct Opts {
        std::string in, out;
        int level = 16, threads = 0;
    };
    auto o = std::make_shared<Opts>();
    CLI::App* sub = app.add_subcommand("unpack", "Decode a .fvb at one level to NRRD");
    sub->add_option("IN", o->in, "Input .fvb")->required();
    sub->add_option("-o,--output", o->out, "Output .nrrd")->required();
    sub->add_option("--level", o->level, "Block resolution: 16 (full), 8, 4, 2 or 1")
        ->check(CLI::IsMember({1, 2, 4, 8, 16}))
        ->capture_default_str();
    sub->add_option("--threads", o->threads, "Worker threads (default: all cores)")
        ->check(CLI::Range(0, 4096));
    return {sub, [o]() {
                ThreadLimit limit(o->threads);
                check_not_input(o->out, o->in, "-o");
                check_output_extension(o->out, ".nrrd", "-o");
                check_output_path(o->out);  // before the decode
                const FvbReader r(o->in);
                check_free_space(o->out, double(r.geometry_at(o->level).voxel_count()) *
                                             double(voxel_bytes(r.stored_type())));
                Progress progress("unpack");
                const Volume v = r.decode_volume(o->level, [&](size_t d, size_t t) {
                    progress.update(double(d), double(t));
                });
                write_nrrd(o->out, v);
                std::printf("%s: level %d, %d x %d x %d voxels\n", o->out.c_str(), o->level,
                            v.dims().x, v.dims().y, v.dims().z);
                return 0;
            }};
}

}  // namespace fathom::cli
