#pragma once
/// The only door to threads in fathom (STYLE.md item 3). Wraps oneTBB.
#include <cstddef>
#include <functional>
#include <memory>

namespace fathom {

/// Number of hardware threads this process may use.
int hardware_threads();
/// Number of workers parallel loops may use now: hardware_threads(), or less under a ThreadLimit.
int active_threads();

/// While alive, limits every parallel loop to `threads` workers (0 = all cores).
class ThreadLimit {
  public:
    explicit ThreadLimit(int threads);
    ~ThreadLimit();
    ThreadLimit(const ThreadLimit&) = delete;
    ThreadLimit& operator=(const ThreadLimit&) = delete;
    int threads() const { return m_threads; }

  private:
    struct Impl;
    std::unique_ptr<Impl> m_impl;
    int m_threads;
};

/// Calls body(begin, end) on disjoint sub-ranges covering [begin, end), at most `grain`
/// items per call. Results must not depend on how the range is split.
void parallel_for(size_t begin, size_t end, size_t grain,
                  const std::function<void(size_t, size_t)>& body);

/// Runs a() and b(), at once when a worker is free (each may run parallel loops), and returns
/// when both have. An exception from either is rethrown here once neither is running (the
/// other may then not have run at all).
void parallel_invoke(const std::function<void()>& a, const std::function<void()>& b);

/// Calls body(x0, x1, y0, y1) over tiles of a width × height image.
void parallel_for_2d(int width, int height, int tile,
                     const std::function<void(int, int, int, int)>& body);

}  // namespace fathom
