#include "slice_positions_local.h"

#include <fathom/core/error.h>

#include <algorithm>
#include <cmath>

namespace fathom::detail {

namespace {

double dot(const double a[3], const double b[3]) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/// " (the folder also holds N files that are not readable slices of this series: a, b, ...)",
/// or "" when there are none.
std::string unread_note(const std::vector<std::string>& unread) {
    if (unread.empty()) return "";
    std::string list;
    const size_t shown = std::min<size_t>(unread.size(), 5);
    for (size_t i = 0; i < shown; ++i) list += (i ? ", " : "") + unread[i];
    if (shown < unread.size()) list += ", ...";
    const bool one = unread.size() == 1;
    return " (the folder also holds " + std::to_string(unread.size()) +
           (one ? " file that is not a readable slice" : " files that are not readable slices") +
           " of this series: " + list + ")";
}

}  // namespace

void check_slice_positions(const std::string& source, const std::vector<SlicePosition>& slices,
                           const std::vector<std::string>& unread) {
    if (slices.empty()) return;
    const double* orientation = slices.front().orientation;
    for (const SlicePosition& slice : slices)
        for (int i = 0; i < 6; ++i)
            FATHOM_THROW_IF(std::abs(slice.orientation[i] - orientation[i]) > 1e-3, CorruptData,
                            "%s: slice %s is oriented otherwise than slice %s "
                            "(ImageOrientationPatient); a volume needs one orientation: read the "
                            "slices of one orientation only",
                            source.c_str(), slice.name.c_str(), slices.front().name.c_str());
    if (slices.size() < 2) return;
    const double* row = orientation;
    const double* col = orientation + 3;
    double normal[3] = {row[1] * col[2] - row[2] * col[1], row[2] * col[0] - row[0] * col[2],
                        row[0] * col[1] - row[1] * col[0]};
    const double len = std::sqrt(dot(normal, normal));
    FATHOM_THROW_IF(!(len > 0.5), CorruptData,
                    "%s: ImageOrientationPatient of slice %s does not give two orthogonal unit "
                    "directions",
                    source.c_str(), slices.front().name.c_str());
    for (double& c : normal) c /= len;
    const size_t n = slices.size();
    const double span = dot(slices.back().position, normal) - dot(slices.front().position, normal);
    const double mean = span / double(n - 1);
    FATHOM_THROW_IF(!(std::abs(mean) > 1e-6), CorruptData,
                    "%s: all %zu slices of the series lie at one position (%s and %s among them); "
                    "a stack of slices through a volume is needed%s",
                    source.c_str(), n, slices.front().name.c_str(), slices.back().name.c_str(),
                    unread_note(unread).c_str());
    const double spacing = std::abs(mean);
    const double tolerance = std::max(0.1 * spacing, std::min(0.1, 0.5 * spacing));
    for (size_t i = 0; i + 1 < n; ++i) {
        const SlicePosition &a = slices[i], &b = slices[i + 1];
        const double step[3] = {b.position[0] - a.position[0], b.position[1] - a.position[1],
                                b.position[2] - a.position[2]};
        const double along = dot(step, normal);
        if (std::abs(along - mean) > tolerance) {
            FATHOM_THROW(CorruptData,
                         "%s: slices %s and %s are %.4g mm apart where the series' slices are %.4g "
                         "mm apart on average: a slice is missing, repeated or unevenly spaced%s; "
                         "fathom reads evenly spaced series only: restore the missing slice or "
                         "remove the extra one",
                         source.c_str(), a.name.c_str(), b.name.c_str(), std::abs(along), spacing,
                         unread_note(unread).c_str());
        }
        // The offset from the first slice across the normal: a tilt of a few degrees shifts
        // each slice by little, but the stack by its height times the tilt's tangent.
        const SlicePosition& first = slices.front();
        const double from[3] = {b.position[0] - first.position[0],
                                b.position[1] - first.position[1],
                                b.position[2] - first.position[2]};
        const double height = dot(from, normal);
        double shift2 = 0;
        for (int c = 0; c < 3; ++c) {
            const double d = from[c] - height * normal[c];
            shift2 += d * d;
        }
        const double shift = std::sqrt(shift2);
        FATHOM_THROW_IF(shift > tolerance, CorruptData,
                        "%s: slice %s lies %.3g mm sideways of where slice %s puts it (a tilted "
                        "gantry or a sheared series, %.2f degrees); fathom does not resample "
                        "sheared slices: correct the tilt first (dcm2niix does, for example)",
                        source.c_str(), b.name.c_str(), shift, first.name.c_str(),
                        std::atan2(shift, std::abs(height)) * 180.0 / 3.14159265358979323846);
    }
}

}  // namespace fathom::detail
