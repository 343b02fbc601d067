// The compressed block index of .fvb files (fvb_index_local.h).
#include "fvb_index_local.h"

#include <fathom/core/error.h>
#include <fathom/core/parallel.h>

#include <libdeflate.h>
#include <zlib.h>

#include <atomic>
#include <bit>
#include <cstring>
#include <memory>

namespace fathom::detail {

namespace {

static_assert(std::endian::native == std::endian::little, "the .fvb format is little-endian");

/// Stored bytes per block: level lengths, checksums and quantizer step (44), then min, max,
/// mean and histogram (28), detail RMS (8), error max (16) and error RMS (8). Format 3 stored
/// the RMS figures as floats: 120 bytes, BlockMeta's layout after the first 44.
constexpr size_t kRecordBytes = 104, kRecordBytesV3 = 120;
constexpr size_t kMetaOffset = 44;
static_assert(kMetaOffset + offsetof(BlockMeta, voxels) == kRecordBytesV3);

/// The RMS figures are stored as bfloat16, the high half of the float rounded to nearest even:
/// within 2^-8 relative (ordering blocks for the LOD selector never needs more), for
/// 16 bytes a block less; their low halves are noise that does not compress. The maxima stay
/// exact: `fathom info` and the lossy limit report them.
uint16_t to_bf16(float f) {
    uint32_t u;
    std::memcpy(&u, &f, 4);
    if ((u & 0x7fffffffu) > 0x7f800000u) return uint16_t((u >> 16) | 0x40);  // NaN stays NaN
    return uint16_t((u + 0x7fffu + ((u >> 16) & 1u)) >> 16);
}

float from_bf16(uint16_t h) {
    const uint32_t u = uint32_t(h) << 16;
    float f;
    std::memcpy(&f, &u, 4);
    return f;
}

void put_rms(const float (&v)[4], uint8_t* r) {
    for (int i = 0; i < 4; ++i) {
        const uint16_t h = to_bf16(v[i]);
        std::memcpy(r + 2 * i, &h, 2);
    }
}

void get_rms(const uint8_t* r, float (&v)[4]) {
    for (int i = 0; i < 4; ++i) {
        uint16_t h;
        std::memcpy(&h, r + 2 * i, 2);
        v[i] = from_bf16(h);
    }
}

void put_record(const BlockEntry& e, const BlockMeta& m, uint8_t* r) {
    uint32_t lengths[5];
    for (size_t i = 0; i < 5; ++i) lengths[i] = e.ends[i] - (i ? e.ends[i - 1] : 0);
    std::memcpy(r, lengths, 20);
    std::memcpy(r + 20, e.crc, 20);
    std::memcpy(r + 40, &e.qstep, 4);
    uint8_t* q = r + kMetaOffset;
    std::memcpy(q, &m.min, 4);
    std::memcpy(q + 4, &m.max, 4);
    std::memcpy(q + 8, &m.mean, 4);
    std::memcpy(q + 12, m.histogram, 16);
    put_rms(m.detail_rms, q + 28);
    std::memcpy(q + 36, m.error_max, 16);
    put_rms(m.error_rms, q + 52);
}

void get_record(const uint8_t* r, BlockEntry& e, BlockMeta& m, uint32_t version) {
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
    const uint8_t* q = r + kMetaOffset;
    if (version == 3) {
        std::memcpy(static_cast<void*>(&m), q, offsetof(BlockMeta, voxels));
        return;
    }
    std::memcpy(&m.min, q, 4);
    std::memcpy(&m.max, q + 4, 4);
    std::memcpy(&m.mean, q + 8, 4);
    std::memcpy(m.histogram, q + 12, 16);
    get_rms(q + 28, m.detail_rms);
    std::memcpy(m.error_max, q + 36, 16);
    get_rms(q + 52, m.error_rms);
}

/// Records rebuilt from the transposed bytes at a time (unpack_index).
constexpr size_t kTileRecords = 64;

size_t chunk_count(size_t blocks) {
    return (blocks + kIndexChunkBlocks - 1) / kIndexChunkBlocks;
}

}  // namespace

float index_precision(float rms) {
    return from_bf16(to_bf16(rms));
}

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
                  HugeVector<BlockEntry>& table, HugeVector<BlockMeta>& meta, const char* file,
                  uint32_t version) {
    FATHOM_THROW_IF(version != 3 && version != 4, InvalidArgument, "block index: no format %u",
                    version);
    const size_t record = version == 3 ? kRecordBytesV3 : kRecordBytes;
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
        std::vector<uint8_t> plain, tile(kTileRecords * record);
        // The chunks are zlib streams (written by zlib, above); libdeflate inflates them 2.3x
        // faster than zlib, with the same checks (Adler-32, the exact length).
        const std::unique_ptr<libdeflate_decompressor, void (*)(libdeflate_decompressor*)> inflater(
            libdeflate_alloc_decompressor(), libdeflate_free_decompressor);
        for (size_t c = c0; c < c1; ++c) {
            const size_t first = c * kIndexChunkBlocks,
                         n = std::min(kIndexChunkBlocks, blocks - first);
            plain.resize(n * record);
            size_t len = 0;
            if (!inflater ||
                libdeflate_zlib_decompress(inflater.get(), data + start[c], start[c + 1] - start[c],
                                           plain.data(), plain.size(),
                                           &len) != LIBDEFLATE_SUCCESS ||
                len != plain.size()) {
                bad = c;
                continue;
            }
            // Records are rebuilt a tile at a time: byte j of a tile's records is one run of
            // the plain bytes. Rebuilding one record at a time read its bytes n apart, n = 4096
            // in a full chunk: 104 loads a record, all in one cache set (2.5x slower).
            for (size_t i0 = 0; i0 < n; i0 += kTileRecords) {
                const size_t t = std::min(kTileRecords, n - i0);
                for (size_t j = 0; j < record; ++j) {
                    const uint8_t* from = plain.data() + j * n + i0;
                    for (size_t i = 0; i < t; ++i) tile[i * record + j] = from[i];
                }
                for (size_t i = 0; i < t; ++i) {
                    const size_t b = first + i0 + i;
                    get_record(tile.data() + i * record, table[b], meta[b], version);
                    const Vec3i ext = grid.extent(b);
                    meta[b].voxels = uint16_t(ext.x * ext.y * ext.z);
                }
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
