// Entropy coding of wavelet subbands. Each level's bits are byte-aligned, so the stream for
// level n is a prefix of the stream for 2n (thesis §3.1.1, adaptive decompression).
#include "bitstream_local.h"
#include "block_decode_local.h"
#include "block_model_local.h"

#include <fathom/codec/block_codec.h>

#include <algorithm>
#include <bit>
#include <cstring>

namespace fathom {

using namespace detail;

int level_index(int n) {
    for (int i = 0; i < 5; ++i)
        if (kBlockLevels[i] == n) return i;
    return -1;
}

void quantize_details(int32_t* c, int qstep) {
    if (qstep <= 1) return;
    int step[5];
    for (int li = 1; li < 5; ++li) step[li] = level_step(qstep, li);
    for (int z = 0; z < S; ++z)
        for (int y = 0; y < S; ++y)
            for (int x = 0; x < S; ++x) {
                // Mallat layout: the detail level of a coefficient is the bit width of its
                // largest coordinate (1 for the 2³ step … 4 for the 16³ step; 0 is the DC).
                const int li = int(std::bit_width(unsigned(std::max({x, y, z}))));
                if (li == 0) continue;
                int32_t& v = c[(z * S + y) * S + x];
                v = dequantize(quantize(v, step[li]), step[li]);
            }
}

LevelEnds encode_block(const int32_t* voxels, int qstep, std::vector<uint8_t>& out) {
    alignas(64) int32_t c[kBlockVoxels];
    std::copy(voxels, voxels + kBlockVoxels, c);
    wavelet_forward_53(c);
    return encode_coefficients(c, qstep, out);
}

namespace {

/// Codes one unit (planes [z0, z0 + depth) of a subband of side h): an all-zero flag, then
/// every coefficient's zigzag magnitude, Rice-coded with k from its causal neighbours' class;
/// in lossy streams, rows after zero rows carry a zero-row flag first (ZeroRows).
void encode_unit(BitWriter& w, AdaptiveRice& rice, PaddedSubband& zz, const int32_t* c,
                 const CodingUnit& unit, int h, int qstep, int q) {
    int ox, oy, oz;
    octant_origin(unit.octant, h, ox, oy, oz);
    oz += unit.z0;
    bool all_zero = true;
    zz.reset(h, unit.depth);
    for (int z = 0; z < unit.depth; ++z)
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < h; ++x) {
                const int32_t v = quantize(c[((oz + z) * S + oy + y) * S + ox + x], q);
                zz.at(x, y, z) = zigzag(v);
                all_zero = all_zero && v == 0;
            }
    w.put(all_zero ? 1 : 0, 1);
    if (all_zero) return;
    ZeroRows rows;
    for (int z = 0; z < unit.depth; ++z)
        for (int y = 0; y < h; ++y) {
            if (qstep > 1) {  // zero-row flags: lossy streams only
                bool row_zero = true;
                for (int x = 0; x < h; ++x) row_zero = row_zero && zz.at(x, y, z) == 0;
                const bool flagged = rows.flagged(y, z);
                rows.zero[z][y] = row_zero;
                if (flagged) {
                    w.put(row_zero ? 1 : 0, 1);
                    if (row_zero) continue;
                }
            }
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
}

}  // namespace

LevelEnds encode_coefficients(const int32_t* c, int qstep, std::vector<uint8_t>& out) {
    const size_t base = out.size();
    LevelEnds ends{};
    // Level 1: the DC coefficient, zigzag in 32 bits (16-bit data needs ~18).
    {
        BitWriter w(out);
        w.put(zigzag(c[0]), 32);
        w.align();
    }
    ends[0] = uint32_t(out.size() - base);
    PaddedSubband zz;
    AdaptiveRice rice;
    // Per-stream buffers, reused across blocks by each worker thread instead of allocated per
    // block.
    thread_local std::vector<uint8_t> part[kStreams];
    for (int li = 1; li < 5; ++li) {
        const int h = kBlockLevels[li] / 2, streams = stream_count(h);
        CodingUnit unit[kMaxUnits];
        const int units = level_units(h, unit);
        for (int st = 0; st < streams; ++st) {
            part[st].clear();
            BitWriter w(part[st]);
            rice.reset();
            for (int i = st; i < units; i += streams)
                encode_unit(w, rice, zz, c, unit[i], h, qstep, level_step(qstep, li));
            w.align();
        }
        for (int st = 0; st + 1 < streams; ++st) {  // ≤ 3.5 subbands × 512 × 7 bytes: fits a u16
            out.push_back(uint8_t(part[st].size()));
            out.push_back(uint8_t(part[st].size() >> 8));
        }
        for (int st = 0; st < streams; ++st)
            out.insert(out.end(), part[st].begin(), part[st].end());
        ends[size_t(li)] = uint32_t(out.size() - base);
    }
    return ends;
}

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
    if (!active_decode_levels()(data, ends, qstep, top, c)) return false;
    wavelet_inverse_53(c, n);
    return true;
}

}  // namespace fathom
