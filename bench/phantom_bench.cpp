// Body phantom generation speed (voxels/s) at 1 and 2 threads; 1 thread is the baseline.
// Each volume spreads its few slices over the whole body (coarse z spacing), so the per-slice
// mix of air, trunk, limbs and head matches a full scan and voxels/s predicts its time:
// a 512 × 512 × 3396 body takes 890 M voxels / (BM_BodyPhantom512 items_per_second).
#include <fathom/core/parallel.h>
#include <fathom/core/phantom.h>

#include <benchmark/benchmark.h>

#include <cstdint>

namespace {

void run(benchmark::State& state, const fathom::PhantomSpec& spec) {
    fathom::ThreadLimit limit(int(state.range(0)));
    int64_t checksum = 0;
    for (auto _ : state) {
        fathom::generate_body_phantom(
            spec, [&](int, int, const int16_t* voxels) { checksum += voxels[0]; });
    }
    benchmark::DoNotOptimize(checksum);
    state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(spec.dims.x) *
                            int64_t(spec.dims.y) * int64_t(spec.dims.z));
}

/// One 256 × 256 × 64 slab group with slices 30 mm apart (the default phantom's in-plane size).
void BM_BodyPhantom256(benchmark::State& state) {
    fathom::PhantomSpec spec;
    spec.dims = {256, 256, 64};
    spec.spacing = {1.95, 1.95, 30.0};
    run(state, spec);
}

/// 512 × 512 × 32 with slices 62 mm apart: the in-plane size of the full-body target.
void BM_BodyPhantom512(benchmark::State& state) {
    fathom::PhantomSpec spec;
    spec.dims = {512, 512, 32};
    spec.spacing = {0.98, 0.98, 62.0};
    run(state, spec);
}

BENCHMARK(BM_BodyPhantom256)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BodyPhantom512)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
