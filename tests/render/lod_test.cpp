// TF-driven LOD selection and the block pool: budget, culling, determinism, and image error.
#include "render_test_util.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/phantom.h>
#include <fathom/core/volume_io.h>
#include <fathom/render/block_pool.h>
#include <fathom/render/compare.h>
#include <fathom/render/lod.h>
#include <fathom/render/reference_renderer.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <queue>
#include <random>
#include <thread>
#include <tuple>

namespace fathom {

namespace {

struct Packed {
    Volume volume;
    std::string path;
};

/// A body phantom of these dimensions and spacing, packed into scratch folder `dir`.
Packed packed_phantom(Vec3i dims, Vec3d spacing, const std::string& dir) {
    PhantomSpec spec;
    spec.dims = dims;
    spec.spacing = spacing;
    Packed r{make_body_phantom(spec), test::scratch_dir(dir) + "/body.fvb"};
    pack_volume(r.volume, r.path);
    return r;
}

const Packed& body() {
    static const Packed p = packed_phantom({64, 56, 160}, {7.5, 7.5, 12}, "lod");
    return p;
}

using test::select;
using test::settings;

}  // namespace

TEST(Lod, ParsesBudgetsAndStrategies) {
    EXPECT_EQ(parse_budget("64MiB"), size_t(64) << 20);
    EXPECT_EQ(parse_budget("512KiB"), size_t(512) << 10);
    EXPECT_EQ(parse_budget("1GiB"), size_t(1) << 30);
    EXPECT_EQ(parse_budget("1000"), 1000u);
    EXPECT_THROW(parse_budget("64 parsecs"), Error);
    EXPECT_THROW(parse_budget("-5MiB"), Error);
    EXPECT_EQ(parse_lod_strategy("rece"), LodStrategy::RecE);
    EXPECT_THROW(parse_lod_strategy("best"), Error);
}

TEST(Lod, PoolNeverExceedsTheBudgetOverRandomTfsAndCameras) {
    const FvbReader r(body().path);
    BlockPool pool(r);
    std::mt19937 rng(17);
    const size_t raw = r.geometry().voxel_count() * 2;
    for (int i = 0; i < 25; ++i) {
        const double a = -900 + double(rng() % 2000), w = 20 + double(rng() % 600);
        const TransferFunction tf({{a, {1, 0.8, 0.6}, 0.0}, {a + w, {1, 1, 1}, double(rng() % 100) / 100}});
        const size_t budget = raw / (2 + rng() % 100);
        const LodStrategy strat = LodStrategy(rng() % 3);
        LodSelection sel;
        try {
            sel = select(r, tf, strat, budget);
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ErrorCode::OutOfBudget);
            continue;
        }
        pool.apply(sel);
        ASSERT_LE(pool.resident_bytes(), budget) << "step " << i;
        ASSERT_EQ(pool.resident_bytes(), sel.resident_bytes);
        // Each block's kept sample range is the range of the samples it holds now.
        ASSERT_EQ(r.stored_type(), VoxelType::Int16);
        for (size_t b = 0; b < r.block_count(); ++b) {
            const auto range = pool.sample_ranges()[b];
            const int n = pool.level(b);
            if (n == 0) {
                ASSERT_TRUE(range[0] > range[1]) << "block " << b << " step " << i;
                continue;
            }
            const auto* v = static_cast<const int16_t*>(pool.block_samples(b));
            const auto [lo, hi] = std::minmax_element(v, v + n * n * n);
            ASSERT_EQ(range[0], float(pool.rescale().to_physical(*lo)))
                << "block " << b << " step " << i;
            ASSERT_EQ(range[1], float(pool.rescale().to_physical(*hi)))
                << "block " << b << " step " << i;
        }
        if (i % 5 == 0) {  // a frame from a random camera stays finite
            const Image img = render_reference(pool, tf, Camera::orbit(r.geometry(), rng() % 360, 0), settings(16, 16));
            for (float v : img.rgba) ASSERT_TRUE(std::isfinite(v));
        }
        // The incrementally updated pool holds exactly what a fresh pool would.
        BlockPool fresh(r);
        fresh.apply(sel);
        const Vec3i d = r.geometry().dims;
        for (int k = 0; k < d.z; k += 3)
            for (int j = 0; j < d.y; j += 2)
                for (int x = 0; x < d.x; ++x)
                    ASSERT_EQ(pool.voxel(x, j, k), fresh.voxel(x, j, k)) << "step " << i;
    }
}

TEST(Lod, ClassesAreConservativeForAnyTf) {
    // Empty only where the TF is transparent over the block's whole value range, flat only
    // where it is constant there (the exact tests), for TFs whose first visible value falls
    // anywhere in the data's range, so that the pass which skips the blocks wholly below it
    // is checked at every cut.
    const FvbReader r(body().path);
    std::mt19937 rng(5);
    size_t below = 0;  // empty blocks wholly below the TF's first point
    for (int i = 0; i < 40; ++i) {
        const double w = 1 + double(rng() % 400);
        // Every other TF starts just below some block's max, so that the block's max lands
        // in the TF's first visible bin: the edge of the skipped set.
        const BlockMeta& edge = r.meta(rng() % r.block_count());
        const double a = i % 2 ? edge.max - 1e-4 * w : -1100 + double(rng() % 2600);
        std::vector<TfPoint> points{{a, {1, 0.8, 0.6}, 0.0}, {a + w, {1, 1, 1}, 0.1 + double(rng() % 90) / 100}};
        if (i % 3 == 0) points.push_back({a + w + double(rng() % 300), {1, 1, 1}, 0.0});  // a band
        const TransferFunction tf(points);
        const LodSelection sel = select(r, tf, LodStrategy::Tf, size_t(1) << 30);
        for (size_t b = 0; b < r.block_count(); ++b) {
            const BlockMeta& m = r.meta(b);
            if (sel.klass[b] == BlockClass::Empty) {
                ASSERT_TRUE(tf.transparent_over(m.min, m.max)) << "TF " << i << " block " << b;
                below += m.max < a;
            }
            if (sel.klass[b] == BlockClass::Flat) {
                ASSERT_TRUE(tf.constant_over(m.min, m.max)) << "TF " << i << " block " << b;
            }
        }
        size_t empty = 0;
        for (BlockClass c : sel.klass) empty += c == BlockClass::Empty;
        EXPECT_EQ(empty, sel.empty_blocks);
    }
    EXPECT_GT(below, 0u);
}

TEST(Lod, EmptyBlocksAreNeverDecoded) {
    const FvbReader r(body().path);
    BlockPool pool(r);
    const TransferFunction bone = TransferFunction::preset("bone");
    const LodSelection sel = select(r, bone, LodStrategy::Tf, size_t(1) << 30);
    ASSERT_GT(sel.empty_blocks, r.block_count() / 4);  // bone leaves most blocks empty
    pool.apply(sel);
    size_t resident = 0;
    for (size_t b = 0; b < r.block_count(); ++b) {
        if (sel.klass[b] == BlockClass::Empty) {
            EXPECT_EQ(pool.level(b), 0);
        }
        resident += pool.level(b) != 0;
    }
    EXPECT_EQ(pool.decode_calls(), r.block_count() - sel.empty_blocks);
    EXPECT_EQ(resident, r.block_count() - sel.empty_blocks);
    // Re-applying the same selection decodes nothing.
    const BlockPool::Update again = pool.apply(sel);
    EXPECT_EQ(again.decoded_blocks, 0u);
    EXPECT_EQ(pool.decode_calls(), r.block_count() - sel.empty_blocks);
}

TEST(Lod, SmallTfChangeDecodesOnlyChangedBlocks) {
    const FvbReader r(body().path);
    BlockPool pool(r);
    const size_t budget = r.geometry().voxel_count() * 2 / 10;
    const LodSelection a = select(r, TransferFunction::preset("bone"), LodStrategy::Tf, budget);
    pool.apply(a);
    const TransferFunction shifted({{220, {1, 1, 1}, 0.0}, {720, {1, 1, 1}, 0.8}});
    const LodSelection b = select(r, shifted, LodStrategy::Tf, budget);
    size_t changed = 0;
    for (size_t i = 0; i < r.block_count(); ++i) changed += a.level[i] != b.level[i] && b.level[i] != 0;
    const BlockPool::Update up = pool.apply(b);
    EXPECT_EQ(up.decoded_blocks, changed);
    EXPECT_LT(changed, r.block_count() - b.empty_blocks);
}

TEST(Lod, FlatBlocksAtOneVoxelRenderIdentically) {
    const FvbReader r(body().path);
    // A TF that is constant over every value in the volume: every block is flat.
    const TransferFunction flat({{-5000, {0.3, 0.5, 0.7}, 0.02}, {10000, {0.3, 0.5, 0.7}, 0.02}});
    const LodSelection sel = select(r, flat, LodStrategy::Tf, size_t(1) << 30);
    EXPECT_EQ(sel.flat_blocks, r.block_count());
    EXPECT_EQ(sel.blocks_per_level[0], r.block_count());
    BlockPool pool(r);
    pool.apply(sel);
    const Camera cam = Camera::orbit(r.geometry(), 30, 10);
    const Image a = render_reference(pool, flat, cam, settings(40, 60));
    const Image b = render_reference(body().volume, flat, cam, settings(40, 60));
    EXPECT_EQ(compare_images(a, b).delta_e_max, 0.0);
}

TEST(Lod, UnlimitedBudgetMatchesFullResolution) {
    const FvbReader r(body().path);
    const Camera cam = Camera::orbit(r.geometry(), 0, 0);
    for (const char* preset : {"bone", "skin"}) {
        const TransferFunction tf = TransferFunction::preset(preset);
        const Image full = render_reference(body().volume, tf, cam, settings(48, 96));
        for (LodStrategy s : {LodStrategy::RecE, LodStrategy::Uni}) {
            // Without culling every block is at 16: the same voxels, the same image.
            BlockPool pool(r);
            pool.apply(select(r, tf, s, size_t(1) << 32));
            EXPECT_EQ(compare_images(render_reference(pool, tf, cam, settings(48, 96)), full).delta_e_max, 0.0)
                << preset;
        }
        // The TF strategy culls empty blocks (they count as their mean where a neighbour
        // interpolates into them), so agreement is close, not exact.
        BlockPool pool(r);
        pool.apply(select(r, tf, LodStrategy::Tf, size_t(1) << 32));
        const ImageDiff d = compare_images(render_reference(pool, tf, cam, settings(48, 96)), full);
        EXPECT_LT(d.delta_e_rms, 1.0) << preset;
    }
}

TEST(Lod, FullResolutionReferenceReadsThePoolInPlace) {
    // 64 × 56 × 160: the y edge blocks hold 8 of 16 rows, the rest is padding.
    const FvbReader r(body().path);
    BlockPool pool(r);
    pool.apply(select(r, TransferFunction::preset("bone"), LodStrategy::Uni, size_t(1) << 32));
    for (const char* preset : {"bone", "skin"}) {
        const TransferFunction tf = TransferFunction::preset(preset);
        for (int azimuth : {0, 35, 90}) {
            const Camera cam = Camera::orbit(r.geometry(), azimuth, 20);
            const Image full = render_reference(body().volume, tf, cam, settings(48, 96));
            const Image in_place = render_reference_full(pool, tf, cam, settings(48, 96));
            // The same voxels through the same interpolation: the same floats.
            ASSERT_EQ(in_place.rgba, full.rgba) << preset << " azimuth " << azimuth;
            // And what the interblock sampler makes of the same pool.
            EXPECT_EQ(compare_images(render_reference(pool, tf, cam, settings(48, 96)), in_place)
                          .delta_e_max,
                      0.0)
                << preset << " azimuth " << azimuth;
        }
    }
    // A pool with a block below 16 (tf culls the empty ones) is refused, naming a block.
    const TransferFunction bone = TransferFunction::preset("bone");
    pool.apply(select(r, bone, LodStrategy::Tf, size_t(1) << 32));
    try {
        render_reference_full(pool, bone, Camera::orbit(r.geometry(), 0, 0), settings(8, 8));
        FAIL() << "a culled pool was rendered as full resolution";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ErrorCode::InvalidArgument);
        EXPECT_NE(std::string(e.what()).find("block"), std::string::npos) << e.what();
    }
}

TEST(Lod, SelectionIsDeterministic) {
    const FvbReader r(body().path);
    const TransferFunction tf = TransferFunction::preset("skin");
    const size_t budget = r.geometry().voxel_count() * 2 / 30;
    const LodSelection a = select(r, tf, LodStrategy::Tf, budget);
    const LodSelection b = select(r, tf, LodStrategy::Tf, budget);
    EXPECT_EQ(a.level, b.level);
    EXPECT_EQ(a.resident_bytes, b.resident_bytes);
}

TEST(Lod, KeptGainsFollowTheReaderTheTfAndTheStrategy) {
    // The per-block gains are kept between calls (per thread) while the reader, the TF and
    // the strategy stay the same. After calls on other readers, TFs or strategies, and into a
    // reused selection, every selection must equal one made afresh in a new thread.
    const FvbReader a(body().path);
    const FvbReader b(test::packed_phantom({40, 48, 72}, {9, 9, 20}, test::scratch_dir("lod") + "/other.fvb"));
    const TransferFunction bone = TransferFunction::preset("bone"), skin = TransferFunction::preset("skin");
    std::vector<TfPoint> moved = bone.points();
    moved[1].value += 40;
    const TransferFunction bone_moved(moved, bone.reference_step_mm());
    struct Call {
        const FvbReader* reader;
        const TransferFunction* tf;
        LodStrategy strategy;
    };
    const Call calls[] = {{&a, &bone, LodStrategy::Tf},       {&b, &bone, LodStrategy::Tf},
                          {&a, &bone, LodStrategy::Tf},       {&a, &skin, LodStrategy::Tf},
                          {&a, &skin, LodStrategy::RecE},     {&a, &skin, LodStrategy::Tf},
                          {&a, &bone_moved, LodStrategy::Tf}, {&a, &bone, LodStrategy::Uni},
                          {&b, &skin, LodStrategy::RecE},     {&a, &bone, LodStrategy::Tf}};
    LodSelection reused;
    for (const Call& c : calls) {
        LodOptions o;
        o.strategy = c.strategy;
        o.budget_bytes = c.reader->geometry().voxel_count() * 2 / 20;
        select_lod(*c.reader, *c.tf, o, reused);
        LodSelection fresh;
        std::thread([&] { fresh = select_lod(*c.reader, *c.tf, o); }).join();
        EXPECT_EQ(reused.level, fresh.level) << lod_strategy_name(c.strategy);
        EXPECT_EQ(reused.klass, fresh.klass);
        EXPECT_EQ(reused.resident_bytes, fresh.resident_bytes);
        EXPECT_EQ(reused.blocks_per_level, fresh.blocks_per_level);
        EXPECT_EQ(reused.empty_blocks, fresh.empty_blocks);
    }
    // And the calls differ where they should: moving the TF's ramp changes the levels at some
    // budget between 10:1 and 80:1.
    bool differ = false;
    for (size_t ratio : {10, 20, 40, 80}) {
        const size_t budget = a.geometry().voxel_count() * 2 / ratio;
        differ |= select(a, bone, LodStrategy::Tf, budget).level != select(a, bone_moved, LodStrategy::Tf, budget).level;
    }
    EXPECT_TRUE(differ);
}

TEST(Lod, SelectionEqualsTheGreedyHeapOfTheThesis) {
    // An independent, literal version of DESIGN.md's queue: a max-heap of upgrade steps keyed by
    // Δsignificance/Δbytes (ties to the lower block), popped until the next step does not fit.
    const FvbReader r(body().path);
    int compared = 0;
    for (const char* preset : {"bone", "skin", "bodybag"}) {
        const TransferFunction tf = TransferFunction::preset(preset);
        for (double ratio : {8.0, 30.0, 100.0}) {
            const size_t budget = size_t(double(r.geometry().voxel_count() * 2) / ratio);
            LodSelection sel;
            try {
                sel = select(r, tf, LodStrategy::Tf, budget);
            } catch (const Error&) {
                continue;
            }
            const auto [lo, hi] = tf_span(tf, r.value_range());
            const Vec3d sp = r.geometry().spacing;
            const PerceptualTf tstar(tf, lo, hi, 1024, 16.0 * (sp.x + sp.y + sp.z) / 3.0);
            const size_t bytes[5] = {2, 16, 128, 1024, 8192};
            std::vector<uint8_t> level(r.block_count(), 0);
            std::vector<std::array<double, 5>> sig(r.block_count());
            // Keys in float, as the selection keeps them: the gain s(λ_i) − s(λ_{i+1}) times
            // 1 / the step's bytes, rounded to float.
            auto key_of = [&](size_t b, int from) {
                return float((sig[b][size_t(from)] - sig[b][size_t(from + 1)]) *
                             (1.0 / double(bytes[from + 1] - bytes[from])));
            };
            using Entry = std::tuple<float, long, int>;  // key, −block, from
            std::priority_queue<Entry> heap;
            size_t resident = 0;
            for (size_t b = 0; b < r.block_count(); ++b) {
                if (sel.klass[b] == BlockClass::Empty) continue;
                level[b] = 1;
                resident += bytes[0];
                if (sel.klass[b] == BlockClass::Flat) continue;
                sig[b] = block_significance(r.meta(b), tstar);
                heap.emplace(key_of(b, 0), -long(b), 0);
            }
            while (!heap.empty()) {
                const auto [key, nb, from] = heap.top();
                heap.pop();
                const size_t b = size_t(-nb);
                if (resident + bytes[from + 1] - bytes[from] > budget) break;
                resident += bytes[from + 1] - bytes[from];
                level[b] = uint8_t(kBlockLevels[from + 1]);
                if (from + 1 < 4) heap.emplace(key_of(b, from + 1), nb, from + 1);
            }
            EXPECT_EQ(sel.level, level) << preset << " " << ratio << ":1";
            EXPECT_EQ(sel.resident_bytes, resident);
            ++compared;
        }
    }
    EXPECT_GE(compared, 6);
}

TEST(Lod, ViewTermSparesBlocksOutsideTheView) {
    const FvbReader r(body().path);
    const TransferFunction tf = TransferFunction::preset("skin");
    const size_t budget = size_t(1) << 30;  // room for everything: only the weights matter
    LodOptions o;
    o.budget_bytes = budget;
    const LodSelection plain = select_lod(r, tf, o);
    // A camera zoomed 4× on the head: blocks outside the view stay at one voxel.
    const Camera cam = Camera::orbit(r.geometry(), 0, 0, 4.0);
    o.camera = &cam;
    o.width = o.height = 64;
    const LodSelection viewed = select_lod(r, tf, o);
    EXPECT_LE(viewed.resident_bytes, plain.resident_bytes);
    const Vec3d f = normalize(cam.target - cam.eye), rt = normalize(cross(f, cam.up)), up = cross(rt, f);
    size_t outside = 0;
    for (size_t b = 0; b < r.block_count(); ++b) {
        const Vec3i org = r.grid().origin(b);
        const Vec3d c = r.geometry().index_to_patient(Vec3d(org.x + 8, org.y + 8, org.z + 8));
        const double margin = 0.5 * length(Vec3d(16, 16, 16) * r.geometry().spacing);
        const bool out = std::abs(dot(c - cam.eye, up)) > cam.view_height_mm / 2 + margin ||
                         std::abs(dot(c - cam.eye, rt)) > cam.view_height_mm / 2 + margin;
        if (out && viewed.level[b]) {
            EXPECT_EQ(viewed.level[b], 1) << "block " << b;
            ++outside;
        }
    }
    EXPECT_GT(outside, 0u);
}

TEST(Lod, PerspectiveViewTermSparesBlocksBehindTheEye) {
    // The eye inside the body, looking towards the head: the blocks wholly behind it get no
    // upgrades, those ahead do, with the occlusion term's rays fanning out from the eye.
    const FvbReader r(body().path);
    const TransferFunction tf = TransferFunction::preset("skin");
    Camera cam;
    cam.eye = r.geometry().centre();
    cam.target = cam.eye + Vec3d(0, 0, 100);
    cam.up = {0, 1, 0};
    cam.perspective = true;
    cam.fov_deg = 60;
    LodOptions o;
    o.budget_bytes = size_t(1) << 30;  // room for everything: only the weights matter
    o.camera = &cam;
    o.width = o.height = 64;
    const LodSelection sel = select_lod(r, tf, o);
    EXPECT_LE(sel.resident_bytes, o.budget_bytes);
    const Vec3d fwd = normalize(cam.target - cam.eye);
    size_t behind = 0, ahead = 0;
    for (size_t b = 0; b < r.block_count(); ++b) {
        if (sel.level[b] == 0) continue;
        const Vec3i org = r.grid().origin(b);
        const Vec3d c = r.geometry().index_to_patient(Vec3d(org.x + 7.5, org.y + 7.5, org.z + 7.5));
        const double radius = 0.5 * length(Vec3d(16, 16, 16) * r.geometry().spacing);
        const double depth = dot(c - cam.eye, fwd);
        if (depth + radius < 0) {
            EXPECT_EQ(sel.level[b], 1) << "block " << b << " lies behind the eye";
            ++behind;
        } else if (depth > radius && sel.level[b] > 1) {
            ++ahead;
        }
    }
    EXPECT_GT(behind, 0u);
    EXPECT_GT(ahead, 0u);
}

TEST(Lod, OcclusionSparesBlocksBehindAnOpaqueWall) {
    // Along y (the anterior view looks from −y): tissue, an opaque wall, the same tissue
    // again, air. Seen from the front the second layer is hidden, from the back the first.
    VolumeGeometry g;
    g.dims = {64, 64, 32};
    Volume v(g, VoxelType::Int16);
    std::mt19937 rng(3);
    for (int k = 0; k < 32; ++k)
        for (int j = 0; j < 64; ++j)
            for (int i = 0; i < 64; ++i) {
                const int layer = j / 16;
                const double tissue = 100 + 25 * std::sin(0.7 * i + 0.3 * k) + double(rng() % 80);
                v.set_physical(v.index(i, j, k), layer == 1 ? 2000 : layer == 3 ? -1000 : tissue);
            }
    const std::string path = test::scratch_dir("wall") + "/wall.fvb";
    pack_volume(v, path);
    const FvbReader r(path);
    const TransferFunction tf(
        {{0, {1, 0.7, 0.6}, 0.0}, {250, {1, 0.9, 0.8}, 0.3}, {1500, {1, 1, 1}, 1.0}});
    LodOptions o;
    // 24 non-empty blocks at one voxel, and one tissue layer's 8 blocks at 16³: room for
    // one layer, not both.
    o.budget_bytes = 24 * 2 + 8 * (16 * 16 * 16 - 1) * 2;
    auto layer_levels = [&](const LodSelection& sel, int layer) {
        size_t upgraded = 0, blocks = 0;
        for (size_t b = 0; b < r.block_count(); ++b)
            if (r.grid().coord(b).y == layer) {
                ++blocks;
                upgraded += sel.level[b] > 1;
            }
        EXPECT_EQ(blocks, 8u);
        return upgraded;
    };
    const LodSelection plain = select_lod(r, tf, o);
    EXPECT_GT(layer_levels(plain, 0), 0u);  // without a camera both layers earn levels
    EXPECT_GT(layer_levels(plain, 2), 0u);
    for (const double azimuth : {0.0, 180.0}) {
        const Camera cam = Camera::orbit(r.geometry(), azimuth, 0);
        o.camera = &cam;
        o.width = o.height = 128;
        const LodSelection seen = select_lod(r, tf, o);
        EXPECT_LE(seen.resident_bytes, o.budget_bytes);
        const int front = azimuth == 0 ? 0 : 2, back = 2 - front;
        EXPECT_EQ(layer_levels(seen, back), 0u) << "azimuth " << azimuth;
        EXPECT_EQ(layer_levels(seen, front), 8u) << "azimuth " << azimuth;
        o.occlusion = false;  // the same camera without the occlusion term: both again
        const LodSelection unoccluded = select_lod(r, tf, o);
        EXPECT_GT(layer_levels(unoccluded, back), 0u) << "azimuth " << azimuth;
        o.occlusion = true;
    }
}

TEST(Lod, TooSmallBudgetSaysWhatWouldWork) {
    const FvbReader r(body().path);
    try {
        select(r, TransferFunction::preset("skin"), LodStrategy::Tf, 100);
        ADD_FAILURE();
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ErrorCode::OutOfBudget);
        EXPECT_NE(std::string(e.what()).find("at least"), std::string::npos) << e.what();
    }
}

namespace {
/// A 128×128×320 body phantom (3.6×3.6×6 mm), packed once.
const Packed& torso() {
    static const Packed p = packed_phantom({128, 128, 320}, {3.6, 3.6, 6}, "p");
    return p;
}

/// ΔE_RMS of each strategy against full resolution at a data-reduction ratio.
std::array<double, 3> strategy_errors(const Volume& vol, const std::string& fvb_path,
                                      const TransferFunction& tf, double ratio) {
    const FvbReader r(fvb_path);
    const Camera cam = Camera::orbit(r.geometry(), 20, 10);
    RenderSettings s = settings(96, 96);
    s.step = {1.0, true};
    const Image full = render_reference(vol, tf, cam, s);
    std::array<double, 3> e{};
    const size_t budget = size_t(double(vol.voxel_count() * voxel_bytes(r.stored_type())) / ratio);
    int i = 0;
    for (LodStrategy st : {LodStrategy::Tf, LodStrategy::RecE, LodStrategy::Uni}) {
        BlockPool pool(r);
        pool.apply(select(r, tf, st, budget));
        e[size_t(i++)] = compare_images(render_reference(pool, tf, cam, s), full).delta_e_rms;
    }
    return e;
}
}  // namespace

TEST(Lod, TfBeatsRecEAndUniOnPhantom) {
    for (const char* preset : {"bone", "skin", "bodybag"})
        for (double ratio : {10.0, 30.0}) {
            const auto e = strategy_errors(torso().volume, torso().path,
                                           TransferFunction::preset(preset), ratio);
            EXPECT_LT(e[0], e[1]) << preset << " " << ratio << ":1 tf " << e[0] << " rece " << e[1];
            EXPECT_LT(e[0], e[2]) << preset << " " << ratio << ":1 tf " << e[0] << " uni " << e[2];
        }
}

TEST(Lod, OcclusionLowersTheErrorOfOpaqueSurfaces) {
    // Skin and the body bag hide most of the body behind them: the budget the hidden blocks
    // no longer take goes to the surface the view shows. (When written: skin ΔE_RMS 8.66
    // with the term against 9.76 without, bodybag 3.46 against 4.41; at least 5 % is asked.)
    const Volume& v = torso().volume;
    const FvbReader r(torso().path);
    const Camera cam = Camera::orbit(r.geometry(), 20, 10);
    RenderSettings s = settings(96, 96);
    s.step = {1.0, true};
    for (const char* preset : {"skin", "bodybag"}) {
        const TransferFunction tf = TransferFunction::preset(preset);
        const Image full = render_reference(v, tf, cam, s);
        LodOptions o;
        o.budget_bytes = v.voxel_count() * 2 / 30;
        o.camera = &cam;
        o.width = o.height = 96;
        double e[2];
        for (int occluded = 0; occluded < 2; ++occluded) {
            o.occlusion = occluded == 1;
            BlockPool pool(r);
            pool.apply(select_lod(r, tf, o));
            e[occluded] = compare_images(render_reference(pool, tf, cam, s), full).delta_e_rms;
        }
        EXPECT_LT(e[1], 0.95 * e[0])
            << preset << ": with occlusion " << e[1] << ", without " << e[0];
    }
}

TEST(Lod, TfBeatsRecEAndUniOnRealCt) {
    FATHOM_REQUIRE_DATA(path, "lidc_chest_ct_dicom");
    const Volume v = read_volume(path);
    const std::string fvb = test::scratch_dir("ct") + "/ct.fvb";
    pack_volume(v, fvb);
    for (const char* preset : {"bone", "skin", "bodybag"})
        for (double ratio : {10.0, 30.0}) {
            const auto e = strategy_errors(v, fvb, TransferFunction::preset(preset), ratio);
            EXPECT_LT(e[0], e[1]) << preset << " " << ratio << ":1 tf " << e[0] << " rece " << e[1];
            EXPECT_LT(e[0], e[2]) << preset << " " << ratio << ":1 tf " << e[0] << " uni " << e[2];
        }
}

}  // namespace fathom
