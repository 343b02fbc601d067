// The compressed block index of .fvb files (fvb_index_local.h).
#include "fvb_index_local.h"

#include <fathom/core/error.h>
#include <fathom/core/parallel.h>

#include <zlib.h>
#include <atomic>
#include <bit>
#include <cstring>

namespace fathom::detail {

namespace {

static_assert(std::endian::native == std::endian::little, "the .fvb format is little-endian");

/// Stored bytes per block: level lengths, checksums and quantizer step (44), then min, max,
/// mean, histogram, detail RMS, error max and error RMS (76).
constexpr size_t kRecordBytes = 120;
constexpr size_t kMetaOffset = 44;
constexpr size_t kMetaBytes = offsetof(BlockMeta, voxels);
static_assert(kMetaOffset + kMetaBytes == kRecordBytes);

void put_record(const BlockEntry& e, const BlockMeta& m, uint8_t* r) {
    uint32_t lengths[5];
    for (size_t i = 0; i < 5; ++i) lengths[i] = e.ends[i] - (i ? e.ends[i - 1] : 0);
    std::memcpy(r, lengths, 20);
    std::memcpy(r + 20, e.crc, 20);
    std::memcpy(r + 40, &e.qstep, 4);
    std::memcpy(r + kMetaOffset, &m, kMetaBytes);
}

void get_record(const uint8_t* r, BlockEntry& e, BlockMeta& m) {
    uint32_t lengths[5];
    std::memcpy(lengths, r, 20);
    uint64_t end = 0;
    for (size_t i = 0; i < 5; ++i) {
        end += lengths[i];
        // Saturated: an impossible length is caught by the caller's checks, not wrapped.
        e.ends[i] = end > UINT32_MAX ? UINT32_MAX : uint32_t(end);
    }
    std::memcpy(e.crc, r + 20, 20);
    std::memcpy(&e.qstep, r + 40, 4);
    std::memcpy(static_cast<void*>(&m), r + kMetaOffset, kMetaBytes);
}

size_t chunk_count(size_t blocks) {
    return (blocks + kIndexChunkBlocks - 1) / kIndexChunkBlocks;
}

}  // namespace

IndexBuilder::IndexBuilder(size_t blocks) : m_blocks(blocks) {
    m_chunks.reserve(chunk_count(blocks));
    m_records.reserve(std::min(blocks, kIndexChunkBlocks) * kRecordBytes);
}

void IndexBuilder::add(const BlockEntry& e, const BlockMeta& m) {
    FATHOM_THROW_IF(m_added >= m_blocks, InvalidArgument,
                    "block index: more blocks than the %zu expected", m_blocks);
    const size_t at = m_records.size();
    m_records.resize(at + kRecordBytes);
    put_record(e, m, m_records.data() + at);
    if (++m_added % kIndexChunkBlocks == 0 || m_added == m_blocks) flush();
}

void IndexBuilder::flush() {
    const size_t n = m_records.size() / kRecordBytes;
    std::vector<uint8_t> plain(m_records.size());
    for (size_t i = 0; i < n; ++i)
        for (size_t j = 0; j < kRecordBytes; ++j)
            plain[j * n + i] = m_records[i * kRecordBytes + j];
    uLongf len = compressBound(uLong(plain.size()));
    std::vector<uint8_t> packed(len);
    FATHOM_THROW_IF(compress2(packed.data(), &len, plain.data(), uLong(plain.size()), 6) != Z_OK,
                    Io, "block index: zlib could not compress it (out of memory?)");
    packed.resize(len);
    m_chunks.push_back(std::move(packed));
    m_records.clear();
}

std::vector<uint8_t> IndexBuilder::finish() {
    FATHOM_THROW_IF(m_added != m_blocks, InvalidArgument,
                    "block index: %zu of its %zu blocks were added", m_added, m_blocks);
    std::vector<uint8_t> out(4 + 4 * m_chunks.size());
    const uint32_t count = uint32_t(m_chunks.size());
    std::memcpy(out.data(), &count, 4);
    for (size_t c = 0; c < m_chunks.size(); ++c) {
        const uint32_t len = uint32_t(m_chunks[c].size());
        std::memcpy(out.data() + 4 + 4 * c, &len, 4);
        out.insert(out.end(), m_chunks[c].begin(), m_chunks[c].end());
        std::vector<uint8_t>().swap(m_chunks[c]);
    }
    return out;
}

std::vector<uint8_t> pack_index(std::span<const BlockEntry> table,
                                std::span<const BlockMeta> meta) {
    IndexBuilder index(table.size());
    for (size_t b = 0; b < table.size(); ++b) index.add(table[b], meta[b]);
    return index.finish();
}

void unpack_index(const uint8_t* data, size_t bytes, const BlockGrid& grid, uint64_t streams_bytes,
                  std::vector<BlockEntry>& table, std::vector<BlockMeta>& meta, const char* file) {
    const size_t blocks = grid.count(), chunks = chunk_count(blocks);
    uint32_t count = 0;
    FATHOM_THROW_IF(bytes < 4, CorruptData,
                    "%s: block index: %zu bytes, too short; the file is damaged", file, bytes);
    std::memcpy(&count, data, 4);
    FATHOM_THROW_IF(
        count != chunks || bytes < 4 + 4 * size_t(count), CorruptData,
        "%s: block index: field chunk count is %u, the dimensions need %zu; the index is damaged",
        file, count, chunks);
    std::vector<size_t> start(chunks + 1);
    start[0] = 4 + 4 * chunks;
    for (size_t c = 0; c < chunks; ++c) {
        uint32_t len = 0;
        std::memcpy(&len, data + 4 + 4 * c, 4);
        start[c + 1] = start[c] + len;
        FATHOM_THROW_IF(
            start[c + 1] > bytes, CorruptData,
            "%s: block index: chunk %zu runs past the section's %zu bytes; the index is damaged",
            file, c, bytes);
    }
    FATHOM_THROW_IF(start[chunks] != bytes, CorruptData,
                    "%s: block index: its chunks fill %zu of its %zu bytes; the index is damaged",
                    file, start[chunks], bytes);
    table.assign(blocks, BlockEntry{});
    meta.assign(blocks, BlockMeta{});
    std::atomic<size_t> bad{SIZE_MAX};
    parallel_for(0, chunks, 1, [&](size_t c0, size_t c1) {
        std::vector<uint8_t> plain, rec(kRecordBytes);
        for (size_t c = c0; c < c1; ++c) {
            const size_t first = c * kIndexChunkBlocks,
                         n = std::min(kIndexChunkBlocks, blocks - first);
            plain.resize(n * kRecordBytes);
            uLongf len = uLongf(plain.size());
            if (uncompress(plain.data(), &len, data + start[c], uLong(start[c + 1] - start[c])) !=
                    Z_OK ||
                len != plain.size()) {
                bad = c;
                continue;
            }
            for (size_t i = 0; i < n; ++i) {
                for (size_t j = 0; j < kRecordBytes; ++j) rec[j] = plain[j * n + i];
                get_record(rec.data(), table[first + i], meta[first + i]);
                const Vec3i ext = grid.extent(first + i);
                meta[first + i].voxels = uint16_t(ext.x * ext.y * ext.z);
            }
        }
    });
    FATHOM_THROW_IF(
        bad != SIZE_MAX, CorruptData,
        "%s: block index: chunk %zu does not decompress to its %zu blocks; the index is damaged",
        file, size_t(bad), std::min(kIndexChunkBlocks, blocks - size_t(bad) * kIndexChunkBlocks));
    uint64_t offset = 0;
    for (size_t b = 0; b < blocks; ++b) {
        table[b].offset = offset;
        offset += table[b].ends[4];
    }
    FATHOM_THROW_IF(
        offset != streams_bytes, CorruptData,
        "%s: block index: the blocks' streams add up to %llu bytes, the streams section has %llu; "
        "the index is damaged",
        file, (unsigned long long)offset, (unsigned long long)streams_bytes);
}

}  // namespace fathom::detail
