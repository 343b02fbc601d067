#include "../../codec/src/block_decode_local.h"
#include "../../codec/src/crc32c_local.h"

#include <fathom/codec/block_codec.h>
#include <fathom/codec/wavelet.h>
#include <fathom/core/isa.h>

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace fathom {

namespace {
std::vector<int32_t> block_of(int kind, std::mt19937& rng) {
    std::vector<int32_t> b(kBlockVoxels);
    for (int i = 0; i < kBlockVoxels; ++i) {
        const int x = i % 16, y = (i / 16) % 16, z = i / 256;
        switch (kind) {
        case 0: b[size_t(i)] = int32_t(rng() % 65536) - 32768; break;       // int16, white noise
        case 1: b[size_t(i)] = (rng() & 1) ? -32768 : 32767; break;          // int16 extremes
        case 2: b[size_t(i)] = int32_t(rng() % 65536); break;                // uint16 full range
        case 3: b[size_t(i)] = (rng() & 1) ? 0 : 65535; break;               // uint16 extremes
        case 4: b[size_t(i)] = int32_t(rng() % 256); break;                  // uint8
        case 5: b[size_t(i)] = (rng() % 500 == 0) ? 3000 : -1000; break;    // air, rare spikes
        default: b[size_t(i)] = 40 * x - 25 * y + 7 * z + int32_t(rng() % 30);  // smooth CT-like
        }
    }
    return b;
}
}  // namespace

TEST(Wavelet, LosslessRoundTripAtEveryTypesExtremes) {
    std::mt19937 rng(7);
    for (int kind = 0; kind < 6; ++kind)
        for (int rep = 0; rep < 20; ++rep) {
            const auto a = block_of(kind, rng);
            auto b = a;
            wavelet_forward_53(b.data());
            wavelet_inverse_53(b.data(), 16);
            ASSERT_EQ(a, b) << "kind " << kind;
        }
}

TEST(Wavelet, ConstantBlockHasOnlyDc) {
    std::vector<int32_t> b(kBlockVoxels, -1000);
    wavelet_forward_53(b.data());
    EXPECT_EQ(b[0], -1000);
    for (int i = 1; i < kBlockVoxels; ++i) ASSERT_EQ(b[size_t(i)], 0) << i;
}

TEST(Wavelet, ApproximationIsInDataUnits) {
    // The 5/3 low-pass has unit DC gain and is centred on even samples: on a linear ramp the
    // level-n approximation stays within the values of the 16/n voxels it stands for.
    std::vector<int32_t> b(kBlockVoxels);
    for (int i = 0; i < kBlockVoxels; ++i) b[size_t(i)] = 10 * (i % 16);
    wavelet_forward_53(b.data());
    wavelet_inverse_53(b.data(), 4);
    for (int z = 0; z < 4; ++z)
        for (int y = 0; y < 4; ++y)
            for (int x = 0; x < 4; ++x) {
                const int32_t v = b[size_t((z * 16 + y) * 16 + x)];
                EXPECT_GE(v, 10 * (4 * x));
                EXPECT_LE(v, 10 * (4 * x + 3));
            }
}

TEST(BlockCodec, LosslessAndLevelDecodeEqualsWaveletApproximation) {
    std::mt19937 rng(11);
    for (int kind = 0; kind < 7; ++kind)
        for (int rep = 0; rep < 10; ++rep) {
            const auto a = block_of(kind, rng);
            std::vector<uint8_t> s;
            const LevelEnds e = encode_block(a.data(), 1, s);
            ASSERT_EQ(e[4], s.size());
            for (int n : {1, 2, 4, 8, 16}) {
                std::vector<int32_t> dec(kBlockVoxels, 77777), ref = a;
                ASSERT_TRUE(decode_block(s.data(), e, 1, n, dec.data()));
                wavelet_forward_53(ref.data());
                wavelet_inverse_53(ref.data(), n);
                for (int z = 0; z < n; ++z)
                    for (int y = 0; y < n; ++y)
                        for (int x = 0; x < n; ++x) {
                            const size_t i = size_t((z * 16 + y) * 16 + x);
                            ASSERT_EQ(dec[i], ref[i]) << "kind " << kind << " level " << n;
                        }
            }
        }
}

TEST(BlockCodec, LevelPrefixesAreNested) {
    std::mt19937 rng(3);
    const auto a = block_of(5, rng);
    std::vector<uint8_t> s;
    const LevelEnds e = encode_block(a.data(), 1, s);
    for (int i = 1; i < 5; ++i) EXPECT_LE(e[size_t(i - 1)], e[size_t(i)]);
    // Decoding level 8 from a buffer cut right after level 8 works: it reads only that prefix.
    std::vector<uint8_t> prefix(s.begin(), s.begin() + e[3]);
    std::vector<int32_t> out(kBlockVoxels);
    EXPECT_TRUE(decode_block(prefix.data(), e, 1, 8, out.data()));
}

TEST(BlockCodec, QuantizationBoundsTheError) {
    std::mt19937 rng(5);
    const auto a = block_of(5, rng);
    for (int q : {2, 4, 16}) {
        std::vector<uint8_t> s, lossless;
        const LevelEnds e = encode_block(a.data(), q, s);
        encode_block(a.data(), 1, lossless);
        EXPECT_LT(s.size(), lossless.size()) << q;
        std::vector<int32_t> dec(kBlockVoxels);
        ASSERT_TRUE(decode_block(s.data(), e, q, 16, dec.data()));
        int32_t worst = 0;
        for (int i = 0; i < kBlockVoxels; ++i) worst = std::max(worst, std::abs(dec[size_t(i)] - a[size_t(i)]));
        // Each detail moves by < q; 4 levels of synthesis gain keep the voxel error within 8q.
        EXPECT_LE(worst, 8 * q) << q;
    }
}

TEST(BlockCodec, LossyDecodeIsTheQuantizedWaveletAtEveryLevel) {
    // The writer's error figures come from quantize_details; the decoder must reconstruct the
    // same coefficients, level by level, for every kind of block and step.
    std::mt19937 rng(11);
    for (int kind : {0, 5, 6}) {
        const auto a = block_of(kind, rng);
        for (int q : {2, 3, 7, 40, 1000}) {
            std::vector<int32_t> c(a);
            wavelet_forward_53(c.data());
            std::vector<uint8_t> s;
            const LevelEnds e = encode_coefficients(c.data(), q, s);
            quantize_details(c.data(), q);
            for (int n : {1, 2, 4, 8, 16}) {
                std::vector<int32_t> want(c), got(kBlockVoxels);
                wavelet_inverse_53(want.data(), n);
                ASSERT_TRUE(decode_block(s.data(), e, q, n, got.data()))
                    << kind << " q " << q << " n " << n;
                for (int z = 0; z < n; ++z)
                    for (int y = 0; y < n; ++y)
                        for (int x = 0; x < n; ++x) {
                            const int i = (z * 16 + y) * 16 + x;
                            ASSERT_EQ(got[size_t(i)], want[size_t(i)])
                                << kind << " q " << q << " n " << n;
                        }
            }
        }
    }
}

TEST(BlockCodec, GarbageNeverCrashes) {
    std::mt19937 rng(9);
    std::vector<int32_t> out(kBlockVoxels);
    for (int rep = 0; rep < 300; ++rep) {
        std::vector<uint8_t> junk(size_t(rng() % 3000 + 4));
        for (auto& c : junk) c = uint8_t(rng());
        LevelEnds e{};
        e[0] = 4;
        for (int i = 1; i < 5; ++i) e[size_t(i)] = std::min<uint32_t>(uint32_t(junk.size()), e[size_t(i - 1)] + rng() % 1000);
        decode_block(junk.data(), e, 1 + int(rng() % 4), 16, out.data());  // any result, no UB
    }
    LevelEnds bad{};
    bad[0] = 8;
    bad[1] = 4;  // not monotone
    std::vector<uint8_t> z(64, 0);
    EXPECT_FALSE(decode_block(z.data(), bad, 1, 16, out.data()));
}

TEST(Crc32c, KnownValueIncrementalAndBothBuilds) {
    const char* check = "123456789";  // the standard check input; CRC-32C gives 0xE3069283
    EXPECT_EQ(detail::crc32c_table(check, 9, 0), 0xE3069283u);
    EXPECT_EQ(detail::crc32c(check, 9), 0xE3069283u);
    EXPECT_EQ(detail::crc32c(check + 4, 5, detail::crc32c(check, 4)), 0xE3069283u);
    std::mt19937 rng(4);
    std::vector<uint8_t> data(5000);
    for (auto& b : data) b = uint8_t(rng());
    if (!isa_supported(Isa::Sse42)) {
        GTEST_SKIP() << "this CPU lacks SSE4.2: only the table CRC runs here";
    }
    EXPECT_EQ(detail::crc32c_sse42(check, 9, 0), 0xE3069283u);
    for (size_t n : {0, 1, 7, 8, 9, 63, 4999, 5000})
        EXPECT_EQ(detail::crc32c_table(data.data(), n, 123), detail::crc32c_sse42(data.data(), n, 123)) << n;
}

TEST(Wavelet, BothForwardBuildsAgree) {
    if (!isa_supported(Isa::Avx2)) {
        GTEST_SKIP() << "this CPU lacks AVX2: only the baseline forward transform runs here";
    }
    std::mt19937 rng(23);
    for (int kind = 0; kind < 8; ++kind) {
        // Real-looking blocks, and raw extremes that wrap.
        std::vector<int32_t> a =
            kind < 7 ? block_of(kind, rng) : std::vector<int32_t>(kBlockVoxels);
        if (kind == 7)
            for (auto& v : a) v = int32_t(rng());
        std::vector<int32_t> b = a;
        detail::wavelet_forward_53_baseline(a.data());
        detail::wavelet_forward_53_avx2(b.data());
        ASSERT_EQ(a, b) << "kind " << kind;
    }
}

TEST(Wavelet, BothInverseBuildsAgree) {
    if (!isa_supported(Isa::Avx2)) {
        GTEST_SKIP() << "this CPU lacks AVX2: only the baseline inverse runs here";
    }
    std::mt19937 rng(17);
    for (int kind = 0; kind < 8; ++kind) {
        // Forward coefficients of real-looking blocks, and raw extremes that wrap.
        std::vector<int32_t> c = kind < 7 ? block_of(kind, rng) : std::vector<int32_t>(kBlockVoxels);
        if (kind < 7) {
            wavelet_forward_53(c.data());
        } else {
            for (auto& v : c) v = int32_t(rng());
        }
        for (int n : {1, 2, 4, 8, 16}) {
            std::vector<int32_t> a = c, b = c;
            detail::wavelet_inverse_53_baseline(a.data(), n);
            detail::wavelet_inverse_53_avx2(b.data(), n);
            ASSERT_EQ(a, b) << "kind " << kind << " level " << n;
        }
    }
}

TEST(BlockCodec, BothDecoderBuildsAgree) {
    if (!detail::cpu_has_bmi2()) {
        GTEST_SKIP() << "this CPU lacks BMI2/LZCNT: only the baseline decoder runs here";
    }
    std::mt19937 rng(21);
    auto agree = [](const std::vector<uint8_t>& s, const LevelEnds& e, int qstep, const char* what) {
        for (int top = 1; top < 5; ++top) {
            std::vector<int32_t> a(kBlockVoxels, 5), b(kBlockVoxels, 5);
            const bool ok_a = detail::decode_levels_baseline(s.data(), e, qstep, top, a.data());
            const bool ok_b = detail::decode_levels_bmi2(s.data(), e, qstep, top, b.data());
            ASSERT_EQ(ok_a, ok_b) << what << " top " << top;
            if (ok_a) {
                ASSERT_EQ(a, b) << what << " top " << top;
            }
        }
    };
    for (int kind = 0; kind < 7; ++kind)
        for (int qstep : {1, 3, 40})
            for (int rep = 0; rep < 4; ++rep) {
                const auto blk = block_of(kind, rng);
                std::vector<uint8_t> s;
                const LevelEnds e = encode_block(blk.data(), qstep, s);
                agree(s, e, qstep, "valid stream");
                s[size_t(rng() % s.size())] ^= uint8_t(1u << (rng() % 8));  // one flipped bit
                agree(s, e, qstep, "damaged stream");
            }
}

}  // namespace fathom
