// fathom info FILE: geometry, orientation, value range and a histogram summary.
#include "commands.h"
#include "options.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/histogram.h>
#include <fathom/core/volume_io.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <limits>
#include <cstdio>
#include <memory>

namespace fathom::cli {

namespace {
/// The LPS letter an axis direction points to most.
char axis_letter(const Vec3d& d) {
    int a = 0;
    for (int i = 1; i < 3; ++i)
        if (std::abs(d[i]) > std::abs(d[a])) a = i;
    static const char pos[] = "LPS", neg[] = "RAI";
    return d[a] >= 0 ? pos[a] : neg[a];
}
/// The .fvb summary: ratio, and bytes and error per level.
int fvb_info(const std::string& path, bool json) {
    const FvbReader r(path);
    const VolumeGeometry& g = r.geometry();
    const size_t raw = g.voxel_count() * voxel_bytes(r.original_type());
    double level_bytes[5] = {}, emax[4] = {}, ess[4] = {}, vox = 0;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (size_t b = 0; b < r.block_count(); ++b) {
        const BlockEntry& e = r.entry(b);
        const BlockMeta& m = r.meta(b);
        for (int i = 0; i < 5; ++i) level_bytes[i] += e.ends[size_t(i)];
        for (int i = 0; i < 4; ++i) {
            emax[i] = std::max(emax[i], double(m.error_max[i]));
            ess[i] += double(m.error_rms[i]) * m.error_rms[i] * m.voxels;
        }
        vox += m.voxels;
        lo = std::min(lo, double(m.min));
        hi = std::max(hi, double(m.max));
    }
    const double ratio = double(raw) / double(r.file_bytes());
    const size_t index_bytes = r.index_bytes();
    if (json) {
        nlohmann::json j;
        j["file"] = path;
        j["dims"] = {g.dims.x, g.dims.y, g.dims.z};
        j["spacing_mm"] = {g.spacing.x, g.spacing.y, g.spacing.z};
        j["origin_mm"] = {g.origin.x, g.origin.y, g.origin.z};
        j["direction"] = g.direction.m;
        j["blocks"] = r.block_count();
        j["lossless"] = r.lossless();
        j["format_version"] = r.format_version();
        j["ratio"] = ratio;
        j["raw_bytes"] = raw;
        j["file_bytes"] = r.file_bytes();
        j["index_bytes"] = index_bytes;
        j["physical_range"] = {lo, hi};
        for (int i = 0; i < 5; ++i) {
            nlohmann::json l = {{"level", kBlockLevels[i]}, {"bytes", level_bytes[i]}};
            if (i < 4) {
                l["error_max"] = emax[i];
                l["error_rms"] = std::sqrt(ess[i] / vox);
            }
            j["levels"].push_back(l);
        }
        std::printf("%s\n", j.dump(2).c_str());
        return 0;
    }
    std::printf("file          %s (.fvb, %s)\n", path.c_str(), r.lossless() ? "lossless" : "lossy");
    if (r.format_version() < FvbReader::format_version_written())
        std::printf(
            "format        %d, older than this fathom's %d: `fathom pack %s -o NEW.fvb` rewrites "
            "it\n",
            r.format_version(), FvbReader::format_version_written(), path.c_str());
    std::printf("dimensions    %d x %d x %d, %zu blocks of 16^3\n", g.dims.x, g.dims.y, g.dims.z,
                r.block_count());
    std::printf("spacing       %.6g x %.6g x %.6g mm\n", g.spacing.x, g.spacing.y, g.spacing.z);
    std::printf("input         %s, %s %s, value range %g..%g\n", voxel_type_name(r.original_type()),
                r.modality().c_str(), r.units().c_str(), lo, hi);
    std::printf("ratio         %.3f:1 (%zu raw bytes, %zu file bytes)\n", ratio, raw, r.file_bytes());
    std::printf("index         %zu bytes, %.1f per block (block table and metadata, compressed)\n",
                index_bytes, double(index_bytes) / double(r.block_count()));
    std::printf("level   bytes (cumulative)   ratio     max error   RMS error\n");
    for (int i = 0; i < 5; ++i) {
        std::printf("%5d   %18.0f   %7.2f", kBlockLevels[i], level_bytes[i], double(raw) / level_bytes[i]);
        if (i < 4) std::printf("   %9.2f   %9.3f\n", emax[i], std::sqrt(ess[i] / vox));
        else std::printf("   %9s   %9s\n", r.lossless() ? "0" : "(lossy)", "");
    }
    return 0;
}

}  // namespace

Command add_info(CLI::App& app) {
    struct Opts {
        std::string file;
        InputOptions input;
        bool json = false;
    };
    auto o = std::make_shared<Opts>();
    CLI::App* sub = app.add_subcommand(
        "info", "Describe a volume: dimensions, spacing, orientation, value range, histogram");
    sub->add_option("FILE", o->file, "Volume file or DICOM folder")->required();
    add_input_options(*sub, o->input);
    sub->add_flag("--json", o->json, "Print JSON instead of text");
    return {sub, [o]() {
                o->input.check(o->file);
                if (o->input.raw.empty() && is_fvb_file(o->file)) return fvb_info(o->file, o->json);
                const Volume v = read_volume(o->file, o->input.resolve());
                const VolumeGeometry& g = v.geometry();
                const Histogram h = compute_histogram(v, 64);
                const auto [slo, shi] = v.stored_range();
                std::string orient;
                for (int a = 0; a < 3; ++a) orient += axis_letter(g.direction.column(a));
                const char* units = v.units.empty() ? "(units unknown)" : v.units.c_str();
                if (o->json) {
                    nlohmann::json j;
                    j["file"] = o->file;
                    j["dims"] = {g.dims.x, g.dims.y, g.dims.z};
                    j["spacing_mm"] = {g.spacing.x, g.spacing.y, g.spacing.z};
                    j["origin_mm"] = {g.origin.x, g.origin.y, g.origin.z};
                    j["direction"] = g.direction.m;
                    j["orientation"] = orient;
                    j["voxel_type"] = voxel_type_name(v.type());
                    j["rescale"] = {{"slope", v.rescale.slope}, {"intercept", v.rescale.intercept}};
                    j["modality"] = v.modality;
                    j["units"] = v.units;
                    j["stored_range"] = {slo, shi};
                    j["physical_range"] = {h.lo, h.hi};
                    j["mean"] = h.mean;
                    j["percentiles"] = {{"p1", h.quantile(0.01)}, {"p50", h.quantile(0.5)},
                                        {"p99", h.quantile(0.99)}};
                    std::printf("%s\n", j.dump(2).c_str());
                    return 0;
                }
                std::printf("file          %s\n", o->file.c_str());
                std::printf("dimensions    %d x %d x %d (%zu voxels)\n", g.dims.x, g.dims.y,
                            g.dims.z, g.voxel_count());
                std::printf("spacing       %.6g x %.6g x %.6g mm\n", g.spacing.x, g.spacing.y,
                            g.spacing.z);
                std::printf("origin        %.6g, %.6g, %.6g mm (LPS)\n", g.origin.x, g.origin.y,
                            g.origin.z);
                std::printf("orientation   %s (index axes i, j, k point to these LPS sides)\n",
                            orient.c_str());
                for (int a = 0; a < 3; ++a) {
                    const Vec3d c = g.direction.column(a);
                    std::printf("  axis %c      (%.6f, %.6f, %.6f)\n", "ijk"[a], c.x, c.y, c.z);
                }
                std::printf("voxel type    %s, stored %g..%g\n", voxel_type_name(v.type()), slo,
                            shi);
                std::printf("rescale       physical = %g * stored + %g\n", v.rescale.slope,
                            v.rescale.intercept);
                std::printf("modality      %s\n", v.modality.c_str());
                std::printf("value range   %g..%g %s, mean %.2f\n", h.lo, h.hi, units, h.mean);
                std::printf("percentiles   p1 %.1f  p5 %.1f  p50 %.1f  p95 %.1f  p99 %.1f\n",
                            h.quantile(0.01), h.quantile(0.05), h.quantile(0.5), h.quantile(0.95),
                            h.quantile(0.99));
                std::printf("histogram     (16 bins, share of voxels)\n");
                const size_t per = h.counts.size() / 16;
                for (size_t b = 0; b < 16; ++b) {
                    uint64_t c = 0;
                    for (size_t i = b * per; i < (b + 1) * per; ++i) c += h.counts[i];
                    const double f = double(c) / double(std::max<uint64_t>(1, h.total));
                    const int bar = int(std::lround(f * 50));
                    std::printf("  %9.1f  %6.2f%% %.*s\n", h.lo + h.bin_width() * double(b * per),
                                100 * f, bar, "##################################################");
                }
                return 0;
            }};
}

}  // namespace fathom::cli
