// results.csv and the shared helpers of the report's writers.
#include "report_local.h"

#include <fathom/core/error.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

namespace fathom::report {

namespace detail {

std::map<AggregateKey, Aggregate> aggregate(const std::vector<ReportRow>& rows) {
    std::map<AggregateKey, Aggregate> agg;
    for (const ReportRow& r : rows) {
        Aggregate& a = agg[{r.tf, r.size, r.renderer, r.strategy, r.ratio, r.interp, r.step}];
        a.delta_e_rms += r.delta_e_rms;
        a.delta_e6 += r.delta_e6;
        a.delta_e6_max = std::max(a.delta_e6_max, r.delta_e6);
        a.ssim += r.ssim;
        a.ms_median += r.ms_median;
        a.ms_min += r.ms_min;
        a.samples += double(r.samples);
        a.resident_bytes = std::max(a.resident_bytes, r.resident_bytes);
        ++a.views;
    }
    for (auto& [key, a] : agg) {
        const double n = a.views;
        a.delta_e_rms /= n;
        a.delta_e6 /= n;
        a.ssim /= n;
        a.ms_median /= n;
        a.ms_min /= n;
        a.samples /= n;
    }
    return agg;
}

std::optional<Aggregate> find_fast(const std::map<AggregateKey, Aggregate>& agg,
                                   const std::string& tf, int size, const std::string& strategy,
                                   double ratio, const std::string& interp,
                                   const std::string& step) {
    const auto it = agg.find({tf, size, "fast", strategy, ratio, interp, step});
    if (it == agg.end()) return std::nullopt;
    return it->second;
}

std::string fmt(const char* format, double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, format, v);
    return buf;
}

std::vector<double> sorted_ratios(const ReportOptions& o) {
    std::vector<double> r = o.ratios;
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
    return r;
}

double nearest_ratio(const ReportOptions& o, double want) {
    const std::vector<double> r = sorted_ratios(o);
    return *std::min_element(r.begin(), r.end(), [&](double a, double b) {
        return std::abs(std::log(a / want)) < std::abs(std::log(b / want));
    });
}

std::string headline_interp(const ReportOptions& o) {
    const bool has_max =
        std::find(o.interps.begin(), o.interps.end(), InterblockMode::Max) != o.interps.end();
    return interblock_mode_name(has_max ? InterblockMode::Max : o.interps.front());
}

int headline_size(const ReportOptions& o) {
    return *std::max_element(o.sizes.begin(), o.sizes.end());
}

}  // namespace detail

std::vector<std::string> csv_columns() {
    return {"dataset",   "tf",           "view",           "azimuth_deg",    "size",
            "renderer",  "strategy",     "ratio",          "interp",         "step",
            "ms_median", "ms_min",       "delta_e_rms",    "delta_e6",       "delta_e_max",
            "ssim",      "budget_bytes", "resident_bytes", "voxels_decoded", "decode_ms",
            "select_ms", "samples"};
}

namespace {

std::string csv(const std::vector<ReportRow>& rows) {
    std::string out;
    for (const std::string& c : csv_columns()) out += (out.empty() ? "" : ",") + c;
    out += "\n";
    char buf[512];
    for (const ReportRow& r : rows) {
        std::snprintf(buf, sizeof buf,
                      "%s,%s,%d,%.6g,%d,%s,%s,%.6g,%s,%s,%.4f,%.4f,%.6g,%.6g,%.6g,%.6g,%zu,%zu,%zu,"
                      "%.4f,%.4f,%llu\n",
                      r.dataset.c_str(), r.tf.c_str(), r.view, r.azimuth_deg, r.size,
                      r.renderer.c_str(), r.strategy.c_str(), r.ratio, r.interp.c_str(),
                      r.step.c_str(), r.ms_median, r.ms_min, r.delta_e_rms, r.delta_e6,
                      r.delta_e_max, r.ssim, r.budget_bytes, r.resident_bytes, r.voxels_decoded,
                      r.decode_ms, r.select_ms, (unsigned long long)r.samples);
        out += buf;
    }
    return out;
}

}  // namespace

std::vector<std::string> write_report(const ReportResult& result, const ReportOptions& options,
                                      const ReportContext& context, const std::string& dir) {
    options.validate();
    std::error_code ec;
    std::filesystem::create_directories(std::filesystem::path(dir) / "plots", ec);
    FATHOM_THROW_IF(ec, Io, "report: cannot create the folder '%s': %s", dir.c_str(),
                    ec.message().c_str());
    const std::filesystem::path d(dir);
    write_text_atomic((d / "results.csv").string(), csv(result.rows));
    std::vector<std::string> problems = detail::write_plots(result, options, dir);
    write_text_atomic((d / "summary.md").string(),
                      detail::summary_markdown(result, options, context, problems));
    return problems;
}

}  // namespace fathom::report
