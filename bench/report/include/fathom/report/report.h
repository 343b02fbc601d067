#pragma once
/// The speed-versus-error report (thesis §3.1.3, Figs. 3.3 and 3.7): renders a fixed set of
/// views of one packed volume at several data-reduction ratios, LOD strategies and interblock
/// interpolation variants, and measures each frame's time and its distortion against the
/// reference renderer at full resolution.
#include <fathom/codec/fvb.h>
#include <fathom/core/image.h>
#include <fathom/core/transfer_function.h>
#include <fathom/render/compare.h>
#include <fathom/render/interblock.h>
#include <fathom/render/lod.h>
#include <fathom/render/reference_renderer.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace fathom::report {

/// The report's TFs: the thesis's autopsy presets bodybag, skin and bone, plus low-opacity
/// (the skin preset with every α × 0.2: rays cross the whole body) and high-opacity (bone
/// reaching α = 1 at 500 HU: rays stop at the first surface).
std::vector<std::string> report_tf_names();
/// One of report_tf_names() or any preset; InvalidArgument otherwise.
TransferFunction report_tf(const std::string& name);

/// What the report renders.
struct ReportOptions {
    std::string dataset = "volume";  ///< name written in every row
    std::vector<std::string> tfs = report_tf_names();
    std::vector<double> ratios = {1, 5, 10, 30, 60, 120};  ///< 1 = full resolution, no budget
    std::vector<LodStrategy> strategies = {LodStrategy::Tf, LodStrategy::RecE, LodStrategy::Uni};
    std::vector<InterblockMode> interps = {InterblockMode::Nearest, InterblockMode::Min,
                                           InterblockMode::Split, InterblockMode::Max};
    std::vector<int> sizes = {512, 1024};  ///< square images, pixels
    int views = 8;                         ///< orbit views, evenly spaced in azimuth
    double elevation_deg = 0;
    int repeats = 3;            ///< timed renders per fast combination (median and min)
    int reference_repeats = 1;  ///< timed renders of the reference per view
    StepSize step;              ///< base step of every renderer (the reference's fine step)
    bool shade = false;
    /// Also render the `tf` strategy with `max` interpolation at a fixed step (no step × 16/n
    /// in coarse blocks): the fixed-step baseline.
    bool fixed_step_baseline = true;
    /// Select the levels per view and size (LodOptions::camera: the pixel-size, frustum and,
    /// for `tf`, occlusion terms) instead of once for the whole orbit.
    bool view_lod = false;
    double sheet_ratio = 30;  ///< ratio shown in the contact sheet (the nearest one rendered)
    /// Called after every render with (renders done, renders in all).
    std::function<void(size_t, size_t)> progress;

    /// The --quick set: 4 views at 192², ratios 1, 10, 30, all five TFs and three strategies,
    /// nearest and max interpolation, 2 repeats.
    static ReportOptions quick();
    /// Throws InvalidArgument naming the field for empty lists, ratios < 1, sizes outside
    /// 16..8192, views outside 1..360, or repeats outside 1..100.
    void validate() const;
};

/// One measured combination (a row of results.csv).
struct ReportRow {
    std::string dataset, tf;
    int view = 0;
    double azimuth_deg = 0;
    int size = 0;
    std::string renderer;  ///< "fast" or "reference"
    std::string strategy;  ///< tf, rece, uni; "full" for the reference
    double ratio = 1;
    std::string interp;  ///< nearest, min, split, max
    std::string step;    ///< "per-block" (step × 16/n) or "fixed"
    double ms_median = 0, ms_min = 0;
    double delta_e_rms = 0, delta_e6 = 0, delta_e_max = 0, ssim = 1;
    size_t budget_bytes = 0;    ///< 0: no budget (ratio 1)
    size_t resident_bytes = 0;  ///< pool voxel bytes while rendering this frame
    size_t voxels_decoded = 0;  ///< decoded before this frame, in the report's order
    double decode_ms = 0, select_ms = 0;
    uint64_t samples = 0;
};

/// The images of the contact sheet: view 0 at the smallest size, `max` interpolation.
struct SheetEntry {
    std::string tf;
    Image reference;
    std::vector<std::string> strategies;
    std::vector<Image> images;
    std::vector<ImageDiff> diffs;
};

struct ReportResult {
    std::vector<ReportRow> rows;
    std::vector<SheetEntry> sheet;
    double sheet_ratio = 0;
    std::string cpu;  ///< model name from /proc/cpuinfo, when readable
    int threads = 0;
    std::string isa;
    int packet_width = 0;
    double wall_s = 0;
    VolumeGeometry geometry;
};

/// Renders every combination. Frames run on all the threads parallel.h allows. Throws what
/// the renderers and the LOD selection throw (OutOfBudget for a ratio too high to hold
/// every visible block at one voxel).
ReportResult run_report(const FvbReader& fvb, const ReportOptions& options);

/// Where the report came from, for summary.md.
struct ReportContext {
    std::string command;  ///< the command line that made it
    std::string commit;   ///< the build's source commit
    std::string input;    ///< the input file
};

/// Writes results.csv, summary.md, the plots (delta_e_vs_ratio.png, ms_vs_delta_e.png, drawn
/// by gnuplot from the scripts and data kept in plots/) and contact_sheet.png into `dir`,
/// each through a temporary file and a rename. Returns the problems that did not stop the
/// report (gnuplot missing or failing), one line each; empty when every file was written.
std::vector<std::string> write_report(const ReportResult& result, const ReportOptions& options,
                                      const ReportContext& context, const std::string& dir);

/// The CSV columns, in order.
std::vector<std::string> csv_columns();

}  // namespace fathom::report
