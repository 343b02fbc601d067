// The memory-mapped .fvb reader. Everything read from the file is checked before use.
#include "crc32c_local.h"
#include "fvb_format_local.h"
#include "fvb_index_local.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/parallel.h>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <vector>

namespace fathom {

BlockGrid::BlockGrid(Vec3i voxel_dims) : dims(voxel_dims) {
    for (int a = 0; a < 3; ++a) blocks[a] = (voxel_dims[a] + kBlockSize - 1) / kBlockSize;
}

bool is_fvb_file(const std::string& path) {
    // Only a regular file can be one (opening a pipe to look would wait for a writer).
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) return false;
    char m[8] = {};
    FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return false;
    const size_t n = std::fread(m, 1, 8, f);
    std::fclose(f);
    return n == 8 && std::memcmp(m, detail::kFvbMagic, 8) == 0;
}

struct FvbReader::Impl {
    std::string path;
    int fd = -1;
    const uint8_t* map = nullptr;
    size_t size = 0;
    detail::FvbHeader h{};
    VolumeGeometry geometry;
    BlockGrid grid;
    std::string modality, units;
    // Huge pages: 136 bytes a block, 30 MB for a full-body scan (huge_pages.h).
    HugeVector<BlockEntry> table;  ///< from the block index
    HugeVector<BlockMeta> meta;
    std::vector<std::array<float, 2>> ranges;  ///< per block {min, max}
    double value_lo = 0, value_hi = 0;         ///< over every block
    const uint8_t* streams = nullptr;
    uint64_t serial = 0;

    ~Impl() {
        if (map) ::munmap(const_cast<uint8_t*>(map), size);
        if (fd >= 0) ::close(fd);
    }
};

namespace {

#ifdef FATHOM_FUZZING
// The fuzz target skips checksums so that mutated bytes reach the parser and the decoder.
constexpr bool kVerifyChecksums = false;
#else
constexpr bool kVerifyChecksums = true;
#endif

/// Every checksum of the format is CRC-32C (crc32c_local.h).
uint32_t crc(const void* p, size_t n) { return detail::crc32c(p, n); }

bool valid_type(uint8_t t) { return t <= uint8_t(VoxelType::Float32); }

std::string fixed_string(const char* p, size_t n) {
    size_t len = 0;
    while (len < n && p[len] != '\0') ++len;
    std::string s(p, len);
    for (char& c : s)
        if (c < 32 || c > 126) c = '?';
    return s;
}

}  // namespace

FvbReader::FvbReader(const std::string& path) : m_impl(std::make_unique<Impl>()) {
    Impl& m = *m_impl;
    static std::atomic<uint64_t> readers{0};
    m.serial = ++readers;
    m.path = path;
    // O_NONBLOCK: opening a pipe with no writer returns at once, and fstat refuses it below.
    m.fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    FATHOM_THROW_IF(m.fd < 0, Io, "%s: cannot open (%s)", path.c_str(), std::strerror(errno));
    struct stat st {};
    FATHOM_THROW_IF(::fstat(m.fd, &st) != 0, Io, "%s: cannot stat", path.c_str());
    FATHOM_THROW_IF(!S_ISREG(st.st_mode), Unsupported,
                    "%s: not a regular file (a pipe, socket or device); give fathom the .fvb file",
                    path.c_str());
    m.size = size_t(st.st_size);
    FATHOM_THROW_IF(m.size < sizeof(detail::FvbHeader), CorruptData,
                    "%s: header: the file has %zu bytes, less than the 512-byte header; it is "
                    "truncated",
                    path.c_str(), m.size);
    void* p = ::mmap(nullptr, m.size, PROT_READ, MAP_PRIVATE, m.fd, 0);
    FATHOM_THROW_IF(p == MAP_FAILED, Io, "%s: cannot map (%s)", path.c_str(), std::strerror(errno));
    m.map = static_cast<const uint8_t*>(p);
    std::memcpy(&m.h, m.map, sizeof m.h);
    const detail::FvbHeader& h = m.h;
    const char* f = path.c_str();

    FATHOM_THROW_IF(std::memcmp(h.magic, detail::kFvbMagic, 8) != 0, CorruptData,
                    "%s: header: not a .fvb file (bad magic)", f);
    FATHOM_THROW_IF(h.version < detail::kFvbOldestVersion || h.version > detail::kFvbVersion,
                    Unsupported,
                    "%s: header: format version %u; this fathom reads versions %u to %u: repack "
                    "the source volume with fathom pack",
                    f, h.version, detail::kFvbOldestVersion, detail::kFvbVersion);
    FATHOM_THROW_IF(kVerifyChecksums && crc(&h, offsetof(detail::FvbHeader, header_crc)) != h.header_crc, CorruptData,
                    "%s: header: checksum mismatch; the header is damaged", f);
    FATHOM_THROW_IF(h.header_bytes != 512 || h.block_size != 16 || h.levels != 5, CorruptData,
                    "%s: header: fields header_bytes/block_size/levels are %u/%u/%u, expected "
                    "512/16/5",
                    f, h.header_bytes, h.block_size, unsigned(h.levels));
    FATHOM_THROW_IF(!valid_type(h.original_type) || !valid_type(h.stored_type) ||
                        h.stored_type == uint8_t(VoxelType::Float32),
                    CorruptData, "%s: header: field voxel type is invalid", f);
    for (int a = 0; a < 3; ++a) {
        m.geometry.dims[a] = h.dims[a];
        m.geometry.spacing[a] = h.spacing[a];
        m.geometry.origin[a] = h.origin[a];
    }
    for (int i = 0; i < 9; ++i) m.geometry.direction.m[size_t(i)] = h.direction[i];
    try {
        m.geometry.validate(path + ": header");
    } catch (const Error& e) {
        FATHOM_THROW(CorruptData, "%s", e.what());
    }
    check_rescale({h.slope, h.intercept}, VoxelType(h.stored_type), path + ": header", "rescale");
    m.grid = BlockGrid(m.geometry.dims);
    FATHOM_THROW_IF(h.block_count != m.grid.count(), CorruptData,
                    "%s: header: field block_count is %llu, the dimensions need %zu", f,
                    (unsigned long long)h.block_count, m.grid.count());
    auto check_section = [&](const char* name, uint64_t off, uint64_t bytes, uint64_t expect) {
        FATHOM_THROW_IF(off < 512 || off > m.size || bytes > m.size - off, CorruptData,
                        "%s: %s: the section lies outside the file (offset %llu, %llu bytes, file "
                        "%zu); the file is truncated",
                        f, name, (unsigned long long)off, (unsigned long long)bytes, m.size);
        FATHOM_THROW_IF(expect != 0 && bytes != expect, CorruptData,
                        "%s: %s: %llu bytes, expected %llu", f, name, (unsigned long long)bytes,
                        (unsigned long long)expect);
    };
    check_section("streams section", h.streams_offset, h.streams_bytes, 0);
    check_section("block index", h.index_offset, h.index_bytes, 0);
    // Every block's stream has at least 4 bytes: this bounds what the index may claim.
    FATHOM_THROW_IF(
        h.block_count > h.streams_bytes / 4, CorruptData,
        "%s: header: field block_count is %llu, more than the %llu-byte streams section can hold",
        f, (unsigned long long)h.block_count, (unsigned long long)h.streams_bytes);
    FATHOM_THROW_IF(h.index_offset < h.streams_offset + h.streams_bytes, CorruptData,
                    "%s: header: the block index overlaps the streams section", f);
    FATHOM_THROW_IF(kVerifyChecksums && crc(m.map + h.index_offset, h.index_bytes) != h.index_crc,
                    CorruptData, "%s: block index: checksum mismatch; the index is damaged", f);
    detail::unpack_index(m.map + h.index_offset, h.index_bytes, m.grid, h.streams_bytes, m.table,
                         m.meta, f, h.version);
    m.streams = m.map + h.streams_offset;
    m.ranges.resize(h.block_count);
    for (size_t b = 0; b < h.block_count; ++b) {
        const BlockEntry& e = m.table[b];
        bool ok = e.ends[0] >= 4 && e.ends[4] <= (1u << 16) && e.qstep >= 1 && e.qstep <= 65536;
        for (int i = 1; i < 5 && ok; ++i) ok = e.ends[size_t(i)] >= e.ends[size_t(i - 1)];
        const BlockMeta& md = m.meta[b];
        ok = ok && std::isfinite(md.min) && std::isfinite(md.max) && std::isfinite(md.mean) &&
             md.min <= md.max && md.voxels >= 1 && md.voxels <= 4096;
        FATHOM_THROW_IF(!ok, CorruptData,
                        "%s: block index: block %zu: its table entry or metadata is inconsistent",
                        f, b);
        m.ranges[b] = {md.min, md.max};
        m.value_lo = b ? std::min(m.value_lo, double(md.min)) : double(md.min);
        m.value_hi = b ? std::max(m.value_hi, double(md.max)) : double(md.max);
    }
    m.modality = fixed_string(h.modality, sizeof h.modality);
    m.units = fixed_string(h.units, sizeof h.units);
}

FvbReader::~FvbReader() = default;

const std::string& FvbReader::path() const { return m_impl->path; }
const VolumeGeometry& FvbReader::geometry() const { return m_impl->geometry; }
const BlockGrid& FvbReader::grid() const { return m_impl->grid; }
Rescale FvbReader::rescale() const { return {m_impl->h.slope, m_impl->h.intercept}; }
VoxelType FvbReader::stored_type() const { return VoxelType(m_impl->h.stored_type); }
VoxelType FvbReader::original_type() const { return VoxelType(m_impl->h.original_type); }
const std::string& FvbReader::modality() const { return m_impl->modality; }
const std::string& FvbReader::units() const { return m_impl->units; }
bool FvbReader::lossless() const { return m_impl->h.lossless != 0; }
double FvbReader::float_scale() const { return m_impl->h.float_scale; }
double FvbReader::max_error() const {
    return m_impl->h.max_error;
}
int FvbReader::format_version() const {
    return int(m_impl->h.version);
}
int FvbReader::format_version_written() {
    return int(detail::kFvbVersion);
}
size_t FvbReader::block_count() const { return size_t(m_impl->h.block_count); }
uint64_t FvbReader::serial() const { return m_impl->serial; }
const BlockMeta& FvbReader::meta(size_t b) const { return m_impl->meta[b]; }
std::span<const BlockMeta> FvbReader::metas() const {
    return m_impl->meta;
}
std::span<const std::array<float, 2>> FvbReader::value_ranges() const { return m_impl->ranges; }

std::pair<double, double> FvbReader::value_range() const {
    return {m_impl->value_lo, m_impl->value_hi};
}
const BlockEntry& FvbReader::entry(size_t b) const { return m_impl->table[b]; }
size_t FvbReader::stream_bytes() const { return size_t(m_impl->h.streams_bytes); }
size_t FvbReader::index_bytes() const {
    return size_t(m_impl->h.index_bytes);
}
size_t FvbReader::file_bytes() const { return m_impl->size; }

void FvbReader::decode(size_t b, int n, int32_t* out) const {
    const Impl& m = *m_impl;
    FATHOM_THROW_IF(b >= block_count(), InvalidArgument, "block %zu is beyond the %zu blocks", b,
                    block_count());
    const int li = level_index(n);
    FATHOM_THROW_IF(li < 0, InvalidArgument, "level %d: use 1, 2, 4, 8 or 16", n);
    const BlockEntry& e = m.table[b];
    const uint8_t* s = m.streams + e.offset;
    FATHOM_THROW_IF(kVerifyChecksums && crc(s, e.ends[size_t(li)]) != e.crc[li], CorruptData,
                    "%s: block %zu: checksum mismatch in its stream through level %d; the file is damaged",
                    m.path.c_str(), b, n);
    FATHOM_THROW_IF(!decode_block(s, e.ends, int(e.qstep), n, out), CorruptData,
                    "%s: block %zu: the level %d stream does not decode; the file is damaged",
                    m.path.c_str(), b, n);
}

namespace {

#ifndef MADV_POPULATE_READ
constexpr int MADV_POPULATE_READ = 22;  // Linux 5.14; older kernels answer EINVAL
#endif

/// madvise over the whole pages that [from, to) of the mapped file touches. The file is mapped
/// read-only, so MADV_DONTNEED just drops its pages (a later read faults them back in) and
/// MADV_POPULATE_READ maps them in; both are hints, so their failure changes nothing.
void advise_pages(const uint8_t* from, const uint8_t* to, int advice) {
    const uintptr_t page = uintptr_t(::sysconf(_SC_PAGE_SIZE));
    const uintptr_t begin = uintptr_t(from) & ~(page - 1);
    const uintptr_t end = uintptr_t(to);
    if (end > begin) (void)::madvise(reinterpret_cast<void*>(begin), end - begin, advice);
}

}  // namespace

void FvbReader::map_stream_pages(std::span<const uint32_t> blocks,
                                 std::span<const uint8_t> levels) const {
    const Impl& m = *m_impl;
    constexpr uint64_t kGap = 64 << 10;
    uint64_t from = 0, to = 0;
    bool open = false;
    for (const uint32_t b : blocks) {
        if (b >= block_count() || b >= levels.size()) continue;
        const int li = level_index(levels[b]);
        if (li < 0) continue;
        const BlockEntry& e = m.table[b];
        const uint64_t lo = e.offset, hi = e.offset + e.ends[size_t(li)];
        if (open && lo >= to && lo - to < kGap) {
            to = std::max(to, hi);
            continue;
        }
        if (open) advise_pages(m.streams + from, m.streams + to, MADV_POPULATE_READ);
        from = lo, to = hi, open = true;
    }
    if (open) advise_pages(m.streams + from, m.streams + to, MADV_POPULATE_READ);
}

void FvbReader::release_stream_pages(size_t first, size_t last) const {
    const Impl& m = *m_impl;
    if (first > last || last >= block_count()) return;
    const BlockEntry& a = m.table[first];
    const BlockEntry& b = m.table[last];
    advise_pages(m.streams + a.offset, m.streams + b.offset + b.ends[4], MADV_DONTNEED);
}

VolumeGeometry FvbReader::geometry_at(int n) const {
    FATHOM_THROW_IF(level_index(n) < 0, InvalidArgument, "--level %d: use 16, 8, 4, 2 or 1", n);
    const int f = 16 / n;
    const VolumeGeometry& g = geometry();
    VolumeGeometry out_g = g;
    for (int a = 0; a < 3; ++a) {
        out_g.dims[a] = (g.dims[a] + f - 1) / f;
        out_g.spacing[a] = g.spacing[a] * f;
    }
    // The 5/3 low-pass is centred on even samples, so coarse sample i sits on voxel i·f.
    out_g.origin = g.origin;
    return out_g;
}

Volume FvbReader::decode_volume(int n, const std::function<void(size_t, size_t)>& progress) const {
    const VolumeGeometry out_g = geometry_at(n);
    const int f = 16 / n;
    Volume vol(out_g, stored_type(), path());
    vol.rescale = rescale();
    vol.modality = modality();
    vol.units = units();
    const BlockGrid& grid = m_impl->grid;
    const size_t rows = size_t(grid.blocks.y) * size_t(grid.blocks.z);
    size_t done = 0;
    for (size_t r0 = 0; r0 < rows; r0 += 64) {
        const size_t r1 = std::min(rows, r0 + 64);
        parallel_for(r0 * size_t(grid.blocks.x), r1 * size_t(grid.blocks.x), 1, [&](size_t b0, size_t b1) {
            alignas(64) int32_t c[kBlockVoxels];
            for (size_t b = b0; b < b1; ++b) {
                decode(b, n, c);
                const Vec3i o = grid.origin(b);
                const Vec3i ob{o.x / f, o.y / f, o.z / f};
                const Vec3i ne{std::min(n, out_g.dims.x - ob.x), std::min(n, out_g.dims.y - ob.y),
                               std::min(n, out_g.dims.z - ob.z)};
                // Row by row, so the clamp and narrowing vectorize (per-voxel index() calls
                // cost more than the decode itself).
                auto store = [&](auto* dst) {
                    using T = std::remove_pointer_t<decltype(dst)>;
                    constexpr int32_t lo = std::numeric_limits<T>::min(), hi = std::numeric_limits<T>::max();
                    for (int z = 0; z < ne.z; ++z)
                        for (int y = 0; y < ne.y; ++y) {
                            const int32_t* from = c + (z * 16 + y) * 16;
                            T* to = dst + vol.index(ob.x, ob.y + y, ob.z + z);
                            for (int x = 0; x < ne.x; ++x) to[x] = T(std::clamp(from[x], lo, hi));
                        }
                };
                switch (vol.type()) {
                case VoxelType::UInt8: store(vol.data<uint8_t>()); break;
                case VoxelType::Int16: store(vol.data<int16_t>()); break;
                default: store(vol.data<uint16_t>()); break;
                }
            }
        });
        done = r1;
        if (progress) progress(done, rows);
    }
    return vol;
}

}  // namespace fathom
