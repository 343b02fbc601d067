#include <fathom/core/histogram.h>
#include <fathom/core/parallel.h>

#include <algorithm>

namespace fathom {

double Histogram::quantile(double q) const {
    if (total == 0 || counts.empty()) return lo;
    const double target = std::clamp(q, 0.0, 1.0) * double(total);
    double acc = 0;
    for (size_t b = 0; b < counts.size(); ++b) {
        const double next = acc + double(counts[b]);
        if (next >= target && counts[b] > 0)
            return lo + bin_width() * (double(b) + (target - acc) / double(counts[b]));
        acc = next;
    }
    return hi;
}

Histogram compute_histogram(const Volume& volume, int bins) {
    Histogram h;
    auto [lo, hi] = volume.physical_range();
    h.lo = lo;
    h.hi = hi > lo ? hi : lo + 1;
    h.counts.assign(size_t(std::max(1, bins)), 0);
    const size_t n = volume.voxel_count();
    const double scale = double(h.counts.size()) / (h.hi - h.lo);
    const size_t chunk = 1 << 20;
    const size_t chunks = (n + chunk - 1) / chunk;
    std::vector<std::vector<uint64_t>> partial(chunks, std::vector<uint64_t>(h.counts.size(), 0));
    std::vector<double> sums(chunks, 0.0);
    visit_voxels(volume, [&](const auto* p) {
        parallel_for(0, chunks, 1, [&](size_t c0, size_t c1) {
            for (size_t c = c0; c < c1; ++c) {
                auto& counts = partial[c];
                double sum = 0;
                const size_t e = std::min(n, (c + 1) * chunk);
                for (size_t i = c * chunk; i < e; ++i) {
                    const double v = volume.rescale.to_physical(double(p[i]));
                    sum += v;
                    const auto b = size_t(std::clamp((v - h.lo) * scale, 0.0,
                                                     double(counts.size() - 1)));
                    ++counts[b];
                }
                sums[c] = sum;
            }
        });
    });
    double sum = 0;
    for (size_t c = 0; c < chunks; ++c) {
        for (size_t b = 0; b < h.counts.size(); ++b) h.counts[b] += partial[c][b];
        sum += sums[c];
    }
    h.total = n;
    h.mean = n ? sum / double(n) : 0;
    return h;
}

}  // namespace fathom
