// The .fvb container: exact lossless round-trips, level decodes, lossy targets, metadata,
// and a clear error for every damaged file.
#include "../../codec/src/fvb_index_local.h"
#include "test_util.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/phantom.h>
#include <fathom/core/volume_io.h>

#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>

namespace fathom {

using test::read_file;
using test::scratch_dir;
using test::write_file;

namespace {

Volume small_body(Vec3i dims = {45, 38, 70}) {
    PhantomSpec spec;
    spec.dims = dims;  // not multiples of 16: edge blocks are padded
    spec.spacing = {10, 10, 27};
    return make_body_phantom(spec);
}

void expect_identical(const Volume& a, const Volume& b) {
    ASSERT_EQ(a.dims(), b.dims());
    for (size_t i = 0; i < a.voxel_count(); ++i)
        ASSERT_EQ(a.rescale.to_physical(a.stored(i)), b.rescale.to_physical(b.stored(i))) << "voxel " << i;
}

void expect_corrupt(const std::string& path, const std::string& must_contain) {
    try {
        FvbReader r(path);
        // The header and table may be intact; then the damage shows when blocks decode.
        r.decode_volume(16);
        ADD_FAILURE() << "damage not detected in " << path;
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ErrorCode::CorruptData) << e.what();
        EXPECT_NE(std::string(e.what()).find(must_contain), std::string::npos) << e.what();
    }
}

}  // namespace

TEST(Fvb, LosslessRoundTripOnPhantomsIsExact) {
    const std::string dir = scratch_dir("fvb");
    std::vector<Volume> vols;
    vols.push_back(small_body());
    vols.push_back(make_extremes_phantom({19, 33, 17}, 5));
    vols.push_back(make_sphere_phantom({20, 20, 1}, {1, 1, 1}, 6));  // 1 voxel thick, float32
    for (size_t i = 0; i < vols.size(); ++i) {
        const std::string p = dir + "/v" + std::to_string(i) + ".fvb";
        const PackStats s = pack_volume(vols[i], p);
        EXPECT_GT(s.packed_bytes, 0u);
        const FvbReader r(p);
        const Volume back = r.decode_volume(16);
        if (vols[i].type() == VoxelType::Float32) {
            // float32 is quantized to 16 bits; the error is at most half a step.
            for (size_t k = 0; k < back.voxel_count(); ++k)
                ASSERT_NEAR(back.rescale.to_physical(back.stored(k)), vols[i].stored(k),
                            r.float_scale() * 0.5 + 1e-6);
        } else {
            expect_identical(vols[i], back);
            EXPECT_EQ(back.type(), vols[i].type());
        }
        for (int a = 0; a < 3; ++a) {
            EXPECT_EQ(back.geometry().spacing[a], vols[i].geometry().spacing[a]);
            EXPECT_EQ(back.geometry().origin[a], vols[i].geometry().origin[a]);
        }
    }
}

TEST(Fvb, StreamedNrrdPackingEqualsInMemoryPacking) {
    const std::string dir = scratch_dir("fvb");
    const Volume v = small_body();
    write_nrrd(dir + "/v.nrrd", v);
    ASSERT_TRUE(raw_nrrd_layout(dir + "/v.nrrd").has_value());
    pack_file(dir + "/v.nrrd", {}, dir + "/a.fvb");
    pack_volume(v, dir + "/b.fvb");
    EXPECT_EQ(read_file(dir + "/a.fvb"), read_file(dir + "/b.fvb"));
}

TEST(Fvb, RepackingAFvbKeepsItsVoxelsAndBoundsTheError) {
    const std::string dir = scratch_dir("fvb");
    const Volume v = small_body({40, 36, 50});  // edge blocks cut on every axis
    pack_volume(v, dir + "/a.fvb");
    // Lossless from lossless: the same file, byte for byte.
    const std::string a = read_file(dir + "/a.fvb");
    pack_file(dir + "/a.fvb", {}, dir + "/b.fvb");
    EXPECT_EQ(read_file(dir + "/b.fvb"), a);
    // Lossy from lossless is the lossy file made from the volume itself.
    PackOptions lossy;
    lossy.lossy = true;
    lossy.max_error = 25;
    pack_file(dir + "/a.fvb", {}, dir + "/c.fvb", lossy);
    pack_volume(v, dir + "/d.fvb", lossy);
    EXPECT_EQ(read_file(dir + "/c.fvb"), read_file(dir + "/d.fvb"));
    // Lossless from lossy keeps the lossy voxels and the file says it is not lossless, with the
    // first packing's error.
    const PackStats st = pack_file(dir + "/c.fvb", {}, dir + "/e.fvb");
    const FvbReader c(dir + "/c.fvb"), e(dir + "/e.fvb");
    EXPECT_FALSE(e.lossless());
    EXPECT_GT(c.max_error(), 0.0);
    EXPECT_EQ(e.max_error(), c.max_error());
    EXPECT_EQ(st.max_error, c.max_error());
    const Volume vc = c.decode_volume(16), ve = e.decode_volume(16);
    ASSERT_EQ(vc.byte_count(), ve.byte_count());
    EXPECT_EQ(std::memcmp(vc.bytes(), ve.bytes(), vc.byte_count()), 0);
    // A float32 volume's file (16-bit quantization, its scale kept) repacks to itself too.
    pack_volume(make_sphere_phantom({20, 24, 3}, {1, 1, 2}, 6), dir + "/f.fvb");
    ASSERT_EQ(FvbReader(dir + "/f.fvb").original_type(), VoxelType::Float32);
    pack_file(dir + "/f.fvb", {}, dir + "/g.fvb");
    EXPECT_EQ(read_file(dir + "/g.fvb"), read_file(dir + "/f.fvb"));
    // Never over its own input, a .fvb or a scan, by any spelling of the path.
    write_nrrd(dir + "/v.nrrd", v);
    const std::string scan = read_file(dir + "/v.nrrd");
    for (const auto& [in, out] : {std::pair<std::string, std::string>{"/a.fvb", "/a.fvb"},
                                  {"/a.fvb", "/./a.fvb"},
                                  {"/v.nrrd", "/v.nrrd"}}) {
        try {
            pack_file(dir + in, {}, dir + out);
            ADD_FAILURE() << "packing " << in << " onto " << out << " was not refused";
        } catch (const Error& err) {
            EXPECT_EQ(err.code(), ErrorCode::InvalidArgument) << err.what();
        }
    }
    EXPECT_EQ(read_file(dir + "/a.fvb"), a);
    EXPECT_EQ(read_file(dir + "/v.nrrd"), scan);
}

TEST(Fvb, LevelDecodeIsTheWaveletApproximation) {
    const std::string dir = scratch_dir("fvb");
    const Volume v = small_body({32, 32, 32});
    pack_volume(v, dir + "/v.fvb");
    const FvbReader r(dir + "/v.fvb");
    std::vector<int32_t> blk(kBlockVoxels), dec(kBlockVoxels);
    for (size_t b = 0; b < r.block_count(); ++b) {
        const Vec3i o = r.grid().origin(b);
        for (int z = 0; z < 16; ++z)
            for (int y = 0; y < 16; ++y)
                for (int x = 0; x < 16; ++x)
                    blk[size_t((z * 16 + y) * 16 + x)] = int32_t(v.stored(v.index(o.x + x, o.y + y, o.z + z)));
        wavelet_forward_53(blk.data());
        for (int n : {1, 2, 4, 8}) {
            auto ref = blk;
            wavelet_inverse_53(ref.data(), n);
            r.decode(b, n, dec.data());
            for (int z = 0; z < n; ++z)
                for (int y = 0; y < n; ++y)
                    for (int x = 0; x < n; ++x)
                        ASSERT_EQ(dec[size_t((z * 16 + y) * 16 + x)], ref[size_t((z * 16 + y) * 16 + x)]);
        }
    }
    // unpack at level 8 halves every dimension and doubles the spacing.
    const Volume half = r.decode_volume(8);
    EXPECT_EQ(half.dims(), Vec3i(16, 16, 16));
    EXPECT_DOUBLE_EQ(half.geometry().spacing.x, 2 * v.geometry().spacing.x);
}

TEST(Fvb, MappingAndReleasingStreamPagesChangeNoDecode) {
    // map_stream_pages and release_stream_pages are hints about the mapping: every decode
    // after them equals the decode before, and hostile block lists (ids past the last block,
    // levels that are no level, a level table shorter than the ids) are ignored, not read
    // out of bounds (the sanitizer build checks that).
    const std::string dir = scratch_dir("fvb");
    pack_volume(small_body(), dir + "/v.fvb");
    const FvbReader r(dir + "/v.fvb");
    const size_t nb = r.block_count();
    ASSERT_GT(nb, 8u);
    std::vector<std::vector<int32_t>> before;
    std::vector<int32_t> out(kBlockVoxels);
    for (size_t b = 0; b < nb; ++b)
        for (int n : {1, 2, 4, 8, 16}) {
            std::fill(out.begin(), out.end(), 0);  // a decode writes only its n³ corner
            r.decode(b, n, out.data());
            before.push_back(out);
        }
    std::vector<uint32_t> all(nb), hostile = {0, 1, uint32_t(nb), uint32_t(nb) + 7, UINT32_MAX};
    for (size_t b = 0; b < nb; ++b) all[b] = uint32_t(b);
    std::vector<uint8_t> levels(nb, 16), odd(nb, 3), short_levels(2, 8);
    for (size_t b = 0; b < nb; ++b) levels[b] = uint8_t(16 >> (b % 5));
    r.release_stream_pages(0, nb - 1);
    r.map_stream_pages(all, levels);
    r.map_stream_pages(hostile, levels);
    r.map_stream_pages(all, odd);
    r.map_stream_pages(all, short_levels);
    r.map_stream_pages({}, levels);
    size_t i = 0;
    for (size_t b = 0; b < nb; ++b)
        for (int n : {1, 2, 4, 8, 16}) {
            std::fill(out.begin(), out.end(), 0);
            r.decode(b, n, out.data());
            ASSERT_EQ(out, before[i++]) << "block " << b << " level " << n;
        }
    r.release_stream_pages(0, nb - 1);
    r.decode(nb - 1, 16, out.data());
    EXPECT_EQ(out, before.back());
}

TEST(Fvb, LossyMeetsMaxError) {
    const std::string dir = scratch_dir("fvb");
    const Volume v = small_body();
    const PackStats lossless = pack_volume(v, dir + "/l.fvb");
    for (double e : {2.0, 10.0, 50.0}) {
        PackOptions o;
        o.lossy = true;
        o.max_error = e;
        const PackStats s = pack_volume(v, dir + "/q.fvb", o);
        EXPECT_LE(s.packed_bytes, lossless.packed_bytes) << e;
        if (e >= 10) {
            EXPECT_LT(s.packed_bytes, lossless.packed_bytes) << e;
        }
        const Volume back = FvbReader(dir + "/q.fvb").decode_volume(16);
        double worst = 0;
        for (size_t i = 0; i < v.voxel_count(); ++i)
            worst = std::max(worst, std::abs(back.rescale.to_physical(back.stored(i)) -
                                             v.rescale.to_physical(v.stored(i))));
        EXPECT_LE(worst, e) << "max error " << e;
        EXPECT_LE(s.max_error, e);
        EXPECT_NEAR(s.max_error, worst, 1e-9);
    }
}

TEST(Fvb, MetadataMatchesDecodedVoxels) {
    const std::string dir = scratch_dir("fvb");
    Volume v = small_body();
    // The body's own rescale (integral), a fractional one, and two falling ones: the packer
    // computes the extremes and the histogram from stored thresholds, which must give the
    // segments of the physical values themselves in every case.
    const Rescale own = v.rescale;
    for (const Rescale rescale :
         {own, Rescale{2.20863, 0}, Rescale{-1, 1000}, Rescale{-0.37, 12.5}}) {
        SCOPED_TRACE(testing::Message()
                     << "rescale " << rescale.slope << ", " << rescale.intercept);
        v.rescale = rescale;
        pack_volume(v, dir + "/v.fvb");
        const FvbReader r(dir + "/v.fvb");
        for (size_t b = 0; b < r.block_count(); ++b) {
            const Vec3i o = r.grid().origin(b), ext = r.grid().extent(b);
            double lo = 1e30, hi = -1e30, sum = 0;
            std::vector<double> vals;
            for (int z = 0; z < ext.z; ++z)
                for (int y = 0; y < ext.y; ++y)
                    for (int x = 0; x < ext.x; ++x) {
                        const double p = v.physical(o.x + x, o.y + y, o.z + z);
                        lo = std::min(lo, p);
                        hi = std::max(hi, p);
                        sum += p;
                        vals.push_back(p);
                    }
            const BlockMeta& m = r.meta(b);
            ASSERT_EQ(m.voxels, vals.size()) << "block " << b;
            EXPECT_FLOAT_EQ(m.min, float(lo));
            EXPECT_FLOAT_EQ(m.max, float(hi));
            // The packed value ranges the LOD classification reads are the same numbers.
            ASSERT_EQ(r.value_ranges().size(), r.block_count());
            EXPECT_FLOAT_EQ(r.value_ranges()[b][0], float(lo)) << "block " << b;
            EXPECT_FLOAT_EQ(r.value_ranges()[b][1], float(hi)) << "block " << b;
            EXPECT_NEAR(m.mean, sum / double(vals.size()),
                        1e-3 * std::max(1.0, std::abs(sum / double(vals.size()))));
            uint32_t total = 0;
            for (uint16_t c : m.histogram) total += c;
            EXPECT_EQ(total, vals.size());  // padding never enters the histogram
            // Each segment's count: min(7, ⌊(v − min)/w⌋) over the physical values, w = range/8.
            uint16_t expect_hist[8] = {};
            const double w = (hi - lo) / 8.0;
            for (const double p : vals) ++expect_hist[w > 0 ? std::min(7, int((p - lo) / w)) : 0];
            for (int k = 0; k < 8; ++k)
                ASSERT_EQ(m.histogram[k], expect_hist[k]) << "block " << b << " segment " << k;
            // The per-level errors are those of the decoded coarse samples: sample (x,y,z) of
            // level n stands for the voxels [x·16/n, (x+1)·16/n) of each axis.
            std::vector<int32_t> dec(kBlockVoxels);
            for (int li = 0; li < 4; ++li) {
                const int n = kBlockLevels[li], f = 16 / n;
                r.decode(b, n, dec.data());
                double emax = 0, ess = 0;
                size_t k = 0;
                for (int z = 0; z < ext.z; ++z)
                    for (int y = 0; y < ext.y; ++y)
                        for (int x = 0; x < ext.x; ++x, ++k) {
                            const double c = r.rescale().to_physical(
                                dec[size_t(((z / f) * 16 + y / f) * 16 + x / f)]);
                            emax = std::max(emax, std::abs(c - vals[k]));
                            ess += (c - vals[k]) * (c - vals[k]);
                        }
                EXPECT_NEAR(m.error_max[li], emax, 1e-3 * std::max(1.0, emax))
                    << "block " << b << " level " << n;
                // RMS figures are stored as bfloat16: within 2^-8 relative (fvb_index_local.h).
                const double rms = std::sqrt(ess / double(vals.size()));
                EXPECT_NEAR(m.error_rms[li], rms, 1e-3 * std::max(1.0, emax) + rms / 256);
            }
        }
    }
}

TEST(Fvb, DamagedFilesAreRefusedByName) {
    const std::string dir = scratch_dir("fvb");
    pack_volume(small_body(), dir + "/v.fvb");
    const std::string good = read_file(dir + "/v.fvb");
    const FvbReader r(dir + "/v.fvb");
    auto variant = [&](const std::string& name, std::string bytes) {
        const std::string p = dir + "/" + name + ".fvb";
        write_file(p, bytes);
        return p;
    };
    // Truncations: inside the header, inside the streams, inside the table.
    expect_corrupt(variant("trunc_header", good.substr(0, 100)), "header");
    expect_corrupt(variant("trunc_streams", good.substr(0, 2000)), "outside the file");
    expect_corrupt(variant("trunc_end", good.substr(0, good.size() - 10)), "outside the file");
    // Bit flips: header field, the block index (its chunk sizes and its last chunk), and one
    // block's stream.
    std::string flip = good;
    flip[20] ^= 0x40;  // dims
    expect_corrupt(variant("flip_header", flip), "header");
    const size_t index_offset = r.file_bytes() - r.index_bytes();  // the index ends the file
    flip = good;
    flip[index_offset + 5] ^= 0x01;
    expect_corrupt(variant("flip_index_sizes", flip), "block index");
    flip = good;
    flip[good.size() - 7] ^= 0x10;
    expect_corrupt(variant("flip_index_chunk", flip), "block index");
    flip = good;
    const size_t victim = r.block_count() / 2;
    flip[size_t(512 + r.entry(victim).offset + r.entry(victim).ends[4] - 1)] ^= 0x08;
    expect_corrupt(variant("flip_stream", flip), "block " + std::to_string(victim));
    // Not an .fvb at all, and an unknown version.
    expect_corrupt(variant("magic", "NRRD0004\n" + good.substr(9)), "magic");
    for (char version : {char(2), char(9)}) {  // before format 3, and from the future
        std::string ver = good;
        ver[8] = version;
        try {
            FvbReader bad(variant("version", ver));
            ADD_FAILURE() << "version " << int(version);
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ErrorCode::Unsupported);
            EXPECT_NE(std::string(e.what()).find("versions 3 to 4"), std::string::npos) << e.what();
        }
    }
    // The input file is never modified by reading.
    EXPECT_EQ(read_file(dir + "/v.fvb"), good);
}

TEST(Fvb, PackingRefusesARescaleThatFloatsCannotCarryNamingTheInput) {
    // An intercept of 1e308 used to pack into a .fvb whose block metadata (floats) was
    // infinite, so render failed on its own temporary file with "block index: block 0: its
    // table entry or metadata is inconsistent".
    const std::string dir = scratch_dir("rescale");
    Volume v = small_body({20, 18, 17});
    write_nrrd(dir + "/ok.nrrd", v);
    std::string text = read_file(dir + "/ok.nrrd");
    const std::string key = "fathom_rescale_intercept:=";
    const size_t at = text.find(key);
    ASSERT_NE(at, std::string::npos);
    text.replace(at + key.size(), text.find('\n', at) - at - key.size(), "1e308");
    write_file(dir + "/far.nrrd", text);
    for (const bool in_memory : {false, true}) {  // the streamed NRRD path and the in-memory one
        try {
            if (in_memory)
                pack_volume(read_volume(dir + "/far.nrrd"), dir + "/far.fvb");
            else
                pack_file(dir + "/far.nrrd", {}, dir + "/far.fvb");
            ADD_FAILURE() << "no error";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ErrorCode::CorruptData);
            const std::string what = e.what();
            EXPECT_NE(what.find("cannot hold"), std::string::npos) << what;
            if (!in_memory) {
                EXPECT_NE(what.find(dir + "/far.nrrd: field rescale"), std::string::npos) << what;
            }
        }
        EXPECT_FALSE(std::filesystem::exists(dir + "/far.fvb"));
    }
}

TEST(FvbIndex, RoundTripsEveryFieldOverSeveralChunks) {
    // 17 × 17 × 16 blocks: two chunks, the second partly filled and ending in a partial tile
    // of records (528 = 8 · 64 + 16); edge blocks of 5 and 1 voxels.
    const BlockGrid grid({16 * 16 + 5, 16 * 16 + 1, 16 * 15 + 5});
    const size_t n = grid.count();
    ASSERT_GT(n, detail::kIndexChunkBlocks);
    ASSERT_NE((n - detail::kIndexChunkBlocks) % 64, 0u);
    std::mt19937 rng(7);
    std::vector<BlockEntry> table(n);
    std::vector<BlockMeta> meta(n);
    uint64_t offset = 0;
    for (size_t b = 0; b < n; ++b) {
        BlockEntry& e = table[b];
        e.offset = offset;
        uint32_t end = 0;
        for (size_t i = 0; i < 5; ++i) {
            end += 4 + rng() % 3000;
            e.ends[i] = end;
            e.crc[i] = uint32_t(rng());
        }
        offset += end;
        e.qstep = 1 + rng() % 40;
        BlockMeta& m = meta[b];
        m.min = float(int(rng() % 4000) - 2000);
        m.max = m.min + float(rng() % 3000);
        m.mean = m.min + 0.37f * (m.max - m.min);
        for (auto& h : m.histogram) h = uint16_t(rng() % 513);
        for (int i = 0; i < 4; ++i) {
            m.detail_rms[i] = float(rng()) * 1e-6f;
            m.error_max[i] = float(rng() % 900);
            m.error_rms[i] = float(rng()) * 3e-7f;
        }
        const Vec3i ext = grid.extent(b);
        m.voxels = uint16_t(ext.x * ext.y * ext.z);
    }
    const std::vector<uint8_t> packed = detail::pack_index(table, meta);
    HugeVector<BlockEntry> t2;
    HugeVector<BlockMeta> m2;
    detail::unpack_index(packed.data(), packed.size(), grid, offset, t2, m2, "x.fvb");
    ASSERT_EQ(t2.size(), n);
    ASSERT_EQ(m2.size(), n);
    for (size_t b = 0; b < n; ++b) {
        ASSERT_EQ(std::memcmp(&t2[b], &table[b], sizeof(BlockEntry)), 0) << "table entry " << b;
        // The RMS figures come back as the index stores them, within 2^-8; the rest exactly.
        BlockMeta want = meta[b];
        for (int i = 0; i < 4; ++i) {
            want.detail_rms[i] = detail::index_precision(meta[b].detail_rms[i]);
            want.error_rms[i] = detail::index_precision(meta[b].error_rms[i]);
            ASSERT_LE(std::abs(want.detail_rms[i] - meta[b].detail_rms[i]),
                      meta[b].detail_rms[i] / 256)
                << b;
            ASSERT_LE(std::abs(want.error_rms[i] - meta[b].error_rms[i]),
                      meta[b].error_rms[i] / 256)
                << b;
        }
        ASSERT_EQ(std::memcmp(&m2[b], &want, sizeof(BlockMeta)), 0) << "metadata " << b;
    }
    // Format 3's index (120-byte records, floats whole) still reads, every field exact.
    {
        std::vector<uint8_t> v3(4 + 4 * 2);
        const uint32_t chunks = 2;
        std::memcpy(v3.data(), &chunks, 4);
        for (uint32_t c = 0; c < chunks; ++c) {
            const size_t first = c * detail::kIndexChunkBlocks,
                         count = std::min(detail::kIndexChunkBlocks, n - first);
            std::vector<uint8_t> rec(count * 120), plain(count * 120);
            for (size_t i = 0; i < count; ++i) {
                const BlockEntry& e = table[first + i];
                uint8_t* r = rec.data() + i * 120;
                for (size_t k = 0; k < 5; ++k) {
                    const uint32_t len = e.ends[k] - (k ? e.ends[k - 1] : 0);
                    std::memcpy(r + 4 * k, &len, 4);
                }
                std::memcpy(r + 20, e.crc, 20);
                std::memcpy(r + 40, &e.qstep, 4);
                std::memcpy(r + 44, &meta[first + i], 76);
            }
            for (size_t i = 0; i < count; ++i)
                for (size_t j = 0; j < 120; ++j) plain[j * count + i] = rec[i * 120 + j];
            uLongf len = compressBound(uLong(plain.size()));
            std::vector<uint8_t> z(len);
            ASSERT_EQ(compress2(z.data(), &len, plain.data(), uLong(plain.size()), 6), Z_OK);
            const uint32_t zlen = uint32_t(len);
            std::memcpy(v3.data() + 4 + 4 * c, &zlen, 4);
            v3.insert(v3.end(), z.begin(), z.begin() + long(len));
        }
        detail::unpack_index(v3.data(), v3.size(), grid, offset, t2, m2, "old.fvb", 3);
        for (size_t b = 0; b < n; ++b) {
            ASSERT_EQ(std::memcmp(&t2[b], &table[b], sizeof(BlockEntry)), 0)
                << "format 3 table entry " << b;
            ASSERT_EQ(std::memcmp(&m2[b], &meta[b], sizeof(BlockMeta)), 0)
                << "format 3 metadata " << b;
        }
    }
    // Damage: a wrong stream total, a cut section, a flipped byte inside a chunk.
    auto expect_refused = [&](const std::vector<uint8_t>& bytes, uint64_t streams,
                              const char* what) {
        try {
            detail::unpack_index(bytes.data(), bytes.size(), grid, streams, t2, m2, "x.fvb");
            ADD_FAILURE() << what << ": not refused";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ErrorCode::CorruptData) << what;
            EXPECT_NE(std::string(e.what()).find("x.fvb: block index"), std::string::npos)
                << e.what();
        }
    };
    expect_refused(packed, offset + 1, "stream total");
    expect_refused(std::vector<uint8_t>(packed.begin(), packed.end() - 9), offset, "truncated");
    std::vector<uint8_t> flip = packed;
    flip[packed.size() / 2] ^= 0x20;
    expect_refused(flip, offset, "flipped");
    expect_refused(std::vector<uint8_t>(packed.begin(), packed.begin() + 3), offset,
                   "no chunk count");
    // The last chunk replaced by an intact zlib stream one byte short, then one byte long.
    {
        uint32_t count = 0;
        std::memcpy(&count, packed.data(), 4);
        size_t last = 4 + 4 * size_t(count);
        for (uint32_t c = 0; c + 1 < count; ++c) {
            uint32_t len = 0;
            std::memcpy(&len, packed.data() + 4 + 4 * c, 4);
            last += len;
        }
        uint32_t last_len = 0;
        std::memcpy(&last_len, packed.data() + 4 + 4 * size_t(count - 1), 4);
        // 104 bytes a record in format 4.
        std::vector<uint8_t> plain((n - size_t(count - 1) * detail::kIndexChunkBlocks) * 104);
        uLongf len = uLongf(plain.size());
        ASSERT_EQ(uncompress(plain.data(), &len, packed.data() + last, last_len), Z_OK);
        ASSERT_EQ(len, plain.size());
        for (const long delta : {-1L, 1L}) {
            std::vector<uint8_t> other(size_t(long(plain.size()) + delta));
            std::copy_n(plain.begin(), std::min(plain.size(), other.size()), other.begin());
            uLongf zlen = compressBound(uLong(other.size()));
            std::vector<uint8_t> z(zlen);
            ASSERT_EQ(compress2(z.data(), &zlen, other.data(), uLong(other.size()), 6), Z_OK);
            std::vector<uint8_t> bad(packed.begin(), packed.begin() + long(last));
            const uint32_t zlen32 = uint32_t(zlen);
            std::memcpy(bad.data() + 4 + 4 * size_t(count - 1), &zlen32, 4);
            bad.insert(bad.end(), z.begin(), z.begin() + long(zlen));
            expect_refused(bad, offset, delta < 0 ? "a short chunk" : "a long chunk");
        }
    }
    // A writer that adds fewer or more blocks than it announced is stopped.
    detail::IndexBuilder two(2);
    two.add(table[0], meta[0]);
    EXPECT_THROW(two.finish(), Error);
    two.add(table[1], meta[1]);
    EXPECT_THROW(two.add(table[2], meta[2]), Error);
    EXPECT_FALSE(two.finish().empty());
}

TEST(FvbIndex, IsSmallerThanItsRecords) {
    // The point of compressing it: on a phantom the index takes under 60 % of the 136 bytes per
    // block that the uncompressed table and metadata took (format 2).
    const std::string path = scratch_dir("fvb_index") + "/v.fvb";
    pack_volume(small_body({96, 80, 120}), path);
    const FvbReader r(path);
    const double per_block = double(r.index_bytes()) / double(r.block_count());
    EXPECT_LT(per_block, 0.6 * double(sizeof(BlockEntry) + sizeof(BlockMeta))) << per_block;
}

TEST(Fvb, LosslessRoundTripOnRealScans) {
    const char* sets[] = {"totalseg_ct_torso_nifti/example_ct.nii.gz", "seg3d_tooth_nrrd/tooth.nhdr",
                          "vtk_headsq_quarter_nrrd/quarter.nhdr", "imageio_stent_cta_npz/stent.nrrd",
                          "prism_avm_cta_nifti/AVM.nii.gz", "opensci_engine_nifti/engine.nii.gz",
                          "mricron_colin27_t1_nifti/ch2.nii.gz", "xa30i_mr_t1w_sag_dicom_gz",
                          "lidc_chest_ct_dicom", "mricron_colin27_t1_nifti/ch2better.nii.gz"};
    int ran = 0;
    const std::string dir = scratch_dir("real");
    for (const char* s : sets) {
        const std::string path = test::data_path(s);
        if (path.empty()) continue;
        const Volume v = read_volume(path);
        const PackStats st = pack_volume(v, dir + "/v.fvb");
        const Volume back = FvbReader(dir + "/v.fvb").decode_volume(16);
        expect_identical(v, back);
        RecordProperty(s, std::to_string(double(st.raw_bytes) / double(st.packed_bytes)));
        ++ran;
    }
    if (ran == 0) GTEST_SKIP() << "real-scan folder not found (" << test::data_dir() << ")";
}

}  // namespace fathom

namespace fathom {

TEST(Fvb, LossyRatioTargetIsMetWithinTenPercent) {
    const std::string dir = test::scratch_dir("fvb");
    PhantomSpec spec;
    spec.dims = {96, 80, 160};
    spec.spacing = {5, 5, 12};
    const Volume v = make_body_phantom(spec);
    for (double ratio : {5.0, 10.0, 30.0}) {
        PackOptions o;
        o.lossy = true;
        o.ratio = ratio;
        const PackStats s = pack_volume(v, dir + "/r.fvb", o);
        const double got = double(s.raw_bytes) / double(s.packed_bytes);
        EXPECT_NEAR(got, ratio, 0.1 * ratio) << "asked " << ratio;
        // The stated max error is the true one.
        const Volume back = FvbReader(dir + "/r.fvb").decode_volume(16);
        double worst = 0;
        for (size_t i = 0; i < v.voxel_count(); ++i)
            worst = std::max(worst, std::abs(back.rescale.to_physical(back.stored(i)) -
                                             v.rescale.to_physical(v.stored(i))));
        EXPECT_NEAR(s.max_error, worst, 1e-9);
    }
}

}  // namespace fathom
