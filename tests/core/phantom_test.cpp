// Properties of the procedural phantoms: determinism, orientation, HU ranges, the analytic
// hard cases. Volumes are small so each test runs well under a second (seconds under ASan).
#include <fathom/core/error.h>
#include <fathom/core/parallel.h>
#include <fathom/core/phantom.h>

#include "test_util.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <utility>
#include <vector>

namespace fathom {
namespace {

/// A small whole-body phantom at ~6–8 mm voxels (the body is scaled to about adult size).
PhantomSpec small_spec(double noise = 20) {
    PhantomSpec s;
    s.dims = {96, 96, 240};
    s.spacing = {6, 6, 8};
    s.seed = 7;
    s.noise_hu = noise;
    return s;
}

/// Slices (k) whose voxels include solid tissue (> 0 HU, which no plastic or air reaches).
std::pair<int, int> body_k_range(const Volume& v) {
    const Vec3i d = v.dims();
    int lo = d.z, hi = -1;
    for (int k = 0; k < d.z; ++k) {
        int count = 0;
        for (int j = 0; j < d.y; ++j)
            for (int i = 0; i < d.x; ++i) count += v.physical(i, j, k) > 0;
        if (count >= 3) {
            lo = std::min(lo, k);
            hi = std::max(hi, k);
        }
    }
    return {lo, hi};
}

TEST(BodyPhantom, GeometryIsCentredLpsCtInHu) {
    PhantomSpec spec;
    spec.dims = {32, 24, 40};
    spec.spacing = {10, 12, 48};
    const Volume v = make_body_phantom(spec);
    EXPECT_EQ(v.type(), VoxelType::Int16);
    EXPECT_EQ(v.modality, "CT");
    EXPECT_EQ(v.units, "HU");
    EXPECT_EQ(v.rescale.slope, 1.0);
    EXPECT_EQ(v.rescale.intercept, 0.0);
    const VolumeGeometry& g = v.geometry();
    EXPECT_EQ(g.dims, spec.dims);
    EXPECT_EQ(g.spacing, spec.spacing);
    EXPECT_EQ(g.direction.m, Mat3::identity().m);
    EXPECT_NEAR(length(g.centre()), 0.0, 1e-9);
    const VolumeGeometry g2 = body_phantom_geometry(spec);
    EXPECT_EQ(g2.origin, g.origin);
}

TEST(BodyPhantom, SameVoxelsForAnyThreadCountAndSlabSize) {
    PhantomSpec spec = small_spec();
    spec.dims = {64, 56, 120};
    spec.spacing = {9, 9, 16};
    std::vector<int16_t> ref;
    {
        ThreadLimit one(1);
        const Volume v = make_body_phantom(spec);
        ref.assign(v.data<int16_t>(), v.data<int16_t>() + v.voxel_count());
    }
    for (int threads : {2, 0}) {
        for (int slab : {0, 1, 7, 1000}) {
            ThreadLimit limit(threads);
            PhantomSpec s = spec;
            s.slab_slices = slab;
            const Volume v = make_body_phantom(s);
            ASSERT_EQ(v.voxel_count(), ref.size());
            EXPECT_EQ(std::memcmp(v.data<int16_t>(), ref.data(), ref.size() * sizeof(int16_t)), 0)
                << "threads " << threads << ", slab " << slab;
        }
    }
    // Same spec, same voxels; another seed changes the noise only.
    const Volume again = make_body_phantom(spec);
    EXPECT_EQ(std::memcmp(again.data<int16_t>(), ref.data(), ref.size() * sizeof(int16_t)), 0);
    PhantomSpec other = spec;
    other.seed = spec.seed + 1;
    const Volume o = make_body_phantom(other);
    size_t differ = 0;
    double max_diff = 0;
    for (size_t n = 0; n < ref.size(); ++n) {
        const double d = std::abs(double(o.data<int16_t>()[n]) - ref[n]);
        differ += d > 0;
        max_diff = std::max(max_diff, d);
    }
    EXPECT_GT(differ, ref.size() / 2);
    // Two noise fields of σ = 20 differ by at most 2 · 2√3 σ ≈ 139 HU (Irwin–Hall tails).
    EXPECT_LE(max_diff, 140);
}

TEST(BodyPhantom, SlabsArriveInOrderAndCoverEverySlice) {
    PhantomSpec spec = small_spec();
    spec.dims = {40, 32, 75};
    spec.spacing = {14, 14, 26};
    spec.slab_slices = 8;
    std::vector<std::pair<int, int>> slabs;
    std::vector<std::pair<int, int>> progress;
    generate_body_phantom(
        spec,
        [&](int k0, int k1, const int16_t* p) {
            ASSERT_NE(p, nullptr);
            slabs.emplace_back(k0, k1);
        },
        [&](int done, int total) { progress.emplace_back(done, total); });
    ASSERT_FALSE(slabs.empty());
    EXPECT_EQ(slabs.front().first, 0);
    EXPECT_EQ(slabs.back().second, spec.dims.z);
    for (size_t n = 0; n < slabs.size(); ++n) {
        EXPECT_LT(slabs[n].first, slabs[n].second);
        EXPECT_LE(slabs[n].second - slabs[n].first, 8);
        if (n > 0) {
            EXPECT_EQ(slabs[n].first, slabs[n - 1].second);
        }
    }
    ASSERT_EQ(progress.size(), slabs.size());
    for (size_t n = 0; n < progress.size(); ++n) {
        EXPECT_EQ(progress[n].first, slabs[n].second);
        EXPECT_EQ(progress[n].second, spec.dims.z);
    }
    // The automatic slab size also covers everything in order.
    spec.slab_slices = 0;
    int next = 0;
    generate_body_phantom(spec, [&](int k0, int k1, const int16_t*) {
        EXPECT_EQ(k0, next);
        next = k1;
    });
    EXPECT_EQ(next, spec.dims.z);
}

TEST(BodyPhantom, HistogramHasTheTissuesOfAContrastCt) {
    const Volume v = make_body_phantom(small_spec());
    const int16_t* p = v.data<int16_t>();
    const size_t n = v.voxel_count();
    size_t lung = 0, cortical = 0, contrast_or_spongy = 0, metal = 0, fat = 0, soft = 0;
    int16_t lo = std::numeric_limits<int16_t>::max();
    for (size_t q = 0; q < n; ++q) {
        const int h = p[q];
        lo = std::min(lo, p[q]);
        lung += h >= -900 && h <= -800;
        fat += h >= -130 && h <= -70;
        soft += h >= 0 && h <= 100;
        contrast_or_spongy += h >= 150 && h <= 400;
        cortical += h > 1000;
        metal += h > 3000;
    }
    EXPECT_GT(lung, 2000u);
    EXPECT_GT(fat, 2000u);
    EXPECT_GT(soft, 20000u);
    EXPECT_GT(contrast_or_spongy, 500u);
    EXPECT_GT(cortical, 50u);
    EXPECT_GE(metal, 1u);
    // Nothing is below air except its noise (σ = 20, bounded by 2√3 σ ≈ 69 HU).
    EXPECT_GE(lo, -1100);
    // Every corner of the volume is air.
    const Vec3i d = v.dims();
    for (int c = 0; c < 8; ++c) {
        const int i = (c & 1) ? d.x - 1 : 0, j = (c & 2) ? d.y - 1 : 0, k = (c & 4) ? d.z - 1 : 0;
        EXPECT_NEAR(v.physical(i, j, k), -1000, 70) << "corner " << c;
    }
}

TEST(BodyPhantom, NoiseHasTheRequestedSigmaAndZeroNoiseIsExact) {
    PhantomSpec spec = small_spec(25);
    spec.dims = {64, 64, 64};
    spec.spacing = {10, 10, 31};
    const Volume v = make_body_phantom(spec);
    // A 12 × 12 × 64 block in a corner is pure air.
    double sum = 0, sum2 = 0;
    size_t count = 0;
    for (int k = 0; k < 64; ++k)
        for (int j = 0; j < 12; ++j)
            for (int i = 0; i < 12; ++i) {
                const double h = v.physical(i, j, k);
                sum += h;
                sum2 += h * h;
                ++count;
            }
    const double mean = sum / double(count);
    const double sigma = std::sqrt(sum2 / double(count) - mean * mean);
    EXPECT_NEAR(mean, -1000, 1.5);
    EXPECT_NEAR(sigma, 25, 25 * 0.06);  // 9216 samples: ~1 % standard error, plus rounding

    spec.noise_hu = 0;
    const Volume quiet = make_body_phantom(spec);
    for (int k = 0; k < 64; ++k) ASSERT_EQ(quiet.physical(0, 0, k), -1000);
    spec.noise_hu = -1;
    EXPECT_THROW(make_body_phantom(spec), Error);
    spec.noise_hu = 10;
    spec.slab_slices = -2;
    EXPECT_THROW(make_body_phantom(spec), Error);
    spec.slab_slices = 0;
    spec.dims = {0, 4, 4};
    EXPECT_THROW(make_body_phantom(spec), Error);
}

TEST(BodyPhantom, HeadIsSuperiorFeetInferiorLiverOnTheRight) {
    const Volume v = make_body_phantom(small_spec(0));
    const Vec3i d = v.dims();
    const auto [k_lo, k_hi] = body_k_range(v);
    ASSERT_GT(k_hi - k_lo, d.z / 2) << "the body should span most of the volume's height";
    const int height = k_hi - k_lo;
    // Nervous tissue (exactly 35 HU without noise) is in the top sixth of the body (brain) and
    // the spinal cord, which ends at the first lumbar vertebra: none in the lower half. The
    // skull at the top holds cortical bone.
    size_t brain_top = 0, brain_low = 0, skull_top = 0;
    size_t liver_right = 0, liver_left = 0;
    std::vector<int> feet_x;
    const double cx = 0.5 * (d.x - 1);
    for (int k = k_lo; k <= k_hi; ++k) {
        const bool top = k > k_hi - height / 6;
        const bool low = k < k_lo + height / 2;
        const bool bottom = k < k_lo + height / 25 + 1;
        for (int j = 0; j < d.y; ++j)
            for (int i = 0; i < d.x; ++i) {
                const double h = v.physical(i, j, k);
                if (h == 35 && top) ++brain_top;
                if (h == 35 && low) ++brain_low;
                if (top && h > 1000) ++skull_top;
                if (h == 60) (i < cx ? liver_right : liver_left)++;
                if (bottom && h > 0) feet_x.push_back(i);
            }
    }
    EXPECT_GT(brain_top, 200u);
    EXPECT_LT(brain_low, brain_top / 20);
    EXPECT_GT(skull_top, 20u);
    // The patient's right is −x: most liver voxels have i below the centre.
    EXPECT_GT(liver_right, 4 * liver_left);
    EXPECT_GT(liver_right, 200u);
    // At the soles there are two feet, one each side of the midline, and nothing between.
    ASSERT_FALSE(feet_x.empty());
    const auto left = std::count_if(feet_x.begin(), feet_x.end(), [&](int i) { return i > cx; });
    const auto right = std::count_if(feet_x.begin(), feet_x.end(), [&](int i) { return i < cx; });
    const auto middle = std::count_if(feet_x.begin(), feet_x.end(),
                                      [&](int i) { return std::abs(i - cx) < d.x * 0.05; });
    EXPECT_GT(left, 3);
    EXPECT_GT(right, 3);
    EXPECT_EQ(middle, 0);
}

TEST(BodyPhantom, MidSagittalColumnThroughTheSpineIsBone) {
    const Volume v = make_body_phantom(small_spec(0));
    const Vec3i d = v.dims();
    const auto [k_lo, k_hi] = body_k_range(v);
    const int height = k_hi - k_lo;
    // From the lumbar spine to the first thoracic vertebra: 55 %–80 % of the body's height.
    const int k0 = k_lo + height * 55 / 100, k1 = k_lo + height * 80 / 100;
    auto bone_fraction = [&](int i, int j) {
        int bone = 0;
        for (int k = k0; k <= k1; ++k) bone += v.physical(i, j, k) > 150;
        return double(bone) / double(k1 - k0 + 1);
    };
    double best_posterior = 0, best_anterior = 0;
    for (int i : {d.x / 2 - 1, d.x / 2})
        for (int j = 0; j < d.y; ++j) {
            const double f = bone_fraction(i, j);
            // +y is posterior: the spine is behind the mid-coronal plane.
            if (j > d.y / 2) best_posterior = std::max(best_posterior, f);
            if (j < d.y / 2 - d.y / 10) best_anterior = std::max(best_anterior, f);
        }
    EXPECT_GT(best_posterior, 0.6) << "vertebral bodies stack along the posterior midline";
    // Anteriorly the midline holds the sternum (upper chest only) and soft tissue.
    EXPECT_LT(best_anterior, 0.5);
}

TEST(BodyPhantom, BagIsASeparatePlasticSheetAroundTheBody) {
    const Volume v = make_body_phantom(small_spec(0));
    const Vec3i d = v.dims();
    const auto [k_lo, k_hi] = body_k_range(v);
    const int k = k_lo + (k_hi - k_lo) * 2 / 3;  // the chest
    int partial_plastic = 0;
    for (int j : {d.y / 2 - 4, d.y / 2, d.y / 2 + 4}) {
        // Walking in from patient right: air, the plastic sheet, an air gap, then skin.
        int i = 0;
        while (i < d.x && v.physical(i, j, k) < -950) ++i;
        ASSERT_LT(i, d.x / 2);
        const double sheet = v.physical(i, j, k);
        EXPECT_LE(sheet, -100 + 1) << "the first thing met is plastic or its partial volume";
        partial_plastic += sheet > -600 && sheet < -300;
        while (i < d.x && v.physical(i, j, k) >= -950) ++i;
        const int gap_start = i;
        while (i < d.x && v.physical(i, j, k) < -950) ++i;
        EXPECT_GT(i - gap_start, 0) << "an air gap separates the bag from the skin";
        EXPECT_GT(v.physical(std::min(i + 2, d.x - 1), j, k), -150) << "then the body";
    }
    // The partial-volume band of the sheet (−600…−300) exists somewhere along the bag.
    size_t band = 0;
    for (int j = 0; j < d.y; ++j)
        for (int i = 0; i < d.x / 8; ++i) {
            const double h = v.physical(i, j, k);
            band += h > -600 && h < -300;
        }
    EXPECT_GT(band + size_t(partial_plastic), 0u);
}

TEST(BodyPhantom, EdgesAreAntialiased) {
    // Without noise, boundary voxels take values between the materials they straddle.
    const Volume v = make_body_phantom(small_spec(0));
    size_t between = 0;
    const int16_t* p = v.data<int16_t>();
    for (size_t q = 0; q < v.voxel_count(); ++q) between += p[q] > -950 && p[q] < -150;
    EXPECT_GT(between, 1000u);
}

TEST(BodyPhantom, WritesTheSameVoxelsToNrrd) {
    const std::string dir = test::scratch_dir("nrrd");
    const std::string path = dir + "/body.nrrd";
    PhantomSpec spec = small_spec();
    spec.dims = {40, 36, 60};
    spec.spacing = {14, 14, 32};
    spec.slab_slices = 16;
    int last = 0;
    write_body_phantom(path, spec, [&](int done, int total) {
        EXPECT_GT(done, last);
        EXPECT_EQ(total, spec.dims.z);
        last = done;
    });
    EXPECT_EQ(last, spec.dims.z);
    const std::string bytes = test::read_file(path);
    const size_t header_end = bytes.find("\n\n");
    ASSERT_NE(header_end, std::string::npos);
    const std::string header = bytes.substr(0, header_end);
    EXPECT_NE(header.find("type: int16"), std::string::npos);
    EXPECT_NE(header.find("sizes: 40 36 60"), std::string::npos);
    EXPECT_NE(header.find("space: left-posterior-superior"), std::string::npos);
    const Volume v = make_body_phantom(spec);
    ASSERT_EQ(bytes.size() - header_end - 2, v.byte_count());
    EXPECT_EQ(std::memcmp(bytes.data() + header_end + 2, v.bytes(), v.byte_count()), 0);
    // Only the committed file remains (no temporary beside it).
    size_t files = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir)) files += e.is_regular_file();
    EXPECT_EQ(files, 1u);
}

// ---- hard cases ----

TEST(SpherePhantom, MidValueIsoSurfaceIsTheAnalyticSphere) {
    const Vec3i dims{49, 41, 37};
    const Vec3d spacing{1.0, 1.25, 1.5};
    const double radius = 12.3;
    const Volume v = make_sphere_phantom(dims, spacing, radius, 1000, -1000);
    ASSERT_EQ(v.type(), VoxelType::Float32);
    const int ci = 24, cj = 20, ck = 18;  // the centre voxel (odd dims)
    EXPECT_NEAR(length(v.geometry().index_to_patient(Vec3d(ci, cj, ck)) - v.geometry().centre()),
                0.0, 1e-9);
    EXPECT_EQ(v.physical(ci, cj, ck), 1000);
    EXPECT_EQ(v.physical(0, 0, 0), -1000);
    // Along each axis, both ways, the 0 HU crossing lies within half a voxel of the radius.
    for (int axis = 0; axis < 3; ++axis)
        for (int dir : {-1, 1}) {
            int n = 0;
            double prev = 1000, crossing = -1;
            for (n = 1; n < 30; ++n) {
                int idx[3] = {ci, cj, ck};
                idx[axis] += dir * n;
                if (idx[axis] < 0 || idx[axis] >= dims[axis]) break;
                const double h = v.physical(idx[0], idx[1], idx[2]);
                EXPECT_LE(h, prev + 1e-3) << "monotone outward";
                if (prev > 0 && h <= 0) {
                    crossing = (n - 1 + prev / (prev - h)) * spacing[axis];
                    break;
                }
                prev = h;
            }
            ASSERT_GT(crossing, 0) << "axis " << axis;
            EXPECT_NEAR(crossing, radius, 0.5 * spacing[axis]) << "axis " << axis << " dir " << dir;
        }
    EXPECT_THROW(make_sphere_phantom(dims, spacing, -1), Error);
}

TEST(CornerMarkerPhantom, MarksMaxXMinYMaxZ) {
    const Vec3i dims{40, 30, 20};
    const Volume v = make_corner_marker_phantom(dims, {0.8, 0.8, 2.0}, 1500);
    ASSERT_EQ(v.type(), VoxelType::Int16);
    size_t marked = 0;
    Vec3d sum{0, 0, 0};
    for (int k = 0; k < dims.z; ++k)
        for (int j = 0; j < dims.y; ++j)
            for (int i = 0; i < dims.x; ++i) {
                const double h = v.physical(i, j, k);
                ASSERT_TRUE(h == 1500 || h == -1000);
                if (h == 1500) {
                    ++marked;
                    sum += v.geometry().index_to_patient(Vec3d(i, j, k));
                }
            }
    // About a fifth of each axis.
    EXPECT_EQ(marked, size_t(8 * 6 * 4));
    EXPECT_EQ(v.physical(39, 0, 19), 1500);
    EXPECT_EQ(v.physical(0, 29, 0), -1000);
    // In patient space: left (+x), anterior (−y), superior (+z) of the centre.
    const Vec3d c = sum / double(marked) - v.geometry().centre();
    EXPECT_GT(c.x, 0);
    EXPECT_LT(c.y, 0);
    EXPECT_GT(c.z, 0);
}

TEST(ExtremesPhantom, SpansTheWholeInt16RangeSmoothly) {
    const Vec3i dims{48, 40, 24};
    const Volume v = make_extremes_phantom(dims, 3);
    ASSERT_EQ(v.type(), VoxelType::Int16);
    const int16_t* p = v.data<int16_t>();
    const size_t n = v.voxel_count();
    EXPECT_NE(std::find(p, p + n, int16_t(-32768)), p + n);
    EXPECT_NE(std::find(p, p + n, int16_t(32767)), p + n);
    const auto [lo, hi] = v.stored_range();
    EXPECT_EQ(lo, -32768);
    EXPECT_EQ(hi, 32767);
    // Smooth-ish: neighbours along x differ on average by under 10 % of the range.
    double step = 0;
    size_t steps = 0;
    for (int k = 0; k < dims.z; ++k)
        for (int j = 0; j < dims.y; ++j)
            for (int i = 1; i < dims.x; ++i) {
                step += std::abs(v.physical(i, j, k) - v.physical(i - 1, j, k));
                ++steps;
            }
    EXPECT_LT(step / double(steps), 0.1 * 65535);
    // Deterministic in the seed; another seed gives another field.
    const Volume same = make_extremes_phantom(dims, 3);
    EXPECT_EQ(std::memcmp(same.bytes(), v.bytes(), v.byte_count()), 0);
    const Volume other = make_extremes_phantom(dims, 4);
    EXPECT_NE(std::memcmp(other.bytes(), v.bytes(), v.byte_count()), 0);
}

}  // namespace
}  // namespace fathom
