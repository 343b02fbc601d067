// The geometry check of a DICOM series' slice positions, on positions made here.
#include "../../core/src/slice_positions_local.h"

#include <fathom/core/error.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace fathom {
namespace {

using detail::SlicePosition;

constexpr double kAxial[6] = {1, 0, 0, 0, 1, 0};      // normal +z
constexpr double kSagittal[6] = {0, 1, 0, 0, 0, -1};  // normal −x (row × column)

/// n slices of orientation `iop` from `start`, `step` mm apart along `dir`, each position
/// rounded to `decimals` places as a scanner may write them (−1: not rounded).
std::vector<SlicePosition> stack(const double iop[6], int n, const double start[3],
                                 const double dir[3], double step, int decimals = -1) {
    std::vector<SlicePosition> s(static_cast<size_t>(n));
    const double scale = decimals < 0 ? 0 : std::pow(10.0, decimals);
    for (int i = 0; i < n; ++i) {
        std::string name = "s";
        name += std::to_string(i);
        s[size_t(i)].name = name + ".dcm";
        std::copy_n(iop, 6, s[size_t(i)].orientation);
        for (int c = 0; c < 3; ++c) {
            const double p = start[c] + dir[c] * step * i;
            s[size_t(i)].position[c] = decimals < 0 ? p : std::round(p * scale) / scale;
        }
    }
    return s;
}

/// The message of the CorruptData error check_slice_positions throws, or "" for none.
std::string refusal(const std::vector<SlicePosition>& s, const std::vector<std::string>& unread = {}) {
    try {
        detail::check_slice_positions("series", s, unread);
    } catch (const Error& e) {
        EXPECT_EQ(int(e.code()), int(ErrorCode::CorruptData)) << e.what();
        return e.what();
    }
    return "";
}

const double kOrigin[3] = {-201.0, -59.0, -606.8};
const double kUp[3] = {0, 0, 1}, kLeft[3] = {-1, 0, 0};

TEST(SlicePositions, EvenStacksPass) {
    EXPECT_EQ(refusal(stack(kAxial, 128, kOrigin, kUp, 1.0)), "");
    EXPECT_EQ(refusal(stack(kAxial, 60, kOrigin, kUp, -2.5)), "");  // sorted downward
    EXPECT_EQ(refusal(stack(kSagittal, 96, kOrigin, kLeft, 2.0)), "");
    // Positions written with one decimal: 0.625 mm slices come out 0.6 and 0.7 mm apart.
    EXPECT_EQ(refusal(stack(kAxial, 200, kOrigin, kUp, 0.625, 1)), "");
    // Fine micro-CT spacing written in full.
    EXPECT_EQ(refusal(stack(kAxial, 300, kOrigin, kUp, 0.05, 4)), "");
    // One or two slices have no spacing to check.
    EXPECT_EQ(refusal(stack(kAxial, 1, kOrigin, kUp, 1.0)), "");
    EXPECT_EQ(refusal(stack(kAxial, 2, kOrigin, kUp, 3.0)), "");
}

TEST(SlicePositions, AMissingSliceIsNamedByItsNeighbours) {
    for (const double step : {0.05, 0.625, 1.0, 5.0}) {
        auto s = stack(kAxial, 40, kOrigin, kUp, step, 4);
        s.erase(s.begin() + 17);
        const std::string why = refusal(s, {"broken.dcm"});
        EXPECT_NE(why.find("s16.dcm and s18.dcm"), std::string::npos) << step << ": " << why;
        EXPECT_NE(why.find("missing"), std::string::npos) << why;
        EXPECT_NE(why.find("broken.dcm"), std::string::npos) << why;  // the unread file
    }
}

TEST(SlicePositions, RepeatedAndUnevenSlicesAreRefused) {
    auto repeated = stack(kAxial, 30, kOrigin, kUp, 1.0);
    repeated.insert(repeated.begin() + 10, repeated[10]);
    repeated[10].name = "copy.dcm";
    EXPECT_NE(refusal(repeated).find("copy.dcm and s10.dcm are 0 mm apart"),
              std::string::npos)
        << refusal(repeated);
    // 5 mm slices, then 2.5 mm ones in the same series.
    auto uneven = stack(kAxial, 20, kOrigin, kUp, 5.0);
    const double from[3] = {kOrigin[0], kOrigin[1], kOrigin[2] + 100};
    for (SlicePosition p : stack(kAxial, 20, from, kUp, 2.5)) {
        p.name = "fine_" + p.name;
        uneven.push_back(p);
    }
    EXPECT_NE(refusal(uneven), "");
    // All at one position: no stack at all.
    EXPECT_NE(refusal(stack(kAxial, 5, kOrigin, kUp, 0.0)).find("one position"), std::string::npos);
}

TEST(SlicePositions, ATiltedGantryIsRefused) {
    // 3 degrees of tilt: each slice moves 0.05 mm sideways, the stack of 100 by 5 mm.
    const double t = std::tan(3.0 * 3.14159265358979323846 / 180.0);
    const double tilted[3] = {0, t / std::sqrt(1 + t * t), 1 / std::sqrt(1 + t * t)};
    const std::string why = refusal(stack(kAxial, 100, kOrigin, tilted, 1.0));
    EXPECT_NE(why.find("tilted"), std::string::npos) << why;
    // Sideways rounding noise of one decimal is not a tilt.
    auto noisy = stack(kAxial, 100, kOrigin, kUp, 1.0);
    for (size_t i = 0; i < noisy.size(); i += 2) noisy[i].position[0] += 0.05;
    EXPECT_EQ(refusal(noisy), "");
}

TEST(SlicePositions, MixedOrientationsAreRefused) {
    auto s = stack(kAxial, 10, kOrigin, kUp, 1.0);
    std::copy_n(kSagittal, 6, s[6].orientation);
    const std::string why = refusal(s);
    EXPECT_NE(why.find("slice s6.dcm is oriented otherwise than slice s0.dcm"), std::string::npos)
        << why;
    // Cosines written to a few decimals are one orientation.
    auto rounded = stack(kAxial, 10, kOrigin, kUp, 1.0);
    rounded[3].orientation[0] = 0.99999;
    rounded[3].orientation[1] = 0.00001;
    EXPECT_EQ(refusal(rounded), "");
}

TEST(SlicePositions, ABrokenOrientationIsRefused) {
    const double parallel[6] = {1, 0, 0, 1, 0, 0};
    EXPECT_NE(refusal(stack(parallel, 4, kOrigin, kUp, 1.0)).find("ImageOrientationPatient"),
              std::string::npos);
}

}  // namespace
}  // namespace fathom
