#pragma once
// A progress bar on stderr, shown only when stderr is a terminal (quiet in batch mode).
#include <chrono>
#include <string>

namespace fathom::cli {

class Progress {
  public:
    explicit Progress(std::string label);
    ~Progress();
    /// Reports `done` of `total`; redraws at most ~10 times a second.
    void update(double done, double total);
    bool enabled() const { return m_enabled; }

  private:
    std::string m_label;
    bool m_enabled;
    bool m_drawn = false;
    std::chrono::steady_clock::time_point m_start, m_last;
};

}  // namespace fathom::cli
