// Packing: stream the input through z-slabs of 16 slices, code the slab's blocks in
// parallel, append their streams, and write the block index (table and metadata) at the end.
#include "crc32c_local.h"
#include "fvb_format_local.h"
#include "fvb_index_local.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/parallel.h>
#include <fathom/core/temp_files.h>
#include <fathom/core/text_file.h>

#include <emmintrin.h>

#include <unistd.h>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

namespace fathom {

namespace {

constexpr int S = kBlockSize;

/// Every checksum of the format is CRC-32C (crc32c_local.h).
uint32_t crc(const void* p, size_t n) { return detail::crc32c(p, n); }

/// A source of z-slices as stored integers, for volumes in memory or on disk.
class SlabSource {
  public:
    virtual ~SlabSource() = default;
    /// Fills `out` with slices [k0, k1), x fastest, as the integers to be coded.
    virtual void read(int k0, int k1, int32_t* out) = 0;
    VolumeGeometry geometry;
    VoxelType original = VoxelType::Int16;
    VoxelType stored = VoxelType::Int16;
    Rescale rescale;  ///< stored → physical
    double float_scale = 0;
    std::string modality, units;
    /// A source that is itself packed (.fvb): its error against the scan it came from, and
    /// whether that packing was lossless. The new file records the sum as its bound.
    double prior_error = 0;
    bool prior_lossless = true;
};

/// A volume in memory; float32 is quantized to uint16 over its own range.
class MemorySource final : public SlabSource {
  public:
    explicit MemorySource(const Volume& v) : m_vol(v) {
        geometry = v.geometry();
        original = stored = v.type();
        rescale = v.rescale;
        modality = v.modality;
        units = v.units;
        if (v.type() == VoxelType::Float32) {
            const auto [lo, hi] = v.stored_range();
            m_lo = lo;
            m_scale = hi > lo ? (hi - lo) / 65535.0 : 1.0;
            stored = VoxelType::UInt16;
            // physical = slope·(lo + scale·q) + intercept
            rescale = {v.rescale.slope * m_scale, v.rescale.slope * lo + v.rescale.intercept};
            float_scale = std::abs(v.rescale.slope) * m_scale;
        }
    }
    void read(int k0, int k1, int32_t* out) override {
        const size_t slice = size_t(geometry.dims.x) * size_t(geometry.dims.y);
        const size_t first = size_t(k0) * slice, n = size_t(k1 - k0) * slice;
        visit_voxels(m_vol, [&](const auto* p) {
            using T = std::remove_const_t<std::remove_pointer_t<decltype(p)>>;
            for (size_t i = 0; i < n; ++i) {
                if constexpr (std::is_floating_point_v<T>)
                    out[i] = int32_t(std::lround((double(p[first + i]) - m_lo) / m_scale));
                else
                    out[i] = int32_t(p[first + i]);
            }
        });
    }

  private:
    const Volume& m_vol;
    double m_lo = 0, m_scale = 1;
};

/// An attached, raw, little-endian NRRD (as fathom writes): slices are read with pread.
class RawNrrdSource final : public SlabSource {
  public:
    RawNrrdSource(const std::string& path, const RawNrrdLayout& layout) : m_layout(layout) {
        geometry = layout.geometry;
        original = stored = layout.type;
        rescale = layout.rescale;
        modality = layout.modality;
        units = layout.units;
        m_in.open(path, std::ios::binary);
        FATHOM_THROW_IF(!m_in, Io, "%s: cannot open", path.c_str());
        m_path = path;
    }
    void read(int k0, int k1, int32_t* out) override {
        const size_t slice = size_t(geometry.dims.x) * size_t(geometry.dims.y);
        const size_t bpv = voxel_bytes(original);
        m_buf.resize(size_t(k1 - k0) * slice * bpv);  // reused: no zero-filling a slab each time
        std::vector<char>& buf = m_buf;
        m_in.seekg(std::streamoff(m_layout.data_offset + size_t(k0) * slice * bpv));
        m_in.read(buf.data(), std::streamsize(buf.size()));
        FATHOM_THROW_IF(!m_in, CorruptData, "%s: slices %d..%d cannot be read; the file is truncated",
                        m_path.c_str(), k0, k1 - 1);
        const size_t n = size_t(k1 - k0) * slice;
        switch (original) {
        case VoxelType::UInt8:
            for (size_t i = 0; i < n; ++i) out[i] = reinterpret_cast<const uint8_t*>(buf.data())[i];
            break;
        case VoxelType::Int16:
            for (size_t i = 0; i < n; ++i) out[i] = reinterpret_cast<const int16_t*>(buf.data())[i];
            break;
        case VoxelType::UInt16:
            for (size_t i = 0; i < n; ++i) out[i] = reinterpret_cast<const uint16_t*>(buf.data())[i];
            break;
        default: FATHOM_THROW(Unsupported, "%s: float NRRD cannot be streamed", m_path.c_str());
        }
    }

  private:
    RawNrrdLayout m_layout;
    std::ifstream m_in;
    std::vector<char> m_buf;
    std::string m_path;
};

/// A .fvb file, decoded at full resolution a row of blocks at a time (the packer reads slabs
/// of 16 slices, one block row): a lossless repack reproduces its voxels, so old formats can be
/// rewritten in the current one and lossless files turned lossy, with bounded memory.
class FvbSource final : public SlabSource {
  public:
    explicit FvbSource(const std::string& path) : m_reader(path) {
        geometry = m_reader.geometry();
        original = m_reader.original_type();
        stored = m_reader.stored_type();
        rescale = m_reader.rescale();
        float_scale = m_reader.float_scale();
        modality = m_reader.modality();
        units = m_reader.units();
        prior_error = m_reader.max_error();
        prior_lossless = m_reader.lossless();
    }
    void read(int k0, int k1, int32_t* out) override {
        const BlockGrid& grid = m_reader.grid();
        FATHOM_CHECK(k0 % S == 0 && k1 - k0 <= S);
        const size_t row_blocks = size_t(grid.blocks.x) * size_t(grid.blocks.y);
        const size_t nx = size_t(geometry.dims.x), ny = size_t(geometry.dims.y);
        parallel_for(0, row_blocks, 1, [&](size_t r0, size_t r1) {
            alignas(64) int32_t blk[kBlockVoxels];
            for (size_t r = r0; r < r1; ++r) {
                const size_t b = size_t(k0 / S) * row_blocks + r;
                m_reader.decode(b, S, blk);
                const Vec3i o = grid.origin(b), ext = grid.extent(b);
                for (int z = 0; z < k1 - k0; ++z)
                    for (int y = 0; y < ext.y; ++y)
                        std::memcpy(out + (size_t(z) * ny + size_t(o.y + y)) * nx + size_t(o.x),
                                    blk + (z * S + y) * S, size_t(ext.x) * sizeof(int32_t));
            }
        });
        m_reader.release_stream_pages(size_t(k0 / S) * row_blocks,
                                      size_t(k0 / S + 1) * row_blocks - 1);
    }

  private:
    FvbReader m_reader;
};

/// Figures for one coded block.
struct CodedBlock {
    std::vector<uint8_t> bytes;
    LevelEnds ends{};
    uint32_t qstep = 1;
    BlockMeta meta;
    double max_error = 0;  ///< stored units, full resolution
};

/// Gathers block b of a slab (slices z0..z0+nz of the volume) with edge replication.
void gather_block(const int32_t* slab, const Vec3i& dims, int nz, const Vec3i& o, int32_t* blk) {
    if (nz == S && o.x + S <= dims.x && o.y + S <= dims.y) {  // inside: whole rows
        for (int z = 0; z < S; ++z)
            for (int y = 0; y < S; ++y)
                std::memcpy(blk + (z * S + y) * S,
                            slab + (size_t(z) * size_t(dims.y) + size_t(o.y + y)) * size_t(dims.x) +
                                size_t(o.x),
                            S * sizeof(int32_t));
        return;
    }
    for (int z = 0; z < S; ++z) {
        const int sz = std::min(z, nz - 1);
        for (int y = 0; y < S; ++y) {
            const int sy = std::min(o.y + y, dims.y - 1);
            const int32_t* row = slab + (size_t(sz) * size_t(dims.y) + size_t(sy)) * size_t(dims.x);
            for (int x = 0; x < S; ++x) blk[(z * S + y) * S + x] = row[std::min(o.x + x, dims.x - 1)];
        }
    }
}

/// |v| of four integers above −2^31.
inline __m128i abs4(__m128i v) {
    const __m128i sign = _mm_srai_epi32(v, 31);
    return _mm_sub_epi32(_mm_xor_si128(v, sign), sign);
}

/// The larger of each pair of non-negative integers.
inline __m128i max4(__m128i a, __m128i b) {
    const __m128i gt = _mm_cmpgt_epi32(a, b);
    return _mm_or_si128(_mm_and_si128(gt, a), _mm_andnot_si128(gt, b));
}

/// acc (two 64-bit sums) + the squares of a's four non-negative integers below 2^31.
inline __m128i add_squares4(__m128i acc, __m128i a) {
    const __m128i odd = _mm_srli_epi64(a, 32);
    return _mm_add_epi64(_mm_add_epi64(acc, _mm_mul_epu32(a, a)), _mm_mul_epu32(odd, odd));
}

inline uint64_t sum64(__m128i v) {
    alignas(16) uint64_t lanes[2];
    _mm_store_si128(reinterpret_cast<__m128i*>(lanes), v);
    return lanes[0] + lanes[1];
}

inline uint32_t max32(__m128i v) {
    alignas(16) uint32_t lanes[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(lanes), v);
    return std::max(std::max(lanes[0], lanes[1]), std::max(lanes[2], lanes[3]));
}

/// Σ v² of `count` integers (a multiple of 4) with |v| < 2^18 (wavelet coefficients).
uint64_t sum_squares(const int32_t* v, int count) {
    __m128i acc = _mm_setzero_si128();
    for (int i = 0; i < count; i += 4)
        acc = add_squares4(acc, abs4(_mm_loadu_si128(reinterpret_cast<const __m128i*>(v + i))));
    return sum64(acc);
}

/// Max |d| and Σ d² of d = decoded − input over the block's true extent, for a level whose
/// sample x stands for voxels [x << Shift, (x + 1) << Shift) on each axis. Integers
/// (|d| < 2^18), so any order of the sums gives the same figures: full rows (the true
/// extent's x is 16 in most blocks) go four voxels at a time in SSE2, which every x86-64
/// has; the rows of narrower blocks one voxel at a time.
template <int Shift>
void level_error(const int32_t* dec, const int32_t* blk, const Vec3i& ext, uint32_t& emax,
                 uint64_t& ess) {
    alignas(16) int32_t row[S];
    __m128i mx4 = _mm_setzero_si128(), ss4 = _mm_setzero_si128();
    uint32_t mx = 0;
    uint64_t ss = 0;
    for (int z = 0; z < ext.z; ++z)
        for (int y = 0; y < ext.y; ++y) {
            const int32_t* coarse = dec + ((z >> Shift) * S + (y >> Shift)) * S;
            if constexpr (Shift == 0) {
                __builtin_memcpy(row, coarse, sizeof row);
            } else {
                for (int x = 0; x < S; ++x) row[x] = coarse[x >> Shift];
            }
            const int32_t* in = blk + (z * S + y) * S;
            if (ext.x == S) {
                for (int x = 0; x < S; x += 4) {
                    const __m128i d =
                        _mm_sub_epi32(_mm_load_si128(reinterpret_cast<const __m128i*>(row + x)),
                                      _mm_loadu_si128(reinterpret_cast<const __m128i*>(in + x)));
                    const __m128i a = abs4(d);
                    mx4 = max4(a, mx4);
                    ss4 = add_squares4(ss4, a);
                }
                continue;
            }
            for (int x = 0; x < ext.x; ++x) {
                const int32_t d = row[x] - in[x];
                const uint32_t a = uint32_t(d < 0 ? -d : d);
                mx = std::max(mx, a);
                ss += uint64_t(a) * a;
            }
        }
    emax = std::max(mx, max32(mx4));
    ess = ss + sum64(ss4);
}

/// Max |error| over the true extent of a full decode with quantizer step q (stored units),
/// from the block's forward coefficients as the decoder reconstructs them (no entropy coding).
double max_error_at(const int32_t* blk, const int32_t* coeffs, const Vec3i& ext, int q) {
    alignas(64) int32_t dec[kBlockVoxels];
    std::copy(coeffs, coeffs + kBlockVoxels, dec);
    quantize_details(dec, q);
    wavelet_inverse_53(dec, kBlockSize);
    uint32_t e = 0;
    uint64_t squares = 0;
    level_error<0>(dec, blk, ext, e, squares);
    return double(e);
}

/// Quantizer steps tried in lossy mode, growing by about √2.
constexpr int kSteps[] = {1,   2,   3,   4,   6,   8,   11,   16,   23,   32,   45,   64,   90,
                          128, 181, 256, 362, 512, 724, 1024, 1448, 2048, 2896, 4096, 5793, 8192};

/// The largest step whose full-resolution error stays within `limit` (stored units).
void choose_step(const int32_t* blk, const int32_t* coeffs, const Vec3i& ext, double limit,
                 CodedBlock& cb) {
    int lo = 0, hi = int(std::size(kSteps)) - 1;  // kSteps[lo] is known to satisfy (lossless)
    while (lo < hi) {
        const int mid = (lo + hi + 1) / 2;
        if (max_error_at(blk, coeffs, ext, kSteps[mid]) <= limit)
            lo = mid;
        else
            hi = mid - 1;
    }
    cb.qstep = uint32_t(kSteps[lo]);
}

/// The voxels of the true extent, visited a row at a time: f(row, count).
template <class F>
void for_rows(const int32_t* blk, const Vec3i& ext, const F& f) {
    for (int z = 0; z < ext.z; ++z)
        for (int y = 0; y < ext.y; ++y) f(blk + (z * S + y) * S, ext.x);
}

/// The block's physical min, max, mean and 8-segment histogram (BlockMeta), the same floats
/// as the direct per-voxel computation (kept below as the general case) but mostly in
/// integers. The physical value v(s) = slope·s + intercept of a stored s is monotone in s
/// (each rounding is), so the extremes are v of the stored extremes, and a voxel's segment,
/// min(7, ⌊(v − min)/w⌋), is monotone in s too: segment k starts at a stored threshold,
/// found by bisection with the same expression, and the segments are counted by comparing
/// the stored integers with the thresholds. With an integer rescale (CT's) every v and every
/// partial sum of them is an integer below 2^53, so the double sum is exact and equals the
/// integer one; otherwise the mean is summed in doubles voxel by voxel, as before.
void value_summary(const int32_t* blk, const Vec3i& ext, const Rescale& rs, BlockMeta& m) {
    const int nvox = ext.x * ext.y * ext.z;
    int32_t smin = std::numeric_limits<int32_t>::max(), smax = std::numeric_limits<int32_t>::min();
    int64_t ssum = 0;
    for_rows(blk, ext, [&](const int32_t* row, int n) {
        for (int x = 0; x < n; ++x) {
            smin = std::min(smin, row[x]);
            smax = std::max(smax, row[x]);
            ssum += row[x];
        }
    });
    const double v_min = rs.to_physical(smin), v_max = rs.to_physical(smax);
    const double lo = std::min(v_min, v_max), hi = std::max(v_min, v_max);
    const bool integral = rs.slope == std::nearbyint(rs.slope) && std::abs(rs.slope) <= 65536 &&
                          rs.intercept == std::nearbyint(rs.intercept) &&
                          std::abs(rs.intercept) <= 2147483648.0;  // stored |s| < 2^16
    double sum = 0;
    if (integral) {
        sum = double(int64_t(rs.slope) * ssum + int64_t(rs.intercept) * nvox);
    } else {
        for_rows(blk, ext, [&](const int32_t* row, int n) {
            for (int x = 0; x < n; ++x) sum += rs.to_physical(row[x]);
        });
    }
    m.min = float(lo);
    m.max = float(hi);
    m.mean = float(sum / nvox);
    m.voxels = uint16_t(nvox);
    const double w = (hi - lo) / 8.0;
    std::fill(std::begin(m.histogram), std::end(m.histogram), uint16_t(0));
    if (!(w > 0)) {
        m.histogram[0] = uint16_t(nvox);
        return;
    }
    auto segment = [&](int32_t s) { return std::min(7, int((rs.to_physical(s) - lo) / w)); };
    // at_least[k]: the voxels whose segment is k or above, k = 1..7. With a positive slope
    // those are the stored values from a threshold up, else from one down.
    const bool rising = rs.slope > 0;
    int32_t bound[8] = {};
    for (int k = 1; k < 8; ++k) {
        // rising: the least s in [smin, smax + 1] with segment(s) >= k (smax + 1: none);
        // falling: the greatest s in [smin − 1, smax] with segment(s) >= k.
        int64_t a = smin, b = int64_t(smax) + 1;  // the answer lies in [a, b]
        if (rising) {
            while (a < b) {
                const int64_t mid = a + (b - a) / 2;
                if (segment(int32_t(mid)) >= k)
                    b = mid;
                else
                    a = mid + 1;
            }
            bound[k] = int32_t(a - 1);  // at least k: s > bound
        } else {
            a = int64_t(smin) - 1;
            b = smax;
            while (a < b) {
                const int64_t mid = a + (b - a + 1) / 2;
                if (segment(int32_t(mid)) >= k)
                    a = mid;
                else
                    b = mid - 1;
            }
            bound[k] = int32_t(a + 1);  // at least k: s < bound
        }
    }
    uint32_t at_least[8] = {};
    __m128i count[8];
    for (int k = 1; k < 8; ++k) count[k] = _mm_setzero_si128();
    for_rows(blk, ext, [&](const int32_t* row, int n) {
        int x = 0;
        for (; x + 4 <= n; x += 4) {
            const __m128i s4 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + x));
            for (int k = 1; k < 8; ++k) {
                const __m128i t = _mm_set1_epi32(bound[k]);
                count[k] = _mm_sub_epi32(count[k],
                                         rising ? _mm_cmpgt_epi32(s4, t) : _mm_cmpgt_epi32(t, s4));
            }
        }
        for (; x < n; ++x)
            for (int k = 1; k < 8; ++k)
                at_least[k] += rising ? row[x] > bound[k] : row[x] < bound[k];
    });
    for (int k = 1; k < 8; ++k) {
        alignas(16) uint32_t lanes[4];
        _mm_store_si128(reinterpret_cast<__m128i*>(lanes), count[k]);
        at_least[k] += lanes[0] + lanes[1] + lanes[2] + lanes[3];
    }
    at_least[0] = uint32_t(nvox);
    for (int k = 0; k < 8; ++k)
        m.histogram[k] = uint16_t(at_least[k] - (k < 7 ? at_least[k + 1] : 0));
}

/// Codes one block and computes its metadata (physical units).
void code_block(const int32_t* blk, const Vec3i& ext, const Rescale& rs, double limit_stored,
                bool lossy, CodedBlock& cb) {
    // One forward transform serves the step search, the stream, and the metadata.
    alignas(64) int32_t c[kBlockVoxels];
    std::copy(blk, blk + kBlockVoxels, c);
    wavelet_forward_53(c);
    if (lossy) choose_step(blk, c, ext, limit_stored, cb);
    cb.bytes.clear();
    cb.ends = encode_coefficients(c, int(cb.qstep), cb.bytes);

    BlockMeta& m = cb.meta;
    const int nvox = ext.x * ext.y * ext.z;
    value_summary(blk, ext, rs, m);

    // Detail RMS: the coefficients a level-n decode leaves out (all finer steps): the sum of
    // every square less the n³ corner's. In integers (|c| < 2^18, so every sum is below 2^53
    // and equals the double sum it replaces).
    const double slope = std::abs(rs.slope);
    const uint64_t all = sum_squares(c, kBlockVoxels);
    for (int li = 0; li < 4; ++li) {
        const int n = kBlockLevels[li];
        uint64_t corner = 0;
        for (int z = 0; z < n; ++z)
            for (int y = 0; y < n; ++y) {
                const int32_t* r = c + (z * S + y) * S;
                if (n >= 4) {
                    corner += sum_squares(r, n);
                } else {
                    for (int x = 0; x < n; ++x) corner += uint64_t(int64_t(r[x]) * r[x]);
                }
            }
        m.detail_rms[li] =
            float(slope * std::sqrt(double(all - corner) / double(kBlockVoxels - n * n * n)));
    }
    // Reconstruction error of each coarse level against the input, over the true extent,
    // from the coefficients the decoder will see (no entropy decoding needed). Differences
    // and squares in integers (|d| < 2^18), as exact as the doubles they replace. Unquantized
    // details (step 1) decode at 16 to the input itself (the lifting is exactly invertible,
    // which the lossless round-trip tests check), so that level is computed only when lossy.
    alignas(64) int32_t rec[kBlockVoxels], dec[kBlockVoxels];
    std::copy(c, c + kBlockVoxels, rec);
    quantize_details(rec, int(cb.qstep));
    cb.max_error = 0;
    for (int li = 0; li < (cb.qstep == 1 ? 4 : 5); ++li) {
        // wavelet_inverse_53 reads and writes [0, n)³ only: copy just that corner.
        const int n = kBlockLevels[li];
        for (int z = 0; z < n; ++z)
            for (int y = 0; y < n; ++y)
                std::copy_n(rec + (z * S + y) * S, n, dec + (z * S + y) * S);
        wavelet_inverse_53(dec, n);
        uint32_t emax = 0;
        uint64_t ess = 0;
        // Voxel x lies in sample x >> (4 − li).
        static constexpr void (*kLevelError[5])(const int32_t*, const int32_t*, const Vec3i&,
                                                uint32_t&, uint64_t&) = {
            level_error<4>, level_error<3>, level_error<2>, level_error<1>, level_error<0>};
        kLevelError[li](dec, blk, ext, emax, ess);
        if (li < 4) {
            m.error_max[li] = float(slope * double(emax));
            m.error_rms[li] = float(slope * std::sqrt(double(ess) / nvox));
        } else {
            cb.max_error = double(emax);
        }
    }
}

std::string temp_path(const std::string& path) {
    static std::atomic<unsigned> n{0};
    return path + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(n++);
}

/// Writes the .fvb for a source; `limit_stored` < 0 means lossless.
PackStats pack_source(SlabSource& src, const std::string& in_name, const std::string& out_path,
                      double limit_stored, const PackOptions& options) {
    const auto t0 = std::chrono::steady_clock::now();
    const VolumeGeometry& g = src.geometry;
    g.validate(out_path);
    check_rescale(src.rescale, src.stored, in_name, "rescale");
    const BlockGrid grid(g.dims);
    const bool lossy = limit_stored >= 0;
    PackStats stats;
    stats.raw_bytes = g.voxel_count() * voxel_bytes(src.original);
    stats.float_max_error = src.float_scale * 0.5;

    const std::string tmp = temp_path(out_path);
    const TempFileRegistration on_signal(tmp);  // removed if the process is stopped
    struct Cleanup {
        const std::string& p;
        bool keep = false;
        ~Cleanup() {
            if (!keep) std::remove(p.c_str());
        }
    } cleanup{tmp};
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    FATHOM_THROW_IF(!out, Io, "%s: cannot create the output file", out_path.c_str());
    detail::FvbHeader h{};
    out.write(reinterpret_cast<const char*>(&h), sizeof h);

    detail::IndexBuilder index(grid.count());
    const size_t slab_voxels = size_t(g.dims.x) * size_t(g.dims.y) * S;
    const size_t row_blocks = size_t(grid.blocks.x) * size_t(grid.blocks.y);
    // Two of each: while one row of blocks is coded, the row before it is written and the
    // slab after it read (parallel_invoke), so the reads and writes leave no core idle.
    std::vector<int32_t> slab(slab_voxels), next_slab(slab_voxels);
    std::vector<CodedBlock> coded(row_blocks), written(row_blocks);
    uint64_t stream_pos = 0;
    double max_err = 0;
    // A coded row's streams go to the file and its records to the index, in block order.
    auto write_row = [&](const std::vector<CodedBlock>& row) {
        for (const CodedBlock& cb : row) {
            BlockEntry e;
            e.offset = stream_pos;
            e.ends = cb.ends;
            e.qstep = cb.qstep;
            // Prefix checksums: crc[i] covers the bytes through level i, so a level-n read
            // checks its whole prefix with one call.
            uint32_t running = 0;
            for (int i = 0; i < 5; ++i) {
                const uint32_t from = i == 0 ? 0 : cb.ends[size_t(i - 1)];
                running = detail::crc32c(cb.bytes.data() + from, cb.ends[size_t(i)] - from, running);
                e.crc[i] = running;
            }
            index.add(e, cb.meta);
            out.write(reinterpret_cast<const char*>(cb.bytes.data()), std::streamsize(cb.bytes.size()));
            stream_pos += cb.bytes.size();
            max_err = std::max(max_err, cb.max_error);
        }
    };
    const int rows = grid.blocks.z;
    src.read(0, std::min(g.dims.z, S), slab.data());
    for (int bz = 0; bz < rows; ++bz) {
        const int k0 = bz * S, k1 = std::min(g.dims.z, k0 + S);
        parallel_invoke(
            [&] {
                parallel_for(0, row_blocks, 1, [&](size_t r0, size_t r1) {
                    alignas(64) int32_t blk[kBlockVoxels];
                    for (size_t r = r0; r < r1; ++r) {
                        const size_t b = size_t(bz) * row_blocks + r;
                        const Vec3i o = grid.origin(b), ext = grid.extent(b);
                        gather_block(slab.data(), g.dims, k1 - k0, o, blk);
                        // Fresh figures, but the stream buffer keeps its capacity.
                        CodedBlock fresh;
                        fresh.bytes = std::move(coded[r].bytes);
                        coded[r] = std::move(fresh);
                        code_block(blk, ext, src.rescale, limit_stored, lossy, coded[r]);
                    }
                });
            },
            [&] {
                if (bz > 0) write_row(written);
                if (bz + 1 < rows) src.read(k1, std::min(g.dims.z, k1 + S), next_slab.data());
            });
        size_t buffered = 2 * slab.size() * sizeof(int32_t);
        for (size_t r = 0; r < row_blocks; ++r)
            buffered += coded[r].bytes.capacity() + written[r].bytes.capacity();
        stats.peak_buffer_bytes = std::max(stats.peak_buffer_bytes, buffered);
        std::swap(slab, next_slab);
        std::swap(coded, written);
        if (options.progress) options.progress(size_t(k1), size_t(g.dims.z));
    }
    write_row(written);
    FATHOM_THROW_IF(!out, Io, "%s: write failed (disk full?)", out_path.c_str());

    // The block index after the streams.
    h.streams_offset = sizeof h;
    h.streams_bytes = stream_pos;
    const std::vector<uint8_t> index_bytes = index.finish();
    h.index_offset = sizeof h + stream_pos;
    h.index_bytes = index_bytes.size();
    h.index_crc = crc(index_bytes.data(), index_bytes.size());
    out.write(reinterpret_cast<const char*>(index_bytes.data()),
              std::streamsize(index_bytes.size()));

    std::memcpy(h.magic, detail::kFvbMagic, 8);
    h.version = detail::kFvbVersion;
    h.header_bytes = sizeof h;
    h.block_size = S;
    h.levels = 5;
    for (int a = 0; a < 3; ++a) {
        h.dims[a] = g.dims[a];
        h.spacing[a] = g.spacing[a];
        h.origin[a] = g.origin[a];
    }
    for (int i = 0; i < 9; ++i) h.direction[i] = g.direction.m[size_t(i)];
    h.slope = src.rescale.slope;
    h.intercept = src.rescale.intercept;
    h.float_scale = src.float_scale;
    stats.max_error = max_err * std::abs(src.rescale.slope) + src.prior_error;
    h.max_error = stats.max_error;
    h.original_type = uint8_t(src.original);
    h.stored_type = uint8_t(src.stored);
    h.lossless = lossy || !src.prior_lossless ? 0 : 1;
    std::strncpy(h.modality, src.modality.c_str(), sizeof h.modality - 1);
    std::strncpy(h.units, src.units.c_str(), sizeof h.units - 1);
    h.block_count = grid.count();
    h.header_crc = crc(&h, offsetof(detail::FvbHeader, header_crc));
    out.seekp(0);
    out.write(reinterpret_cast<const char*>(&h), sizeof h);
    out.close();
    FATHOM_THROW_IF(!out, Io, "%s: write failed (disk full?)", out_path.c_str());
    std::error_code ec;
    std::filesystem::rename(tmp, out_path, ec);
    FATHOM_THROW_IF(bool(ec), Io, "%s: cannot rename into place (%s)", out_path.c_str(),
                    ec.message().c_str());
    cleanup.keep = true;
    stats.packed_bytes = size_t(std::filesystem::file_size(out_path));
    stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return stats;
}

/// What a block's share of the compressed block index is taken to be when aiming at a ratio
/// (lossy files; measured on LIDC and the phantoms, BENCHMARKS.md).
constexpr double kIndexBytesPerBlock = 50;

/// The error limit (stored units) whose packed size best meets `ratio`, estimated from
/// every block of a sample of block rows coded at each quantizer step.
double limit_for_ratio(SlabSource& src, double ratio) {
    const VolumeGeometry& g = src.geometry;
    const BlockGrid grid(g.dims);
    const int every = std::max(1, grid.blocks.z / 8);
    const size_t row_blocks = size_t(grid.blocks.x) * size_t(grid.blocks.y);
    constexpr int kCount = int(std::size(kSteps));
    struct Curve {
        float bytes[kCount];
        float error[kCount];
    };
    std::vector<Curve> curves;
    std::vector<int32_t> slab(size_t(g.dims.x) * size_t(g.dims.y) * S);
    for (int bz = 0; bz < grid.blocks.z; bz += every) {
        const int k0 = bz * S, k1 = std::min(g.dims.z, k0 + S);
        src.read(k0, k1, slab.data());
        const size_t first = curves.size();
        curves.resize(first + row_blocks);
        parallel_for(0, row_blocks, 1, [&](size_t r0, size_t r1) {
            alignas(64) int32_t blk[kBlockVoxels], c[kBlockVoxels];
            std::vector<uint8_t> bytes;
            for (size_t r = r0; r < r1; ++r) {
                const size_t b = size_t(bz) * row_blocks + r;
                gather_block(slab.data(), g.dims, k1 - k0, grid.origin(b), blk);
                std::copy(blk, blk + kBlockVoxels, c);
                wavelet_forward_53(c);
                for (int i = 0; i < kCount; ++i) {
                    bytes.clear();
                    encode_coefficients(c, kSteps[i], bytes);
                    curves[first + r].bytes[i] = float(bytes.size());
                    curves[first + r].error[i] = float(max_error_at(blk, c, grid.extent(b), kSteps[i]));
                }
            }
        });
    }
    const double scale = double(grid.count()) / double(curves.size());
    const double overhead = double(grid.count()) * kIndexBytesPerBlock + 512;
    const double target = double(g.voxel_count() * voxel_bytes(src.original)) / ratio;
    auto predicted = [&](double limit) {
        double total = 0;
        for (const Curve& c : curves) {
            int best = 0;  // mirrors choose_step's binary search
            int lo = 0, hi = kCount - 1;
            while (lo < hi) {
                const int mid = (lo + hi + 1) / 2;
                if (c.error[mid] <= limit) lo = mid;
                else hi = mid - 1;
            }
            best = lo;
            total += c.bytes[best];
        }
        return total * scale + overhead;
    };
    double lo = 0, hi = 1;
    while (predicted(hi) > target && hi < 1e7) hi *= 2;
    FATHOM_THROW_IF(predicted(hi) > target, InvalidArgument,
                    "--ratio %g cannot be reached: even the coarsest quantizer gives about %.1f:1",
                    ratio, double(g.voxel_count() * voxel_bytes(src.original)) / predicted(hi));
    for (int it = 0; it < 40; ++it) {
        const double mid = 0.5 * (lo + hi);
        if (predicted(mid) > target) lo = mid;
        else hi = mid;
    }
    return hi;
}

/// Lossy error limit in stored units, or −1 for lossless.
double stored_limit(SlabSource& src, const PackOptions& o) {
    if (!o.lossy) return -1;
    FATHOM_THROW_IF(o.ratio > 0 && o.max_error > 0, InvalidArgument,
                    "--ratio and --max-error are alternatives; give one");
    if (o.ratio > 0) {
        FATHOM_THROW_IF(!(o.ratio > 1) || !std::isfinite(o.ratio), InvalidArgument,
                        "--ratio must be above 1, got %g", o.ratio);
        return limit_for_ratio(src, o.ratio);
    }
    FATHOM_THROW_IF(!(o.max_error > 0) || !std::isfinite(o.max_error), InvalidArgument,
                    "--lossy needs --max-error E with E > 0 (physical units, e.g. HU)");
    return o.max_error / std::abs(src.rescale.slope);
}

}  // namespace

PackStats pack_volume(const Volume& volume, const std::string& out_path, const PackOptions& options) {
    MemorySource src(volume);
    return pack_source(src, "the volume to pack", out_path, stored_limit(src, options), options);
}

PackStats pack_file(const std::string& in_path, const ReadOptions& read, const std::string& out_path,
                    const PackOptions& options) {
    check_volume_path(in_path, read);  // before any of the readers below opens it
    // Whatever the input (a scan as much as a .fvb), by any spelling or link.
    check_not_input(out_path, in_path, "output");
    if (!read.raw && is_fvb_file(in_path)) {
        FvbSource src(in_path);
        return pack_source(src, in_path, out_path, stored_limit(src, options), options);
    }
    if (!read.raw) {
        if (const auto layout = raw_nrrd_layout(in_path);
            layout && layout->type != VoxelType::Float32) {
            RawNrrdSource src(in_path, *layout);
            return pack_source(src, in_path, out_path, stored_limit(src, options), options);
        }
    }
    const Volume v = read_volume(in_path, read);
    MemorySource src(v);
    return pack_source(src, in_path, out_path, stored_limit(src, options), options);
}

}  // namespace fathom
