#pragma once
/// The .fvb container: a volume packed once into 16³ wavelet-coded blocks, with per-block
/// metadata stored apart from the streams, read through a memory map with random access by
/// block and level.
///
/// Layout: header (512 bytes) · block streams · block table · metadata section.
#include <fathom/codec/block_codec.h>
#include <fathom/core/volume.h>
#include <fathom/core/volume_io.h>

#include <algorithm>
#include <array>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <utility>

namespace fathom {

/// The block grid of a volume: ⌈dims/16⌉ blocks, x fastest.
struct BlockGrid {
    Vec3i dims;    ///< voxels
    Vec3i blocks;  ///< blocks along each axis
    explicit BlockGrid(Vec3i voxel_dims = {0, 0, 0});
    size_t count() const { return size_t(blocks.x) * size_t(blocks.y) * size_t(blocks.z); }
    Vec3i coord(size_t b) const {
        return {int(b % size_t(blocks.x)), int((b / size_t(blocks.x)) % size_t(blocks.y)),
                int(b / (size_t(blocks.x) * size_t(blocks.y)))};
    }
    size_t index(int bx, int by, int bz) const {
        return (size_t(bz) * size_t(blocks.y) + size_t(by)) * size_t(blocks.x) + size_t(bx);
    }
    /// First voxel of block b.
    Vec3i origin(size_t b) const { const Vec3i c = coord(b); return {c.x * 16, c.y * 16, c.z * 16}; }
    /// True extent of block b (16 except at the far edges).
    Vec3i extent(size_t b) const { return extent(coord(b)); }
    /// The same for the block at grid coordinates c.
    Vec3i extent(const Vec3i& c) const {
        return {std::min(16, dims.x - 16 * c.x), std::min(16, dims.y - 16 * c.y),
                std::min(16, dims.z - 16 * c.z)};
    }
};

/// Per-block figures the LOD selector reads without touching voxels. Physical units.
struct BlockMeta {
    float min = 0, max = 0, mean = 0;  ///< over the block's true extent (padding excluded)
    uint16_t histogram[8] = {};        ///< voxel counts in 8 equal segments of [min, max]
    float detail_rms[4] = {};  ///< RMS of the detail coefficients dropped when decoding at 1,2,4,8
    float error_max[4] = {};   ///< max |level-n decode − full| over the true extent, n = 1,2,4,8
    float error_rms[4] = {};   ///< RMS of the same
    uint16_t voxels = 0;       ///< voxels in the true extent (≤ 4096)
    uint16_t reserved = 0;
};
static_assert(sizeof(BlockMeta) == 80);

/// Where a block's stream lies and how to check it.
struct BlockEntry {
    uint64_t offset = 0;   ///< from the start of the streams section
    LevelEnds ends{};      ///< bytes through level 1, 2, 4, 8, 16
    uint32_t crc[5] = {};  ///< CRC-32C of the stream bytes through level 1, 2, 4, 8, 16
    uint32_t qstep = 1;    ///< dead-zone quantizer step of the details (1 = lossless)
    uint32_t reserved = 0;
};
static_assert(sizeof(BlockEntry) == 56);

struct PackOptions {
    bool lossy = false;
    double max_error = 0;  ///< lossy: largest |error| allowed per voxel, physical units
    double ratio = 0;      ///< lossy: aim at this compression ratio instead
    /// Called with (slices done, total) while packing.
    std::function<void(size_t, size_t)> progress;
};

struct PackStats {
    size_t raw_bytes = 0;     ///< voxel bytes of the input in its stored type
    size_t packed_bytes = 0;  ///< the .fvb file
    double seconds = 0;
    double float_max_error = 0;  ///< float32 inputs: the 16-bit quantization's max error
    double max_error = 0;        ///< largest |decoded − input| over the volume, physical
    size_t peak_buffer_bytes = 0;  ///< the largest slab and stream buffers held at once
};

/// Packs an in-memory volume. Writes a temporary file, then renames it.
PackStats pack_volume(const Volume& volume, const std::string& out_path,
                      const PackOptions& options = {});

/// Packs a volume file. Raw-encoded little-endian NRRD files (fathom's own phantom output)
/// and .fvb files are streamed slab by slab, so memory does not grow with the depth; other
/// formats are read whole first. A .fvb input is repacked from its full-resolution voxels
/// (to the current format, or lossy from lossless); the new file's max_error is the sum of
/// both packings' errors, a bound against the original scan. Refuses out_path == in_path.
PackStats pack_file(const std::string& in_path, const ReadOptions& read, const std::string& out_path,
                    const PackOptions& options = {});

/// A memory-mapped .fvb. Every header field, offset and checksum is validated on open, and
/// every decode checks its level's CRC: a damaged file gives Error(CorruptData) naming the
/// section or the block, never a crash.
class FvbReader {
  public:
    explicit FvbReader(const std::string& path);
    ~FvbReader();
    FvbReader(const FvbReader&) = delete;
    FvbReader& operator=(const FvbReader&) = delete;

    const std::string& path() const;
    const VolumeGeometry& geometry() const;
    const BlockGrid& grid() const;
    /// stored → physical for the decoded integers.
    Rescale rescale() const;
    VoxelType stored_type() const;    ///< type the decoded integers fit (uint8/int16/uint16)
    VoxelType original_type() const;  ///< type of the packed input (float32 is quantized)
    const std::string& modality() const;
    const std::string& units() const;
    bool lossless() const;
    double float_scale() const;  ///< float inputs: physical step of the 16-bit quantization
    /// The largest |decoded − input| the packer found (physical units); for a file packed from
    /// another .fvb, a bound: the sum of both packings' errors.
    double max_error() const;
    int format_version()
        const;  ///< the file's format (3 or 4); fathom writes format_version_written()
    static int format_version_written();

    size_t block_count() const;
    /// A number no other reader in this process has had, so that results derived from the
    /// metadata (the LOD selection's per-TF block gains) can be kept per reader.
    uint64_t serial() const;
    const BlockMeta& meta(size_t b) const;
    /// Every block's metadata, in block order (what meta(b) reads), for passes over all blocks.
    std::span<const BlockMeta> metas() const;
    /// Every block's {min, max}, in block order, packed apart from the rest of its metadata:
    /// a pass that needs only the value ranges (the LOD classification) reads a tenth of the
    /// bytes. Built when the file is opened.
    std::span<const std::array<float, 2>> value_ranges() const;
    /// The lowest and highest physical value of the volume (over every block).
    std::pair<double, double> value_range() const;
    const BlockEntry& entry(size_t b) const;
    size_t stream_bytes() const;
    size_t index_bytes() const;  ///< the compressed block index (table and metadata)
    size_t file_bytes() const;

    /// Decodes block b at resolution n into `out` (16³ ints, Mallat layout; the n³ corner
    /// holds the samples). Throws Error(CorruptData) naming the block.
    void decode(size_t b, int n, int32_t* out) const;
    /// Hands the mapped pages holding the streams of blocks first … last back to the kernel
    /// (they are re-read on demand; block order is file order), so a renderer's resident
    /// memory is its pool, not the blocks it once decoded: the pool releases each batch.
    void release_stream_pages(size_t first, size_t last) const;
    /// Maps in, ahead of decode(), the stream pages that decoding `blocks` (ascending) at
    /// `levels[b]` (16, 8, 4, 2 or 1; indexed by block) reads: one call per run of streams
    /// less than 64 KiB apart, instead of a page fault per stream, which costs microseconds
    /// under virtualization. Only a hint: a kernel without MADV_POPULATE_READ (before Linux
    /// 5.14) leaves the faults to decode().
    void map_stream_pages(std::span<const uint32_t> blocks, std::span<const uint8_t> levels) const;
    /// The geometry of decode_volume(n)'s volume. Throws Error(InvalidArgument) for a level
    /// other than 16, 8, 4, 2 or 1.
    VolumeGeometry geometry_at(int n) const;
    /// The whole volume at level n: ⌈dims·n/16⌉ voxels, spacing × 16/n, in the stored type.
    /// Coarse sample i sits on voxel i·16/n (the 5/3 low-pass is centred on even samples).
    Volume decode_volume(int n, const std::function<void(size_t, size_t)>& progress = {}) const;

  private:
    struct Impl;
    std::unique_ptr<Impl> m_impl;
};

/// True when the file starts with the .fvb magic.
bool is_fvb_file(const std::string& path);

}  // namespace fathom
