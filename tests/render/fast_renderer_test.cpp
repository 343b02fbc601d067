// The fast packet renderer: agreement with the oracle, ISA and packet-width consistency,
// partial packets, thread determinism, seams, and the hard cases.
#include "render_test_util.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/parallel.h>
#include <fathom/core/phantom.h>
#include <fathom/core/volume_io.h>
#include <fathom/render/block_pool.h>
#include <fathom/render/compare.h>
#include <fathom/render/fast_renderer.h>
#include <fathom/render/isa.h>
#include <fathom/render/lod.h>
#include <fathom/render/reference_renderer.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <random>

namespace fathom {

namespace {

struct Packed {
    Volume volume;
    std::string path;
};

Packed pack(Volume v, const std::string& name) {
    Packed p{std::move(v), test::scratch_dir("fast") + "/" + name + ".fvb"};
    pack_volume(p.volume, p.path);
    return p;
}

const Packed& body() {
    static const Packed p = [] {
        PhantomSpec spec;
        spec.dims = {64, 56, 150};  // not multiples of 16 along y and z
        spec.spacing = {7.5, 7.5, 12};
        return pack(make_body_phantom(spec), "body");
    }();
    return p;
}

using test::select;
using test::settings;

/// Every block at 16, empty ones included (RecE keeps them): the same voxels as the volume.
std::unique_ptr<BlockPool> full_pool(const FvbReader& r) {
    auto pool = std::make_unique<BlockPool>(r);
    pool->apply(select(r, TransferFunction::preset("bone"), LodStrategy::RecE, size_t(1) << 40));
    return pool;
}

/// Every block the TF needs at 16 and the others left out, as `fathom render` without a
/// budget pools them; the volume must have some of the latter.
std::unique_ptr<BlockPool> culled_pool(const FvbReader& r, const TransferFunction& tf) {
    auto pool = std::make_unique<BlockPool>(r);
    pool->apply(select(r, tf, LodStrategy::Tf, size_t(1) << 40));
    size_t empty = 0;
    for (size_t b = 0; b < r.block_count(); ++b) empty += pool->level(b) == 0;
    EXPECT_GT(empty, 0u) << tf.name() << ": no block left out";
    return pool;
}

/// Blocks at a repeating pattern of levels, for seams and interblock paths.
LodSelection mixed_levels(const FvbReader& r, const std::vector<int>& lv) {
    return test::fixed_levels(r, [&](size_t b) { return lv[(b * 7 + b / 5) % lv.size()]; });
}

FastOptions fast(InterblockMode mode, bool per_block_step = false) {
    FastOptions o;
    o.interp = mode;
    o.per_block_step = per_block_step;
    return o;
}

bool all_finite(const Image& img) {
    for (float v : img.rgba)
        if (!std::isfinite(v)) return false;
    return true;
}

}  // namespace

TEST(FastRenderer, AgreesWithTheOracleAtFullResolution) {
    const FvbReader r(body().path);
    const auto pool = full_pool(r);
    FastRenderer fr(*pool);
    for (const std::string& preset : TransferFunction::preset_names())
        for (bool shade : {false, true}) {
            const TransferFunction tf = TransferFunction::preset(preset);
            const Camera cam = Camera::orbit(r.geometry(), 30, 15);
            RenderSettings s = settings(48, 96);
            s.shade = shade;
            const Image ref = render_reference(body().volume, tf, cam, s);
            for (InterblockMode mode : {InterblockMode::Nearest, InterblockMode::Max}) {
                // At level 16 everywhere every interblock variant is plain trilinear.
                const ImageDiff d = compare_images(fr.render(tf, cam, s, fast(mode, true)), ref);
                EXPECT_LT(d.delta_e_rms, 0.5) << preset << " shade " << shade;
                EXPECT_EQ(d.delta_e6, 0.0) << preset << " shade " << shade;
            }
        }
}

TEST(FastRenderer, EveryModeIsTrilinearBesideEmptyBlocksAtFullResolution) {
    // Without a budget the TF's empty blocks are left out of the pool. Beside a full-resolution
    // block each stands for its mean at full resolution in every mode (the volume's image
    // blends toward its voxels there), so every interblock mode is then trilinear over the
    // voxel grid, as nearest-block access is. Before, `max`, `split` and `min` left the empty
    // block out, keeping the resident block's own samples up to the face: ΔE_max 17 against
    // nearest on the LIDC bone frame.
    const FvbReader r(body().path);
    const Camera cam = Camera::orbit(r.geometry(), 30, 15);
    for (const char* preset : {"bone", "skin"}) {
        const TransferFunction tf = TransferFunction::preset(preset);
        const auto pool = culled_pool(r, tf);
        const BlockPool& culled = *pool;
        FastRenderer fr(culled);
        for (bool shade : {false, true}) {
            RenderSettings s = settings(48, 96);
            s.shade = shade;
            const Image nearest = fr.render(tf, cam, s, fast(InterblockMode::Nearest));
            for (InterblockMode mode :
                 {InterblockMode::Min, InterblockMode::Split, InterblockMode::Max}) {
                const std::string what = std::string(preset) + " " + interblock_mode_name(mode) +
                                         (shade ? " shaded" : "");
                // Float rounding (a left-out block's mean is a stored value: BlockPool::mean).
                EXPECT_LT(compare_images(fr.render(tf, cam, s, fast(mode)), nearest).delta_e_max,
                          0.05)
                    << what;
                EXPECT_LT(
                    compare_images(render_reference(culled, tf, cam, s, nullptr, nullptr, mode),
                                   render_reference(culled, tf, cam, s, nullptr, nullptr,
                                                    InterblockMode::Nearest))
                        .delta_e_max,
                    0.05)
                    << what << " (reference)";
            }
        }
    }
}

TEST(FastRenderer, AgreesWithTheOracleForEveryStoredType) {
    // The kernels read 8-bit samples one by one and 16-bit ones in x-neighbour pairs (signed
    // and unsigned split apart differently): the body phantom restored as uint8 (HU / 8 + 128)
    // and uint16 (HU + 32768, so that tissue crosses the int16 sign bit), at full resolution
    // and at mixed levels.
    const Volume& hu = body().volume;
    for (VoxelType type : {VoxelType::UInt8, VoxelType::UInt16}) {
        Volume v(hu.geometry(), type);
        v.rescale = type == VoxelType::UInt8 ? Rescale{8.0, -1024.0} : Rescale{1.0, -32768.0};
        for (size_t n = 0; n < v.voxel_count(); ++n)
            v.set_physical(n, hu.rescale.to_physical(hu.stored(n)));
        const Packed p = pack(std::move(v), std::string("type_") + voxel_type_name(type));
        const FvbReader r(p.path);
        ASSERT_EQ(r.stored_type(), type);
        const TransferFunction tf = TransferFunction::preset("skin");
        const Camera cam = Camera::orbit(r.geometry(), 40, 10);
        const RenderSettings s = settings(40, 80);
        const auto full = full_pool(r);
        const ImageDiff df =
            compare_images(FastRenderer(*full).render(tf, cam, s, fast(InterblockMode::Max)),
                           render_reference(p.volume, tf, cam, s));
        EXPECT_LT(df.delta_e_rms, 0.5) << voxel_type_name(type);
        EXPECT_EQ(df.delta_e6, 0.0) << voxel_type_name(type);
        // The reference read in place from the full pool (the report's) is the volume's image.
        EXPECT_EQ(render_reference_full(*full, tf, cam, s).rgba,
                  render_reference(p.volume, tf, cam, s).rgba)
            << voxel_type_name(type);
        BlockPool mixed(r);
        mixed.apply(mixed_levels(r, {1, 2, 4, 8, 16, 16}));
        for (InterblockMode mode : {InterblockMode::Nearest, InterblockMode::Max}) {
            const Image ref = render_reference(mixed, tf, cam, s, nullptr, nullptr, mode);
            for (Isa isa : supported_isas()) {
                FastOptions o = fast(mode);
                o.isa = isa;
                const ImageDiff d = compare_images(FastRenderer(mixed).render(tf, cam, s, o), ref);
                EXPECT_LT(d.delta_e_rms, 0.3) << voxel_type_name(type) << " "
                                              << interblock_mode_name(mode) << " " << isa_name(isa);
                EXPECT_EQ(d.delta_e6, 0.0) << voxel_type_name(type) << " "
                                           << interblock_mode_name(mode) << " " << isa_name(isa);
            }
        }
    }
}

TEST(FastRenderer, AgreesWithThePooledReferenceAtEveryInterpolation) {
    // Mixed levels and culled empty blocks: the kernel's float interblock path must be the same
    // function as the reference's (interblock.cpp), and skipping must not drop visible samples.
    const FvbReader r(body().path);
    const Camera cam = Camera::orbit(r.geometry(), 60, 20);
    for (const char* preset : {"skin", "bone"}) {
        const TransferFunction tf = TransferFunction::preset(preset);
        BlockPool culled(r), mixed(r), coarse(r);
        culled.apply(select(r, tf, LodStrategy::Tf, size_t(1) << 40));
        mixed.apply(mixed_levels(r, {1, 2, 4, 8, 16, 16}));
        // Coarse blocks beside ones the TF leaves out: rays march neither into the latter.
        coarse.apply(select(r, tf, LodStrategy::Tf, 48 << 10));
        for (BlockPool* pool : {&culled, &mixed, &coarse}) {
            FastRenderer fr(*pool);
            for (InterblockMode mode : {InterblockMode::Nearest, InterblockMode::Min,
                                        InterblockMode::Split, InterblockMode::Max}) {
                const RenderSettings s = settings(40, 80);
                const Image ref = render_reference(*pool, tf, cam, s, nullptr, nullptr, mode);
                const ImageDiff d = compare_images(fr.render(tf, cam, s, fast(mode)), ref);
                const char* what = pool == &culled  ? " culled"
                                   : pool == &mixed ? " mixed"
                                                    : " coarse";
                EXPECT_LT(d.delta_e_rms, 0.3)
                    << preset << " " << interblock_mode_name(mode) << what;
                EXPECT_EQ(d.delta_e6, 0.0) << preset << " " << interblock_mode_name(mode) << what;
            }
        }
    }
}

TEST(FastRenderer, ShadedFramesAgreeWithThePooledReferenceBesideEmptyBlocks) {
    // Gradients sample one voxel either side of a surface, so at a bone surface beside a block
    // the TF leaves out (not resident) they read that block within half a voxel of its face.
    // Both renderers must give it the same value there, whichever path the kernel takes (the
    // full-neighbourhood face path blended toward the mean, the position-based one had read
    // the bare mean, and so had the reference: dE up to 20 on such pixels).
    PhantomSpec spec;
    spec.dims = {77, 61, 93};
    spec.spacing = {2.1, 2.7, 3.3};
    const Packed p = pack(make_body_phantom(spec), "shaded_empty");
    const FvbReader r(p.path);
    for (const char* preset : {"bone", "vessels"}) {
        const TransferFunction tf = TransferFunction::preset(preset);
        const auto culled = culled_pool(r, tf);
        const BlockPool& pool = *culled;
        FastRenderer fr(pool);
        for (InterblockMode mode : {InterblockMode::Nearest, InterblockMode::Max})
            for (double az : {58.0, 87.0, 174.0, 203.0}) {
                const Camera cam = Camera::orbit(r.geometry(), az, az > 100 ? -33 : 26);
                RenderSettings s = settings(64, 64);
                s.shade = true;
                FastOptions o = fast(mode);
                o.shade_alpha_threshold = 0;  // every sample shaded, as the reference does
                const Image ref = render_reference(pool, tf, cam, s, nullptr, nullptr, mode);
                const ImageDiff d = compare_images(fr.render(tf, cam, s, o), ref);
                EXPECT_LT(d.delta_e_max, 1.0)
                    << preset << " " << interblock_mode_name(mode) << " azimuth " << az;
            }
    }
}

TEST(FastRenderer, FaintSamplesCannotAddUpUnshaded) {
    // A TF with a faint floor everywhere (α 0.0005 per mm, below the shading threshold at this
    // step) and an opaque bone ramp: each ray takes hundreds of faint samples. Left unshaded
    // (lit as if facing the light) they added up to dE_RMS 1.2-1.8 against the reference; the
    // weight left unshaded per pixel is now bounded.
    const FvbReader r(body().path);
    const auto pool = full_pool(r);
    const Vec3d white{1, 1, 1};
    const TransferFunction tf(
        {{-3000, white, 0.0005}, {200, white, 0.0005}, {700, white, 0.8}, {4000, white, 0.8}}, 1.0,
        "faint floor");
    FastRenderer fr(*pool);
    for (double az : {30.0, 120.0}) {
        const Camera cam = Camera::orbit(r.geometry(), az, 20);
        RenderSettings s = settings(48, 64);
        s.shade = true;
        s.step = StepSize{1.0, false};  // 1 mm: α 0.0005 a sample
        const Image ref = render_reference(body().volume, tf, cam, s);
        const ImageDiff d = compare_images(fr.render(tf, cam, s, fast(InterblockMode::Max)), ref);
        EXPECT_LT(d.delta_e_rms, 0.1) << "azimuth " << az;
        EXPECT_LT(d.delta_e_max, 1.0) << "azimuth " << az;
    }
}

TEST(FastRenderer, AgreesWithTheOracleOnRealCt) {
    FATHOM_REQUIRE_DATA(path, "lidc_chest_ct_dicom");
    const Packed ct = pack(read_volume(path), "lidc");
    const FvbReader r(ct.path);
    const auto pool = full_pool(r);
    FastRenderer fr(*pool);
    const Camera cam = Camera::orbit(r.geometry(), 20, 10);
    for (const std::string& preset : TransferFunction::preset_names()) {
        const TransferFunction tf = TransferFunction::preset(preset);
        const RenderSettings s = settings(64, 64, 1.0);
        const ImageDiff d = compare_images(fr.render(tf, cam, s, fast(InterblockMode::Max, true)),
                                           render_reference(ct.volume, tf, cam, s));
        EXPECT_LT(d.delta_e_rms, 0.5) << preset;
        EXPECT_EQ(d.delta_e6, 0.0) << preset;
    }
}

TEST(FastRenderer, AgreesWithThePooledReferenceOnCoarseRealCt) {
    // At 64 KiB most of the chest is at levels 1-4, beside blocks the TF leaves out. Neither
    // renderer marches into those (the reference takes their mean there, which the TF hides),
    // though gradients read the blend half a voxel into them. Frames a fuzz found.
    FATHOM_REQUIRE_DATA(path, "lidc_chest_ct_dicom");
    const Packed ct = pack(read_volume(path), "lidc_coarse");
    const FvbReader r(ct.path);
    struct Case {
        const char* preset;
        InterblockMode mode;
        double azimuth, elevation, zoom;
        int width, height;
        bool mip;  ///< MIP marches every block, those left out too, as their mean
    } cases[] = {{"vessels", InterblockMode::Max, 201.24, -65.57, 1, 128, 80, false},
                 {"bone", InterblockMode::Split, 136.75, 90, 2, 61, 97, false},
                 {"vessels", InterblockMode::Min, 180, 0, 0.5, 128, 80, false},
                 {"vessels", InterblockMode::Nearest, 270, 45, 1, 96, 96, true}};
    for (const Case& c : cases) {
        const TransferFunction tf = TransferFunction::preset(c.preset);
        BlockPool pool(r);
        pool.apply(select(r, tf, LodStrategy::Tf, 64 << 10));
        FastRenderer fr(pool);
        const Camera cam = Camera::orbit(r.geometry(), c.azimuth, c.elevation, c.zoom, false, 30,
                                         double(c.width) / c.height);
        RenderSettings s = settings(c.width, c.height);
        if (c.mip) s.mode = RenderMode::Mip;
        const Image ref = render_reference(pool, tf, cam, s, nullptr, nullptr, c.mode);
        const ImageDiff d = compare_images(fr.render(tf, cam, s, fast(c.mode)), ref);
        EXPECT_LT(d.delta_e_rms, 0.3) << c.preset << " azimuth " << c.azimuth;
        EXPECT_EQ(d.delta_e6, 0.0) << c.preset << " azimuth " << c.azimuth;
    }
}

TEST(FastRenderer, AgreesWithThePooledReferenceOnCoarseShadedMr) {
    // The XA30 phantom at 64 KiB: blocks of one voxel beside others at one voxel (bricks must
    // not open there), and wide fields so nearly flat that a float gradient's direction is
    // rounding noise (GradientFade lights them as flat in both renderers). The fuzz's frame.
    FATHOM_REQUIRE_DATA(path, "xa30i_mr_t1w_sag_dicom_gz");
    const Packed mr = pack(read_volume(path), "xa30_coarse");
    const FvbReader r(mr.path);
    const TransferFunction tf = TransferFunction::preset("skin");
    BlockPool pool(r);
    pool.apply(select(r, tf, LodStrategy::Tf, 64 << 10));
    FastRenderer fr(pool);
    const Camera cam = Camera::orbit(r.geometry(), 13.157, -60.582, 1, false, 30, 61.0 / 97);
    RenderSettings s = settings(61, 97, 0.25);
    s.shade = true;
    for (InterblockMode mode : {InterblockMode::Max, InterblockMode::Min}) {
        const Image ref = render_reference(pool, tf, cam, s, nullptr, nullptr, mode);
        const ImageDiff d = compare_images(fr.render(tf, cam, s, fast(mode)), ref);
        EXPECT_LT(d.delta_e_rms, 0.3) << interblock_mode_name(mode);
        EXPECT_EQ(d.delta_e6, 0.0) << interblock_mode_name(mode);
    }
}

TEST(GradientFade, LightsFlatFieldsAsFlatAndRealGradientsByTheirNormal) {
    // CT: −1024 … 3071 HU stored with intercept −1024.
    const GradientFade f = gradient_fade(-1024, 3071, Rescale{1, -1024});
    EXPECT_NEAR(f.lo, 4095.0 / 131072, 1e-12);
    EXPECT_NEAR(f.hi, 4095.0 / 16384, 1e-12);
    EXPECT_EQ(f.weight(0), 0.0);
    EXPECT_EQ(f.weight(f.lo), 0.0);
    EXPECT_EQ(f.weight(f.hi), 1.0);
    EXPECT_EQ(f.weight(1.0), 1.0);  // 1 HU per voxel: below CT's noise, and lit by its normal
    // Continuous and monotone between.
    double prev = 0;
    for (double g = f.lo; g <= f.hi * 1.01; g += (f.hi - f.lo) / 1000) {
        const double w = f.weight(g);
        EXPECT_GE(w, prev);
        EXPECT_LE(w - prev, 1.01 / 1000);
        prev = w;
    }
    // Data with no range of their own still light their real gradients.
    const GradientFade zero = gradient_fade(0, 0, Rescale{});
    EXPECT_EQ(zero.weight(0), 0.0);
    EXPECT_EQ(zero.weight(1e-12), 1.0);
}

TEST(FastRenderer, EveryIsaAndWidthGivesTheScalarImage) {
    const FvbReader r(body().path);
    BlockPool pool(r);
    pool.apply(mixed_levels(r, {2, 4, 8, 16}));
    FastRenderer fr(pool);
    const TransferFunction tf = TransferFunction::preset("skin");
    const Camera cam = Camera::orbit(r.geometry(), 45, 10);
    RenderSettings s = settings(36, 70);  // rows of 16, 16 and 4: full and partial packets
    s.shade = true;
    FastOptions o = fast(InterblockMode::Max, true);
    o.isa = Isa::Scalar;
    o.packet_width = 1;
    const Image scalar = fr.render(tf, cam, s, o);
    int checked = 0;
    for (Isa isa : supported_isas())
        for (int w : packet_widths(isa)) {
            o.isa = isa;
            o.packet_width = w;
            const ImageDiff d = compare_images(fr.render(tf, cam, s, o), scalar);
            EXPECT_LT(d.delta_e_max, 0.5) << isa_name(isa) << " W=" << w;
            ++checked;
        }
    EXPECT_GE(checked, 3);
}

TEST(FastRenderer, EmbreeSkippingGivesTheDdaImage) {
    const FvbReader r(body().path);
    for (const char* preset : {"bone", "skin", "bodybag"}) {
        const TransferFunction tf = TransferFunction::preset(preset);
        BlockPool pool(r);
        pool.apply(select(r, tf, LodStrategy::Tf, r.geometry().voxel_count() * 2 / 10));
        FastRenderer fr(pool);
        for (double az : {0.0, 75.0}) {
            const Camera cam = Camera::orbit(r.geometry(), az, 20);
            RenderSettings s = settings(48, 96);
            s.shade = true;
            for (Isa isa : supported_isas())
                for (int w : packet_widths(isa)) {
                    FastOptions o = fast(InterblockMode::Max, true);
                    o.isa = isa;
                    o.packet_width = w;
                    const Image dda = fr.render(tf, cam, s, o);
                    o.skip = SkipMethod::Embree;
                    const ImageDiff d = compare_images(fr.render(tf, cam, s, o), dda);
                    EXPECT_LT(d.delta_e_max, 0.5) << preset << " " << isa_name(isa) << " W=" << w;
                }
        }
    }
    EXPECT_EQ(parse_skip_method("embree"), SkipMethod::Embree);
    EXPECT_THROW(parse_skip_method("octree"), Error);
}

TEST(FastRenderer, PartialPacketsMatchTheScalarPath) {
    const FvbReader r(body().path);
    BlockPool pool(r);
    pool.apply(mixed_levels(r, {1, 4, 16}));
    FastRenderer fr(pool);
    const TransferFunction tf = TransferFunction::preset("bone");
    const Camera cam = Camera::orbit(r.geometry(), 10, 5);
    RenderSettings s = settings(16, 16);
    s.shade = true;
    std::vector<Ray> all;
    for (int y = 0; y < 16; ++y)
        for (int x = 0; x < 16; ++x) all.push_back(cam.ray(x * 3 % 16, y, 16, 16));
    FastOptions o = fast(InterblockMode::Max, true);
    for (SkipMethod skip : {SkipMethod::Dda, SkipMethod::Embree})
        for (Isa isa : supported_isas())
            for (int w : packet_widths(isa)) {
                if (w == 1) continue;
                o.skip = skip;
                for (int count = 1; count < w; ++count) {
                    // The first `count` rays of a packet (the lanes after them are inactive), and
                    // the same rays traced one by one on the scalar path.
                    const std::vector<Ray> rays(all.begin() + count * 7 % 100,
                                                all.begin() + count * 7 % 100 + count);
                    o.isa = Isa::Scalar;
                    o.packet_width = 1;
                    const std::vector<float> want = fr.trace(rays, tf, s, o);
                    o.isa = isa;
                    o.packet_width = w;
                    const std::vector<float> got = fr.trace(rays, tf, s, o);
                    ASSERT_EQ(got.size(), want.size());
                    Image a(count, 1), b(count, 1);
                    a.rgba.assign(got.begin(), got.end());
                    b.rgba.assign(want.begin(), want.end());
                    EXPECT_LT(compare_images(a, b).delta_e_max, 0.5)
                        << isa_name(isa) << " W=" << w << " lanes " << count;
                    for (size_t i = 3; i < got.size(); i += 4) EXPECT_NEAR(got[i], want[i], 2e-3);
                }
            }
}

TEST(FastRenderer, ImageIsBitIdenticalForAnyThreadCount) {
    const FvbReader r(body().path);
    BlockPool pool(r);
    pool.apply(mixed_levels(r, {2, 8, 16}));
    FastRenderer fr(pool);
    const TransferFunction tf = TransferFunction::preset("skin");
    const Camera cam = Camera::orbit(r.geometry(), 200, -20);
    RenderSettings s = settings(70, 90);
    s.shade = true;
    std::vector<float> first;
    for (int threads : {1, 2, 7}) {
        ThreadLimit limit(threads);
        const Image img = fr.render(tf, cam, s, fast(InterblockMode::Max, true));
        if (first.empty()) first.assign(img.rgba.begin(), img.rgba.end());
        ASSERT_EQ(img.rgba.size(), first.size());
        EXPECT_EQ(std::memcmp(img.rgba.data(), first.data(), first.size() * sizeof(float)), 0)
            << threads << " threads";
    }
}

TEST(FastRenderer, BricksGiveTheFacePathImage) {
    // Bricks (per-thread copies of full-resolution blocks with their neighbours' voxels as an
    // apron) must change where a sample is computed, not what it is: the same image within
    // float rounding as the face path (a left-out block's mean, which the apron holds, is a
    // stored value: BlockPool::mean), and the face path nearly unused where every
    // block is at full resolution. Dimensions not multiples of 16 put bricks at cut edges.
    const FvbReader r(body().path);
    const TransferFunction tf = TransferFunction::preset("skin");
    const auto full = full_pool(r);
    BlockPool culled(r), mixed(r), holes(r);
    culled.apply(select(r, tf, LodStrategy::Tf, size_t(1) << 40));
    mixed.apply(mixed_levels(r, {16, 16, 16, 8}));
    // Scattered blocks not resident: beside a brick's open side, the interblock modes
    // renormalize over the resident corners, which no apron can stand for.
    holes.apply(mixed_levels(r, {16, 16, 16, 16, 0}));
    // With `max`, coarse blocks among neighbours at their own level get bricks too (the blend
    // is trilinear over their common sample grid there).
    BlockPool eight(r), coarse_holes(r), coarse_mixed(r);
    eight.apply(mixed_levels(r, {8}));
    coarse_holes.apply(mixed_levels(r, {4, 4, 4, 4, 0}));
    coarse_mixed.apply(mixed_levels(r, {2, 2, 2, 1, 2, 2, 8}));
    const Camera cam = Camera::orbit(r.geometry(), 35, 25);
    const std::vector<std::pair<const BlockPool*, std::string>> pools = {
        {full.get(), "full"},
        {&culled, "culled"},
        {&mixed, "mixed"},
        {&holes, "holes"},
        {&eight, "level 8"},
        {&coarse_holes, "level 4 with holes"},
        {&coarse_mixed, "levels 1, 2, 8"}};
    for (const auto& [pool, name] : pools) {
        FastRenderer fr(*pool);
        for (InterblockMode mode : {InterblockMode::Nearest, InterblockMode::Max})
            for (bool shade : {false, true}) {
                RenderSettings s = settings(60, 72);
                s.shade = shade;
                FastOptions on = fast(mode), off = fast(mode);
                off.bricks = false;
                RenderStats st;
                FastStats with, without;
                const Image a = fr.render(tf, cam, s, on, &st, &with);
                const Image b = fr.render(tf, cam, s, off, nullptr, &without);
                const ImageDiff d = compare_images(a, b);
                const std::string what =
                    name + " " + interblock_mode_name(mode) + (shade ? " shaded" : "");
                EXPECT_LT(d.delta_e_max, 0.05) << what;
                // (Bricks stay cached between frames of one pool, so a frame may build none.)
                EXPECT_EQ(without.brick_builds, 0u) << what;
                // Coarse blocks clamp to their own samples with nearest-block access: no bricks.
                if (mode == InterblockMode::Max || pool == full.get() || pool == &culled ||
                    pool == &holes) {
                    EXPECT_LT(with.slow_samples, without.slow_samples) << what;
                }
                if (pool == full.get()) {
                    // Only cells past the volume's own faces are left to the face path; in
                    // shaded frames not the gradients' positions up to a voxel and a half
                    // beyond a block either (the bricks' second apron sample, gradient_range:
                    // 1.4 % of the samples without it), and those past the volume's faces
                    // clamp in the brick.
                    EXPECT_LT(double(with.slow_samples),
                              (shade ? 0.002 : 0.02) * double(st.samples))
                        << what;
                }
            }
    }
}

TEST(FastRenderer, BrickRunsGiveTheGeneralStepImage) {
    // Brick runs (whole steps while every lane of a packet samples a level-16 brick, shaded or
    // not) repeat the general step's operations in its order: the same image bit for bit, for
    // every SIMD ISA, packet width, step mode, shading and partial packet, and most samples
    // taken in runs where every block is at full resolution.
    const FvbReader r(body().path);
    const auto full = full_pool(r);
    BlockPool mixed(r), culled(r);
    mixed.apply(mixed_levels(r, {16, 16, 16, 8}));
    // The TF's empty blocks left out, as in a render without a budget: bricks beside them
    // close their sides, and shaded runs send more gradient positions to sample_march.
    culled.apply(select(r, TransferFunction::preset("skin"), LodStrategy::Tf, size_t(1) << 40));
    const Camera cam = Camera::orbit(r.geometry(), 35, 25);
    int checked = 0;
    for (const BlockPool* pool : {full.get(), &mixed, &culled}) {
        FastRenderer fr(*pool);
        for (const char* preset : {"soft", "skin"}) {
            const TransferFunction tf = TransferFunction::preset(preset);
            for (Isa isa : supported_isas()) {
                if (isa == Isa::Scalar) continue;  // runs are SIMD only
                for (int w : packet_widths(isa))
                    for (int mode = 0; mode < 3; ++mode) {
                        // Per-block step, fixed step, and shaded with the per-block step.
                        const bool per_block = mode != 1, shade = mode == 2;
                        FastOptions on = fast(InterblockMode::Max, per_block), off = on;
                        on.isa = off.isa = isa;
                        on.packet_width = off.packet_width = w;
                        off.brick_runs = false;
                        RenderStats st;
                        FastStats with, without;
                        RenderSettings s = settings(60, 72);
                        s.shade = shade;
                        const Image a = fr.render(tf, cam, s, on, &st, &with);
                        const Image b = fr.render(tf, cam, s, off, nullptr, &without);
                        const std::string what =
                            std::string(preset) + " " + isa_name(isa) + " W=" + std::to_string(w) +
                            (per_block ? " per-block step" : "") + (shade ? " shaded" : "");
                        EXPECT_TRUE(a.rgba == b.rgba) << what;
                        EXPECT_EQ(without.run_samples, 0u) << what;
                        if (pool == full.get()) {
                            EXPECT_GT(with.run_samples, st.samples / 2) << what;
                        }
                        // Partial packets: the first `count` rays of a packet.
                        std::vector<Ray> rays;
                        for (int count = 1; count < w; count += 3) {
                            rays.clear();
                            for (int i = 0; i < count; ++i)
                                rays.push_back(cam.ray(20 + i, 30 + i % 5, 60, 72));
                            EXPECT_EQ(fr.trace(rays, tf, s, on), fr.trace(rays, tf, s, off))
                                << what << " " << count;
                        }
                        ++checked;
                    }
            }
        }
    }
    if (checked == 0) GTEST_SKIP() << "this CPU has no SIMD ISA";
}

TEST(FastRenderer, TileCullingGivesTheSameImage) {
    // Tiles whose pixels' rays all miss the needed blocks' box are written as background
    // without tracing: the same image bit for bit, with tiles culled where the volume is small
    // in the frame, none when the eye is inside the volume, and all when no block is needed.
    const FvbReader r(body().path);
    BlockPool mixed(r);
    mixed.apply(mixed_levels(r, {16, 8, 4}));
    FastRenderer fr(mixed);
    RenderSettings s = settings(80, 64);
    s.background = {0.2, 0.4, 0.6};
    struct View {
        Camera cam;
        const char* what;
        bool culls;
    };
    const VolumeGeometry& g = r.geometry();
    Camera inside = Camera::orbit(g, 20, 10, 1.0, true, 60);
    inside.target = g.centre() + normalize(g.centre() - inside.eye) * 10.0;
    inside.eye = g.centre();
    const View views[] = {
        {Camera::orbit(g, 30, 20, 0.4, false, 30, 80.0 / 64), "orthographic, zoom 0.4", true},
        {Camera::orbit(g, 200, -30, 0.5, true, 40, 80.0 / 64), "perspective, zoom 0.5", true},
        {inside, "perspective, eye inside", false},
    };
    for (const View& v : views)
        for (const char* preset : {"bone", "skin"})
            for (RenderMode mode : {RenderMode::Composite, RenderMode::Mip}) {
                RenderSettings m = s;
                m.mode = mode;
                FastOptions on = fast(InterblockMode::Max, true), off = on;
                off.tile_culling = false;
                FastStats with, without;
                const TransferFunction tf = TransferFunction::preset(preset);
                const Image a = fr.render(tf, v.cam, m, on, nullptr, &with);
                const Image b = fr.render(tf, v.cam, m, off, nullptr, &without);
                const std::string what =
                    std::string(v.what) + " " + preset + (mode == RenderMode::Mip ? " MIP" : "");
                EXPECT_TRUE(a.rgba == b.rgba) << what;
                EXPECT_EQ(without.culled_pixels, 0u) << what;
                if (v.culls) {
                    EXPECT_GT(with.culled_pixels, uint64_t(80 * 64) / 4) << what;
                } else {
                    EXPECT_EQ(with.culled_pixels, 0u) << what;
                }
            }
    // A camera whose eye is its target (Camera::orbit and the CLI refuse one) gives rays
    // without a direction: they meet nothing in either renderer instead of marching forever.
    Camera degenerate = inside;
    degenerate.target = degenerate.eye;
    const Image nan_rays =
        fr.render(TransferFunction::preset("bone"), degenerate, s, fast(InterblockMode::Max, true));
    const Image oracle_rays = render_reference(mixed, TransferFunction::preset("bone"), degenerate,
                                               s, nullptr, nullptr, InterblockMode::Max);
    for (size_t i = 0; i < nan_rays.rgba.size(); i += 4) {
        ASSERT_EQ(nan_rays.rgba[i + 3], 0.0f);
        ASSERT_EQ(oracle_rays.rgba[i + 3], 0.0f);
    }
    // A TF under which nothing is visible needs no block: every pixel is background.
    TransferFunction none({{-2000, {1, 1, 1}, 0}, {4000, {1, 1, 1}, 0}});
    FastStats st;
    const Image a = fr.render(none, views[0].cam, s, fast(InterblockMode::Max, true), nullptr, &st);
    EXPECT_EQ(st.culled_pixels, uint64_t(80 * 64));
    for (size_t i = 0; i < a.rgba.size(); i += 4) {
        ASSERT_EQ(a.rgba[i + 0], 0.2f);
        ASSERT_EQ(a.rgba[i + 1], 0.4f);
        ASSERT_EQ(a.rgba[i + 2], 0.6f);
        ASSERT_EQ(a.rgba[i + 3], 0.0f);
    }
}

TEST(FastRenderer, TfPointsFarBeyondTheDataChangeNothing) {
    // The same TF with two more points at ±10⁹ HU, each repeating its end's value (so the
    // function is the same): its tables used to spread their entries over ±10⁹ (8192 entries
    // 244 000 HU apart, the T* table's 1024 two million apart), so the LOD kept other blocks
    // and the image lost the bone (ΔE_RMS 54 on the LIDC CT).
    const FvbReader r(body().path);
    for (const char* preset : {"bone", "skin"}) {
        const TransferFunction tf = TransferFunction::preset(preset);
        std::vector<TfPoint> wide = tf.points();
        TfPoint first = wide.front(), last = wide.back();
        first.value = -1e9;
        last.value = 1e9;
        wide.insert(wide.begin(), first);
        wide.push_back(last);
        const TransferFunction far(wide, tf.reference_step_mm());
        const size_t budget = r.geometry().voxel_count() * 2 / 20;  // 20:1
        const LodSelection a = select(r, tf, LodStrategy::Tf, budget);
        const LodSelection b = select(r, far, LodStrategy::Tf, budget);
        EXPECT_EQ(a.level, b.level) << preset;
        BlockPool pool(r);
        pool.apply(a);
        FastRenderer fr(pool);
        const Camera cam = Camera::orbit(r.geometry(), 30, 15);
        const RenderSettings s = settings(48, 96);
        const Image ia = fr.render(tf, cam, s, fast(InterblockMode::Max, true));
        const Image ib = fr.render(far, cam, s, fast(InterblockMode::Max, true));
        EXPECT_EQ(ia.rgba, ib.rgba) << preset;
    }
    // A TF that starts with a step at its first point is 0 below it, as the same TF with one
    // more point before the step: tables over [the step, …] used to give the step's upper
    // value below it too.
    const TransferFunction step(
        {{300, {1, 1, 1}, 0}, {300, {1, 1, 1}, 0.6}, {900, {1, 1, 1}, 0.6}});
    const TransferFunction before(
        {{-500, {1, 1, 1}, 0}, {300, {1, 1, 1}, 0}, {300, {1, 1, 1}, 0.6}, {900, {1, 1, 1}, 0.6}});
    const auto pool = full_pool(r);
    FastRenderer fr(*pool);
    const Camera cam = Camera::orbit(r.geometry(), 30, 15);
    const RenderSettings s = settings(48, 96);
    const Image a = fr.render(step, cam, s, fast(InterblockMode::Max, true));
    const Image b = fr.render(before, cam, s, fast(InterblockMode::Max, true));
    EXPECT_EQ(a.rgba, b.rgba);
    const ImageDiff d = compare_images(a, render_reference(body().volume, step, cam, s));
    EXPECT_LT(d.delta_e_rms, 0.5);
}

TEST(FastRenderer, MaxInterpolationRemovesSeams) {
    const FvbReader r(body().path);
    const TransferFunction tf = TransferFunction::preset("skin");
    const Camera cam = Camera::orbit(r.geometry(), 0, 0);
    const RenderSettings s = settings(64, 128);
    const auto full = full_pool(r);
    const Image ref = FastRenderer(*full).render(tf, cam, s, fast(InterblockMode::Max));
    BlockPool pool(r);
    pool.apply(mixed_levels(r, {2, 4, 8, 16}));
    FastRenderer fr(pool);
    const double nearest =
        compare_images(fr.render(tf, cam, s, fast(InterblockMode::Nearest, true)), ref).delta_e_rms;
    const double max =
        compare_images(fr.render(tf, cam, s, fast(InterblockMode::Max, true)), ref).delta_e_rms;
    EXPECT_LT(max, nearest);
}

TEST(FastRenderer, ReportsWhatAFrameCost) {
    const FvbReader r(body().path);
    BlockPool pool(r);
    const TransferFunction tf = TransferFunction::preset("bone");
    pool.apply(select(r, tf, LodStrategy::Tf, r.geometry().voxel_count() * 2 / 10));
    FastRenderer fr(pool);
    FastOptions o = fast(InterblockMode::Max, true);
    o.profile = true;
    RenderStats st;
    FastStats fs;
    RenderSettings s = settings(64, 64);
    s.shade = true;
    fr.render(tf, Camera::orbit(r.geometry(), 0, 0), s, o, &st, &fs);
    EXPECT_GT(st.samples, 0u);
    EXPECT_GT(fs.blocks_visited, 0u);
    EXPECT_GT(fs.lane_utilization, 0.0);
    EXPECT_LE(fs.lane_utilization, 1.0);
    EXPECT_GT(fs.samples_per_second_per_core, 0.0);
    EXPECT_GT(fs.sample_ms, 0.0);
    EXPECT_GT(fs.shade_ms, 0.0);
    // Skipping: fewer blocks visited than a ray count times the blocks along a ray.
    EXPECT_LT(fs.blocks_visited,
              st.rays * uint64_t(r.grid().blocks.y + r.grid().blocks.x + r.grid().blocks.z));
    // The tables are cached between frames with the same TF and pool.
    fr.render(tf, Camera::orbit(r.geometry(), 90, 0), s, o, &st, &fs);
    EXPECT_LT(fs.prepare_ms, 1.0);
}

TEST(FastRenderer, RefusesUnknownIsasAndWidths) {
    const FvbReader r(body().path);
    BlockPool pool(r);
    FastRenderer fr(pool);
    FastOptions o;
    o.isa = Isa::Avx2;
    o.packet_width = 1;
    const TransferFunction tf = TransferFunction::preset("bone");
    const Camera cam = Camera::orbit(r.geometry(), 0, 0);
    if (isa_supported(Isa::Avx2)) {
        EXPECT_THROW(fr.render(tf, cam, settings(8, 8), o), Error);
    }
    o.packet_width = 5;
    o.isa = Isa::Scalar;
    EXPECT_THROW(fr.render(tf, cam, settings(8, 8), o), Error);
    // 32 lanes are built for AVX2 and AVX-512 only; the message names the widths there are.
    o.packet_width = 32;
    try {
        fr.render(tf, cam, settings(8, 8), o);
        ADD_FAILURE() << "32 lanes on the scalar kernels";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("use 1, 8, 16"), std::string::npos) << e.what();
    }
    EXPECT_EQ(packet_widths(Isa::Scalar), (std::vector<int>{1, 8, 16}));
    EXPECT_EQ(packet_widths(Isa::Avx2), (std::vector<int>{8, 16, 32}));
    EXPECT_EQ(packet_widths(Isa::Avx512), (std::vector<int>{8, 16, 32}));
    EXPECT_EQ(default_packet_width(Isa::Avx2), 32);
    EXPECT_EQ(default_packet_width(Isa::Avx512), 32);
    EXPECT_THROW(parse_isa("neon"), Error);
    EXPECT_EQ(parse_isa("avx512"), Isa::Avx512);
}

// ---------------------------------------------------------------------------------------
// Hard cases: no NaN or Inf, and agreement with the reference on the same pool.

namespace {

void expect_agrees(const BlockPool& pool, const Volume& vol, const TransferFunction& tf,
                   const Camera& cam, const RenderSettings& s, const char* what) {
    FastRenderer fr(pool);
    const Image ref = render_reference(vol, tf, cam, s);
    for (SkipMethod skip : {SkipMethod::Dda, SkipMethod::Embree}) {
        FastOptions o = fast(InterblockMode::Max, true);
        o.skip = skip;
        const Image fast_img = fr.render(tf, cam, s, o);
        EXPECT_TRUE(all_finite(fast_img)) << what << " " << skip_method_name(skip);
        const ImageDiff d = compare_images(fast_img, ref);
        EXPECT_LT(d.delta_e_rms, 0.5) << what << " " << skip_method_name(skip);
        EXPECT_EQ(d.delta_e6, 0.0) << what << " " << skip_method_name(skip);
    }
}

}  // namespace

TEST(FastRendererHardCases, RaysAlongBlockFacesAndAxes) {
    const FvbReader r(body().path);
    const auto pool = full_pool(r);
    const VolumeGeometry& g = r.geometry();
    const TransferFunction tf = TransferFunction::preset("bone");
    // Orthographic views along each axis, pixel spacing = voxel spacing and the central ray
    // through index (15.5, 15.5, 15.5): every ray runs between voxel centres, many exactly
    // along block faces and edges.
    for (int axis = 0; axis < 3; ++axis) {
        Camera cam;
        const Vec3d target = g.index_to_patient({15.5, 15.5, 15.5});
        Vec3d dir{0, 0, 0};
        dir[axis] = 1;
        cam.target = target;
        cam.eye = target - dir * 1000.0;
        cam.up = axis == 2 ? Vec3d{0, 1, 0} : Vec3d{0, 0, 1};
        const int n = 33;
        cam.view_height_mm = n * (axis == 2 ? g.spacing.y : g.spacing.z);
        RenderSettings s = settings(n, n);
        s.shade = true;
        expect_agrees(*pool, body().volume, tf, cam, s,
                      axis == 0   ? "x rays"
                      : axis == 1 ? "y rays"
                                  : "z rays");
    }
}

TEST(FastRendererHardCases, RaysAlmostAlongBlockFaces) {
    // Orbit cameras at azimuth 180 or 270 give directions whose x or y part is about 1e-16
    // (sin 180°, cos 270° in double), and an odd image puts its central ray through the
    // volume's centre, which lies on a block face when the volume is 32 voxels wide. Such a
    // ray starts its DDA in whichever cell rounding picks and may cross the face "behind" its
    // entry point: it must not step back in t and sample outside the volume.
    const FvbReader r(body().path);
    const auto pool = full_pool(r);
    const VolumeGeometry& g = r.geometry();
    const TransferFunction tf = TransferFunction::preset("skin");
    for (double eps : {1e-16, -1e-16, 1e-17, -1e-17, 1e-18, -1e-18, -1e-9})
        for (int axis = 0; axis < 2; ++axis) {
            Camera cam;
            cam.target = g.index_to_patient({15.5, 15.5, 15.5});
            Vec3d dir{eps, eps, 1};
            dir[axis] = 1;
            cam.eye = cam.target - normalize(dir) * 1000.0;
            cam.up = Vec3d{0, 0, 1};
            cam.view_height_mm = 33 * g.spacing.z;
            char what[64];
            std::snprintf(what, sizeof what, "eps %g axis %d", eps, axis);
            expect_agrees(*pool, body().volume, tf, cam, settings(33, 33), what);
        }
    // The orbit cameras themselves, over a volume 64 voxels wide at 1 mm, whose centre lies
    // on a block face in x and y; an odd image puts its middle column on that face.
    PhantomSpec spec;
    spec.dims = {64, 64, 48};
    spec.spacing = {1, 1, 1};
    const Packed p = pack(make_body_phantom(spec), "face64");
    const FvbReader r64(p.path);
    const auto pool64 = full_pool(r64);
    for (double az : {180.0, 270.0})
        for (double el : {30.0, 45.0, 89.0}) {
            const Camera cam = Camera::orbit(r64.geometry(), az, el);
            char what[64];
            std::snprintf(what, sizeof what, "orbit azimuth %g elevation %g", az, el);
            expect_agrees(*pool64, p.volume, tf, cam, settings(61, 61), what);
        }
}

TEST(FastRendererHardCases, CameraInsideAndGrazingRays) {
    const FvbReader r(body().path);
    const auto pool = full_pool(r);
    const VolumeGeometry& g = r.geometry();
    const TransferFunction tf = TransferFunction::preset("skin");
    Camera inside;
    inside.eye = g.index_to_patient({32, 28, 75});
    inside.target = g.index_to_patient({32, 60, 80});
    inside.perspective = true;
    inside.fov_deg = 90;
    expect_agrees(*pool, body().volume, tf, inside, settings(48, 48), "camera inside");
    // Grazing: an orthographic view whose rays meet the top face at about 1°.
    Camera graze;
    graze.target = g.index_to_patient({32, 28, 149.4});
    graze.eye = graze.target + Vec3d{0, -1000, 1000 * std::tan(1.0 * 3.14159265 / 180)};
    graze.view_height_mm = 100;
    expect_agrees(*pool, body().volume, tf, graze, settings(48, 48), "grazing");
}

TEST(FastRendererHardCases, ThinAnisotropicAndOddVolumes) {
    const TransferFunction tf({{0, {1, 0.8, 0.6}, 0},
                               {400, {1, 0.8, 0.6}, 0},
                               {400, {1, 1, 1}, 1},
                               {2000, {1, 1, 1}, 1}});
    struct Case {
        Vec3i dims;
        Vec3d spacing;
        const char* what;
    } cases[] = {{{40, 37, 1}, {1, 1, 1}, "one voxel thick"},
                 {{33, 17, 19}, {0.3, 0.3, 5}, "0.3x0.3x5 mm"},
                 {{17, 1, 21}, {1, 1, 1}, "one voxel in y"}};
    for (const Case& c : cases) {
        const Packed p =
            pack(make_sphere_phantom(c.dims, c.spacing, 0.35 * c.dims.x * c.spacing.x), c.what);
        const FvbReader r(p.path);
        const auto pool = full_pool(r);
        for (double az : {0.0, 90.0})
            for (double el : {0.0, 60.0}) {
                const Camera cam = Camera::orbit(r.geometry(), az, el);
                // Opacity steps to 1: the TF jumps from 0 to fully opaque at 400.
                expect_agrees(*pool, p.volume, tf, cam, settings(40, 40), c.what);
            }
    }
}

TEST(FastRendererHardCases, SparseBlocksAcrossEmptySpaceAreAllMet) {
    // Small bright specks in a few blocks of an empty 6 x 6 x 6-block volume: the DDA leaps
    // over the empty cubes between them in every octant of directions, and a leap that ends a
    // ray, or lands two blocks too far, loses a speck (a pixel far off the reference). One
    // block too far skips only a block needed for the blend band beside a speck, which this
    // cannot see: ray_traverse_test.cpp checks the blocks entered themselves.
    VolumeGeometry g;
    g.dims = {96, 90, 93};
    g.spacing = {1, 1, 1.25};
    Volume v(g, VoxelType::Int16, "specks");
    v.modality = "CT";
    v.units = "HU";
    for (size_t n = 0; n < v.voxel_count(); ++n) v.set_physical(n, -1000);
    std::mt19937 rng(11);
    for (int speck = 0; speck < 14; ++speck) {
        const int x0 = std::uniform_int_distribution<int>(1, g.dims.x - 5)(rng);
        const int y0 = std::uniform_int_distribution<int>(1, g.dims.y - 5)(rng);
        const int z0 = std::uniform_int_distribution<int>(1, g.dims.z - 5)(rng);
        for (int k = z0; k < z0 + 4; ++k)
            for (int j = y0; j < y0 + 4; ++j)
                for (int i = x0; i < x0 + 4; ++i) v.set_physical(v.index(i, j, k), 1000);
    }
    const Packed p = pack(std::move(v), "specks");
    const FvbReader r(p.path);
    const auto pool = full_pool(r);
    const TransferFunction tf({{-1000, {1, 1, 1}, 0},
                               {300, {1, 1, 1}, 0},
                               {301, {1, 0.9, 0.8}, 0.9},
                               {2000, {1, 0.9, 0.8}, 0.9}});
    // Oblique views in the eight octants, and views along the axes, whose rays leave a cube
    // through the face where the speck's block lies.
    for (double az : {20.0, 110.0, 200.0, 290.0})
        for (double el : {-35.0, 40.0})
            expect_agrees(*pool, p.volume, tf, Camera::orbit(r.geometry(), az, el),
                          settings(64, 64), "specks, oblique");
    for (double az : {0.0, 90.0, 180.0, 270.0})
        expect_agrees(*pool, p.volume, tf, Camera::orbit(r.geometry(), az, 0), settings(64, 64),
                      "specks, along an axis");
}

}  // namespace fathom
