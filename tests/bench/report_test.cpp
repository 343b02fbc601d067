// The speed-versus-error report: every file, every combination, sane values.
#include "test_util.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/image.h>
#include <fathom/core/phantom.h>
#include <fathom/report/report.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <tuple>

namespace fathom {
namespace {

namespace fs = std::filesystem;

struct Csv {
    std::vector<std::string> header;
    std::vector<std::map<std::string, std::string>> rows;
};

Csv read_csv(const std::string& path) {
    Csv csv;
    std::istringstream in(test::read_file(path));
    std::string line;
    const auto split = [](const std::string& l) {
        std::vector<std::string> cells;
        std::string cell;
        std::istringstream s(l);
        while (std::getline(s, cell, ',')) cells.push_back(cell);
        return cells;
    };
    std::getline(in, line);
    csv.header = split(line);
    while (std::getline(in, line)) {
        const auto cells = split(line);
        EXPECT_EQ(cells.size(), csv.header.size()) << line;
        std::map<std::string, std::string> row;
        for (size_t i = 0; i < cells.size() && i < csv.header.size(); ++i)
            row[csv.header[i]] = cells[i];
        csv.rows.push_back(row);
    }
    return csv;
}

double num(const std::map<std::string, std::string>& row, const std::string& col) {
    return std::stod(row.at(col));
}

/// One small phantom report, made once: 8 views at 40², ratios 1..30, every strategy and
/// interpolation, all five TFs.
struct Made {
    std::string dir;
    report::ReportOptions options;
    report::ReportResult result;
    std::vector<std::string> problems;
};

const Made& made() {
    static const Made m = [] {
        Made m;
        const std::string dir = test::scratch_dir("report");
        PhantomSpec spec;
        spec.dims = {56, 48, 120};  // not multiples of 16 along x and z
        spec.spacing = {8, 8, 15};
        const std::string fvb_path = dir + "/body.fvb";
        pack_volume(make_body_phantom(spec), fvb_path);
        const FvbReader fvb(fvb_path);
        m.options.dataset = "phantom";
        m.options.ratios = {1, 5, 10, 30};
        m.options.sizes = {40};
        m.options.views = 8;
        m.options.repeats = 1;
        m.dir = dir + "/out";
        m.result = report::run_report(fvb, m.options);
        report::ReportContext ctx{"fathom bench report (test)", "test", fvb_path};
        m.problems = report::write_report(m.result, m.options, ctx, m.dir);
        return m;
    }();
    return m;
}

TEST(Report, WritesEveryFile) {
    const Made& m = made();
    EXPECT_TRUE(m.problems.empty()) << m.problems.front();
    for (const char* f :
         {"results.csv", "summary.md", "delta_e_vs_ratio.png", "ms_vs_delta_e.png",
          "contact_sheet.png", "plots/delta_e_vs_ratio.gp", "plots/delta_e_vs_ratio.dat",
          "plots/ms_vs_delta_e.gp", "plots/ms_vs_delta_e.dat", "plots/contact_sheet.gp"})
        EXPECT_TRUE(fs::exists(m.dir + "/" + f)) << f;
    for (const char* png : {"delta_e_vs_ratio.png", "ms_vs_delta_e.png", "contact_sheet.png"}) {
        const Image img = read_image(m.dir + "/" + png);
        EXPECT_GT(img.width, 300) << png;
        EXPECT_GT(img.height, 200) << png;
    }
    for (const auto& e : fs::recursive_directory_iterator(m.dir))
        EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
    const std::string md = test::read_file(m.dir + "/summary.md");
    for (const char* heading :
         {"# Speed against error: phantom", "## Distortion against data reduction",
          "## Frame times", "## Interblock interpolation", "## Baselines"})
        EXPECT_NE(md.find(heading), std::string::npos) << heading;
}

TEST(Report, CsvHasEveryCombinationOnce) {
    const Made& m = made();
    const Csv csv = read_csv(m.dir + "/results.csv");
    for (const char* c :
         {"dataset", "tf", "view", "size", "strategy", "ratio", "interp", "ms_median", "ms_min",
          "delta_e_rms", "delta_e6", "ssim", "resident_bytes", "voxels_decoded", "samples"})
        EXPECT_NE(std::find(csv.header.begin(), csv.header.end(), c), csv.header.end()) << c;
    using Key = std::tuple<std::string, std::string, std::string, std::string, std::string,
                           std::string, std::string>;
    std::set<Key> seen;
    for (const auto& r : csv.rows) {
        const Key k{
            r.at("tf"),    r.at("view"),   r.at("size"), r.at("renderer") + r.at("strategy"),
            r.at("ratio"), r.at("interp"), r.at("step")};
        EXPECT_TRUE(seen.insert(k).second) << "duplicate row";
    }
    size_t expected = 0;
    for (const std::string& tf : report::report_tf_names())
        for (int v = 0; v < 8; ++v) {
            EXPECT_TRUE(seen.count(
                {tf, std::to_string(v), "40", "referencefull", "1", "nearest", "fixed"}));
            ++expected;
            for (const char* st : {"tf", "rece", "uni"})
                for (const char* ratio : {"1", "5", "10", "30"}) {
                    for (const char* in : {"nearest", "min", "split", "max"}) {
                        EXPECT_TRUE(seen.count({tf, std::to_string(v), "40",
                                                std::string("fast") + st, ratio, in, "per-block"}))
                            << tf << " " << st << " " << ratio << " " << in;
                        ++expected;
                    }
                    if (std::string(st) == "tf") {
                        EXPECT_TRUE(seen.count(
                            {tf, std::to_string(v), "40", "fasttf", ratio, "max", "fixed"}));
                        ++expected;
                    }
                }
        }
    EXPECT_EQ(csv.rows.size(), expected);
    EXPECT_EQ(m.result.rows.size(), expected);
}

TEST(Report, ValuesAreSane) {
    const Made& m = made();
    const Csv csv = read_csv(m.dir + "/results.csv");
    const double full_bytes = 56.0 * 48 * 120 * 2;
    // (tf, strategy, interp, step, ratio) → mean ΔE_RMS and max resident bytes over the views.
    std::map<std::tuple<std::string, std::string, std::string, std::string, double>,
             std::pair<double, double>>
        mean;
    for (const auto& r : csv.rows) {
        EXPECT_GT(num(r, "ms_median"), 0);
        EXPECT_LE(num(r, "ms_min"), num(r, "ms_median"));
        EXPECT_GE(num(r, "delta_e_rms"), 0);
        EXPECT_GE(num(r, "delta_e6"), 0);
        EXPECT_LE(num(r, "delta_e6"), 1);
        EXPECT_LE(num(r, "ssim"), 1 + 1e-9);
        EXPECT_GE(num(r, "ssim"), -1);
        EXPECT_GT(num(r, "samples"), 0);
        if (r.at("renderer") != "fast") continue;
        const double ratio = num(r, "ratio");
        // The pool never exceeds its budget.
        if (ratio > 1) {
            EXPECT_LE(num(r, "resident_bytes"), full_bytes / ratio);
        }
        // At 1:1 with the reference's settings (every block at full resolution, nearest, the
        // same step: the per-block step is the base step at level 16) the fast renderer agrees
        // with the oracle to its stated tolerance (fast_renderer_test): ΔE_RMS < 0.5 and
        // ΔE6 = 0. rece and uni keep every block at 1:1; tf leaves out the blocks its TF makes
        // empty, which drops their voxels from the interpolation at their faces (a few pixels).
        if (ratio == 1 && r.at("interp") == "nearest") {
            EXPECT_LT(num(r, "delta_e_rms"), 0.5) << r.at("tf") << " " << r.at("strategy");
            EXPECT_GT(num(r, "ssim"), 0.99);
            if (r.at("strategy") == "tf")
                EXPECT_LE(num(r, "delta_e6"), 0.005) << r.at("tf");
            else
                EXPECT_EQ(num(r, "delta_e6"), 0) << r.at("tf") << " " << r.at("strategy");
        }
        auto& [de, res] = mean[{r.at("tf"), r.at("strategy"), r.at("interp"), r.at("step"), ratio}];
        de += num(r, "delta_e_rms") / 8;
        res = std::max(res, num(r, "resident_bytes"));
    }
    // Monotone in budget: a bigger budget (lower ratio) never distorts more, within 10 % + 0.3
    // ΔE (the greedy selection is not exactly monotone), and never holds fewer bytes.
    const std::vector<double> ratios = {1, 5, 10, 30};
    size_t checked = 0;
    for (const auto& [key, v] : mean) {
        const auto& [tf, st, in, step, ratio] = key;
        const auto it = std::find(ratios.begin(), ratios.end(), ratio);
        if (it + 1 == ratios.end()) continue;
        const auto coarser = mean.find({tf, st, in, step, *(it + 1)});
        ASSERT_NE(coarser, mean.end());
        EXPECT_LE(v.first, 1.1 * coarser->second.first + 0.3)
            << tf << " " << st << " " << in << " " << step << " at " << ratio << ":1";
        EXPECT_GE(v.second, coarser->second.second) << tf << " " << st << " at " << ratio << ":1";
        ++checked;
    }
    EXPECT_EQ(checked, 5u * (3 * 4 + 1) * 3);
    // Data reduction costs something: at 30:1 the TF-driven bone view is no longer exact.
    const auto bone30 = mean.find({"bone", "tf", "max", "per-block", 30.0});
    ASSERT_NE(bone30, mean.end());
    EXPECT_GT(bone30->second.first, 0.01);
}

TEST(Report, ContactSheetHoldsEveryTfAtTheSheetRatio) {
    const Made& m = made();
    EXPECT_EQ(m.result.sheet_ratio, 30);
    ASSERT_EQ(m.result.sheet.size(), 5u);
    for (const report::SheetEntry& e : m.result.sheet) {
        EXPECT_EQ(e.strategies, (std::vector<std::string>{"tf", "rece", "uni"}));
        ASSERT_EQ(e.images.size(), 3u);
        EXPECT_EQ(e.reference.width, 40);
        EXPECT_EQ(e.diffs.size(), 3u);
    }
}

TEST(Report, ViewLodSelectsPerViewWithinTheBudget) {
    const std::string dir = test::scratch_dir("report_view");
    PhantomSpec spec;
    spec.dims = {56, 48, 120};
    spec.spacing = {8, 8, 15};
    const std::string fvb_path = dir + "/body.fvb";
    pack_volume(make_body_phantom(spec), fvb_path);
    const FvbReader fvb(fvb_path);
    report::ReportOptions o;
    o.tfs = {"skin"};
    o.ratios = {1, 10};
    o.strategies = {LodStrategy::Tf, LodStrategy::Uni};
    o.interps = {InterblockMode::Nearest, InterblockMode::Max};
    o.sizes = {40};
    o.views = 4;
    o.repeats = 1;
    o.fixed_step_baseline = false;
    o.view_lod = true;
    const report::ReportResult res = report::run_report(fvb, o);
    // 4 references, then per strategy and ratio 4 views × 2 interpolations.
    ASSERT_EQ(res.rows.size(), 4u + 2 * 2 * 4 * 2);
    const double budget = 56.0 * 48 * 120 * 2 / 10;
    std::set<std::pair<std::string, int>> selected;  // (strategy, view) with its own selection
    for (const report::ReportRow& r : res.rows) {
        if (r.renderer != "fast") continue;
        // At 1:1 one selection serves the orbit; the oracle's agreement as in ValuesAreSane.
        if (r.ratio == 1) {
            if (r.interp == "nearest") {
                EXPECT_LT(r.delta_e_rms, 0.5) << r.strategy;
            }
            continue;
        }
        EXPECT_LE(double(r.resident_bytes), budget) << r.strategy << " view " << r.view;
        if (r.select_ms > 0) selected.insert({r.strategy, r.view});
    }
    EXPECT_EQ(selected.size(), 2u * 4);  // every view of every strategy selected its levels
}

TEST(Report, BadOptionsAreRefusedByName) {
    const auto refused = [](const std::function<void(report::ReportOptions&)>& change,
                            const std::string& field) {
        report::ReportOptions o;
        change(o);
        try {
            o.validate();
            ADD_FAILURE() << "accepted a bad " << field;
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ErrorCode::InvalidArgument);
            EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
        }
    };
    refused([](auto& o) { o.ratios = {0.5}; }, "ratio");
    refused([](auto& o) { o.ratios.clear(); }, "ratios");
    refused([](auto& o) { o.sizes = {8}; }, "size");
    refused([](auto& o) { o.views = 0; }, "views");
    refused([](auto& o) { o.repeats = 0; }, "repeats");
    refused([](auto& o) { o.tfs = {"nosuchtf"}; }, "nosuchtf");
    refused([](auto& o) { o.dataset = "a,b"; }, "dataset");
    refused([](auto& o) { o.strategies.clear(); }, "strategies");
}

TEST(Report, QuickSetKeepsTheRequiredAxes) {
    const report::ReportOptions q = report::ReportOptions::quick();
    EXPECT_NO_THROW(q.validate());
    EXPECT_EQ(q.tfs.size(), 5u);
    EXPECT_EQ(q.strategies.size(), 3u);
    EXPECT_NE(std::find(q.ratios.begin(), q.ratios.end(), 30.0), q.ratios.end());
}

}  // namespace
}  // namespace fathom
