// The block significance s(λ) computed many blocks at once (SIMD across blocks, in float)
// against the one-block form and against the formula worked out in double.
#include "render_test_util.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/color.h>
#include <fathom/render/lod.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace fathom {

namespace {

/// block_significance's formula (lod.h) in double, from the same histogram sums.
std::array<double, 5> significance_in_double(const BlockMeta& m, const PerceptualTf& tstar) {
    PerceptualTf::PerturbationRow row[3];
    for (int j = 0; j < 3; ++j) row[j] = tstar.perturbation_row(m.error_rms[j + 1]);
    const PerceptualTf::HistogramTerms t = tstar.histogram_terms(m, row);
    std::array<double, 5> s{};
    s[0] = std::sqrt(t.spread / double(kBlockVoxels));
    if (t.count > 0) {
        const Vec3d d =
            linear_rgb_to_luv(tstar.seen(t.extinction / t.count, t.emission * (1.0 / t.count))) - t.mean_seen;
        s[0] = std::max(s[0], length(d));
    }
    auto energy = [&](int li) {
        const double n = kBlockLevels[li];
        return double(m.detail_rms[li]) * m.detail_rms[li] * (kBlockVoxels - n * n * n);
    };
    const double e1 = energy(0);
    for (int j = 0; j < 3; ++j) {
        const double share = e1 > 0 ? s[0] * std::sqrt(energy(j + 1) / e1) : 0.0;
        double p = std::sqrt(t.moved[j] * row[j].factor / double(kBlockVoxels));
        if (!std::isfinite(p)) p = 0;
        s[size_t(j + 1)] = std::min(std::sqrt(share * std::min(share, p)), s[size_t(j)]);
    }
    for (size_t li = 1; li < 4; ++li) s[li] /= std::sqrt(double(kBlockLevels[li]));  // a ray's average
    return s;
}

}  // namespace

TEST(LodSignificance, BatchesMatchOneBlockAtATimeAndTheFormulaInDouble) {
    const std::string path = test::packed_phantom({64, 56, 160}, {7.5, 7.5, 12},
                                                  test::scratch_dir("lod_significance") + "/body.fvb");
    const FvbReader r(path);
    const Vec3d sp = r.geometry().spacing;
    size_t compared = 0;
    for (const char* preset : {"bone", "skin", "bodybag"}) {
        const TransferFunction tf = TransferFunction::preset(preset);
        const auto [lo, hi] = tf_span(tf, r.value_range());
        const PerceptualTf tstar(tf, lo, hi, 1024, 16.0 * (sp.x + sp.y + sp.z) / 3.0);
        // Blocks that are not all one value (the others have s = 0 throughout).
        std::vector<const BlockMeta*> metas;
        for (size_t b = 0; b < r.block_count(); ++b)
            if (r.meta(b).max > r.meta(b).min) metas.push_back(&r.meta(b));
        ASSERT_GT(metas.size(), 100u) << preset;
        // Every batch size from 1 (a partial SIMD batch) to 17 (full batches and a tail).
        for (size_t n = 1; n <= 17; ++n) {
            std::vector<std::array<double, 5>> out(metas.size());
            for (size_t first = 0; first < metas.size(); first += n)
                block_significance(metas.data() + first, std::min(n, metas.size() - first), tstar,
                                   out.data() + first);
            for (size_t i = 0; i < metas.size(); ++i) {
                // Lanes are independent: the same values whichever batch and lane a block is in.
                ASSERT_EQ(out[i], block_significance(*metas[i], tstar)) << preset << " batch " << n << " block " << i;
                if (n > 1) continue;
                const std::array<double, 5> want = significance_in_double(*metas[i], tstar);
                for (size_t li = 0; li < 5; ++li)
                    EXPECT_NEAR(out[i][li], want[li], 1e-4 * std::max(1.0, want[li]))
                        << preset << " block " << i << " level index " << li;
                ++compared;
            }
        }
        // A block that matters: the TF sees it (the test is not all zeros).
        EXPECT_TRUE(std::any_of(metas.begin(), metas.end(), [&](const BlockMeta* m) {
            return block_significance(*m, tstar)[0] > 1.0;
        })) << preset;
    }
    EXPECT_GT(compared, 300u);
}

TEST(LodSignificance, HistogramLanesAreTheOneBlockSumsBitForBit) {
    const std::string path = test::packed_phantom({64, 56, 160}, {7.5, 7.5, 12},
                                                  test::scratch_dir("lod_significance") + "/lanes.fvb");
    const FvbReader r(path);
    size_t compared = 0;
    for (const char* preset : {"bone", "skin", "bodybag"}) {
        const TransferFunction tf = TransferFunction::preset(preset);
        const auto [lo, hi] = tf_span(tf, r.value_range());
        const PerceptualTf tstar(tf, lo, hi, 1024, 40.0);
        std::vector<const BlockMeta*> metas;
        for (size_t b = 0; b < r.block_count(); ++b)
            if (r.meta(b).max > r.meta(b).min) metas.push_back(&r.meta(b));
        // Blocks in lanes 0–3 in a rotating order, so every block meets every lane.
        for (size_t first = 0; first + 4 <= metas.size(); ++first) {
            const BlockMeta* group[4];
            for (size_t l = 0; l < 4; ++l) group[l] = metas[first + (l + first) % 4];
            PerceptualTf::HistogramLanes lanes;
            tstar.histogram_lanes(group, lanes);
            for (size_t l = 0; l < 4; ++l) {
                const BlockMeta& m = *group[l];
                PerceptualTf::PerturbationRow row[3];
                for (int j = 0; j < 3; ++j) row[j] = tstar.perturbation_row(m.error_rms[j + 1]);
                const PerceptualTf::HistogramTerms t = tstar.histogram_terms(m, row);
                ASSERT_EQ(lanes.spread[l], float(t.spread)) << preset << " lane " << l;
                ASSERT_EQ(lanes.count[l], float(t.count));
                ASSERT_EQ(lanes.extinction[l], float(t.extinction));
                for (int c = 0; c < 3; ++c) {
                    ASSERT_EQ(lanes.moved[c][l], float(t.moved[c])) << preset << " row " << c;
                    ASSERT_EQ(lanes.factor[c][l], float(row[c].factor));
                    ASSERT_EQ(lanes.emission[c][l], float(t.emission[c]));
                    ASSERT_EQ(lanes.mean_seen[c][l], float(t.mean_seen[c]));
                }
                ++compared;
            }
        }
    }
    EXPECT_GT(compared, 1000u);
}

}  // namespace fathom
