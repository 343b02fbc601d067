#include <fathom/core/parallel.h>

#include <tbb/blocked_range.h>
#include <tbb/blocked_range2d.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/partitioner.h>

#include <algorithm>
#include <optional>

namespace fathom {

int hardware_threads() { return std::max(1, int(tbb::info::default_concurrency())); }

int active_threads() {
    const size_t allowed = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
    return std::max(1, std::min(hardware_threads(), int(allowed)));
}

struct ThreadLimit::Impl {
    std::optional<tbb::global_control> control;
};

ThreadLimit::ThreadLimit(int threads)
    : m_impl(std::make_unique<Impl>()), m_threads(threads > 0 ? threads : hardware_threads()) {
    m_impl->control.emplace(tbb::global_control::max_allowed_parallelism, size_t(m_threads));
}

ThreadLimit::~ThreadLimit() = default;

void parallel_for(size_t begin, size_t end, size_t grain,
                  const std::function<void(size_t, size_t)>& body) {
    if (end <= begin) return;
    tbb::parallel_for(tbb::blocked_range<size_t>(begin, end, std::max<size_t>(1, grain)),
                      [&](const tbb::blocked_range<size_t>& r) { body(r.begin(), r.end()); },
                      tbb::simple_partitioner());
}

void parallel_invoke(const std::function<void()>& a, const std::function<void()>& b) {
    tbb::parallel_invoke(a, b);
}

void parallel_for_2d(int width, int height, int tile,
                     const std::function<void(int, int, int, int)>& body) {
    if (width <= 0 || height <= 0) return;
    tile = std::max(1, tile);
    const int tx = (width + tile - 1) / tile, ty = (height + tile - 1) / tile;
    // Tiles are fixed squares so the work split never depends on the thread count.
    tbb::parallel_for(tbb::blocked_range<int>(0, tx * ty, 1), [&](const tbb::blocked_range<int>& r) {
        for (int t = r.begin(); t != r.end(); ++t) {
            const int x0 = (t % tx) * tile, y0 = (t / tx) * tile;
            body(x0, std::min(width, x0 + tile), y0, std::min(height, y0 + tile));
        }
    }, tbb::simple_partitioner());
}

}  // namespace fathom
