// NRRD output: a detached-free, raw-encoded, little-endian NRRD0004 file with patient geometry.
#include <fathom/core/error.h>
#include <fathom/core/volume_io.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <unistd.h>

namespace fathom {

namespace {

const char* nrrd_type(VoxelType t) {
    switch (t) {
    case VoxelType::UInt8: return "uint8";
    case VoxelType::Int16: return "int16";
    case VoxelType::UInt16: return "uint16";
    case VoxelType::Float32: return "float";
    }
    return "?";
}

std::string nrrd_header(const VolumeGeometry& g, VoxelType type, const Rescale& rescale,
                        const std::string& modality, const std::string& units) {
    std::ostringstream h;
    h.precision(17);
    h << "NRRD0004\n# written by fathom\n";
    h << "type: " << nrrd_type(type) << "\ndimension: 3\n";
    h << "space: left-posterior-superior\n";
    h << "sizes: " << g.dims.x << " " << g.dims.y << " " << g.dims.z << "\n";
    h << "space directions:";
    for (int a = 0; a < 3; ++a) {
        Vec3d d = g.direction.column(a) * g.spacing[a];
        h << " (" << d.x << "," << d.y << "," << d.z << ")";
    }
    h << "\nkinds: domain domain domain\nendian: little\nencoding: raw\n";
    h << "space origin: (" << g.origin.x << "," << g.origin.y << "," << g.origin.z << ")\n";
    h << "fathom_rescale_slope:=" << rescale.slope << "\n";
    h << "fathom_rescale_intercept:=" << rescale.intercept << "\n";
    h << "fathom_modality:=" << modality << "\n";
    h << "fathom_units:=" << units << "\n\n";
    return h.str();
}

std::string temp_path_for(const std::string& path) {
    static std::atomic<unsigned> counter{0};
    return path + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
}

}  // namespace

NrrdSlabWriter::NrrdSlabWriter(const std::string& path, const VolumeGeometry& geometry,
                               VoxelType type, const Rescale& rescale, const std::string& modality,
                               const std::string& units)
    : m_path(path), m_tmp(temp_path_for(path)) {
    geometry.validate(path);
    m_expected = geometry.voxel_count() * voxel_bytes(type);
    m_out.open(m_tmp, std::ios::binary | std::ios::trunc);
    FATHOM_THROW_IF(!m_out, Io, "%s: cannot create the output file (%s)", path.c_str(),
                    std::strerror(errno));
    const std::string header = nrrd_header(geometry, type, rescale, modality, units);
    m_out.write(header.data(), std::streamsize(header.size()));
}

NrrdSlabWriter::~NrrdSlabWriter() {
    if (!m_committed) {
        m_out.close();
        std::error_code ec;
        std::filesystem::remove(m_tmp, ec);
    }
}

void NrrdSlabWriter::write_slices(const void* data, size_t bytes) {
    FATHOM_THROW_IF(m_written + bytes > m_expected, InvalidArgument,
                    "%s: more voxel data than the header declares", m_path.c_str());
    m_out.write(static_cast<const char*>(data), std::streamsize(bytes));
    FATHOM_THROW_IF(!m_out, Io, "%s: write failed (disk full?)", m_path.c_str());
    m_written += bytes;
}

void NrrdSlabWriter::commit() {
    FATHOM_THROW_IF(m_written != m_expected, InvalidArgument,
                    "%s: %zu of %zu voxel bytes written", m_path.c_str(), m_written, m_expected);
    m_out.close();
    FATHOM_THROW_IF(!m_out, Io, "%s: closing the file failed", m_path.c_str());
    std::error_code ec;
    std::filesystem::rename(m_tmp, m_path, ec);
    FATHOM_THROW_IF(bool(ec), Io, "%s: cannot rename the finished file into place (%s)",
                    m_path.c_str(), ec.message().c_str());
    m_committed = true;
}

void write_nrrd(const std::string& path, const Volume& volume) {
    NrrdSlabWriter w(path, volume.geometry(), volume.type(), volume.rescale, volume.modality,
                     volume.units);
    w.write_slices(volume.bytes(), volume.byte_count());
    w.commit();
}

}  // namespace fathom
