// fathom bench report IN -o DIR: the speed-versus-error report (thesis Figs. 3.3 and 3.7).
#include "commands.h"
#include "options.h"
#include "progress.h"
#include "temp_pack.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/parallel.h>
#include <fathom/report/report.h>

#include <cstdio>
#include <filesystem>
#include <memory>

#include "git_commit.h"  // generated at build time: FATHOM_GIT_COMMIT

namespace fathom::cli {

namespace {

std::vector<double> parse_numbers(const std::string& text, const std::string& flag) {
    std::vector<double> out;
    for (const std::string& part : split_list(text)) out.push_back(to_double(part, flag));
    return out;
}

/// The input's name as a dataset label: its file or folder name without extensions, with any
/// character other than letters, digits, '_', '-' and '.' replaced by '_'.
std::string dataset_name(const std::string& path) {
    std::filesystem::path p(path);
    if (p.filename().empty()) p = p.parent_path();
    std::string name = p.filename().string();
    const auto dot = name.find('.');
    if (dot != std::string::npos && dot > 0) name = name.substr(0, dot);
    for (char& c : name)
        if (!(std::isalnum((unsigned char)c) || c == '_' || c == '-' || c == '.')) c = '_';
    return name.empty() ? "volume" : name;
}

}  // namespace

Command add_bench(CLI::App& app) {
    struct Opts {
        std::string file, out, dataset, tfs, ratios, strategies, interps, sizes, step = "0.5vox";
        InputOptions input;
        int views = 0, repeats = 0, threads = 0;
        double elevation = 0;
        bool quick = false, shade = false, no_fixed = false, view_lod = false;
    };
    auto o = std::make_shared<Opts>();
    CLI::App* bench = app.add_subcommand("bench", "Benchmarks that need whole scans");
    bench->require_subcommand(1, 1);
    CLI::App* sub = bench->add_subcommand(
        "report",
        "Speed against error: render an orbit at every ratio, LOD strategy and "
        "interpolation, and write results.csv, plots, a contact sheet and summary.md");
    sub->add_option("FILE", o->file, "Volume file, DICOM folder or .fvb")->required();
    add_input_options(*sub, o->input);
    sub->add_option("-o,--output", o->out, "Report folder (created if needed)")->required();
    sub->add_flag("--quick", o->quick,
                  "The quick set: 4 views at 192², ratios 1, 10, 30, nearest and max, 2 repeats");
    sub->add_option("--dataset", o->dataset, "Dataset name in the rows (default: the file name)");
    sub->add_option("--tfs", o->tfs,
                    "Comma-separated TFs (default bodybag,skin,bone,low-opacity,high-opacity)");
    sub->add_option("--ratios", o->ratios,
                    "Comma-separated data-reduction ratios (default 1,5,10,30,60,120)");
    sub->add_option("--strategies", o->strategies,
                    "Comma-separated LOD strategies (default tf,rece,uni)");
    sub->add_option("--interps", o->interps,
                    "Comma-separated interblock interpolations (default nearest,min,split,max)");
    sub->add_option("--sizes", o->sizes, "Comma-separated square image sizes (default 512,1024)");
    sub->add_option("--views", o->views, "Orbit views (default 8)");
    sub->add_option("--repeats", o->repeats, "Timed renders per combination (default 3)");
    sub->add_option("--elevation", o->elevation, "Orbit elevation, degrees")->capture_default_str();
    sub->add_option("--step", o->step, "Base ray step: 0.5mm, or 0.5vox")->capture_default_str();
    sub->add_flag("--shade", o->shade, "Gradient Blinn-Phong shading");
    sub->add_flag("--no-fixed-step-baseline", o->no_fixed,
                  "Leave out the fixed-step baseline (tf strategy, max interpolation)");
    sub->add_flag("--view-lod", o->view_lod,
                  "Select the levels per view (as render --view-lod) instead of once per orbit");
    sub->add_option("--threads", o->threads, "Worker threads (default: all cores)")
        ->check(CLI::Range(0, 4096));
    return {bench, [o, sub]() {
                report::ReportOptions r =
                    o->quick ? report::ReportOptions::quick() : report::ReportOptions{};
                r.dataset = o->dataset.empty() ? dataset_name(o->file) : o->dataset;
                if (sub->count("--tfs")) r.tfs = split_list(o->tfs);
                if (sub->count("--ratios")) r.ratios = parse_numbers(o->ratios, "--ratios");
                if (sub->count("--strategies")) {
                    r.strategies.clear();
                    for (const std::string& s : split_list(o->strategies))
                        r.strategies.push_back(parse_lod_strategy(s, "--strategies"));
                }
                if (sub->count("--interps")) {
                    r.interps.clear();
                    for (const std::string& s : split_list(o->interps))
                        r.interps.push_back(parse_interblock_mode(s, "--interps"));
                }
                if (sub->count("--sizes")) {
                    r.sizes.clear();
                    for (double s : parse_numbers(o->sizes, "--sizes")) {
                        FATHOM_THROW_IF(s != std::floor(s), InvalidArgument,
                                        "--sizes '%s': sizes are whole pixels", o->sizes.c_str());
                        r.sizes.push_back(s > 0 && s < 1e6 ? int(s) : 0);
                    }
                }
                if (sub->count("--views")) r.views = o->views;
                if (sub->count("--repeats")) r.repeats = o->repeats;
                r.elevation_deg = o->elevation;
                r.step = StepSize::parse(o->step);
                r.shade = o->shade;
                r.fixed_step_baseline = !o->no_fixed;
                r.view_lod = o->view_lod;
                r.validate();  // bad arguments are refused before any loading

                ThreadLimit limit(o->threads);
                std::unique_ptr<TempPack> temp;
                o->input.check(o->file);
                const bool is_fvb = o->input.raw.empty() && is_fvb_file(o->file);
                if (!is_fvb) temp = std::make_unique<TempPack>(o->file, o->input);
                FvbReader fvb(temp ? temp->path : o->file);
                // Every TF of the report is in HU (report_tf).
                const auto [lo, hi] = fvb.value_range();
                warn_if_not_hounsfield("bench report", o->file, r.tfs, fvb.modality(), fvb.units(),
                                       lo, hi,
                                       "the report's speed and error figures still hold, for "
                                       "TFs that show this volume's values arbitrarily");
                Progress progress("report");
                r.progress = [&](size_t done, size_t total) {
                    progress.update(double(done), double(total));
                };
                const report::ReportResult result = report::run_report(fvb, r);
                report::ReportContext ctx;
                ctx.command = command_line();
                ctx.commit = FATHOM_GIT_COMMIT;
                ctx.input = o->file;
                const std::vector<std::string> problems =
                    report::write_report(result, r, ctx, o->out);
                std::printf(
                    "%s: %zu rows in %.1f s (results.csv, summary.md, plots, contact "
                    "sheet)\n",
                    o->out.c_str(), result.rows.size(), result.wall_s);
                for (const std::string& p : problems)
                    std::fprintf(stderr, "fathom bench report: warning: %s\n", p.c_str());
                return problems.empty() ? int(kOk) : int(kFailure);
            }};
}

}  // namespace fathom::cli
