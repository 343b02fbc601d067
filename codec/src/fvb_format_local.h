#pragma once
// The on-disk header of .fvb files. Private to codec/. Little-endian, fixed 512 bytes.
#include <cstddef>
#include <cstdint>

namespace fathom::detail {

inline constexpr char kFvbMagic[8] = {'F', 'V', 'B', '1', '\r', '\n', 0x1a, '\n'};
// 2: the 8³ and 16³ steps in three streams; 3: the block table and metadata compressed into
// one block index (fvb_index_local.h)
inline constexpr uint32_t kFvbVersion = 4;
/// The oldest format the reader takes: 3 differs from 4 only in its index records.
inline constexpr uint32_t kFvbOldestVersion = 3;

struct FvbHeader {
    char magic[8];
    uint32_t version;
    uint32_t header_bytes;  // 512
    int32_t dims[3];
    uint32_t block_size;  // 16
    double spacing[3];
    double origin[3];
    double direction[9];
    double slope, intercept;      // stored → physical, float quantization folded in
    double float_scale;           // float32 inputs: physical step; 0 otherwise
    double max_error;             // largest |decoded − input|, physical
    uint8_t original_type;        // VoxelType of the input
    uint8_t stored_type;          // VoxelType the decoded integers fit
    uint8_t lossless;
    uint8_t levels;               // 5: 1, 2, 4, 8, 16
    char modality[16];
    char units[16];
    uint64_t block_count;
    uint64_t streams_offset, streams_bytes;
    uint64_t index_offset, index_bytes;  // the block index, after the streams
    uint64_t reserved_offsets[2];
    uint32_t index_crc, reserved_crc;
    uint8_t pad[512 - 292];
    uint32_t header_crc;  // CRC-32C of the preceding 508 bytes (every checksum is CRC-32C)
};
static_assert(sizeof(FvbHeader) == 512);
static_assert(offsetof(FvbHeader, header_crc) == 508);

}  // namespace fathom::detail
