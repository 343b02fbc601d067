// Lossy packing: PSNR (over the scan's value range) and maximum error at target ratios, with
// decode speed, on the LIDC chest CT (or the phantom when the data folder is absent).
#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/parallel.h>
#include <fathom/core/phantom.h>
#include <fathom/core/volume_io.h>

#include <benchmark/benchmark.h>

#include "cached_phantom.h"

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>

namespace {

const fathom::Volume& volume() {
    static const fathom::Volume v = [] {
        const std::string dir = fathom::bench::data_root() + "/lidc_chest_ct_dicom";
        if (std::filesystem::exists(dir)) return fathom::read_volume(dir);
        fathom::PhantomSpec spec;
        spec.dims = {256, 256, 256};
        spec.spacing = {1.8, 1.8, 7};
        return fathom::make_body_phantom(spec);
    }();
    return v;
}

void BM_Lossy(benchmark::State& state) {
    const fathom::Volume& v = volume();
    const double ratio = double(state.range(0));
    const std::string path = (std::filesystem::temp_directory_path() / "fathom-lossy-bench.fvb").string();
    fathom::PackOptions o;
    o.lossy = true;
    o.ratio = ratio;
    fathom::PackStats ps;
    double psnr = 0, max_err = 0, decode_s = 0;
    for (auto _ : state) {
        try {
            ps = fathom::pack_volume(v, path, o);
        } catch (const fathom::Error& e) {
            state.SkipWithError(e.what());
            return;
        }
        const fathom::FvbReader r(path);
        fathom::ThreadLimit one(1);
        const auto t0 = std::chrono::steady_clock::now();
        const fathom::Volume back = r.decode_volume(16);
        decode_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const auto [lo, hi] = v.physical_range();
        double ss = 0;
        max_err = 0;
        for (size_t i = 0; i < v.voxel_count(); ++i) {
            const double d = back.rescale.to_physical(back.stored(i)) - v.rescale.to_physical(v.stored(i));
            ss += d * d;
            max_err = std::max(max_err, std::abs(d));
        }
        const double mse = ss / double(v.voxel_count());
        psnr = mse > 0 ? 10 * std::log10((hi - lo) * (hi - lo) / mse) : 999;
    }
    std::filesystem::remove(path);
    state.counters["ratio"] = double(ps.raw_bytes) / double(ps.packed_bytes);
    state.counters["psnr_db"] = psnr;
    state.counters["max_error"] = max_err;
    state.counters["decode_MBps_1thread"] = double(ps.raw_bytes) / 1e6 / decode_s;
}
BENCHMARK(BM_Lossy)->Arg(5)->Arg(10)->Arg(30)->Arg(60)->Iterations(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
