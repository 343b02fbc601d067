#pragma once
// The geometry of a series of 2-D slices (DICOM): whether their positions make one evenly
// spaced, unsheared volume. Plain C++ (no ITK), so that tests can feed it positions directly.
#include <string>
#include <vector>

namespace fathom::detail {

/// One slice: its file name (for messages), ImagePositionPatient (mm) and
/// ImageOrientationPatient (the row and column direction cosines).
struct SlicePosition {
    std::string name;
    double position[3] = {0, 0, 0};
    double orientation[6] = {1, 0, 0, 0, 1, 0};
};

/// Throws CorruptData naming `source` and the slices concerned unless the slices share one
/// orientation and, in the order given (sorted along the slice normal), lie evenly spaced
/// along its normal, each straight beyond the first (no in-plane shift, as a tilted gantry
/// gives). The reader places the
/// slices at the mean spacing, so a missing, duplicated or unevenly spaced slice would
/// misplace the ones after it. Spacings may differ by the rounding of positions written with
/// one decimal: 10 % of the mean spacing, or up to 0.1 mm (at most half the spacing).
/// `unread` lists files of the folder that are not in the series, for the message.
void check_slice_positions(const std::string& source, const std::vector<SlicePosition>& slices,
                           const std::vector<std::string>& unread);

}  // namespace fathom::detail
