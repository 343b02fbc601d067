#include "progress.h"

#include <cstdio>
#include <unistd.h>

namespace fathom::cli {

Progress::Progress(std::string label)
    : m_label(std::move(label)), m_enabled(::isatty(2) == 1),
      m_start(std::chrono::steady_clock::now()), m_last(m_start) {}

Progress::~Progress() {
    if (m_enabled && m_drawn) std::fputc('\n', stderr);
}

void Progress::update(double done, double total) {
    if (!m_enabled || total <= 0) return;
    const auto now = std::chrono::steady_clock::now();
    if (done < total && m_drawn && now - m_last < std::chrono::milliseconds(100)) return;
    m_last = now;
    m_drawn = true;
    const double f = std::min(1.0, done / total);
    const int width = 30, filled = int(f * width);
    const double secs = std::chrono::duration<double>(now - m_start).count();
    std::fprintf(stderr, "\r%s [%.*s%*s] %5.1f%%  %.1fs", m_label.c_str(), filled,
                 "##############################", width - filled, "", 100 * f, secs);
    std::fflush(stderr);
}

}  // namespace fathom::cli
