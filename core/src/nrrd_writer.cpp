// NRRD output: a detached-free, raw-encoded, little-endian NRRD0004 file with patient geometry.
#include <fathom/core/error.h>
#include <fathom/core/text_file.h>
#include <fathom/core/volume_io.h>

#include <unistd.h>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>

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
    check_free_space(path, double(m_expected));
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

std::optional<RawNrrdLayout> raw_nrrd_layout(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return std::nullopt;
    std::string line;
    if (!std::getline(in, line) || line.rfind("NRRD000", 0) != 0) return std::nullopt;
    RawNrrdLayout r;
    bool raw = false, little = false, have_sizes = false, have_dirs = false;
    Vec3d cols[3];
    auto parse_vec = [](const std::string& s, Vec3d& v) {
        return std::sscanf(s.c_str(), " (%lf,%lf,%lf)", &v.x, &v.y, &v.z) == 3;
    };
    for (int lines = 0; std::getline(in, line) && lines < 1000; ++lines) {
        if (line.empty()) break;
        if (line[0] == '#') continue;
        const auto colon = line.find(':');
        if (colon == std::string::npos) return std::nullopt;
        const std::string key = line.substr(0, colon);
        std::string value = line.substr(colon + 1);
        if (!value.empty() && value[0] == '=') {  // key/value pair "key:=value"
            value.erase(0, 1);
            if (key == "fathom_rescale_slope") r.rescale.slope = std::atof(value.c_str());
            if (key == "fathom_rescale_intercept") r.rescale.intercept = std::atof(value.c_str());
            if (key == "fathom_modality") r.modality = value;
            if (key == "fathom_units") r.units = value;
            continue;
        }
        value.erase(0, value.find_first_not_of(' '));
        if (key == "type") {
            if (value == "int16" || value == "short") r.type = VoxelType::Int16;
            else if (value == "uint16" || value == "ushort" || value == "unsigned short") r.type = VoxelType::UInt16;
            else if (value == "uint8" || value == "uchar" || value == "unsigned char") r.type = VoxelType::UInt8;
            else if (value == "float") r.type = VoxelType::Float32;
            else return std::nullopt;
        } else if (key == "dimension") {
            if (value != "3") return std::nullopt;
        } else if (key == "sizes") {
            have_sizes = std::sscanf(value.c_str(), "%d %d %d", &r.geometry.dims.x,
                                     &r.geometry.dims.y, &r.geometry.dims.z) == 3;
        } else if (key == "space directions") {
            std::istringstream vs(value);
            std::string a, b, c;
            vs >> a >> b >> c;
            have_dirs = parse_vec(a, cols[0]) && parse_vec(b, cols[1]) && parse_vec(c, cols[2]);
        } else if (key == "space origin") {
            if (!parse_vec(value, r.geometry.origin)) return std::nullopt;
        } else if (key == "encoding") {
            raw = value == "raw";
        } else if (key == "endian") {
            little = value == "little";
        } else if (key == "data file" || key == "datafile" || key == "line skip" ||
                   key == "byte skip") {
            return std::nullopt;
        }
    }
    if (!raw || !have_sizes || !have_dirs || (!little && r.type != VoxelType::UInt8))
        return std::nullopt;
    for (int a = 0; a < 3; ++a) {
        r.geometry.spacing[a] = length(cols[a]);
        if (!(r.geometry.spacing[a] > 0)) return std::nullopt;
        cols[a] = cols[a] / r.geometry.spacing[a];
    }
    r.geometry.direction = Mat3::from_columns(cols[0], cols[1], cols[2]);
    if (!(r.rescale.slope != 0) || !std::isfinite(r.rescale.slope)) return std::nullopt;
    try {
        r.geometry.validate(path);
    } catch (const Error&) {
        return std::nullopt;
    }
    const auto pos = in.tellg();
    if (pos < 0) return std::nullopt;
    r.data_offset = size_t(pos);
    std::error_code ec;
    const auto size = std::filesystem::file_size(path, ec);
    if (ec || size < r.data_offset + r.geometry.voxel_count() * voxel_bytes(r.type)) return std::nullopt;
    return r;
}

void write_nrrd(const std::string& path, const Volume& volume) {
    NrrdSlabWriter w(path, volume.geometry(), volume.type(), volume.rescale, volume.modality,
                     volume.units);
    w.write_slices(volume.bytes(), volume.byte_count());
    w.commit();
}

}  // namespace fathom
