#pragma once
// Bit I/O for the block entropy coder: LSB-first, 64-bit buffered. Private to codec/.
#include <bit>
#include <cstdint>
#include <cstring>
#include <vector>

namespace fathom::detail {

class BitWriter {
  public:
    explicit BitWriter(std::vector<uint8_t>& out) : m_out(out) {}
    /// Appends the low `n` bits of v (n ≤ 32).
    void put(uint64_t v, int n) {
        m_acc |= (v & ((uint64_t(1) << n) - 1)) << m_bits;
        m_bits += n;
        if (m_bits >= 32) {
            const uint32_t w = uint32_t(m_acc);
            const size_t at = m_out.size();
            m_out.resize(at + 4);
            std::memcpy(m_out.data() + at, &w, 4);
            m_acc >>= 32;
            m_bits -= 32;
        }
    }
    /// `count` one bits then a zero (count < 32).
    void put_unary(int count) { put((uint64_t(1) << count) - 1, count + 1); }
    /// Flushes to a byte boundary.
    void align() {
        while (m_bits > 0) {
            m_out.push_back(uint8_t(m_acc));
            m_acc >>= 8;
            m_bits = m_bits > 8 ? m_bits - 8 : 0;
        }
        m_acc = 0;
    }

  private:
    std::vector<uint8_t>& m_out;
    uint64_t m_acc = 0;
    int m_bits = 0;
};

/// Reads bits from [begin, end). Past the end it yields zeros and records the overrun, so a
/// corrupt stream can never read out of bounds or loop forever.
class BitReader {
  public:
    BitReader(const uint8_t* begin, const uint8_t* end) : m_p(begin), m_end(end) { refill(); }
    uint32_t peek32() { return uint32_t(m_acc); }
    /// At least 48 valid bits (zeros past the end).
    uint64_t peek64() const { return m_acc; }
    void skip(int n) {
        m_acc >>= n;
        m_bits -= n;
        m_consumed += uint64_t(n);
        if (m_bits < 48) refill();
    }
    uint32_t get(int n) {
        if (n == 0) return 0;
        const uint32_t v = uint32_t(m_acc) & uint32_t((uint64_t(1) << n) - 1);
        skip(n);
        return v;
    }
    /// Number of consecutive one bits at the head (up to 32).
    int ones() { return std::countr_one(uint32_t(m_acc)); }
    bool overrun() const { return m_consumed > m_total_bits; }
    void start(const uint8_t* begin, const uint8_t* end) {
        m_p = begin;
        m_end = end;
        m_acc = 0;
        m_bits = 0;
        m_consumed = 0;
        m_total_bits = 0;
        refill();
    }

  private:
    void refill() {
        if (m_end - m_p >= 8) {  // fast path: one unaligned 64-bit load
            uint64_t w;
            std::memcpy(&w, m_p, 8);
            const int take = (63 - m_bits) >> 3;
            m_acc |= w << m_bits;
            m_p += take;
            m_bits += take * 8;
            m_total_bits += uint64_t(take) * 8;
            return;
        }
        while (m_bits <= 56) {
            uint64_t byte = 0;
            if (m_p < m_end) {
                byte = *m_p++;
                m_total_bits += 8;
            }
            m_acc |= byte << m_bits;
            m_bits += 8;
        }
    }
    const uint8_t* m_p;
    const uint8_t* m_end;
    uint64_t m_acc = 0;
    int m_bits = 0;
    uint64_t m_consumed = 0, m_total_bits = 0;
};

}  // namespace fathom::detail
