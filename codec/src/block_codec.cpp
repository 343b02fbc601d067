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

/// Rice parameter from the magnitudes of already-coded causal neighbours.
inline int rice_k(uint32_t context_sum) {
    // context_sum ≈ 3 neighbours' zigzag magnitudes; mean ≈ sum/3 ≈ (sum·11) >> 5.
    const uint32_t mean = (context_sum * 11) >> 5;
    return mean == 0 ? 0 : std::min(20, int(std::bit_width(mean)) - 1);
}

/// The three causal neighbours (x−1, y−1, z−1) inside a subband of side h, as zigzag values;
/// missing neighbours repeat the previous coded magnitude.
template <class Get>
inline uint32_t context(const Get& get, int x, int y, int z, uint32_t prev) {
    const uint32_t l = x > 0 ? get(x - 1, y, z) : prev;
    const uint32_t u = y > 0 ? get(x, y - 1, z) : prev;
    const uint32_t b = z > 0 ? get(x, y, z - 1) : prev;
    return l + u + b;
}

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

LevelEnds encode_block(const int32_t* voxels, int qstep, std::vector<uint8_t>& out) {
    alignas(64) int32_t c[kBlockVoxels];
    std::copy(voxels, voxels + kBlockVoxels, c);
    wavelet_forward_53(c);
    const size_t base = out.size();
    LevelEnds ends{};
    detail::BitWriter w(out);
    // Level 1: the DC coefficient, zigzag in 32 bits (16-bit data needs ~18).
    w.put(zigzag(c[0]), 32);
    w.align();
    ends[0] = uint32_t(out.size() - base);
    alignas(64) uint32_t zz[kBlockVoxels / 8];
    for (int li = 1; li < 5; ++li) {
        const int n = kBlockLevels[li], h = n / 2;
        for (int o = 1; o < 8; ++o) {
            int ox, oy, oz;
            octant_origin(o, h, ox, oy, oz);
            bool all_zero = true;
            for (int z = 0; z < h; ++z)
                for (int y = 0; y < h; ++y)
                    for (int x = 0; x < h; ++x) {
                        const int32_t v = quantize(c[((oz + z) * S + oy + y) * S + ox + x], qstep);
                        zz[(z * h + y) * h + x] = zigzag(v);
                        all_zero = all_zero && v == 0;
                    }
            w.put(all_zero ? 1 : 0, 1);
            if (all_zero) continue;
            auto get = [&](int x, int y, int z) { return zz[(z * h + y) * h + x]; };
            uint32_t prev = 2;
            for (int z = 0; z < h; ++z)
                for (int y = 0; y < h; ++y)
                    for (int x = 0; x < h; ++x) {
                        const uint32_t u = zz[(z * h + y) * h + x];
                        const int k = rice_k(context(get, x, y, z, prev));
                        const uint32_t q = u >> k;
                        if (q < uint32_t(kUnaryLimit)) {
                            w.put_unary(int(q));
                            w.put(u, k);
                        } else {
                            w.put((uint64_t(1) << kUnaryLimit) - 1, kUnaryLimit);
                            w.put(u, 32);
                        }
                        prev = u;
                    }
        }
        w.align();
        ends[size_t(li)] = uint32_t(out.size() - base);
    }
    return ends;
}

bool decode_block(const uint8_t* data, const LevelEnds& ends, int qstep, int n, int32_t* c) {
    const int top = level_index(n);
    if (top < 0) return false;
    for (int i = 1; i < 5; ++i)
        if (ends[size_t(i)] < ends[size_t(i - 1)]) return false;
    if (ends[0] < 4) return false;
    detail::BitReader r(data, data + ends[0]);
    const int32_t dc = unzigzag(r.get(32));
    if (std::abs(int64_t(dc)) > kCoefficientLimit) return false;
    c[0] = dc;
    alignas(64) uint32_t zz[kBlockVoxels / 8];
    for (int li = 1; li <= top; ++li) {
        const int lvl = kBlockLevels[li], h = lvl / 2;
        r.start(data + ends[size_t(li - 1)], data + ends[size_t(li)]);
        for (int o = 1; o < 8; ++o) {
            int ox, oy, oz;
            octant_origin(o, h, ox, oy, oz);
            const bool all_zero = r.get(1) != 0;
            if (all_zero) {
                for (int z = 0; z < h; ++z)
                    for (int y = 0; y < h; ++y)
                        std::fill_n(c + ((oz + z) * S + oy + y) * S + ox, h, 0);
                continue;
            }
            auto get = [&](int x, int y, int z) { return zz[(z * h + y) * h + x]; };
            uint32_t prev = 2;
            for (int z = 0; z < h; ++z)
                for (int y = 0; y < h; ++y)
                    for (int x = 0; x < h; ++x) {
                        const int k = rice_k(context(get, x, y, z, prev));
                        const int q = r.ones();
                        uint32_t u;
                        if (q < kUnaryLimit) {
                            r.skip(q + 1);
                            u = (uint32_t(q) << k) | r.get(k);
                        } else {
                            r.skip(kUnaryLimit);
                            u = r.get(32);
                        }
                        zz[(z * h + y) * h + x] = u;
                        prev = u;
                        const int32_t v = dequantize(unzigzag(u), qstep);
                        if (v > kCoefficientLimit || v < -kCoefficientLimit) return false;
                        c[((oz + z) * S + oy + y) * S + ox + x] = v;
                    }
        }
        if (r.overrun()) return false;
    }
    wavelet_inverse_53(c, n);
    return true;
}

}  // namespace fathom
