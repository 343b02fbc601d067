// summary.md: the report's tables and its reading against the targets.
#include "report_local.h"

#include <algorithm>
#include <cmath>

namespace fathom::report::detail {

namespace {

std::string pct(double fraction) {
    return fmt("%.2f %%", 100 * fraction);
}

/// Median over views of the reference renderer's frame time.
double reference_ms(const ReportResult& res, const std::string& tf, int size) {
    std::vector<double> ms;
    for (const ReportRow& r : res.rows)
        if (r.renderer == "reference" && r.tf == tf && r.size == size) ms.push_back(r.ms_median);
    if (ms.empty()) return NAN;
    std::sort(ms.begin(), ms.end());
    return ms[ms.size() / 2];
}

}  // namespace

std::string summary_markdown(const ReportResult& res, const ReportOptions& o,
                             const ReportContext& ctx, const std::vector<std::string>& problems) {
    const auto agg = aggregate(res.rows);
    const int size = headline_size(o);
    const std::string interp = headline_interp(o);
    const VolumeGeometry& g = res.geometry;
    std::string md = "# Speed against error: " + o.dataset + "\n\n";
    md += "Made by `" + ctx.command + "`";
    if (!ctx.commit.empty()) md += " from commit `" + ctx.commit + "`";
    md += " on " + res.cpu + ", " + std::to_string(res.threads) + " threads, kernel " + res.isa +
          " x" + std::to_string(res.packet_width) + ". " + std::to_string(res.rows.size()) +
          " rows in " + fmt("%.1f", res.wall_s) + " s.\n\n";
    md += "- Input: `" + ctx.input + "`, " + std::to_string(g.dims.x) + "x" +
          std::to_string(g.dims.y) + "x" + std::to_string(g.dims.z) + " voxels, spacing " +
          fmt("%.4g", g.spacing.x) + " x " + fmt("%.4g", g.spacing.y) + " x " +
          fmt("%.4g", g.spacing.z) + " mm.\n";
    md += "- Views: an orbit of " + std::to_string(o.views) + " views about the long axis at " +
          fmt("%g", o.elevation_deg) + " deg elevation; sizes";
    for (int s : o.sizes) md += fmt(" %g²", s);
    md += "; base step " + fmt("%g", o.step.value) + (o.step.in_voxels ? " voxel" : " mm") +
          (o.shade ? "; shaded" : "; unshaded") + "; " + std::to_string(o.repeats) +
          " timed renders per combination (median and min), " +
          std::to_string(o.reference_repeats) + " per reference view.\n";
    md +=
        "- Reference: the reference renderer (scalar, double precision) on a pool holding every "
        "block at full resolution, empty ones included, its voxels read in place and "
        "interpolated as over the full volume (the same image as rendering the volume), at the "
        "same base step. Every ΔE and SSIM is against it, per view and size.\n";
    md +=
        "- Budget at ratio R: the volume's voxel bytes / R. Ratio 1 has no budget. "
        "`voxels_decoded` counts the voxels decoded before a frame in the report's order "
        "(the pool carries over from the previous combination: rece and uni at 1:1 on the "
        "references' pool, tf at 1:1 for each TF, rece and uni below 1:1 once for all TFs, as "
        "their selections do not read the TF, then tf for each TF with the ratios alternately "
        "up and down), so only the first frame after a selection decodes.\n";
    if (o.view_lod)
        md +=
            "- View-dependent selection (`--view-lod`): below 1:1 every view and size selects its "
            "own levels, with upgrades finer than a pixel down-weighted, blocks outside the view "
            "left at one voxel and, for `tf`, each block's upgrades scaled by the transmittance "
            "in front of it; `voxels_decoded` is then that view's decode.\n";
    md +=
        "- TFs: bodybag, skin and bone are the thesis's autopsy presets; low-opacity is skin "
        "with every α × 0.2; high-opacity is opaque bone (α 0 at 150 HU to 1 at 500 HU).\n\n";

    if (!problems.empty()) {
        md += "**Problems while writing the report:**\n\n";
        for (const std::string& p : problems) md += "- " + p + "\n";
        md += "\n";
    }

    // Fig. 3.3 as a table.
    const std::vector<double> ratios = sorted_ratios(o);
    md += "## Distortion against data reduction\n\n";
    md += std::to_string(size) + "², `" + interp +
          "` interpolation, per-block step; ΔE_RMS is the mean over the views, ΔE6 the mean "
          "share of pixels above ΔE 6.\n\n";
    md += "| TF | ratio |";
    for (LodStrategy s : o.strategies) md += std::string(" ΔE_RMS ") + lod_strategy_name(s) + " |";
    for (LodStrategy s : o.strategies) md += std::string(" ΔE6 ") + lod_strategy_name(s) + " |";
    md += " SSIM tf | resident MiB tf |\n|---|---|";
    for (size_t i = 0; i < 2 * o.strategies.size() + 2; ++i) md += "---|";
    md += "\n";
    for (const std::string& tf : o.tfs)
        for (double r : ratios) {
            md += "| " + tf + " | " + fmt("%g", r) + ":1 |";
            for (LodStrategy s : o.strategies) {
                const auto a = find_fast(agg, tf, size, lod_strategy_name(s), r, interp);
                md += a ? fmt(" %.3f |", a->delta_e_rms) : " – |";
            }
            for (LodStrategy s : o.strategies) {
                const auto a = find_fast(agg, tf, size, lod_strategy_name(s), r, interp);
                md += a ? fmt(" %.2f %% |", 100 * a->delta_e6) : std::string(" – |");
            }
            const auto a = find_fast(agg, tf, size, "tf", r, interp);
            md +=
                a ? fmt(" %.4f |", a->ssim) + fmt(" %.1f |", double(a->resident_bytes) / (1 << 20))
                  : " – | – |";
            md += "\n";
        }

    // The targets.
    const double r30 = nearest_ratio(o, 30);
    md += "\n## Reading at " + fmt("%g", r30) + ":1\n\n";
    for (const std::string& tf : o.tfs) {
        const auto t = find_fast(agg, tf, size, "tf", r30, interp);
        const auto rece = find_fast(agg, tf, size, "rece", r30, interp);
        const auto uni = find_fast(agg, tf, size, "uni", r30, interp);
        if (!t) continue;
        md += "- **" + tf + "**: tf ΔE_RMS " + fmt("%.3f", t->delta_e_rms);
        if (rece)
            md +=
                ", rece " + fmt("%.3f", rece->delta_e_rms) + " (tf " +
                (rece->delta_e_rms > 0
                     ? (t->delta_e_rms <= rece->delta_e_rms
                            ? fmt("%.0f %% below", 100 * (1 - t->delta_e_rms / rece->delta_e_rms))
                            : fmt("%.0f %% above", 100 * (t->delta_e_rms / rece->delta_e_rms - 1)))
                     : std::string("–")) +
                (t->delta_e_rms <= 0.7 * rece->delta_e_rms ? ", meets" : ", misses") +
                " the 30 % target)";
        if (uni)
            md += ", uni " + fmt("%.3f", uni->delta_e_rms) + " (" +
                  (t->delta_e_rms > 0 ? fmt("%.2f×", uni->delta_e_rms / t->delta_e_rms)
                                      : std::string("∞×")) +
                  (2 * t->delta_e_rms <= uni->delta_e_rms ? ", meets" : ", misses") +
                  " the 2× target)";
        md += "; ΔE6 with " + interp + ": " + pct(t->delta_e6) + " (worst view " +
              pct(t->delta_e6_max) + (t->delta_e6 < 0.01 ? ", below" : ", not below") + " 1 %).\n";
    }

    // Frame times beside the thesis's Fig. 3.7.
    md += "\n## Frame times, tf strategy at " + fmt("%g", r30) + ":1, " + std::to_string(size) +
          "²\n\n";
    md +=
        "Median over the views of each view's median. The thesis (Fig. 3.7, 1024², 30:1, a "
        "2006 GPU, precomputed gradients) gives fps without / with interblock interpolation.\n\n";
    md +=
        "| TF | nearest ms | nearest fps | max ms | max fps | max / nearest | thesis fps |\n"
        "|---|---|---|---|---|---|---|\n";
    for (const std::string& tf : o.tfs) {
        const auto n = find_fast(agg, tf, size, "tf", r30, "nearest");
        const auto m = find_fast(agg, tf, size, "tf", r30, "max");
        const std::string thesis = tf == "bodybag" ? "23.3 / 5.0"
                                   : tf == "skin"  ? "38.0 / 8.8"
                                   : tf == "bone"  ? "20.4 / 4.3"
                                                   : "–";
        md += "| " + tf + " | " + (n ? fmt("%.1f", n->ms_median) : "–") + " | " +
              (n ? fmt("%.1f", 1000 / n->ms_median) : "–") + " | " +
              (m ? fmt("%.1f", m->ms_median) : "–") + " | " +
              (m ? fmt("%.1f", 1000 / m->ms_median) : "–") + " | " +
              (n && m ? fmt("%.2f", m->ms_median / n->ms_median) : "–") + " | " + thesis + " |\n";
    }

    // Interblock interpolation: what it costs and buys.
    md += "\n## Interblock interpolation at " + fmt("%g", r30) + ":1 (tf strategy, " +
          std::to_string(size) + "²)\n\n| TF |";
    for (InterblockMode m : o.interps)
        md += std::string(" ") + interblock_mode_name(m) + " ΔE_RMS / ms |";
    md += "\n|---|";
    for (size_t i = 0; i < o.interps.size(); ++i) md += "---|";
    md += "\n";
    for (const std::string& tf : o.tfs) {
        md += "| " + tf + " |";
        for (InterblockMode m : o.interps) {
            const auto a = find_fast(agg, tf, size, "tf", r30, interblock_mode_name(m));
            md += a ? fmt(" %.3f", a->delta_e_rms) + fmt(" / %.1f |", a->ms_median) : " – |";
        }
        md += "\n";
    }

    // Baselines.
    md += "\n## Baselines in the same run (" + std::to_string(size) + "², `" + interp + "`)\n\n";
    md += "| TF | reference ms | fast, full-resolution pool: ms | speed-up | ΔE_RMS |";
    if (o.fixed_step_baseline)
        md +=
            " fixed step at " + fmt("%g", r30) + ":1: ms / ΔE_RMS | per-block step: ms / ΔE_RMS |";
    md += "\n|---|---|---|---|---|" + std::string(o.fixed_step_baseline ? "---|---|" : "") + "\n";
    const double r1 = ratios.front();
    for (const std::string& tf : o.tfs) {
        const double ref = reference_ms(res, tf, size);
        const auto full = find_fast(agg, tf, size, "tf", r1, interp);
        md += "| " + tf + " | " + fmt("%.1f", ref) + " | " +
              (full ? fmt("%.1f", full->ms_median) : "–") + " | " +
              (full ? fmt("%.1f×", ref / full->ms_median) : "–") + " | " +
              (full ? fmt("%.3f", full->delta_e_rms) : "–") + " |";
        if (o.fixed_step_baseline) {
            const auto fixed = find_fast(agg, tf, size, "tf", r30, "max", "fixed");
            const auto per = find_fast(agg, tf, size, "tf", r30, "max");
            md += (fixed ? fmt(" %.1f", fixed->ms_median) + fmt(" / %.3f |", fixed->delta_e_rms)
                         : " – |");
            md +=
                (per ? fmt(" %.1f", per->ms_median) + fmt(" / %.3f |", per->delta_e_rms) : " – |");
        }
        md += "\n";
    }
    if (r1 > 1)
        md += "\n(The smallest ratio rendered is " + fmt("%g", r1) +
              ":1, so the full-resolution column holds it.)\n";

    md +=
        "\n## Files\n\n"
        "- `results.csv`: one row per view and combination; columns as in the header. "
        "Reference rows have renderer `reference`, strategy `full`.\n"
        "- `delta_e_vs_ratio.png`: ΔE_RMS against ratio per strategy (thesis Fig. 3.3).\n"
        "- `ms_vs_delta_e.png`: ms per frame against ΔE_RMS with the Pareto front.\n"
        "- `contact_sheet.png`: view 0 at " +
        fmt("%g", res.sheet_ratio) +
        ":1 beside the reference, with ΔE heat maps (0 black … 12 white).\n"
        "- `plots/`: the gnuplot scripts and data behind the figures.\n";
    return md;
}

}  // namespace fathom::report::detail
