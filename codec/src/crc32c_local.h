#pragma once
// CRC-32C (Castagnoli), the block streams' checksum. Private to codec/.
#include <cstddef>
#include <cstdint>

namespace fathom::detail {

/// CRC-32C of n bytes, continuing from `crc` (0 to start). SSE4.2's crc32 instruction where
/// the CPU has it (about 8 bytes per 3 cycles), a slicing-by-8 table otherwise; both give the
/// same value.
uint32_t crc32c(const void* data, size_t n, uint32_t crc = 0);

/// The two implementations crc32c chooses between, for tests.
uint32_t crc32c_table(const void* data, size_t n, uint32_t crc);
uint32_t crc32c_sse42(const void* data, size_t n, uint32_t crc);

}  // namespace fathom::detail
