#pragma once
// What the report's writers share: aggregation over views and table formatting.
#include <fathom/core/text_file.h>
#include <fathom/report/report.h>

#include <map>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

namespace fathom::report::detail {

/// One combination averaged over the views of the orbit.
struct Aggregate {
    double delta_e_rms = 0, delta_e6 = 0, delta_e6_max = 0, ssim = 0;
    double ms_median = 0, ms_min = 0;
    double samples = 0;
    size_t resident_bytes = 0;
    int views = 0;
};

/// (tf, size, renderer, strategy, ratio, interp, step)
using AggregateKey =
    std::tuple<std::string, int, std::string, std::string, double, std::string, std::string>;

std::map<AggregateKey, Aggregate> aggregate(const std::vector<ReportRow>& rows);

/// The aggregate for a fast combination, if it was rendered.
std::optional<Aggregate> find_fast(const std::map<AggregateKey, Aggregate>& agg,
                                   const std::string& tf, int size, const std::string& strategy,
                                   double ratio, const std::string& interp,
                                   const std::string& step = "per-block");

/// "%.3g"-style formatting helpers for tables.
std::string fmt(const char* format, double v);

/// The plots and the contact sheet (report_plots.cpp); returns problems, one line each.
std::vector<std::string> write_plots(const ReportResult& result, const ReportOptions& options,
                                     const std::string& dir);

/// summary.md (report_summary.cpp).
std::string summary_markdown(const ReportResult& result, const ReportOptions& options,
                             const ReportContext& context,
                             const std::vector<std::string>& problems);

/// The distinct ratios, ascending.
std::vector<double> sorted_ratios(const ReportOptions& options);
/// The rendered ratio nearest `want` (in log scale).
double nearest_ratio(const ReportOptions& options, double want);

/// The interpolation and size the plots and summary read: `max` when rendered (else the
/// first mode), and the largest size.
std::string headline_interp(const ReportOptions& options);
int headline_size(const ReportOptions& options);

}  // namespace fathom::report::detail
