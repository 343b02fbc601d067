// LOD selection cost per frame, and pool update cost after a small TF change, on a packed
// full-body phantom. Set FATHOM_BENCH_FVB to a .fvb (e.g. the 512×512×3396 phantom); by
// default a 512×512×848 phantom (a quarter of the full body's slices) is packed once to /tmp.
#include <fathom/codec/fvb.h>
#include <fathom/core/parallel.h>
#include <fathom/core/phantom.h>
#include <fathom/render/block_pool.h>
#include <fathom/render/lod.h>

#include <benchmark/benchmark.h>

#include "cached_phantom.h"

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <vector>

namespace {

const fathom::FvbReader& fvb() {
    static std::unique_ptr<fathom::FvbReader> r = [] {
        std::string path;
        if (const char* env = std::getenv("FATHOM_BENCH_FVB")) {
            path = env;
        } else {
            path = fathom::bench::cached_phantom("fathom-lod-bench.fvb", {512, 512, 848}, {0.98, 0.98, 2.4});
        }
        return std::make_unique<fathom::FvbReader>(path);
    }();
    return *r;
}

void BM_SelectLod(benchmark::State& state, const char* preset, fathom::LodStrategy strategy) {
    const fathom::FvbReader& r = fvb();
    const fathom::TransferFunction tf = fathom::TransferFunction::preset(preset);
    fathom::ThreadLimit one(1);
    fathom::LodOptions o;
    o.strategy = strategy;
    o.budget_bytes = r.geometry().voxel_count() * 2 / 30;  // 30:1
    // As a renderer's frame loop runs it: into one selection kept between frames.
    fathom::LodSelection sel;
    for (auto _ : state) {
        fathom::select_lod(r, tf, o, sel);
        benchmark::DoNotOptimize(sel.level.data());
    }
    state.SetItemsProcessed(int64_t(state.iterations() * r.block_count()));
    state.counters["blocks"] = double(r.block_count());
    state.counters["empty"] = double(sel.empty_blocks);
    state.counters["flat"] = double(sel.flat_blocks);
}
BENCHMARK_CAPTURE(BM_SelectLod, bone_tf, "bone", fathom::LodStrategy::Tf)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SelectLod, skin_tf, "skin", fathom::LodStrategy::Tf)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SelectLod, bodybag_tf, "bodybag", fathom::LodStrategy::Tf)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SelectLod, skin_rece, "skin", fathom::LodStrategy::RecE)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SelectLod, skin_uni, "skin", fathom::LodStrategy::Uni)->Unit(benchmark::kMillisecond);

/// A frame of an orbit with the view-dependent selection (LodOptions::camera, 1024²): the
/// camera moves 10° a frame at an unchanged TF, so the view term (and, with occlusion, the
/// transmittance in front of every block) is worked out again every frame.
void BM_SelectLodView(benchmark::State& state, const char* preset, bool occlusion) {
    const fathom::FvbReader& r = fvb();
    const fathom::TransferFunction tf = fathom::TransferFunction::preset(preset);
    fathom::ThreadLimit one(1);
    std::vector<fathom::Camera> orbit;
    for (int i = 0; i < 36; ++i) orbit.push_back(fathom::Camera::orbit(r.geometry(), 10.0 * i, 0));
    fathom::LodOptions o;
    o.budget_bytes = r.geometry().voxel_count() * 2 / 30;  // 30:1
    o.width = o.height = 1024;
    o.occlusion = occlusion;
    fathom::LodSelection sel;
    size_t frame = 0;
    for (auto _ : state) {
        o.camera = &orbit[frame++ % orbit.size()];
        fathom::select_lod(r, tf, o, sel);
        benchmark::DoNotOptimize(sel.level.data());
    }
    state.SetItemsProcessed(int64_t(state.iterations() * r.block_count()));
}
BENCHMARK_CAPTURE(BM_SelectLodView, bone, "bone", true)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SelectLodView, skin, "skin", true)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SelectLodView, bodybag, "bodybag", true)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SelectLodView, skin_no_occlusion, "skin", false)
    ->Unit(benchmark::kMillisecond);

/// The same after every TF change: the TF's tables (T*, its perturbation table, the
/// visibility bins) are rebuilt on each call, as on the first frame of a new TF. The TF
/// alternates between the preset and the preset with its first point 1 HU higher.
void BM_SelectLodNewTf(benchmark::State& state, const char* preset) {
    const fathom::FvbReader& r = fvb();
    const fathom::TransferFunction a = fathom::TransferFunction::preset(preset);
    std::vector<fathom::TfPoint> moved = a.points();
    moved.front().value += 1;
    const fathom::TransferFunction b(moved, a.reference_step_mm());
    fathom::ThreadLimit one(1);
    fathom::LodOptions o;
    o.budget_bytes = r.geometry().voxel_count() * 2 / 30;  // 30:1
    bool flip = false;
    fathom::LodSelection sel;
    for (auto _ : state) {
        fathom::select_lod(r, flip ? b : a, o, sel);
        benchmark::DoNotOptimize(sel.level.data());
        flip = !flip;
    }
    state.SetItemsProcessed(int64_t(state.iterations() * r.block_count()));
}
BENCHMARK_CAPTURE(BM_SelectLodNewTf, bone, "bone")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SelectLodNewTf, skin, "skin")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SelectLodNewTf, bodybag, "bodybag")->Unit(benchmark::kMillisecond);

/// Re-selection after the bone ramp moves by 20 HU: blocks decoded and time.
void BM_TfChangeUpdate(benchmark::State& state) {
    const fathom::FvbReader& r = fvb();
    fathom::LodOptions o;
    o.budget_bytes = r.geometry().voxel_count() * 2 / 30;
    const fathom::TransferFunction a = fathom::TransferFunction::preset("bone");
    const fathom::TransferFunction b({{220, {1, 1, 1}, 0.0}, {720, {1, 1, 1}, 0.8}});
    const fathom::LodSelection sa = fathom::select_lod(r, a, o), sb = fathom::select_lod(r, b, o);
    size_t decoded = 0;
    double ms = 0;
    for (auto _ : state) {
        state.PauseTiming();
        fathom::BlockPool pool(r);
        pool.apply(sa);
        state.ResumeTiming();
        const auto up = pool.apply(sb);
        decoded = up.decoded_blocks;
        ms = up.decode_ms;
    }
    state.counters["blocks_decoded"] = double(decoded);
    state.counters["decode_ms"] = ms;
}
BENCHMARK(BM_TfChangeUpdate)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
