// Every real scan in ../shared/data opens with the dimensions, spacing and value range its
// README gives. Each test skips with a message when the folder is absent.
#include "core/dicom_recompress.h"
#include "test_util.h"

#include <fathom/core/error.h>
#include <fathom/core/volume_io.h>

#include <cstring>
#include <filesystem>
#include <sstream>

#include <gtest/gtest.h>

namespace fathom {

namespace {
struct Expected {
    const char* path;
    Vec3i dims;
    Vec3d spacing;
    double lo, hi;          ///< physical range from the README
    double range_tol;       ///< README rounding of the range
    double spacing_tol;
};

[[maybe_unused]] void PrintTo(const Expected& e, std::ostream* os) { *os << e.path; }

void check(const Expected& e, const Volume& v) {
    EXPECT_EQ(v.dims(), e.dims) << e.path;
    for (int a = 0; a < 3; ++a)
        EXPECT_NEAR(v.geometry().spacing[a], e.spacing[a], e.spacing_tol) << e.path << " axis " << a;
    const auto [lo, hi] = v.physical_range();
    EXPECT_NEAR(lo, e.lo, e.range_tol) << e.path;
    EXPECT_NEAR(hi, e.hi, e.range_tol) << e.path;
}
}  // namespace

class Dataset : public testing::TestWithParam<Expected> {};

TEST_P(Dataset, MatchesReadme) {
    const Expected& e = GetParam();
    FATHOM_REQUIRE_DATA(path, e.path);
    check(e, read_volume(path));
}

INSTANTIATE_TEST_SUITE_P(
    SharedData, Dataset,
    testing::Values(
        Expected{"totalseg_ct_torso_nifti/example_ct.nii.gz", {122, 101, 112}, {3, 3, 3}, -1207, 3382, 0.5, 1e-4},
        Expected{"prism_avm_cta_nifti/AVM.nii.gz", {337, 319, 154}, {0.5469, 0.5469, 1.0}, 0, 563.2, 0.1, 1e-3},
        Expected{"imageio_stent_cta_npz/stent.nrrd", {128, 128, 256}, {1, 1, 1}, 0, 2000, 0.5, 1e-6},
        Expected{"seg3d_tooth_nrrd/tooth.nhdr", {103, 94, 161}, {1, 1, 1}, 0, 1300, 0.5, 1e-6},
        Expected{"opensci_engine_nifti/engine.nii.gz", {256, 256, 128}, {1, 1, 1}, 0, 255, 0.5, 1e-6},
        Expected{"vtk_headsq_quarter_nrrd/quarter.nhdr", {64, 64, 93}, {3.2, 3.2, 1.5}, 0, 3926, 0.5, 1e-6},
        Expected{"mricron_colin27_t1_nifti/ch2.nii.gz", {181, 217, 181}, {1, 1, 1}, 0, 254, 0.5, 1e-4},
        Expected{"mricron_colin27_t1_nifti/ch2better.nii.gz", {301, 370, 316}, {0.5, 0.5, 0.5}, 0, 130, 0.5, 1e-4},
        Expected{"xa30i_mr_t1w_sag_dicom_gz", {128, 128, 96}, {2, 2, 2}, 0, 2712, 0.5, 1e-3},
        Expected{"lidc_chest_ct_dicom", {512, 512, 128}, {0.78125, 0.78125, 1.0}, -1000, 1766, 0.5, 1e-6}),
    [](const testing::TestParamInfo<Expected>& info) {
        std::string n = info.param.path;
        n = n.substr(0, n.find('/'));
        if (std::string(info.param.path).find("ch2better") != std::string::npos) n += "_better";
        return n;
    });

TEST(DatasetDetails, LidcIsHounsfieldSortedByPosition) {
    FATHOM_REQUIRE_DATA(path, "lidc_chest_ct_dicom");
    const Volume v = read_volume(path);
    EXPECT_EQ(v.modality, "CT");
    EXPECT_EQ(v.units, "HU");
    // Stored unsigned 12-bit values with RescaleIntercept −1000 stay integers beside the rescale.
    EXPECT_TRUE(v.type() == VoxelType::UInt16 || v.type() == VoxelType::Int16);
    EXPECT_DOUBLE_EQ(v.rescale.slope, 1.0);
    EXPECT_DOUBLE_EQ(v.rescale.intercept, -1000.0);
    const auto [slo, shi] = v.stored_range();
    EXPECT_EQ(slo, 0);
    EXPECT_EQ(shi, 2766);
    // Slices run along +z from IPP z = −606.8 to −479.8 mm (README), whatever the file names.
    const Vec3d first = v.geometry().index_to_patient({0, 0, 0});
    const Vec3d last = v.geometry().index_to_patient({0, 0, 127});
    EXPECT_NEAR(std::min(first.z, last.z), -606.8, 0.05);
    EXPECT_NEAR(std::max(first.z, last.z), -479.8, 0.05);
    EXPECT_NEAR(std::abs(last.z - first.z), 127.0, 0.05);
}

TEST(DatasetDetails, SagittalMrDirectionCosines) {
    FATHOM_REQUIRE_DATA(path, "xa30i_mr_t1w_sag_dicom_gz");
    const Volume v = read_volume(path);
    EXPECT_EQ(v.modality, "MR");
    // ImageOrientationPatient 0,1,0 / 0,0,−1: rows run posterior, columns inferior.
    const Vec3d i = v.geometry().direction.column(0), j = v.geometry().direction.column(1),
                k = v.geometry().direction.column(2);
    EXPECT_NEAR(i.y, 1.0, 1e-3);
    EXPECT_NEAR(j.z, -1.0, 1e-3);
    EXPECT_NEAR(std::abs(k.x), 1.0, 1e-3);
}

TEST(DatasetDetails, NiftiSlopeKeepsStoredIntegers) {
    FATHOM_REQUIRE_DATA(path, "prism_avm_cta_nifti/AVM.nii.gz");
    const Volume v = read_volume(path);
    EXPECT_EQ(v.type(), VoxelType::UInt8);
    EXPECT_NEAR(v.rescale.slope, 2.2086, 1e-4);
    const auto [slo, shi] = v.stored_range();
    EXPECT_EQ(slo, 0);
    EXPECT_EQ(shi, 255);
}

TEST(DatasetDetails, Int32CtIsNarrowedToInt16) {
    FATHOM_REQUIRE_DATA(path, "totalseg_ct_torso_nifti/example_ct.nii.gz");
    EXPECT_EQ(read_volume(path).type(), VoxelType::Int16);
}

TEST(DatasetDetails, BigEndianToothIsByteSwapped) {
    FATHOM_REQUIRE_DATA(path, "seg3d_tooth_nrrd/tooth.nhdr");
    const Volume v = read_volume(path);
    EXPECT_EQ(v.type(), VoxelType::UInt16);
    // Background ≈ 360–400 (README): the median must be there, not a byte-swapped value.
    std::vector<uint16_t> vals(v.data<uint16_t>(), v.data<uint16_t>() + v.voxel_count());
    std::nth_element(vals.begin(), vals.begin() + long(vals.size() / 2), vals.end());
    EXPECT_GT(vals[vals.size() / 2], 300);
    EXPECT_LT(vals[vals.size() / 2], 450);
}

}  // namespace fathom

namespace fathom {

TEST(DatasetDetails, FolderWithTwoSeriesIsRefusedWithTheirUidsAndSeriesPicksOne) {
    FATHOM_REQUIRE_DATA(ct, "lidc_chest_ct_dicom");
    FATHOM_REQUIRE_DATA(mr, "xa30i_mr_t1w_sag_dicom_gz");
    const std::string dir = test::scratch_dir("two-series");
    // Whole series: a few slices picked from each would be unevenly spaced, and refused.
    size_t ct_slices = 0, mr_slices = 0;
    for (const auto& e : std::filesystem::directory_iterator(ct))
        if (e.path().extension() == ".dcm") {
            std::filesystem::copy_file(e.path(), dir + "/ct-" + e.path().filename().string());
            ++ct_slices;
        }
    for (const auto& e : std::filesystem::directory_iterator(mr))
        if (e.path().string().find(".dcm.gz") != std::string::npos) {
            std::filesystem::copy_file(e.path(), dir + "/mr-" + e.path().filename().string());
            ++mr_slices;
        }
    std::string message;
    try {
        read_volume(dir);
        ADD_FAILURE() << "two series were read as one";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ErrorCode::InvalidArgument);
        message = e.what();
    }
    // The message lists both SeriesInstanceUIDs, one per line after the first.
    std::vector<std::string> uids;
    std::istringstream lines(message);
    std::string line;
    std::getline(lines, line);
    EXPECT_NE(line.find("--series"), std::string::npos) << message;
    while (std::getline(lines, line)) uids.push_back(line.substr(line.find_first_not_of(' ')));
    ASSERT_EQ(uids.size(), 2u) << message;
    size_t slices = 0;
    for (const std::string& uid : uids) {
        ReadOptions o;
        o.series_uid = uid;
        const Volume v = read_volume(dir, o);
        slices += size_t(v.dims().z);
        EXPECT_TRUE(v.modality == "CT" || v.modality == "MR");
    }
    EXPECT_EQ(slices, ct_slices + mr_slices);  // each series on its own
    ReadOptions bad;
    bad.series_uid = "1.2.3.4.5";
    EXPECT_THROW(read_volume(dir, bad), Error);
}

}  // namespace fathom

namespace fathom {

// A series of one slice has no neighbour to give a spacing along its normal: the slice's
// SliceThickness does, and ITK's 1 mm stands only where that is absent or not a thickness.
TEST(DatasetDetails, SingleSliceTakesItsSliceThickness) {
    FATHOM_REQUIRE_DATA(ct, "lidc_chest_ct_dicom");
    const std::string slice = ct + "/000002.dcm";
    const struct {
        const char* name;
        const char* thickness;
        double expected_z;
    } cases[] = {{"thick", "2.5", 2.5}, {"none", "", 1.0},       {"text", "thick", 1.0},
                 {"zero", "0", 1.0},    {"negative", "-3", 1.0}, {"huge", "1e9", 1.0}};
    for (const auto& c : cases) {
        const std::string dir = test::scratch_dir(std::string("one-slice-") + c.name);
        test::set_dicom_element(slice, dir + "/slice.dcm", 0x0018, 0x0050, c.thickness);
        const Volume v = read_volume(dir);
        EXPECT_EQ(v.dims(), (Vec3i{512, 512, 1})) << c.name;
        EXPECT_NEAR(v.geometry().spacing.x, 0.78125, 1e-9) << c.name;
        EXPECT_NEAR(v.geometry().spacing.z, c.expected_z, 1e-9) << c.name;
    }
}

TEST(DatasetDetails, DamagedSliceGeometryAndRescaleAreRefused) {
    // ITK and GDCM take a default for a geometry or rescale element they cannot parse (an
    // unrotated slice at the origin, 1 mm pixels, no rescale): the volume would be read in the
    // wrong place, size or units. Each must end in fathom's error naming the slice and field;
    // an absent element keeps its meaning (no geometry to check, no rescale).
    FATHOM_REQUIRE_DATA(ct, "lidc_chest_ct_dicom");
    const std::string slice = ct + "/000002.dcm";
    const struct {
        const char* name;
        uint16_t group, elem;
        std::string value;  // empty: the element removed
        const char* field;  // null: reads
    } cases[] = {
        {"iop-nan", 0x0020, 0x0037, "nan\\nan\\nan\\nan\\nan\\nan", "ImageOrientationPatient"},
        {"iop-five", 0x0020, 0x0037, "1\\0\\0\\0\\1", "ImageOrientationPatient"},
        {"iop-none", 0x0020, 0x0037, "", "ImageOrientationPatient"},  // IPP without it
        {"ipp-empty", 0x0020, 0x0032, " ", "ImagePositionPatient"},
        {"ipp-text", 0x0020, 0x0032, "abc\\0\\0", "ImagePositionPatient"},
        {"spacing-zero", 0x0028, 0x0030, "0\\0", "PixelSpacing"},
        {"spacing-negative", 0x0028, 0x0030, "0.7\\-0.7", "PixelSpacing"},
        {"slope-inf", 0x0028, 0x1053, "inf", "RescaleSlope"},
        {"slope-zero", 0x0028, 0x1053, "0", "RescaleSlope"},
        {"intercept-nan", 0x0028, 0x1052, "nan", "RescaleIntercept"},
        {"intercept-two", 0x0028, 0x1052, "-1024\\0", "RescaleIntercept"},
        {"representation", 0x0028, 0x0103, std::string("\x02\x00", 2), "PixelRepresentation"},
        {"bits-stored", 0x0028, 0x0101, std::string("\x11\x00", 2), "BitsStored"},
        {"intercept-other", 0x0028, 0x1052, "-1000", nullptr},
    };
    for (const auto& c : cases) {
        const std::string dir = test::scratch_dir(std::string("damaged-slice-") + c.name);
        test::set_dicom_element(slice, dir + "/slice.dcm", c.group, c.elem, c.value);
        try {
            const Volume v = read_volume(dir);
            EXPECT_EQ(c.field, nullptr) << c.name << " was read";
            EXPECT_EQ(v.dims(), (Vec3i{512, 512, 1})) << c.name;
        } catch (const Error& e) {
            ASSERT_NE(c.field, nullptr) << c.name << ": " << e.what();
            EXPECT_EQ(e.code(), ErrorCode::CorruptData) << e.what();
            const std::string what = e.what();
            EXPECT_NE(what.find("slice.dcm"), std::string::npos) << what;
            EXPECT_NE(what.find(c.field), std::string::npos) << what;
        }
    }
}

TEST(DatasetDetails, ASliceTheSeriesScanLeavesOutIsRefused) {
    // GDCM's folder scan drops a slice it cannot take as an image (here BitsAllocated 12)
    // from the series: at either end of the stack no gap shows, and the volume was read one
    // slice short without a word.
    FATHOM_REQUIRE_DATA(ct, "lidc_chest_ct_dicom");
    // The slice at the top of the stack, by ImagePositionPatient's z.
    const auto slices = test::slices_by_z(ct);
    ASSERT_FALSE(slices.empty());
    const std::string top = std::filesystem::path(slices.back().second).filename().string();
    // BitsAllocated 11313 and BitsStored 24942 (two bytes of text over them): the scan drops
    // the slice. BitsAllocated 12 alone: it stays, and GDCM's raw codec asserted (aborting
    // the process) on reading it.
    const uint16_t kAllocated[] = {11313, 12}, kStored[] = {24942, 12};
    for (int c = 0; c < 2; ++c) {
        const std::string dir = test::scratch_dir("dropped-slice-" + std::to_string(c));
        for (const auto& e : std::filesystem::directory_iterator(ct))
            if (e.path().extension() == ".dcm" && e.path().filename() != top)
                std::filesystem::copy_file(e.path(), dir + "/" + e.path().filename().string());
        const uint16_t bits = kAllocated[c], stored = kStored[c];
        test::set_dicom_element(ct + "/" + top, dir + "/half.tmp", 0x0028, 0x0100,
                                std::string(reinterpret_cast<const char*>(&bits), 2));
        test::set_dicom_element(dir + "/half.tmp", dir + "/" + top, 0x0028, 0x0101,
                                std::string(reinterpret_cast<const char*>(&stored), 2));
        std::filesystem::remove(dir + "/half.tmp");
        try {
            read_volume(dir);
            ADD_FAILURE() << "read with slice " << top << " at BitsAllocated " << bits;
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ErrorCode::CorruptData) << e.what();
            EXPECT_NE(std::string(e.what()).find(top), std::string::npos) << e.what();
        }
    }
}

}  // namespace fathom
