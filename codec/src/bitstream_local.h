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
///
/// After every refill at least 56 bits are valid. The decoder's hot loop consumes at most 50
/// bits per coefficient and then refills unconditionally (`consume`): the refill reads 8
/// bytes, counts the whole ones, and ORs the rest in again next time (F. Giesen's branchless
/// "variant 4"), so the only branch is the rarely-taken tail path near the end.
class BitReader {
  public:
    BitReader() = default;
    BitReader(const uint8_t* begin, const uint8_t* end) { start(begin, end); }
    /// At least 56 valid bits (zeros past the end).
    uint64_t peek64() const { return m_acc; }
    /// Drops n ≤ 56 bits and refills.
    void consume(int n) {
        m_acc >>= n;
        m_bits -= n;
        refill();
    }
    uint32_t get(int n) {
        if (n == 0) return 0;
        const uint32_t v = uint32_t(m_acc) & uint32_t((uint64_t(1) << n) - 1);
        consume(n);
        return v;
    }
    /// True once any bit past the end has been consumed: only the zero padding lies beyond
    /// the real bits still held, and that padding was appended after them.
    bool overrun() const { return m_pad > m_bits; }
    void start(const uint8_t* begin, const uint8_t* end) {
        m_p = begin;
        m_end = end;
        m_acc = 0;
        m_bits = 0;
        m_pad = 0;
        refill();
    }

  private:
    void refill() {
        if (m_end - m_p >= 8) [[likely]] {
            uint64_t w;
            std::memcpy(&w, m_p, 8);
            m_acc |= w << m_bits;
            m_p += (63 - m_bits) >> 3;
            m_bits |= 56;
            return;
        }
        while (m_bits <= 56) {
            uint64_t byte = 0;
            if (m_p < m_end) {
                byte = *m_p++;
            } else {
                m_pad += 8;
            }
            m_acc |= byte << m_bits;
            m_bits += 8;
        }
    }
    const uint8_t* m_p = nullptr;
    const uint8_t* m_end = nullptr;
    uint64_t m_acc = 0;
    int m_bits = 0;
    int m_pad = 0;  ///< zero bits appended past the end
};

}  // namespace fathom::detail
