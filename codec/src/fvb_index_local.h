#pragma once
// The block index of .fvb files (format 4; the reader also takes format 3): the block table and the
// per-block metadata, stored compressed after the streams. Private to codec/.
//
// Layout (format 4): a u32 chunk count, a u32 compressed size per chunk, then the chunks. Chunk k
// holds blocks [k·kIndexChunkBlocks, (k+1)·kIndexChunkBlocks) as one zlib stream of their records,
// transposed byte by byte (byte j of every record, then byte j + 1: the slowly varying bytes
// of a field lie together, which is what makes the index compress to half its size). A record
// is the 136 bytes of BlockEntry and BlockMeta less what the reader can rebuild: the stream
// offset (the sum of the previous blocks' lengths, streams being in block order), the voxel
// count (the grid's true extent) and the reserved fields. Level ends are stored as the bytes
// of each level, and the RMS figures as bfloat16 (index_precision): 104 bytes.
#include <fathom/codec/fvb.h>
#include <fathom/core/huge_pages.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace fathom::detail {

inline constexpr size_t kIndexChunkBlocks = 4096;

/// Builds the index section block by block, compressing each chunk as soon as it is full, so
/// a writer holds the raw records of one chunk and the compressed bytes of the others (about
/// half of what the raw records of every block would take).
class IndexBuilder {
  public:
    explicit IndexBuilder(size_t blocks);
    /// The next block's entry and metadata (blocks in order; their streams in that order).
    void add(const BlockEntry& e, const BlockMeta& m);
    /// The whole section, once every block is added.
    std::vector<uint8_t> finish();

  private:
    void flush();
    size_t m_blocks, m_added = 0;
    std::vector<uint8_t> m_records;  ///< the current chunk's records, one after another
    std::vector<std::vector<uint8_t>> m_chunks;
};

/// An RMS figure as the index stores it (bfloat16: within 2^-8 relative); every other field
/// is stored exactly.
float index_precision(float rms);

/// The index section of these blocks (streams in block order).
std::vector<uint8_t> pack_index(std::span<const BlockEntry> table, std::span<const BlockMeta> meta);

/// Reads an index section of format `version` (3 or 4) back, rebuilding the offsets and voxel
/// counts. Throws CorruptData
/// naming `file` and the index when it does not decompress to the grid's blocks, or when the
/// blocks' streams do not add up to streams_bytes; the caller checks each block's fields.
void unpack_index(const uint8_t* data, size_t bytes, const BlockGrid& grid, uint64_t streams_bytes,
                  HugeVector<BlockEntry>& table, HugeVector<BlockMeta>& meta, const char* file,
                  uint32_t version = 4);

}  // namespace fathom::detail
