#include <fathom/core/error.h>
#include <fathom/core/histogram.h>
#include <fathom/core/volume.h>

#include <gtest/gtest.h>

#include <cmath>

namespace fathom {

TEST(Volume, IndexPatientRoundTripWithObliqueDirection) {
    VolumeGeometry g;
    g.dims = {10, 20, 30};
    g.spacing = {0.5, 0.7, 2.5};
    g.origin = {-10, 5, 100};
    const double c = std::cos(0.3), s = std::sin(0.3);
    g.direction = Mat3::from_columns({c, s, 0}, {-s, c, 0}, {0, 0, 1});
    const Vec3d ijk{3.25, 7.5, 12.0};
    const Vec3d back = g.patient_to_index(g.index_to_patient(ijk));
    EXPECT_NEAR(back.x, ijk.x, 1e-12);
    EXPECT_NEAR(back.y, ijk.y, 1e-12);
    EXPECT_NEAR(back.z, ijk.z, 1e-12);
    // One step along i moves spacing.x mm along the first direction column.
    const Vec3d d = g.index_to_patient({1, 0, 0}) - g.index_to_patient({0, 0, 0});
    EXPECT_NEAR(length(d), 0.5, 1e-12);
    EXPECT_NEAR(d.x / 0.5, c, 1e-12);
}

TEST(Volume, ValidateRejectsNonsenseGeometry) {
    VolumeGeometry g;
    g.dims = {0, 4, 4};
    EXPECT_THROW(g.validate("x"), Error);
    g.dims = {4, 4, 4};
    g.spacing = {1, -1, 1};
    EXPECT_THROW(g.validate("x"), Error);
    g.spacing = {1, 1, 1};
    g.direction = Mat3::from_columns({1, 0, 0}, {1, 0, 0}, {0, 0, 1});
    EXPECT_THROW(g.validate("x"), Error);
    g.direction = Mat3::identity();
    EXPECT_NO_THROW(g.validate("x"));
    // Spacings and origins no scan has, whose extent or its square would overflow a camera's
    // arithmetic (a blank image, exit 0, before they were refused).
    for (double bad : {1e300, 2e6, 1e-7}) {
        g.spacing = {1, bad, 1};
        EXPECT_THROW(g.validate("x"), Error) << bad;
    }
    g.spacing = {1e-6, 1e6, 0.3};  // the bounds themselves
    EXPECT_NO_THROW(g.validate("x"));
    g.spacing = {1, 1, 1};
    g.origin = {0, 0, -1e300};
    try {
        g.validate("scan.nrrd");
        ADD_FAILURE() << "an origin of -1e300 mm passed";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ErrorCode::CorruptData);
        EXPECT_NE(std::string(e.what()).find("scan.nrrd: origin 2"), std::string::npos) << e.what();
    }
    g.origin = {-1e9, 1e9, 0};
    EXPECT_NO_THROW(g.validate("x"));
}

TEST(Volume, PhysicalValuesUseRescaleAndClampOnStore) {
    VolumeGeometry g;
    g.dims = {4, 1, 1};
    Volume v(g, VoxelType::UInt16);
    v.rescale = {1.0, -1000.0};
    v.set_physical(0, -1000);  // stored 0
    v.set_physical(1, 1766);   // stored 2766
    v.set_physical(2, -5000);  // below the type: clamps to 0
    v.set_physical(3, 1e9);    // above: clamps to 65535
    EXPECT_EQ(v.data<uint16_t>()[0], 0);
    EXPECT_EQ(v.data<uint16_t>()[1], 2766);
    EXPECT_EQ(v.data<uint16_t>()[2], 0);
    EXPECT_EQ(v.data<uint16_t>()[3], 65535);
    EXPECT_DOUBLE_EQ(v.physical(1, 0, 0), 1766);
    const auto [lo, hi] = v.physical_range();
    EXPECT_DOUBLE_EQ(lo, -1000);
    EXPECT_DOUBLE_EQ(hi, 65535 - 1000);
}

TEST(Volume, RescalesThat32BitFloatsCannotCarryAreRefused) {
    EXPECT_NO_THROW(check_rescale({1, -1024}, VoxelType::Int16, "ct", "rescale"));
    EXPECT_NO_THROW(check_rescale({0.001, 0}, VoxelType::UInt16, "mr", "rescale"));
    EXPECT_NO_THROW(check_rescale({-2, 1e6}, VoxelType::UInt8, "x", "rescale"));
    EXPECT_NO_THROW(check_rescale({1, 1e300}, VoxelType::Float32, "f", "rescale"));
    const struct {
        Rescale r;
        VoxelType type;
        const char* says;
    } bad[] = {
        {{0, 0}, VoxelType::Int16, "non-zero"},
        {{NAN, 0}, VoxelType::Int16, "finite"},
        {{1, INFINITY}, VoxelType::UInt16, "finite"},
        {{1, 1e308}, VoxelType::Int16, "cannot hold"},      // physical values beyond float
        {{1e28, 0}, VoxelType::Int16, "cannot hold"},       // 3.3e32 at the type's end
        {{1, 1e8}, VoxelType::Int16, "one stored step"},    // 1e8 + 1 is 1e8 in float
        {{1e-9, 1}, VoxelType::UInt16, "one stored step"},  // 1 + 1e-9 is 1 in float
    };
    for (const auto& c : bad) {
        try {
            check_rescale(c.r, c.type, "scan.nrrd", "fathom_rescale_intercept");
            ADD_FAILURE() << "no error for slope " << c.r.slope << ", intercept " << c.r.intercept;
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ErrorCode::CorruptData);
            const std::string what = e.what();
            EXPECT_NE(what.find("scan.nrrd: field fathom_rescale_intercept"), std::string::npos)
                << what;
            EXPECT_NE(what.find(c.says), std::string::npos) << what;
        }
    }
}

TEST(Histogram, CountsAndQuantiles) {
    VolumeGeometry g;
    g.dims = {100, 1, 1};
    Volume v(g, VoxelType::Int16);
    for (int i = 0; i < 100; ++i) v.data<int16_t>()[i] = int16_t(i);
    const Histogram h = compute_histogram(v, 10);
    EXPECT_EQ(h.total, 100u);
    uint64_t sum = 0;
    for (auto c : h.counts) sum += c;
    EXPECT_EQ(sum, 100u);
    EXPECT_NEAR(h.mean, 49.5, 1e-12);
    EXPECT_NEAR(h.quantile(0.5), 49.5, 10.0);  // bin resolution is 9.9
}

}  // namespace fathom
