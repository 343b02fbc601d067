// The report's measurement loop: references first, then every fast combination, one TF at a
// time so that only that TF's reference images are held.
#include <fathom/core/camera.h>
#include <fathom/core/error.h>
#include <fathom/core/parallel.h>
#include <fathom/render/block_pool.h>
#include <fathom/render/fast_renderer.h>
#include <fathom/render/isa.h>
#include <fathom/report/report.h>

#include "report_local.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>

namespace fathom::report {

std::vector<std::string> report_tf_names() {
    return {"bodybag", "skin", "bone", "low-opacity", "high-opacity"};
}

TransferFunction report_tf(const std::string& name) {
    if (name == "low-opacity") {
        std::vector<TfPoint> p = TransferFunction::preset("skin").points();
        for (TfPoint& q : p) q.alpha *= 0.2;
        return TransferFunction(std::move(p), 1.0, name);
    }
    if (name == "high-opacity") {
        // Opaque bone: 0 up to 150 HU, 1 from 500 HU.
        const Vec3d white{1, 1, 1};
        return TransferFunction({{150, white, 0.0}, {500, white, 1.0}}, 1.0, name);
    }
    return TransferFunction::preset(name);
}

ReportOptions ReportOptions::quick() {
    ReportOptions o;
    o.ratios = {1, 10, 30};
    o.interps = {InterblockMode::Nearest, InterblockMode::Max};
    o.views = 4;
    o.sizes = {192};
    o.repeats = 2;
    return o;
}

void ReportOptions::validate() const {
    // The name goes into CSV cells and file names.
    FATHOM_THROW_IF(dataset.empty(), InvalidArgument, "report: the dataset name is empty");
    for (char c : dataset)
        FATHOM_THROW_IF(!(std::isalnum((unsigned char)c) || c == '_' || c == '-' || c == '.'),
                        InvalidArgument,
                        "report: dataset name '%s' may hold only letters, digits, '_', '-' and '.'",
                        dataset.c_str());
    FATHOM_THROW_IF(tfs.empty(), InvalidArgument, "report: --tfs lists no transfer function");
    for (const std::string& t : tfs) report_tf(t);
    FATHOM_THROW_IF(ratios.empty(), InvalidArgument, "report: --ratios lists no ratio");
    for (double r : ratios)
        FATHOM_THROW_IF(!(std::isfinite(r) && r >= 1 && r <= 4096), InvalidArgument,
                        "report: ratio %g must be in 1..4096 (1 = full resolution)", r);
    FATHOM_THROW_IF(strategies.empty(), InvalidArgument, "report: --strategies lists none");
    FATHOM_THROW_IF(interps.empty(), InvalidArgument, "report: --interps lists none");
    FATHOM_THROW_IF(sizes.empty(), InvalidArgument, "report: --sizes lists no size");
    for (int s : sizes)
        FATHOM_THROW_IF(s < 16 || s > 8192, InvalidArgument,
                        "report: image size %d must be in 16..8192 pixels", s);
    FATHOM_THROW_IF(views < 1 || views > 360, InvalidArgument,
                    "report: --views %d must be in 1..360", views);
    FATHOM_THROW_IF(repeats < 1 || repeats > 100, InvalidArgument,
                    "report: --repeats %d must be in 1..100", repeats);
    FATHOM_THROW_IF(reference_repeats < 1 || reference_repeats > 100, InvalidArgument,
                    "report: reference repeats %d must be in 1..100", reference_repeats);
    FATHOM_THROW_IF(!(elevation_deg >= -90 && elevation_deg <= 90), InvalidArgument,
                    "report: elevation %g must be in -90..90 degrees", elevation_deg);
    FATHOM_THROW_IF(!(std::isfinite(sheet_ratio) && sheet_ratio >= 1), InvalidArgument,
                    "report: sheet ratio %g must be >= 1", sheet_ratio);
}

namespace {

std::string cpu_model() {
    std::ifstream in("/proc/cpuinfo");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind("model name", 0) == 0) {
            const auto colon = line.find(':');
            if (colon != std::string::npos)
                return line.substr(line.find_first_not_of(' ', colon + 1));
        }
    return "unknown CPU";
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// Times `repeats` renders of `render` (which fills `img` and `stats`).
template <class F>
void time_frames(int repeats, ReportRow& row, RenderStats& stats, F&& render) {
    std::vector<double> ms;
    for (int r = 0; r < repeats; ++r) {
        render();
        ms.push_back(stats.wall_ms);
    }
    row.ms_median = median(ms);
    row.ms_min = *std::min_element(ms.begin(), ms.end());
    row.samples = stats.samples;
}

/// Fills the row's distortion figures; returns the per-pixel ΔE for the contact sheet.
ImageDiff score(ReportRow& row, const Image& img, const Image& ref) {
    ImageDiff d = compare_images(img, ref);
    row.delta_e_rms = d.delta_e_rms;
    row.delta_e6 = d.delta_e6;
    row.delta_e_max = d.delta_e_max;
    row.ssim = ssim(img, ref);
    return d;
}

}  // namespace

ReportResult run_report(const FvbReader& fvb, const ReportOptions& o) {
    o.validate();
    const auto t0 = std::chrono::steady_clock::now();
    ReportResult res;
    res.cpu = cpu_model();
    res.threads = active_threads();
    res.isa = isa_name(active_isa());
    res.packet_width = default_packet_width(active_isa());
    res.geometry = fvb.geometry();
    const size_t full_bytes = fvb.geometry().voxel_count() * voxel_bytes(fvb.stored_type());
    const int sheet_size = *std::min_element(o.sizes.begin(), o.sizes.end());
    const std::vector<double> ratios = detail::sorted_ratios(o);
    res.sheet_ratio = detail::nearest_ratio(o, o.sheet_ratio);
    const bool has_max =
        std::find(o.interps.begin(), o.interps.end(), InterblockMode::Max) != o.interps.end();
    const bool sheet_ready = has_max || o.interps.size() == 1;
    const InterblockMode sheet_interp = has_max ? InterblockMode::Max : o.interps.front();

    const size_t per_view = o.sizes.size() * size_t(o.views);
    size_t fast_per_view = 0;
    for (const LodStrategy st : o.strategies)
        fast_per_view +=
            ratios.size() * (o.interps.size() + (o.fixed_step_baseline && st == LodStrategy::Tf));
    const size_t total = o.tfs.size() * per_view * (1 + fast_per_view);
    size_t done = 0;
    const auto tick = [&] {
        ++done;
        if (o.progress) o.progress(done, total);
    };

    LodSelection all_full;
    all_full.level.assign(fvb.block_count(), 16);
    all_full.klass.assign(fvb.block_count(), BlockClass::Varying);
    all_full.resident_bytes = fvb.block_count() * 4096 * voxel_bytes(fvb.stored_type());
    all_full.budget_bytes = all_full.resident_bytes;
    all_full.blocks_per_level[4] = fvb.block_count();
    const auto frame_row = [&](const std::string& tf, int view, int size) {
        ReportRow row;
        row.dataset = o.dataset;
        row.tf = tf;
        row.view = view;
        row.azimuth_deg = 360.0 * view / o.views;
        row.size = size;
        return row;
    };
    BlockPool pool(fvb);
    FastRenderer renderer(pool);
    Image img;
    const auto camera = [&](int view) {
        return Camera::orbit(fvb.geometry(), 360.0 * view / o.views, o.elevation_deg);
    };
    const auto settings = [&](int size) {
        RenderSettings s;
        s.width = s.height = size;
        s.step = o.step;
        s.shade = o.shade;
        return s;
    };
    // The references first, for every TF from one pool: every block at full resolution,
    // empty ones included, so that the oracle sees exactly the voxels of the volume.
    std::map<std::tuple<std::string, int, int>, Image> refs;  // (tf, size, view)
    {
        const BlockPool::Update full_up = pool.apply(all_full);
        bool first = true;
        for (const std::string& tf_name : o.tfs) {
            const TransferFunction tf = report_tf(tf_name);
            for (int size : o.sizes)
                for (int v = 0; v < o.views; ++v) {
                    ReportRow row = frame_row(tf_name, v, size);
                    row.renderer = "reference";
                    row.strategy = "full";
                    row.interp = "nearest";
                    row.step = "fixed";
                    row.resident_bytes = pool.resident_bytes();
                    if (first) {
                        row.voxels_decoded = full_up.voxels_decoded;
                        row.decode_ms = full_up.decode_ms;
                        first = false;
                    }
                    RenderStats stats;
                    Image ref;
                    time_frames(o.reference_repeats, row, stats, [&] {
                        ref = render_reference_full(pool, tf, camera(v), settings(size), &stats);
                    });
                    refs[{tf_name, size, v}] = std::move(ref);
                    res.rows.push_back(row);
                    tick();
                }
        }
    }
    // Then the fast renderer, ordered so that the pool decodes as little as it can: the
    // pool changes only when the selection does, and only rece and uni at any ratio, or tf
    // at full resolution, leave it close to where it was.
    //  1. rece and uni at 1:1 hold every block, as the references' pool does: no decoding.
    //  2. tf at 1:1 for each TF drops what that TF hides, and decodes only what the TF
    //     before it hid and this one shows.
    //  3. rece and uni below 1:1 do not depend on the TF: one selection serves every TF.
    //  4. tf below 1:1, each TF visiting the ratios alternately down and up.
    std::vector<SheetEntry> sheets(o.tfs.size());
    std::vector<TransferFunction> tfs;
    for (size_t ti = 0; ti < o.tfs.size(); ++ti) {
        tfs.push_back(report_tf(o.tfs[ti]));
        sheets[ti].tf = o.tfs[ti];
        sheets[ti].reference = refs[{o.tfs[ti], sheet_size, 0}];
    }
    // Renders every row of one strategy and ratio for the TFs `which` (indices into o.tfs).
    const auto run = [&](LodStrategy strategy, double ratio, const std::vector<size_t>& which) {
        LodOptions lo;
        lo.strategy = strategy;
        lo.budget_bytes = ratio <= 1 ? size_t(1) << 60 : size_t(double(full_bytes) / ratio);
        // Without the view term one selection serves the whole orbit; with it (and a budget)
        // every view and size selects its own.
        const bool per_view = o.view_lod && ratio > 1;
        LodSelection sel;
        BlockPool::Update up;
        bool first_frame = true;
        // The selection reads the TF only for the tf strategy (which runs one TF at a time).
        auto select = [&](const Camera* cam, int size) {
            lo.camera = cam;
            lo.width = lo.height = size;
            select_lod(fvb, tfs[which.front()], lo, sel);
            up = pool.apply(sel);
            first_frame = true;
        };
        if (!per_view) select(nullptr, 0);
        struct Variant {
            InterblockMode interp;
            bool per_block_step;
        };
        std::vector<Variant> variants;
        for (InterblockMode m : o.interps) variants.push_back({m, true});
        if (o.fixed_step_baseline && strategy == LodStrategy::Tf)
            variants.push_back({InterblockMode::Max, false});
        auto frame = [&](size_t ti, int size, const Variant& var, int v) {
            const std::string& tf_name = o.tfs[ti];
            const Image& ref = refs[{tf_name, size, v}];
            const Camera cam = camera(v);
            const RenderSettings s = settings(size);
            ReportRow row = frame_row(tf_name, v, size);
            row.renderer = "fast";
            row.strategy = lod_strategy_name(strategy);
            row.ratio = ratio;
            row.interp = interblock_mode_name(var.interp);
            row.step = var.per_block_step ? "per-block" : "fixed";
            row.budget_bytes = ratio <= 1 ? 0 : lo.budget_bytes;
            row.resident_bytes = pool.resident_bytes();
            if (first_frame) {
                row.voxels_decoded = up.voxels_decoded;
                row.decode_ms = up.decode_ms;
                row.select_ms = sel.select_ms;
                first_frame = false;
            }
            FastOptions fo;
            fo.interp = var.interp;
            fo.per_block_step = var.per_block_step;
            RenderStats stats;
            time_frames(o.repeats, row, stats,
                        [&] { renderer.render_into(img, tfs[ti], cam, s, fo, &stats); });
            ImageDiff diff = score(row, img, ref);
            res.rows.push_back(row);
            if (sheet_ready && v == 0 && size == sheet_size && ratio == res.sheet_ratio &&
                var.per_block_step && var.interp == sheet_interp) {
                sheets[ti].strategies.push_back(row.strategy);
                sheets[ti].images.push_back(img);
                sheets[ti].diffs.push_back(std::move(diff));
            }
            tick();
        };
        if (per_view) {
            // Each view's selection, then its TFs and variants.
            for (int size : o.sizes)
                for (int v = 0; v < o.views; ++v) {
                    const Camera cam = camera(v);
                    select(&cam, size);
                    for (size_t ti : which)
                        for (const Variant& var : variants) frame(ti, size, var, v);
                }
        } else {
            // Views innermost: the renderer's tables depend on the TF and the interpolation,
            // so each pair builds them once for the whole orbit.
            for (size_t ti : which)
                for (int size : o.sizes)
                    for (const Variant& var : variants)
                        for (int v = 0; v < o.views; ++v) frame(ti, size, var, v);
        }
    };
    const auto wants = [&](LodStrategy st) {
        return std::find(o.strategies.begin(), o.strategies.end(), st) != o.strategies.end();
    };
    std::vector<size_t> every_tf(o.tfs.size());
    for (size_t ti = 0; ti < every_tf.size(); ++ti) every_tf[ti] = ti;
    std::vector<double> reduced;  // the ratios below full resolution, ascending
    for (double ratio : ratios)
        if (ratio > 1) reduced.push_back(ratio);
    const bool full = ratios.front() <= 1;
    const LodStrategy baselines[] = {LodStrategy::RecE, LodStrategy::Uni};
    if (full)
        for (const LodStrategy st : baselines)
            if (wants(st)) run(st, 1, every_tf);
    if (full && wants(LodStrategy::Tf))
        for (size_t ti = 0; ti < o.tfs.size(); ++ti) run(LodStrategy::Tf, 1, {ti});
    for (double ratio : reduced)
        for (const LodStrategy st : baselines)
            if (wants(st)) run(st, ratio, every_tf);
    if (wants(LodStrategy::Tf))
        for (size_t ti = 0; ti < o.tfs.size(); ++ti) {
            std::vector<double> order = reduced;
            if (ti % 2) std::reverse(order.begin(), order.end());
            for (double ratio : order) run(LodStrategy::Tf, ratio, {ti});
        }
    // The sheet's columns in the order the strategies were asked for.
    for (SheetEntry& e : sheets) {
        SheetEntry sorted;
        sorted.tf = e.tf;
        sorted.reference = std::move(e.reference);
        for (const LodStrategy st : o.strategies)
            for (size_t i = 0; i < e.strategies.size(); ++i)
                if (e.strategies[i] == lod_strategy_name(st)) {
                    sorted.strategies.push_back(e.strategies[i]);
                    sorted.images.push_back(std::move(e.images[i]));
                    sorted.diffs.push_back(std::move(e.diffs[i]));
                }
        res.sheet.push_back(std::move(sorted));
    }
    res.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return res;
}

}  // namespace fathom::report
