// The report's figures. gnuplot (Debian's gnuplot-nox, pngcairo terminal) draws them from the
// data and scripts written to plots/, so a reader can restyle or redraw them; the contact
// sheet's pixels are composed here and gnuplot only adds its labels.
#include "report_local.h"

#include <fathom/core/error.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <set>

namespace fathom::report::detail {

namespace {

namespace fs = std::filesystem;

/// A path inside a gnuplot single-quoted string: quotes are doubled.
std::string gp_quote(const std::string& s) {
    std::string out = "'";
    for (char c : s) out += c == '\'' ? std::string("''") : std::string(1, c);
    return out + "'";
}

/// A path for the shell, single-quoted.
std::string sh_quote(const std::string& s) {
    std::string out = "'";
    for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return out + "'";
}

bool have_gnuplot() {
    return std::system("command -v gnuplot >/dev/null 2>&1") == 0;
}

/// Runs a script; its output goes to plots/gnuplot.log. The PNG is written as `png`.tmp and
/// renamed, so a failed plot leaves no partial file. Returns a problem line, or "".
std::string run_gnuplot(const fs::path& script, const fs::path& png, const fs::path& log) {
    const std::string cmd =
        "gnuplot " + sh_quote(script.string()) + " >>" + sh_quote(log.string()) + " 2>&1";
    const fs::path tmp = png.string() + ".tmp";
    if (std::system(cmd.c_str()) != 0 || !fs::exists(tmp)) {
        std::error_code ec;
        fs::remove(tmp, ec);
        return png.filename().string() + ": gnuplot failed on " + script.filename().string() +
               " (see plots/gnuplot.log)";
    }
    std::error_code ec;
    fs::rename(tmp, png, ec);
    return ec ? png.filename().string() + ": cannot rename its temporary file" : "";
}

std::string header(const fs::path& png, int w, int h) {
    return "set terminal pngcairo size " + std::to_string(w) + "," + std::to_string(h) +
           " font 'DejaVu Sans,10' noenhanced\nset output " + gp_quote(png.string() + ".tmp") +
           "\n";
}

std::string ratio_tics(const std::vector<double>& ratios) {
    std::string t = "set xtics (";
    for (size_t i = 0; i < ratios.size(); ++i)
        t += (i ? ", " : "") + fmt("\"%g:1\"", ratios[i]) + fmt(" %g", ratios[i]);
    return t + ")\n";
}

std::pair<int, int> panel_layout(size_t n) {
    const int cols = n <= 1 ? 1 : (n <= 4 ? 2 : 3);
    return {int((n + size_t(cols) - 1) / size_t(cols)), cols};
}

/// Fig. 3.3: ΔE_RMS against data reduction, one line per strategy, one panel per TF.
std::string delta_e_vs_ratio(const std::map<AggregateKey, Aggregate>& agg, const ReportOptions& o,
                             const fs::path& dir, const fs::path& png) {
    const int size = headline_size(o);
    const std::string interp = headline_interp(o);
    const std::vector<double> ratios = sorted_ratios(o);
    std::string dat, gp;
    const auto [rows, cols] = panel_layout(o.tfs.size());
    gp = header(png, 420 * cols, 340 * rows);
    gp += "set multiplot layout " + std::to_string(rows) + "," + std::to_string(cols) +
          " title 'Distortion against data reduction (" + std::to_string(size) + "x" +
          std::to_string(size) + ", " + interp + " interpolation, mean of " +
          std::to_string(o.views) + " views)'\n";
    gp += "set logscale x\nset grid\nset key top left\n" + ratio_tics(ratios);
    gp += "set xlabel 'data reduction (ratio of full voxel bytes to budget)'\n";
    gp += "set ylabel 'Delta E RMS (CIELUV) against full resolution'\nset yrange [0:*]\n";
    gp += fmt("set xrange [%g:", ratios.front() / 1.2) + fmt("%g]\n", ratios.back() * 1.2);
    int index = 0;
    for (const std::string& tf : o.tfs) {
        std::string plot = "set title " + gp_quote(tf) + "\nplot ";
        for (LodStrategy st : o.strategies) {
            const std::string name = lod_strategy_name(st);
            dat += "# tf=" + tf + " strategy=" + name + ": ratio delta_e_rms delta_e6\n";
            for (double r : ratios)
                if (auto a = find_fast(agg, tf, size, name, r, interp))
                    dat +=
                        fmt("%g ", r) + fmt("%.6g ", a->delta_e_rms) + fmt("%.6g\n", a->delta_e6);
            dat += "\n\n";
            plot += std::string(plot.back() == ' ' ? "" : ", ") +
                    gp_quote((dir / "delta_e_vs_ratio.dat").string()) + " index " +
                    std::to_string(index++) + " using 1:2 with linespoints lw 2 title " +
                    gp_quote(name);
        }
        gp += plot + "\n";
    }
    gp += "unset multiplot\n";
    write_text_atomic((dir / "delta_e_vs_ratio.dat").string(), dat);
    write_text_atomic((dir / "delta_e_vs_ratio.gp").string(), gp);
    return "delta_e_vs_ratio.gp";
}

/// The Pareto front: ms per frame against ΔE_RMS for every fast combination of a TF.
std::string ms_vs_delta_e(const std::map<AggregateKey, Aggregate>& agg, const ReportOptions& o,
                          const fs::path& dir, const fs::path& png) {
    const int size = headline_size(o);
    const auto [rows, cols] = panel_layout(o.tfs.size());
    std::string dat, gp = header(png, 420 * cols, 340 * rows);
    gp += "set multiplot layout " + std::to_string(rows) + "," + std::to_string(cols) +
          " title 'Frame time against distortion (" + std::to_string(size) + "x" +
          std::to_string(size) + ", mean of " + std::to_string(o.views) +
          " views; line: Pareto front)'\n";
    gp += "set logscale y\nset grid\nset key top right\n";
    gp += "set xlabel 'Delta E RMS (CIELUV) against full resolution'\n";
    gp += "set ylabel 'ms per frame (median)'\n";
    int index = 0;
    for (const std::string& tf : o.tfs) {
        // Series: one per (strategy, interp, step); then the front.
        std::map<std::string, std::string> series;
        std::vector<std::pair<double, double>> points;
        for (const auto& [key, a] : agg) {
            const auto& [k_tf, k_size, k_renderer, k_strategy, k_ratio, k_interp, k_step] = key;
            if (k_tf != tf || k_size != size || k_renderer != "fast") continue;
            const std::string name =
                k_strategy + " " + k_interp + (k_step == "fixed" ? " fixed-step" : "");
            series[name] +=
                fmt("%.6g ", a.delta_e_rms) + fmt("%.6g ", a.ms_median) + fmt("%g\n", k_ratio);
            points.push_back({a.delta_e_rms, a.ms_median});
        }
        std::sort(points.begin(), points.end());
        std::string front;
        double best_ms = INFINITY;
        for (const auto& [de, ms] : points)
            if (ms < best_ms) {
                best_ms = ms;
                front += fmt("%.6g ", de) + fmt("%.6g\n", ms);
            }
        std::string plot = "set title " + gp_quote(tf) + "\nplot ";
        const std::string file = gp_quote((dir / "ms_vs_delta_e.dat").string());
        for (const auto& [name, data] : series) {
            dat += "# tf=" + tf + " " + name + ": delta_e_rms ms_median ratio\n" + data + "\n\n";
            plot += std::string(plot.back() == ' ' ? "" : ", ") + file + " index " +
                    std::to_string(index++) + " using 1:2 with points pt 7 ps 0.8 title " +
                    gp_quote(name);
        }
        dat += "# tf=" + tf + " Pareto front\n" + front + "\n\n";
        plot += std::string(plot.back() == ' ' ? "" : ", ") + file + " index " +
                std::to_string(index++) +
                " using 1:2 with lines lw 2 lc rgb 'black' title 'Pareto front'";
        gp += plot + "\n";
    }
    gp += "unset multiplot\n";
    write_text_atomic((dir / "ms_vs_delta_e.dat").string(), dat);
    write_text_atomic((dir / "ms_vs_delta_e.gp").string(), gp);
    return "ms_vs_delta_e.gp";
}

/// Box-filters `img` down by the integer factor `f`, or, for small frames, enlarges it `up`
/// times by pixel replication so that the sheet's labels have room.
Image shrink(const Image& img, int f, int up = 1) {
    if (up > 1) {
        Image out(img.width * up, img.height * up);
        for (int y = 0; y < out.height; ++y)
            for (int x = 0; x < out.width; ++x)
                std::copy_n(img.pixel(x / up, y / up), 4, out.pixel(x, y));
        return out;
    }
    if (f <= 1) return img;
    Image out(img.width / f, img.height / f);
    for (int y = 0; y < out.height; ++y)
        for (int x = 0; x < out.width; ++x)
            for (int c = 0; c < 4; ++c) {
                double s = 0;
                for (int j = 0; j < f; ++j)
                    for (int i = 0; i < f; ++i) s += img.pixel(x * f + i, y * f + j)[c];
                out.pixel(x, y)[c] = float(s / (f * f));
            }
    return out;
}

void paste(Image& dst, const Image& src, int x0, int y0) {
    for (int y = 0; y < src.height; ++y)
        for (int x = 0; x < src.width; ++x)
            std::copy_n(src.pixel(x, y), 4, dst.pixel(x0 + x, y0 + y));
}

constexpr int kGutter = 6;
constexpr double kHeatMax = 12;

/// Composes the sheet: one row per TF; columns reference, each strategy, then each
/// strategy's ΔE heat map. Returns the cell size (0 when there is nothing to show).
int compose_sheet(const ReportResult& r, Image& sheet, size_t& columns) {
    columns = 0;
    int cell = 0;
    for (const SheetEntry& e : r.sheet) {
        columns = std::max(columns, 1 + 2 * e.images.size());
        cell = std::max(cell, e.reference.width);
    }
    if (cell == 0 || columns == 1) return 0;
    const int f = std::max(1, cell / 256);
    const int up = cell < 128 ? (128 + cell - 1) / cell : 1;
    cell = up > 1 ? cell * up : cell / f;
    sheet = Image(int(columns) * (cell + kGutter) + kGutter,
                  int(r.sheet.size()) * (cell + kGutter) + kGutter);
    for (size_t i = 0; i < sheet.rgba.size(); i += 4) {
        sheet.rgba[i] = sheet.rgba[i + 1] = sheet.rgba[i + 2] = 0.18f;
        sheet.rgba[i + 3] = 1;
    }
    for (size_t row = 0; row < r.sheet.size(); ++row) {
        const SheetEntry& e = r.sheet[row];
        const int y = kGutter + int(row) * (cell + kGutter);
        paste(sheet, shrink(e.reference, f, up), kGutter, y);
        const size_t n = e.images.size();
        for (size_t i = 0; i < n; ++i) {
            paste(sheet, shrink(e.images[i], f, up), kGutter + int(1 + i) * (cell + kGutter), y);
            paste(sheet, shrink(delta_e_heatmap(e.diffs[i], kHeatMax), f, up),
                  kGutter + int(1 + n + i) * (cell + kGutter), y);
        }
    }
    return cell;
}

std::string sheet_script(const ReportResult& r, const fs::path& raw, const fs::path& png,
                         const Image& sheet, int cell) {
    const int left = 110, top = 90, bottom = 30;
    const int w = sheet.width + left + 10, h = sheet.height + top + bottom;
    std::string gp = header(png, w, h);
    gp += "set lmargin at screen " + fmt("%.6f", double(left) / w) + "\n";
    gp += "set rmargin at screen " + fmt("%.6f", double(left + sheet.width) / w) + "\n";
    gp += "set tmargin at screen " + fmt("%.6f", 1.0 - double(top) / h) + "\n";
    gp += "set bmargin at screen " + fmt("%.6f", double(bottom) / h) + "\n";
    gp += "unset border\nunset tics\nunset key\n";
    gp += fmt("set xrange [0:%g]\n", sheet.width) + fmt("set yrange [0:%g]\n", sheet.height);
    // The title sits well above the column labels (a plot title would touch them).
    gp += "set label 999 " +
          gp_quote(fmt("Contact sheet at %g:1, view 0, ", r.sheet_ratio) +
                   "max interpolation; heat maps: Delta E from 0 (black) to " +
                   fmt("%g", kHeatMax) + " (white)") +
          " at screen 0.5," + fmt("%.6f", 1.0 - 25.0 / h) + " center\n";
    std::vector<std::string> columns = {"reference"};
    const SheetEntry& first = r.sheet.front();
    for (const std::string& s : first.strategies) columns.push_back(s);
    for (const std::string& s : first.strategies) columns.push_back("Delta E " + s);
    int label = 1;
    for (size_t c = 0; c < columns.size(); ++c)
        gp += "set label " + std::to_string(label++) + " " + gp_quote(columns[c]) + " at " +
              fmt("%g", kGutter + c * double(cell + kGutter) + cell / 2.0) +
              fmt(",%g center\n", sheet.height + 12.0);
    for (size_t row = 0; row < r.sheet.size(); ++row)
        gp += "set label " + std::to_string(label++) + " " + gp_quote(r.sheet[row].tf) + " at " +
              fmt("%g", -8.0) +
              fmt(",%g right\n",
                  sheet.height - (kGutter + row * double(cell + kGutter) + cell / 2.0));
    gp += "plot " + gp_quote(raw.string()) + " binary filetype=png with rgbimage\n";
    return gp;
}

}  // namespace

std::vector<std::string> write_plots(const ReportResult& result, const ReportOptions& options,
                                     const std::string& dir_text) {
    std::vector<std::string> problems;
    const fs::path dir(dir_text), plots = dir / "plots", log = plots / "gnuplot.log";
    const auto agg = aggregate(result.rows);
    const std::string s1 = delta_e_vs_ratio(agg, options, plots, dir / "delta_e_vs_ratio.png");
    const std::string s2 = ms_vs_delta_e(agg, options, plots, dir / "ms_vs_delta_e.png");

    Image sheet;
    size_t columns = 0;
    const int cell = compose_sheet(result, sheet, columns);
    const fs::path raw = plots / "contact_sheet_images.png";
    if (cell > 0) {
        write_image(raw.string(), sheet);
        write_text_atomic((plots / "contact_sheet.gp").string(),
                          sheet_script(result, raw, dir / "contact_sheet.png", sheet, cell));
    } else {
        problems.push_back("contact_sheet.png: no fast frames at the sheet's settings");
    }
    if (!have_gnuplot()) {
        problems.push_back(
            "gnuplot is not installed (Debian: apt-get install gnuplot-nox): the plots' data "
            "and scripts are in plots/, the PNGs were not drawn");
        if (cell > 0) write_image((dir / "contact_sheet.png").string(), sheet);
        return problems;
    }
    std::error_code ec;
    fs::remove(log, ec);
    for (const auto& [script, png] :
         {std::pair{s1, "delta_e_vs_ratio.png"}, std::pair{s2, "ms_vs_delta_e.png"}}) {
        const std::string p = run_gnuplot(plots / script, dir / png, log);
        if (!p.empty()) problems.push_back(p);
    }
    if (cell > 0) {
        const std::string p =
            run_gnuplot(plots / "contact_sheet.gp", dir / "contact_sheet.png", log);
        if (!p.empty()) {
            problems.push_back(p + "; contact_sheet.png has no labels");
            write_image((dir / "contact_sheet.png").string(), sheet);
        }
    }
    return problems;
}

}  // namespace fathom::report::detail
