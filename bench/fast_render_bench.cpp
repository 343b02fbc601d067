// The fast packet renderer beside its baselines, in one binary (STYLE.md item 13).
//
// Throughput: samples per second on one core, sampling + TF + compositing only (no shading,
// nearest-block access, fixed step), on a full-resolution pool of a 256×256×640 phantom, for
// every ISA the CPU has and the scalar path, with the reference renderer on the same pool.
//
// Throughput on real CT: the same path on the LIDC chest CT from ../shared/data, per TF.
//
// Frame: the full-body phantom (set FATHOM_BENCH_FVB to its .fvb; by default a 512×512×848
// quarter body is packed to /tmp) at 1024², bone preset, 30:1 data reduction, on all cores:
// max interpolation, nearest-block access, and the reference renderer on the same pool.
#include <fathom/codec/fvb.h>
#include <fathom/core/parallel.h>
#include <fathom/core/phantom.h>
#include <fathom/render/block_pool.h>
#include <fathom/render/compare.h>
#include <fathom/render/fast_renderer.h>
#include <fathom/render/lod.h>
#include <fathom/render/reference_renderer.h>

#include <benchmark/benchmark.h>

#include "cached_phantom.h"

#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>

namespace {

using namespace fathom;

/// A reader and a pool at one LOD selection.
struct Scene {
    std::unique_ptr<FvbReader> fvb;
    std::unique_ptr<BlockPool> pool;
    TransferFunction tf;
    Scene(const std::string& path, const char* preset, double ratio)
        : fvb(std::make_unique<FvbReader>(path)),
          pool(std::make_unique<BlockPool>(*fvb)),
          tf(TransferFunction::preset(preset)) {
        LodOptions o;
        o.budget_bytes =
            ratio > 0 ? size_t(double(fvb->geometry().voxel_count() * 2) / ratio) : size_t(1) << 50;
        pool->apply(select_lod(*fvb, tf, o));
    }
};

// ---------------------------------------------------------------------------------------
// Throughput.

const Scene& throughput_scene() {
    // A soft-tissue TF at low opacity keeps rays going through the body.
    static Scene s(
        bench::cached_phantom("fathom-fast-bench-256.fvb", {256, 256, 640}, {1.8, 1.8, 3.0}),
        "soft", 0);
    return s;
}

RenderSettings throughput_settings() {
    RenderSettings r;
    r.width = 256;
    r.height = 512;
    r.step = {0.5, true};
    return r;
}

void report(benchmark::State& state, const RenderStats& st, double ms_sum) {
    state.SetItemsProcessed(int64_t(st.samples) * int64_t(state.iterations()));
    state.counters["samples"] = double(st.samples);
    state.counters["ms"] = ms_sum / double(state.iterations());
}

void run_throughput(benchmark::State& state, Isa isa, int width, bool profile, bool bricks = true,
                    bool runs = true) {
    if (!isa_supported(isa)) {
        state.SkipWithError("this CPU lacks the ISA");
        return;
    }
    const Scene& s = throughput_scene();
    ThreadLimit one(1);
    FastRenderer fr(*s.pool);
    FastOptions o;
    o.isa = isa;
    o.packet_width = width;
    o.interp = InterblockMode::Nearest;
    o.per_block_step = false;
    o.profile = profile;
    o.bricks = bricks;
    o.brick_runs = runs;
    const Camera cam = Camera::orbit(s.fvb->geometry(), 30, 10, 1.0, false, 30, 0.5);
    RenderStats st;
    FastStats fs;
    double ms = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(fr.render(s.tf, cam, throughput_settings(), o, &st, &fs));
        ms += st.wall_ms;
    }
    report(state, st, ms);
    state.counters["lane_utilization"] = fs.lane_utilization;
    state.counters["interblock_share"] =
        double(fs.slow_samples) / double(std::max<uint64_t>(1, st.samples));
    state.counters["run_share"] =
        double(fs.run_samples) / double(std::max<uint64_t>(1, st.samples));
    if (profile) {
        // The kernel's own phase clocks (TSC) of the last frame: samples per second of the
        // sampling, TF and compositing phase alone, and the share of the skip phase (block
        // traversal, ray starts).
        state.counters["sample_phase_Msps"] = double(st.samples) / (fs.sample_ms * 1e3);
        state.counters["skip_ms"] = fs.skip_ms;
        state.counters["sample_ms"] = fs.sample_ms;
        state.counters["brick_ms"] = fs.brick_ms;
        state.counters["brick_builds"] = double(fs.brick_builds);
    }
}
void BM_Throughput(benchmark::State& state, Isa isa, int width, bool runs = true) {
    run_throughput(state, isa, width, false, true, runs);
}
/// The same with the kernel's phase clocks on (they cost a few %).
void BM_ThroughputPhases(benchmark::State& state, Isa isa, int width, bool bricks = true,
                         bool runs = true) {
    run_throughput(state, isa, width, true, bricks, runs);
}
BENCHMARK_CAPTURE(BM_Throughput, scalar_w1, Isa::Scalar, 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Throughput, scalar_w8, Isa::Scalar, 8)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Throughput, sse42_w8, Isa::Sse42, 8)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Throughput, avx2_w8, Isa::Avx2, 8)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Throughput, avx2_w16, Isa::Avx2, 16)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Throughput, avx2_w32, Isa::Avx2, 32)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Throughput, avx512_w8, Isa::Avx512, 8)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Throughput, avx512_w16, Isa::Avx512, 16)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Throughput, avx512_w32, Isa::Avx512, 32)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Throughput, avx512_w16_no_runs, Isa::Avx512, 16, false)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ThroughputPhases, scalar_w8, Isa::Scalar, 8)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ThroughputPhases, avx2_w8, Isa::Avx2, 8)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ThroughputPhases, avx512_w16, Isa::Avx512, 16)->Unit(benchmark::kMillisecond);
// The face path instead of bricks at full-resolution faces (the baseline of the bricks).
BENCHMARK_CAPTURE(BM_ThroughputPhases, avx512_w16_no_bricks, Isa::Avx512, 16, false)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ThroughputPhases, scalar_w1, Isa::Scalar, 1)->Unit(benchmark::kMillisecond);
// The general step instead of brick runs (their baseline).
BENCHMARK_CAPTURE(BM_ThroughputPhases, avx512_w16_no_runs, Isa::Avx512, 16, true, false)
    ->Unit(benchmark::kMillisecond);

void BM_ThroughputReference(benchmark::State& state) {
    const Scene& s = throughput_scene();
    ThreadLimit one(1);
    const Camera cam = Camera::orbit(s.fvb->geometry(), 30, 10, 1.0, false, 30, 0.5);
    RenderStats st;
    double ms = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(render_reference(*s.pool, s.tf, cam, throughput_settings(), &st));
        ms += st.wall_ms;
    }
    report(state, st, ms);
}
BENCHMARK(BM_ThroughputReference)->Unit(benchmark::kMillisecond)->Iterations(1);

// ---------------------------------------------------------------------------------------
// Throughput on real CT: the LIDC chest CT (512×512×128, 0.78×0.78×1 mm) at full resolution,
// 512² from the front, the CLI's default step (0.5 × the finest spacing), nearest-block access,
// no shading, one thread. Skipped, with a message, without the data folder.

/// The LIDC scan's full-resolution pool under one TF; null with `why` set when it is missing.
const Scene* ct_scene(const char* preset, std::string& why) {
    static std::map<std::string, std::unique_ptr<Scene>> scenes;
    const std::string source = bench::data_root() + "/lidc_chest_ct_dicom";
    if (!std::filesystem::exists(source)) {
        why = source +
              " not found: run from the repository root, or set FATHOM_DATA to the "
              "folder that holds the test volumes";
        return nullptr;
    }
    auto& s = scenes[preset];
    if (!s)
        s = std::make_unique<Scene>(bench::cached_scan("fathom-fast-bench-lidc.fvb", source),
                                    preset, 0);
    return s.get();
}

void BM_ThroughputCt(benchmark::State& state, const char* preset, Isa isa, int width) {
    std::string why;
    const Scene* s = ct_scene(preset, why);
    if (!s) {
        state.SkipWithError(why.c_str());
        return;
    }
    if (!isa_supported(isa)) {
        state.SkipWithError("this CPU lacks the ISA");
        return;
    }
    ThreadLimit one(1);
    FastRenderer fr(*s->pool);
    FastOptions o;
    o.isa = isa;
    o.packet_width = width;
    o.interp = InterblockMode::Nearest;
    RenderSettings r;
    r.width = r.height = 512;
    r.step = {0.5, true};
    const Camera cam = Camera::orbit(s->fvb->geometry(), 0, 0);
    RenderStats st;
    FastStats fs;
    double ms = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(fr.render(s->tf, cam, r, o, &st, &fs));
        ms += st.wall_ms;
    }
    report(state, st, ms);
    state.counters["lane_utilization"] = fs.lane_utilization;
    state.counters["blocks_visited"] = double(fs.blocks_visited);
}
#define FATHOM_CT_THROUGHPUT(tf)                                              \
    BENCHMARK_CAPTURE(BM_ThroughputCt, tf##_avx512_w32, #tf, Isa::Avx512, 32) \
        ->Unit(benchmark::kMillisecond);                                      \
    BENCHMARK_CAPTURE(BM_ThroughputCt, tf##_avx2_w32, #tf, Isa::Avx2, 32)     \
        ->Unit(benchmark::kMillisecond);                                      \
    BENCHMARK_CAPTURE(BM_ThroughputCt, tf##_sse42_w8, #tf, Isa::Sse42, 8)     \
        ->Unit(benchmark::kMillisecond);                                      \
    BENCHMARK_CAPTURE(BM_ThroughputCt, tf##_scalar_w1, #tf, Isa::Scalar, 1)   \
        ->Unit(benchmark::kMillisecond)
FATHOM_CT_THROUGHPUT(bodybag);
FATHOM_CT_THROUGHPUT(soft);
FATHOM_CT_THROUGHPUT(skin);
FATHOM_CT_THROUGHPUT(bone);

// ---------------------------------------------------------------------------------------
// Full-body frames.

const std::string& full_body_path() {
    static const std::string path = [] {
        if (const char* env = std::getenv("FATHOM_BENCH_FVB")) return std::string(env);
        return bench::cached_phantom("fathom-lod-bench.fvb", {512, 512, 848}, {0.98, 0.98, 2.4});
    }();
    return path;
}

const Scene& frame_scene(const char* preset) {
    static std::map<std::string, std::unique_ptr<Scene>> scenes;
    auto& s = scenes[preset];
    if (!s) s = std::make_unique<Scene>(full_body_path(), preset, 30.0);
    return *s;
}

RenderSettings frame_settings() {
    RenderSettings r;
    r.width = 1024;
    r.height = 1024;
    r.step = {0.5, true};
    return r;
}

/// The image the reference renderer makes of the same pool, for ΔE.
const Image& reference_image(const char* preset, InterblockMode mode) {
    static std::map<std::pair<std::string, int>, Image> images;
    Image& img = images[{preset, int(mode)}];
    if (img.rgba.empty()) {
        const Scene& s = frame_scene(preset);
        const Camera cam = Camera::orbit(s.fvb->geometry(), 0, 0);
        img = render_reference(*s.pool, s.tf, cam, frame_settings(), nullptr, nullptr, mode);
    }
    return img;
}

/// width 0: the ISA's default; threads 0: all cores.
void BM_FullBodyFrame(benchmark::State& state, const char* preset, InterblockMode mode,
                      bool per_block_step, SkipMethod skip = SkipMethod::Dda, int width = 0,
                      int threads = 0, bool bricks = true, bool tile_culling = true) {
    const Scene& s = frame_scene(preset);
    ThreadLimit limit(threads);
    FastRenderer fr(*s.pool);
    FastOptions o;
    o.interp = mode;
    o.per_block_step = per_block_step;
    o.skip = skip;
    o.packet_width = width;
    o.bricks = bricks;
    o.tile_culling = tile_culling;
    const Camera cam = Camera::orbit(s.fvb->geometry(), 0, 0);
    RenderStats st;
    FastStats fs;
    Image img = fr.render(s.tf, cam, frame_settings(), o);  // warm: tables built
    double ms = 0;
    for (auto _ : state) {
        fr.render_into(img, s.tf, cam, frame_settings(), o, &st, &fs);
        ms += st.wall_ms;
    }
    report(state, st, ms);
    state.counters["threads"] = st.threads;
    state.counters["width"] = fs.packet_width;
    state.counters["lane_utilization"] = fs.lane_utilization;
    state.counters["culled_share"] =
        double(fs.culled_pixels) / (double(frame_settings().width) * frame_settings().height);
    state.counters["brick_builds"] = double(fs.brick_builds);
    state.counters["interblock_share"] =
        double(fs.slow_samples) / double(std::max<uint64_t>(1, st.samples));
    if (std::getenv("FATHOM_BENCH_REFERENCE")) {
        const ImageDiff d = compare_images(
            img, reference_image(preset, per_block_step ? InterblockMode::Max : mode));
        state.counters["dE_rms_vs_ref"] = d.delta_e_rms;
        state.counters["dE6_vs_ref"] = d.delta_e6;
    }
}
BENCHMARK_CAPTURE(BM_FullBodyFrame, bone_max, "bone", InterblockMode::Max, true)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, bone_nearest, "bone", InterblockMode::Nearest, true)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, bone_max_embree, "bone", InterblockMode::Max, true,
                  SkipMethod::Embree)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, bone_max_w8, "bone", InterblockMode::Max, true, SkipMethod::Dda,
                  8)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, bone_max_w16, "bone", InterblockMode::Max, true,
                  SkipMethod::Dda, 16)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, bone_max_1thread, "bone", InterblockMode::Max, true,
                  SkipMethod::Dda, 0, 1)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, bone_max_fixed_step, "bone", InterblockMode::Max, false)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, skin_max, "skin", InterblockMode::Max, true)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, skin_nearest, "skin", InterblockMode::Nearest, true)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, skin_max_embree, "skin", InterblockMode::Max, true,
                  SkipMethod::Embree)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, bodybag_max, "bodybag", InterblockMode::Max, true)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, bodybag_nearest, "bodybag", InterblockMode::Nearest, true)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, bone_max_no_bricks, "bone", InterblockMode::Max, true,
                  SkipMethod::Dda, 0, 0, false)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, skin_max_no_bricks, "skin", InterblockMode::Max, true,
                  SkipMethod::Dda, 0, 0, false)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, bodybag_max_no_bricks, "bodybag", InterblockMode::Max, true,
                  SkipMethod::Dda, 0, 0, false)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, bone_max_no_culling, "bone", InterblockMode::Max, true,
                  SkipMethod::Dda, 0, 0, true, false)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, skin_max_no_culling, "skin", InterblockMode::Max, true,
                  SkipMethod::Dda, 0, 0, true, false)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);
BENCHMARK_CAPTURE(BM_FullBodyFrame, bodybag_max_embree, "bodybag", InterblockMode::Max, true,
                  SkipMethod::Embree)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);

/// The reference renderer on the same pool and settings (fixed step, max interpolation).
void BM_FullBodyFrameReference(benchmark::State& state, const char* preset) {
    const Scene& s = frame_scene(preset);
    const Camera cam = Camera::orbit(s.fvb->geometry(), 0, 0);
    RenderStats st;
    double ms = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(render_reference(*s.pool, s.tf, cam, frame_settings(), &st,
                                                  nullptr, InterblockMode::Max));
        ms += st.wall_ms;
    }
    report(state, st, ms);
    state.counters["threads"] = active_threads();
}
BENCHMARK_CAPTURE(BM_FullBodyFrameReference, bone, "bone")
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
