#pragma once
/// Reading volumes (ITK: NRRD, MetaImage, NIfTI-1, DICOM series; raw) and writing NRRD.
#include <fathom/core/temp_files.h>
#include <fathom/core/volume.h>

#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace fathom {

/// Raw voxels described on the command line: "X,Y,Z:type:sx,sy,sz".
struct RawSpec {
    Vec3i dims;
    VoxelType type = VoxelType::Int16;
    Vec3d spacing{1, 1, 1};
    bool big_endian = false;
};
/// Parses "X,Y,Z:int16:sx,sy,sz" (type: uint8, int16, uint16, float32; ":be" may follow).
/// Throws InvalidArgument naming the bad part.
RawSpec parse_raw_spec(const std::string& text);

struct ReadOptions {
    std::optional<RawSpec> raw;  ///< read `path` as headerless raw voxels
    std::string series_uid;      ///< pick one series from a DICOM folder
    /// The voxel spacing (mm) to use instead of the file's: for a file that gives none (a
    /// NIfTI pixdim of 0, refused without it) or a wrong one. Not with `raw`, which has its own.
    std::optional<Vec3d> spacing;
};

/// Throws what read_volume would before opening `path`: Io when it does not exist,
/// Unsupported when it is neither a regular file nor a folder (a pipe, socket or device: a
/// reader would wait on it, or consume what it then reads again), InvalidArgument for a
/// folder with --raw.
void check_volume_path(const std::string& path, const ReadOptions& options = {});

/// Reads a volume file or a DICOM series folder. Integer types other than the four stored
/// ones are narrowed when their range fits, and refused otherwise. Throws fathom::Error
/// (Io, CorruptData or Unsupported) with a message naming the file and the field.
Volume read_volume(const std::string& path, const ReadOptions& options = {});

/// Writes a volume as NRRD (raw encoding, little endian) with its patient geometry and the
/// rescale in "fathom_" key/value fields; temp file + rename.
void write_nrrd(const std::string& path, const Volume& volume);

/// Where the voxels of an attached, raw, little-endian NRRD file lie, for readers that stream
/// slices straight from disk (the packer).
struct RawNrrdLayout {
    VolumeGeometry geometry;
    VoxelType type = VoxelType::Int16;
    Rescale rescale;
    std::string modality = "OT", units;
    size_t data_offset = 0;  ///< bytes from the start of the file to voxel (0,0,0)
};
/// The layout of `path` when it is such a file (as fathom writes them) and the file is long
/// enough; nullopt for anything else (other encodings, detached data, other types).
std::optional<RawNrrdLayout> raw_nrrd_layout(const std::string& path);

/// Streams a NRRD file slab by slab, so a volume larger than memory can be written.
/// The file appears at `path` only after commit().
class NrrdSlabWriter {
  public:
    NrrdSlabWriter(const std::string& path, const VolumeGeometry& geometry, VoxelType type,
                   const Rescale& rescale, const std::string& modality,
                   const std::string& units);
    ~NrrdSlabWriter();  ///< removes the temporary file unless committed
    NrrdSlabWriter(const NrrdSlabWriter&) = delete;
    NrrdSlabWriter& operator=(const NrrdSlabWriter&) = delete;
    /// Appends whole z-slices (x fastest) in order; `bytes` must be a multiple of a slice.
    void write_slices(const void* data, size_t bytes);
    /// Checks every slice arrived, closes and renames into place.
    void commit();

  private:
    std::string m_path, m_tmp;
    TempFileRegistration m_on_signal{m_tmp};  ///< m_tmp goes if the process is stopped
    std::ofstream m_out;
    size_t m_expected = 0, m_written = 0;
    bool m_committed = false;
};

}  // namespace fathom
