// Entropy coding of wavelet subbands. Each level's bits are byte-aligned, so the stream for
// level n is a prefix of the stream for 2n (thesis §3.1.1, adaptive decompression).
#include "bitstream_local.h"

#include <fathom/codec/block_codec.h>

#include <algorithm>
#include <bit>
#include <cstdlib>
#include <cstring>

namespace fathom {

namespace {

constexpr int S = kBlockSize;
constexpr int kUnaryLimit = 24;
/// No coefficient of 16-bit data after 4 levels of 5/3 comes near this; larger is corrupt.
constexpr int32_t kCoefficientLimit = 1 << 24;
/// The 8³ and 16³ steps (subbands of h³ with h ≥ 4) spread their seven subbands over
/// kStreams independent bit streams, subband o in stream (o − 1) mod kStreams, each with its
/// own Rice statistics, and the level's bytes start with the first kStreams − 1 streams'
/// lengths (u16, little-endian). Each coefficient's context needs the one before it, so one
/// stream is one long dependency chain; the decoder runs kStreams of them at once.
constexpr int kStreams = 3;
inline int stream_count(int h) { return h >= 4 ? kStreams : 1; }

inline uint32_t zigzag(int32_t v) { return (uint32_t(v) << 1) ^ uint32_t(v >> 31); }
inline int32_t unzigzag(uint32_t u) { return int32_t(u >> 1) ^ -int32_t(u & 1); }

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
    /// Fills the border only: every inner cell is written before the coder reads it.
    void reset(int side) {
        h = side;
        const int p = side + 1;
        std::fill_n(v, p * p, kBorder);  // z = −1
        for (int z = 1; z < p; ++z) {
            uint32_t* plane = v + z * p * p;
            std::fill_n(plane, p, kBorder);  // y = −1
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

namespace {

/// Codes one subband (octant o of the level with side h): an all-zero flag, then every
/// coefficient's zigzag magnitude, Rice-coded with k from its causal neighbours' class.
void encode_subband(detail::BitWriter& w, AdaptiveRice& rice, PaddedSubband& zz, const int32_t* c,
                    int o, int h, int qstep) {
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
    if (all_zero) return;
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

}  // namespace

LevelEnds encode_coefficients(const int32_t* c, int qstep, std::vector<uint8_t>& out) {
    const size_t base = out.size();
    LevelEnds ends{};
    // Level 1: the DC coefficient, zigzag in 32 bits (16-bit data needs ~18).
    {
        detail::BitWriter w(out);
        w.put(zigzag(c[0]), 32);
        w.align();
    }
    ends[0] = uint32_t(out.size() - base);
    PaddedSubband zz;
    AdaptiveRice rice;
    std::vector<uint8_t> part[kStreams];
    for (int li = 1; li < 5; ++li) {
        const int h = kBlockLevels[li] / 2, streams = stream_count(h);
        for (int st = 0; st < streams; ++st) {
            part[st].clear();
            detail::BitWriter w(part[st]);
            rice.reset();
            for (int o = st + 1; o < 8; o += streams) encode_subband(w, rice, zz, c, o, h, qstep);
            w.align();
        }
        for (int st = 0; st + 1 < streams; ++st) {  // < 3 subbands × 512 × 7 bytes: fits a u16
            out.push_back(uint8_t(part[st].size()));
            out.push_back(uint8_t(part[st].size() >> 8));
        }
        for (int st = 0; st < streams; ++st) out.insert(out.end(), part[st].begin(), part[st].end());
        ends[size_t(li)] = uint32_t(out.size() - base);
    }
    return ends;
}

namespace {

/// Decodes M subbands of side h at once, subband i from stream i, in lockstep: M independent
/// dependency chains for the out-of-order core. Readers and statistics are copied into local
/// arrays so the compiler can keep them in registers or address them off the stack pointer
/// (through the callers' pointers every store could alias them). The serial loop only writes
/// zigzag magnitudes into the padded context arrays; a second, vectorizable pass turns them
/// into coefficients. False on an inconsistent stream.
template <int M, bool kLossless, int h>
bool decode_subbands(detail::BitReader* const* readers, AdaptiveRice* const* rices, const int* octants,
                     int qstep, int32_t* c) {
    constexpr int p = h + 1;
    detail::BitReader r[M];
    AdaptiveRice rice[M];
    PaddedSubband zz[M];
    for (int i = 0; i < M; ++i) {
        r[i] = *readers[i];
        rice[i] = *rices[i];
        zz[i].reset(h);
    }
    for (int z = 0; z < h; ++z)
        for (int y = 0; y < h; ++y) {
            const int at = ((z + 1) * p + y + 1) * p + 1;  // (0, y, z) in the padded arrays
            uint32_t left[M];
            for (int i = 0; i < M; ++i) left[i] = PaddedSubband::kBorder;
            for (int x = 0; x < h; ++x) {
#pragma GCC unroll 4  // the lanes must become registers, not an indexed array
                for (int i = 0; i < M; ++i) {
                    uint32_t* v = zz[i].v + at + x;
                    const int cls = AdaptiveRice::klass(left[i] + v[-p] + v[-p * p]);
                    const int k = rice[i].k(cls);
                    const uint64_t bits = r[i].peek64();
                    const int q = std::countr_one(uint32_t(bits));
                    uint32_t u;
                    if (q < kUnaryLimit) [[likely]] {
                        // q ones, a zero and k bits: at most 23 + 1 + 28 ≤ 56 bits.
                        u = (uint32_t(q) << k) | (uint32_t(bits >> (q + 1)) & ((1u << k) - 1));
                        r[i].consume(q + 1 + k);
                    } else {
                        r[i].consume(kUnaryLimit);
                        u = r[i].get(32);
                        if (u > uint32_t(2 * kCoefficientLimit)) return false;
                    }
                    *v = u;
                    left[i] = u;
                    rice[i].update(cls, u);
                }
            }
        }
    for (int i = 0; i < M; ++i) {
        *readers[i] = r[i];
        *rices[i] = rice[i];
        int ox, oy, oz;
        octant_origin(octants[i], h, ox, oy, oz);
        for (int z = 0; z < h; ++z)
            for (int y = 0; y < h; ++y) {
                const uint32_t* from = zz[i].v + ((z + 1) * p + y + 1) * p + 1;
                int32_t* row = c + ((oz + z) * S + oy + y) * S + ox;
                if constexpr (kLossless) {
                    for (int x = 0; x < h; ++x) row[x] = unzigzag(from[x]);
                } else {
                    for (int x = 0; x < h; ++x)
                        if (!dequantize_checked(unzigzag(from[x]), qstep, row[x])) return false;
                }
            }
    }
    return true;
}

/// Decodes one level's seven subbands from its bytes [p, end) into c; false when the bytes are
/// inconsistent.
template <bool kLossless, int h>
bool decode_level(const uint8_t* p, const uint8_t* end, int qstep, int32_t* c) {
    constexpr int streams = h >= 4 ? kStreams : 1;
    if (end - p < 2 * (streams - 1)) return false;
    detail::BitReader reader[kStreams];
    AdaptiveRice rice[kStreams];
    const uint8_t* q = p + 2 * (streams - 1);
    for (int st = 0; st < streams; ++st) {
        const size_t len = st + 1 < streams ? size_t(p[2 * st]) | size_t(p[2 * st + 1]) << 8 : size_t(end - q);
        if (len > size_t(end - q)) return false;
        reader[st].start(q, q + len);
        rice[st].reset();
        q += len;
    }
    // Group g holds subbands g·streams + 1 … (one from each stream); all-zero ones drop out.
    for (int first = 1; first < 8; first += streams) {
        detail::BitReader* rs[kStreams];
        AdaptiveRice* ri[kStreams];
        int octants[kStreams];
        int m = 0;
        for (int st = 0; st < streams && first + st < 8; ++st) {
            const int o = first + st;
            if (reader[st].get(1) != 0) {  // all-zero subband
                int ox, oy, oz;
                octant_origin(o, h, ox, oy, oz);
                for (int z = 0; z < h; ++z)
                    for (int y = 0; y < h; ++y) std::fill_n(c + ((oz + z) * S + oy + y) * S + ox, h, 0);
                continue;
            }
            rs[m] = &reader[st];
            ri[m] = &rice[st];
            octants[m++] = o;
        }
        bool ok = true;
        switch (m) {
        case 0: break;
        case 1: ok = decode_subbands<1, kLossless, h>(rs, ri, octants, qstep, c); break;
        case 2: ok = decode_subbands<2, kLossless, h>(rs, ri, octants, qstep, c); break;
        default: ok = decode_subbands<3, kLossless, h>(rs, ri, octants, qstep, c); break;
        }
        if (!ok) return false;
    }
    for (int st = 0; st < streams; ++st)
        if (reader[st].overrun()) return false;
    return true;
}

/// decode_level for level index li (1 … 4), with the subband side a constant.
template <bool kLossless>
bool decode_level_any(int li, const uint8_t* p, const uint8_t* end, int qstep, int32_t* c) {
    switch (li) {
    case 1: return decode_level<kLossless, 1>(p, end, qstep, c);
    case 2: return decode_level<kLossless, 2>(p, end, qstep, c);
    case 3: return decode_level<kLossless, 4>(p, end, qstep, c);
    default: return decode_level<kLossless, 8>(p, end, qstep, c);
    }
}

}  // namespace

bool decode_block(const uint8_t* data, const LevelEnds& ends, int qstep, int n, int32_t* c) {
    const int top = level_index(n);
    if (top < 0 || qstep < 1 || qstep > 65536) return false;
    for (int i = 1; i < 5; ++i)
        if (ends[size_t(i)] < ends[size_t(i - 1)]) return false;
    if (ends[0] < 4) return false;
    uint32_t dc_zigzag;
    std::memcpy(&dc_zigzag, data, 4);
    const int32_t dc = unzigzag(dc_zigzag);
    if (std::abs(int64_t(dc)) > kCoefficientLimit) return false;
    c[0] = dc;
    for (int li = 1; li <= top; ++li) {
        const uint8_t* from = data + ends[size_t(li - 1)];
        const uint8_t* to = data + ends[size_t(li)];
        const bool ok = qstep == 1 ? decode_level_any<true>(li, from, to, qstep, c)
                                   : decode_level_any<false>(li, from, to, qstep, c);
        if (!ok) return false;
    }
    wavelet_inverse_53(c, n);
    return true;
}

}  // namespace fathom
