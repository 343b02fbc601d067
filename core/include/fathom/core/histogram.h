#pragma once
/// Value histograms of a volume, in physical units.
#include <fathom/core/volume.h>

#include <cstdint>
#include <vector>

namespace fathom {

/// A histogram over [lo, hi] in physical units with equal-width bins.
struct Histogram {
    double lo = 0, hi = 0;
    std::vector<uint64_t> counts;
    uint64_t total = 0;
    double mean = 0;

    double bin_width() const { return counts.empty() ? 0 : (hi - lo) / double(counts.size()); }
    /// The physical value below which a fraction q of the voxels lie (bin resolution).
    double quantile(double q) const;
};

/// Histogram of a volume's physical values over its own range.
Histogram compute_histogram(const Volume& volume, int bins = 256);

}  // namespace fathom
