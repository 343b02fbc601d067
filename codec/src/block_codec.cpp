// Entropy coding of wavelet subbands. Each level's bits are byte-aligned, so the stream for
// level n is a prefix of the stream for 2n (thesis §3.1.1, adaptive decompression).
#include "bitstream_local.h"

#include <fathom/codec/block_codec.h>

#include <algorithm>
#include <bit>
#include <cstdlib>

namespace fathom {

namespace {

constexpr int S = kBlockSize;
constexpr int kUnaryLimit = 24;
/// No coefficient of 16-bit data after 4 levels of 5/3 comes near this; larger is corrupt.
constexpr int32_t kCoefficientLimit = 1 << 24;

inline uint32_t zigzag(int32_t v) { return (uint32_t(v) << 1) ^ uint32_t(v >> 31); }
inline int32_t unzigzag(uint32_t u) { return int32_t(u >> 1) ^ -int32_t(u & 1); }

/// Golomb–Rice parameters learned per context class within one level of one block. The class
/// is the bit width of the causal neighbours' summed magnitudes; each class keeps a running
/// mean (LOCO-I style A/N with halving), and k is the smallest with N·2^k ≥ A. Against a
/// fixed k = f(context) this gained 1.6 % (LIDC) and 2.6 % (phantom) in ratio (BENCHMARKS.md).
class AdaptiveRice {
  public:
    void reset() {
        for (int c = 0; c < kClasses; ++c) {
            m_n[c] = 1;
            m_a[c] = c == 0 ? 1 : (1u << (c - 1));
            m_k[c] = c == 0 ? 0 : c - 1;
        }
    }
    static int klass(uint32_t context_sum) { return std::min(kClasses - 1, int(std::bit_width(context_sum))); }
    int k(int c) const { return m_k[c]; }
    void update(int c, uint32_t u) {
        m_a[c] += u;
        if (++m_n[c] >= 32) {
            m_a[c] >>= 1;
            m_n[c] >>= 1;
        }
        int k = m_k[c];
        while (k < kMaxK && (m_n[c] << k) < m_a[c]) ++k;
        while (k > 0 && (m_n[c] << (k - 1)) >= m_a[c]) --k;
        m_k[c] = k;
    }

  private:
    static constexpr int kClasses = 28, kMaxK = 20;
    uint32_t m_a[kClasses], m_n[kClasses];
    int m_k[kClasses];
};

/// Zigzag magnitudes of one subband with a one-sample border on the low side of each axis,
/// so the causal neighbours (x−1, y−1, z−1) need no bounds checks. The border holds a small
/// prior magnitude.
struct PaddedSubband {
    static constexpr int P = kBlockSize / 2 + 1;
    static constexpr uint32_t kBorder = 2;
    uint32_t v[P * P * P];
    int h = 0;
    void reset(int side) {
        h = side;
        const int p = side + 1;
        std::fill_n(v, p * p * p, kBorder);
    }
    uint32_t& at(int x, int y, int z) { return v[((z + 1) * (h + 1) + y + 1) * (h + 1) + x + 1]; }
    uint32_t context(int x, int y, int z) const {
        const int p = h + 1;
        const int i = ((z + 1) * p + y + 1) * p + x + 1;
        return v[i - 1] + v[i - p] + v[i - p * p];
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

}  // namespace

int level_index(int n) {
    for (int i = 0; i < 5; ++i)
        if (kBlockLevels[i] == n) return i;
    return -1;
}

void quantize_details(int32_t* c, int qstep) {
    if (qstep <= 1) return;
    for (int i = 1; i < kBlockVoxels; ++i) c[i] = dequantize(quantize(c[i], qstep), qstep);
}

LevelEnds encode_block(const int32_t* voxels, int qstep, std::vector<uint8_t>& out) {
    alignas(64) int32_t c[kBlockVoxels];
    std::copy(voxels, voxels + kBlockVoxels, c);
    wavelet_forward_53(c);
    return encode_coefficients(c, qstep, out);
}

LevelEnds encode_coefficients(const int32_t* c, int qstep, std::vector<uint8_t>& out) {
    const size_t base = out.size();
    LevelEnds ends{};
    detail::BitWriter w(out);
    // Level 1: the DC coefficient, zigzag in 32 bits (16-bit data needs ~18).
    w.put(zigzag(c[0]), 32);
    w.align();
    ends[0] = uint32_t(out.size() - base);
    PaddedSubband zz;
    AdaptiveRice rice;
    for (int li = 1; li < 5; ++li) {
        const int n = kBlockLevels[li], h = n / 2;
        rice.reset();
        for (int o = 1; o < 8; ++o) {
            int ox, oy, oz;
            octant_origin(o, h, ox, oy, oz);
            bool all_zero = true;
            zz.reset(h);
            for (int z = 0; z < h; ++z)
                for (int y = 0; y < h; ++y)
                    for (int x = 0; x < h; ++x) {
                        const int32_t v = quantize(c[((oz + z) * S + oy + y) * S + ox + x], qstep);
                        zz.at(x, y, z) = zigzag(v);
                        all_zero = all_zero && v == 0;
                    }
            w.put(all_zero ? 1 : 0, 1);
            if (all_zero) continue;
            for (int z = 0; z < h; ++z)
                for (int y = 0; y < h; ++y)
                    for (int x = 0; x < h; ++x) {
                        const uint32_t u = zz.at(x, y, z);
                        const int cls = AdaptiveRice::klass(zz.context(x, y, z));
                        const int k = rice.k(cls);
                        rice.update(cls, u);
                        const uint32_t q = u >> k;
                        if (q < uint32_t(kUnaryLimit)) {
                            w.put_unary(int(q));
                            w.put(u, k);
                        } else {
                            w.put((uint64_t(1) << kUnaryLimit) - 1, kUnaryLimit);
                            w.put(u, 32);
                        }
                    }
        }
        w.align();
        ends[size_t(li)] = uint32_t(out.size() - base);
    }
    return ends;
}

namespace {

/// Decodes one level's seven subbands into c; false on an inconsistent stream.
template <bool kLossless>
bool decode_level(detail::BitReader& r, int h, int qstep, int32_t* c) {
    PaddedSubband zz;
    AdaptiveRice rice;
    rice.reset();
    for (int o = 1; o < 8; ++o) {
        int ox, oy, oz;
        octant_origin(o, h, ox, oy, oz);
        if (r.get(1) != 0) {  // all-zero subband
            for (int z = 0; z < h; ++z)
                for (int y = 0; y < h; ++y) std::fill_n(c + ((oz + z) * S + oy + y) * S + ox, h, 0);
            continue;
        }
        zz.reset(h);
        for (int z = 0; z < h; ++z)
            for (int y = 0; y < h; ++y) {
                int32_t* row = c + ((oz + z) * S + oy + y) * S + ox;
                for (int x = 0; x < h; ++x) {
                    const int cls = AdaptiveRice::klass(zz.context(x, y, z));
                    const int k = rice.k(cls);
                    const uint64_t bits = r.peek64();
                    const int q = std::countr_one(uint32_t(bits));
                    uint32_t u;
                    if (q < kUnaryLimit) {
                        // q ones, a zero and k bits: at most 24 + 1 + 20 < 56 bits.
                        u = (uint32_t(q) << k) | (uint32_t(bits >> (q + 1)) & ((1u << k) - 1));
                        r.skip(q + 1 + k);
                    } else {
                        r.skip(kUnaryLimit);
                        u = r.get(32);
                        if (u > uint32_t(2 * kCoefficientLimit)) return false;
                    }
                    zz.at(x, y, z) = u;
                    rice.update(cls, u);
                    if (kLossless) {
                        row[x] = unzigzag(u);
                    } else if (!dequantize_checked(unzigzag(u), qstep, row[x])) {
                        return false;  // a hostile quantizer step or coefficient
                    }
                }
            }
    }
    return !r.overrun();
}

}  // namespace

bool decode_block(const uint8_t* data, const LevelEnds& ends, int qstep, int n, int32_t* c) {
    const int top = level_index(n);
    if (top < 0 || qstep < 1 || qstep > 65536) return false;
    for (int i = 1; i < 5; ++i)
        if (ends[size_t(i)] < ends[size_t(i - 1)]) return false;
    if (ends[0] < 4) return false;
    detail::BitReader r(data, data + ends[0]);
    const int32_t dc = unzigzag(r.get(32));
    if (std::abs(int64_t(dc)) > kCoefficientLimit) return false;
    c[0] = dc;
    for (int li = 1; li <= top; ++li) {
        r.start(data + ends[size_t(li - 1)], data + ends[size_t(li)]);
        const int h = kBlockLevels[li] / 2;
        const bool ok = qstep == 1 ? decode_level<true>(r, h, qstep, c) : decode_level<false>(r, h, qstep, c);
        if (!ok) return false;
    }
    wavelet_inverse_53(c, n);
    return true;
}

}  // namespace fathom
