#pragma once
// The block coder's model, shared by the encoder and both decoders. Private to codec/.
#include <fathom/codec/wavelet.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstdlib>

namespace fathom::detail {

constexpr int S = kBlockSize;
constexpr int kUnaryLimit = 24;
/// No coefficient of 16-bit data after 4 levels of 5/3 comes near this; larger is corrupt.
constexpr int32_t kCoefficientLimit = 1 << 24;
/// The 8³ and 16³ steps (subbands of h³ with h ≥ 4) spread their coding units over kStreams
/// independent bit streams, unit i in stream i mod kStreams, each stream with its own Rice
/// statistics; the level's bytes start with the first kStreams − 1 streams' lengths (u16,
/// little-endian). Each coefficient's context needs the one before it, so one stream is one
/// long dependency chain, and the decoder runs kStreams of them in lockstep. Two streams
/// decoded as fast as three (fewer registers spilled) and lost less ratio (BENCHMARKS.md).
constexpr int kStreams = 2;
constexpr int stream_count(int h) {
    return h >= 4 ? kStreams : 1;
}

/// A coding unit: planes [z0, z0 + depth) of subband `octant` (1 … 7) of one level.
struct CodingUnit {
    int octant, z0, depth;
};
/// The units of the level with subband side h, in coding order. Where the level has two
/// streams the last subband (HHH) is cut into two halves in z, so every lockstep pair has the
/// same shape; the second half starts from the border prior instead of the plane before it.
inline int level_units(int h, CodingUnit* out) {
    int n = 0;
    if (stream_count(h) == 1) {
        for (int o = 1; o < 8; ++o) out[n++] = {o, 0, h};
        return n;
    }
    static_assert(kStreams == 2, "the unit list pairs subbands");
    for (int o = 1; o < 7; ++o) out[n++] = {o, 0, h};
    out[n++] = {7, 0, h / 2};
    out[n++] = {7, h / 2, h / 2};
    return n;
}
inline constexpr int kMaxUnits = 8;

inline uint32_t zigzag(int32_t v) {
    return (uint32_t(v) << 1) ^ uint32_t(v >> 31);
}
inline int32_t unzigzag(uint32_t u) {
    return int32_t(u >> 1) ^ -int32_t(u & 1);
}

/// Golomb–Rice parameters learned per context class within one stream of one level of one
/// block. The class is the bit width of the causal neighbours' summed magnitudes (x−1, y−1,
/// z−1); each class keeps an exponential running sum A ← A − A/8 + u, i.e. eight times the
/// mean magnitude, and k = bit_width(A/16), the bit width of half the mean. Against LOCO-I's
/// A/N with halving and k = ⌈log₂ mean⌉ this gained 3.2 % (LIDC) and 2.7 % (phantom) in ratio
/// and needs no count, no division-free search and no cap (BENCHMARKS.md lists the variants).
class AdaptiveRice {
  public:
    /// A prior of mean 2^(c−1) for class c: about the mean of three neighbours summing to 2^c.
    void reset() {
        for (int c = 0; c < kClasses; ++c) m_a[c] = 1u << std::clamp(c - 1 + kShift, kShift, 31);
    }
    /// 0 … 32: the class array has a slot for every bit width, so no clamp is needed.
    static int klass(uint32_t context_sum) { return int(std::bit_width(context_sum)); }
    /// At most 28, so a coefficient with fewer than kUnaryLimit ones takes ≤ 23 + 1 + 28 bits.
    int k(int c) const { return int(std::bit_width(m_a[c] >> (kShift + 1))); }
    void update(int c, uint32_t u) { m_a[c] += u - (m_a[c] >> kShift); }  // wraps on hostile data

  private:
    static constexpr int kClasses = 33, kShift = 3;
    uint32_t m_a[kClasses];
};

/// Zigzag magnitudes of one subband with a one-sample border on the low side of each axis,
/// so the causal neighbours (x−1, y−1, z−1) need no bounds checks. The border holds a small
/// prior magnitude.
struct PaddedSubband {
    static constexpr int P = kBlockSize / 2 + 1;
    static constexpr uint32_t kBorder = 2;
    uint32_t v[P * P * P];
    int h = 0;
    /// Fills the border of a side × side × depth unit only: every inner cell is written before
    /// the coder reads it.
    void reset(int side, int depth) {
        h = side;
        const int p = side + 1;
        std::fill_n(v, p * p, kBorder);  // z = −1
        for (int z = 1; z <= depth; ++z) {
            uint32_t* plane = v + z * p * p;
            std::fill_n(plane, p, kBorder);                      // y = −1
            for (int y = 1; y < p; ++y) plane[y * p] = kBorder;  // x = −1
        }
    }
    uint32_t& at(int x, int y, int z) { return v[((z + 1) * (h + 1) + y + 1) * (h + 1) + x + 1]; }
    uint32_t context(int x, int y, int z) const {
        const int p = h + 1;
        const int i = ((z + 1) * p + y + 1) * p + x + 1;
        return v[i - 1] + v[i - p] + v[i - p * p];
    }
};

/// Which rows of a unit are all zero. In lossy streams (quantizer step > 1) a row whose causal
/// rows (y − 1 and z − 1, where the unit has them) are all zero starts with a one-bit flag, 1
/// when it is all zero too and then coded no further: quantized details are mostly zero, and
/// a Rice code cannot spend less than a bit on a coefficient (+3.5 dB PSNR at 30:1 on LIDC).
/// Lossless streams have no flags: they gained 0.1–0.7 % and cost 12 % of the decode speed.
struct ZeroRows {
    bool zero[kBlockSize / 2][kBlockSize / 2];  ///< [z][y]
    bool flagged(int y, int z) const {
        return (y > 0 || z > 0) && (y == 0 || zero[z][y - 1]) && (z == 0 || zero[z - 1][y]);
    }
};

inline int32_t quantize(int32_t c, int q) {
    if (q <= 1) return c;
    const int32_t m = std::abs(c) / q;
    return c < 0 ? -m : m;
}
inline int32_t dequantize(int32_t m, int q) {
    if (q <= 1 || m == 0) return m;
    const int32_t r = std::abs(m) * q + q / 2;
    return m < 0 ? -r : r;
}
/// The quantizer step of detail level li (1 … 4: the steps to 2³ … 16³) in a block of step q:
/// q at the finest level and q / 1.837 per coarser one, 1.837 = √(1.5³) being the 5/3
/// synthesis gain of one 3-D level, so that each level's quantization adds about the same
/// error per coefficient to the decoded voxels (as JPEG 2000 weights its subbands). At least 1,
/// and 1 everywhere for q = 1 (lossless).
inline int level_step(int q, int li) {
    static constexpr int64_t kScale[5] = {0, 10570, 19418, 35673, 65536};  // 2^16 / 1.837^(4 − li)
    if (q <= 1) return 1;
    const int64_t s = (int64_t(q) * kScale[li] + 32768) >> 16;
    return s < 1 ? 1 : int(s);
}

/// The same for untrusted input: false when the value would pass the coefficient limit.
inline bool dequantize_checked(int32_t m, int q, int32_t& out) {
    const int64_t r = q <= 1 || m == 0 ? int64_t(std::abs(m)) : int64_t(std::abs(m)) * q + q / 2;
    if (r > kCoefficientLimit) return false;
    out = m < 0 ? -int32_t(r) : int32_t(r);
    return true;
}

/// Octant o (bits x,y,z) of the level-n step occupies [ox, ox+h) × … with h = n/2.
inline void octant_origin(int o, int h, int& ox, int& oy, int& oz) {
    ox = (o & 1) ? h : 0;
    oy = (o & 2) ? h : 0;
    oz = (o & 4) ? h : 0;
}

}  // namespace fathom::detail
