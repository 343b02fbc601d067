// The reference renderer's throughput (samples/s) on the body phantom, at 1 and 2 threads.
// It is the oracle, not the fast path; its figures are the baseline later renderers divide by.
#include <fathom/core/parallel.h>
#include <fathom/core/phantom.h>
#include <fathom/render/reference_renderer.h>

#include <benchmark/benchmark.h>

namespace {

const fathom::Volume& body() {
    static const fathom::Volume v = [] {
        fathom::PhantomSpec spec;
        spec.dims = {128, 128, 320};
        spec.spacing = {3.6, 3.6, 6.0};
        return fathom::make_body_phantom(spec);
    }();
    return v;
}

void BM_ReferenceRender(benchmark::State& state, const char* preset, bool shade) {
    const fathom::Volume& v = body();
    const fathom::TransferFunction tf = fathom::TransferFunction::preset(preset);
    fathom::RenderSettings s;
    s.width = s.height = 256;
    s.shade = shade;
    const fathom::Camera cam = fathom::Camera::orbit(v.geometry(), 0, 0);
    fathom::ThreadLimit limit(int(state.range(0)));
    uint64_t samples = 0;
    for (auto _ : state) {
        fathom::RenderStats st;
        benchmark::DoNotOptimize(fathom::render_reference(v, tf, cam, s, &st));
        samples += st.samples;
    }
    state.SetItemsProcessed(int64_t(samples));
    state.counters["samples_per_frame"] = double(samples) / double(state.iterations());
}

BENCHMARK_CAPTURE(BM_ReferenceRender, bone, "bone", false)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_ReferenceRender, skin, "skin", false)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_ReferenceRender, skin_shaded, "skin", true)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
