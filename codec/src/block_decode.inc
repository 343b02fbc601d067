// The coefficient decoder's templates. Included twice by block_decode.cpp, once compiled for
// baseline x86-64 and once with BMI1/BMI2/LZCNT, each inside its own namespace, so nothing
// compiled with the extra instructions can be picked up by the baseline path. It has no
// includes of its own; the small inline helpers it calls (bit reader, Rice model) are
// inlined into each build.

/// Decodes M coding units of depth D (subbands of side h, or halves of one) at once, unit i
/// from stream i, in lockstep: M independent dependency chains for the out-of-order core.
/// Readers and statistics are copied into local arrays so the compiler can keep them in
/// registers or address them off the stack pointer (through the callers' pointers every store
/// could alias them). The serial loop only writes zigzag magnitudes into the padded context
/// arrays; a second, vectorizable pass turns them into coefficients. False on an inconsistent
/// stream.
template <int M, bool kLossless, int h, int D>
bool decode_units(BitReader* const* readers, AdaptiveRice* const* rices, const CodingUnit* const* units,
                  int qstep, int32_t* c) {
    constexpr int p = h + 1;
    BitReader r[M];
    AdaptiveRice rice[M];
    PaddedSubband zz[M];
    for (int i = 0; i < M; ++i) {
        r[i] = *readers[i];
        rice[i] = *rices[i];
        zz[i].reset(h, D);
    }
    ZeroRows rows[M];
    for (int z = 0; z < D; ++z)
        for (int y = 0; y < h; ++y) {
            const int at = ((z + 1) * p + y + 1) * p + 1;  // (0, y, z) in the padded arrays
            uint32_t left[M], any[M];
            bool live[M];
            for (int i = 0; i < M; ++i) {
                left[i] = PaddedSubband::kBorder;
                any[i] = 0;
                live[i] = kLossless || !(rows[i].flagged(y, z) && r[i].get(1) != 0);
                if (!live[i])
                    for (int x = 0; x < h; ++x) zz[i].v[at + x] = 0;  // a flagged zero row
            }
            for (int x = 0; x < h; ++x) {
#pragma GCC unroll 4  // the lanes must become registers, not an indexed array
                for (int i = 0; i < M; ++i) {
                    if (!kLossless && !live[i]) continue;
                    uint32_t* v = zz[i].v + at + x;
                    const int cls = AdaptiveRice::klass(left[i] + v[-p] + v[-p * p]);
                    const int k = rice[i].k(cls);
                    const uint64_t bits = r[i].peek64();
                    // Leading ones, counted up to the escape length (so ctz never sees zero).
                    const int q = __builtin_ctz(~uint32_t(bits) | (1u << kUnaryLimit));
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
                    if constexpr (!kLossless) any[i] |= u;
                    rice[i].update(cls, u);
                }
            }
            if constexpr (!kLossless)
                for (int i = 0; i < M; ++i) rows[i].zero[z][y] = any[i] == 0;
        }
    for (int i = 0; i < M; ++i) {
        *readers[i] = r[i];
        *rices[i] = rice[i];
        int ox, oy, oz;
        octant_origin(units[i]->octant, h, ox, oy, oz);
        oz += units[i]->z0;
        for (int z = 0; z < D; ++z)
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

/// The lockstep decode of the m non-zero units of one group, all of depth D.
template <bool kLossless, int h, int D>
bool decode_group(int m, BitReader* const* rs, AdaptiveRice* const* ri, const CodingUnit* const* us,
                  int qstep, int32_t* c) {
    static_assert(kStreams == 2, "one case per lane count");
    switch (m) {
    case 0: return true;
    case 1: return decode_units<1, kLossless, h, D>(rs, ri, us, qstep, c);
    default: return decode_units<2, kLossless, h, D>(rs, ri, us, qstep, c);
    }
}

/// Decodes one level's coding units from its bytes [p, end) into c; false when the bytes are
/// inconsistent.
template <bool kLossless, int h>
bool decode_level(const uint8_t* p, const uint8_t* end, int qstep, int32_t* c) {
    constexpr int streams = stream_count(h);
    if (end - p < 2 * (streams - 1)) return false;
    BitReader reader[kStreams];
    AdaptiveRice rice[kStreams];
    const uint8_t* q = p + 2 * (streams - 1);
    for (int st = 0; st < streams; ++st) {
        const size_t len = st + 1 < streams ? size_t(p[2 * st]) | size_t(p[2 * st + 1]) << 8 : size_t(end - q);
        if (len > size_t(end - q)) return false;
        reader[st].start(q, q + len);
        rice[st].reset();
        q += len;
    }
    CodingUnit unit[kMaxUnits];
    const int units = level_units(h, unit);
    // Group g holds units g·streams … (one from each stream, all of one depth); all-zero units
    // drop out of the lockstep.
    for (int first = 0; first < units; first += streams) {
        BitReader* rs[kStreams];
        AdaptiveRice* ri[kStreams];
        const CodingUnit* us[kStreams];
        int m = 0;
        for (int st = 0; st < streams && first + st < units; ++st) {
            const CodingUnit& u = unit[first + st];
            if (reader[st].get(1) != 0) {  // all zero
                int ox, oy, oz;
                octant_origin(u.octant, h, ox, oy, oz);
                for (int z = u.z0; z < u.z0 + u.depth; ++z)
                    for (int y = 0; y < h; ++y) {
                        int32_t* row = c + ((oz + z) * S + oy + y) * S + ox;
                        for (int x = 0; x < h; ++x) row[x] = 0;
                    }
                continue;
            }
            rs[m] = &reader[st];
            ri[m] = &rice[st];
            us[m++] = &u;
        }
        const bool ok = unit[first].depth == h ? decode_group<kLossless, h, h>(m, rs, ri, us, qstep, c)
                                               : decode_group<kLossless, h, h / 2>(m, rs, ri, us, qstep, c);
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

/// Decodes the detail levels 1 … top (index into kBlockLevels) of a block stream into c.
inline bool decode_levels(const uint8_t* data, const LevelEnds& ends, int qstep, int top, int32_t* c) {
    for (int li = 1; li <= top; ++li) {
        const uint8_t* from = data + ends[size_t(li - 1)];
        const uint8_t* to = data + ends[size_t(li)];
        const bool ok = qstep == 1 ? decode_level_any<true>(li, from, to, qstep, c)
                                   : decode_level_any<false>(li, from, to, level_step(qstep, li), c);
        if (!ok) return false;
    }
    return true;
}
