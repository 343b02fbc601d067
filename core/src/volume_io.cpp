// Volume readers: raw files and read_volume, which hands NRRD, MetaImage, NIfTI and DICOM
// to the ITK module (volume_itk.cpp, dicom_io.cpp; volume_itk_module.h says why it is one),
// loaded on the first such read. No ITK header here.
#include "modules_local.h"
#include "volume_io_local.h"
#include "volume_itk_module.h"

#include <fathom/core/error.h>
#include <fathom/core/temp_files.h>
#include <fathom/core/volume_io.h>

#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <optional>
#include <sstream>
#include <vector>

namespace fs = std::filesystem;

namespace fathom {

namespace io {

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
    return s;
}

bool ends_with(const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

size_t physical_memory_bytes() {
    const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
    return pages > 0 && page > 0 ? size_t(pages) * size_t(page) : size_t(1) << 34;
}

/// Refuses sizes that cannot be real before anything is allocated.
void check_allocation(const std::string& source, const VolumeGeometry& g, size_t bytes_per_voxel,
                      size_t file_bytes_bound) {
    g.validate(source);
    const double bytes = double(g.voxel_count()) * double(bytes_per_voxel);
    FATHOM_THROW_IF(bytes > double(physical_memory_bytes()) * 0.8, CorruptData,
                    "%s: the header declares %d x %d x %d voxels (%.1f GiB), more than this "
                    "machine's memory; the header is probably corrupt",
                    source.c_str(), g.dims.x, g.dims.y, g.dims.z, bytes / double(1ull << 30));
    // gzip cannot exceed ~1032:1, so an attached-data file this small cannot hold the voxels.
    FATHOM_THROW_IF(file_bytes_bound > 0 && bytes > double(file_bytes_bound) * 1100.0 + 1e6,
                    CorruptData,
                    "%s: the header declares %d x %d x %d voxels but the file has only %zu "
                    "bytes; the file is truncated or its header is corrupt",
                    source.c_str(), g.dims.x, g.dims.y, g.dims.z, file_bytes_bound);
}

// Unwraps one .dcm.gz into `out`; refuses files that inflate beyond 2 GiB.
void gunzip_file(const fs::path& in, const fs::path& out) {
    std::ofstream o(out, std::ios::binary);
    inflate(in.string(), size_t(1) << 31, [&](const char* data, size_t n) {
        o.write(data, std::streamsize(n));
        return true;
    });
    FATHOM_THROW_IF(!o, Io, "%s: cannot write the unwrapped copy", in.c_str());
}

}  // namespace io

using namespace io;

namespace {

// ---- The ITK module ----

struct ItkModule {
    FathomItkRead read = nullptr;
};

/// The ITK module, loaded on first use; throws Unsupported naming where it looked.
const ItkModule& itk_module(const std::string& path) {
    static std::mutex mutex;
    static ItkModule module;
    std::lock_guard<std::mutex> lock(mutex);
    if (module.read) return module;
    static const char* const kSymbols[] = {"fathom_itk_abi", "fathom_itk_read", nullptr};
    void* at[2] = {};
    std::string tried, failure;
    if (detail::open_module(FATHOM_ITK_MODULE, kSymbols, at, tried, failure)) {
        const int abi = reinterpret_cast<FathomItkAbi>(at[0])();
        if (abi == kItkAbi) {
            module.read = reinterpret_cast<FathomItkRead>(at[1]);
            return module;
        }
        failure = detail::format(" (it has interface %d, this fathom needs %d: rebuild fathom)",
                                 abi, kItkAbi);
    }
    FATHOM_THROW(Unsupported,
                 "%s: NRRD, MetaImage, NIfTI and DICOM volumes need fathom's ITK module %s, which "
                 "could not be loaded from %s%s; set FATHOM_MODULE_DIR to the folder that holds "
                 "it",
                 path.c_str(), FATHOM_ITK_MODULE, tried.empty() ? "(nowhere)" : tried.c_str(),
                 failure.c_str());
}

/// ItkRequest::make_temp_dir: the folders live in a list of the read's, and go with it.
bool make_temp_dir(void* context, const char* purpose, std::string* path) {
    auto& dirs = *static_cast<std::vector<std::unique_ptr<TempDir>>*>(context);
    try {
        dirs.push_back(std::make_unique<TempDir>(purpose));
        *path = dirs.back()->path.string();
        return true;
    } catch (const std::exception& e) {
        *path = e.what();
        return false;
    }
}

/// Reads `path` through the ITK module; `spacing`, when given, replaces the file's.
Volume read_with_itk(ItkFormat format, const std::string& path, bool attached_data,
                     const std::optional<Vec3d>& spacing = {}, const std::string& series_uid = {}) {
    const ItkModule& module = itk_module(path);
    std::vector<std::unique_ptr<TempDir>> temp_dirs;  // removed when the read returns
    ItkRequest request;
    request.format = format;
    request.path = path.c_str();
    request.attached_data = attached_data;
    request.spacing = spacing ? &*spacing : nullptr;
    request.series_uid = series_uid.c_str();
    request.make_temp_dir = make_temp_dir;
    request.context = &temp_dirs;
    Volume volume;
    ItkResult result;
    module.read(&request, &volume, &result);
    switch (result.status) {
        case ItkResult::Ok:
            return volume;
        case ItkResult::FathomError:
            throw Error(result.code, result.message);
        case ItkResult::OutOfMemory:
            throw std::bad_alloc();
        case ItkResult::OtherError:
            break;
    }
    throw std::runtime_error(result.message);
}

// ---- NRRD headers that NrrdIO refuses ----

/// Some classic datasets (VTK's headsq) combine "space:" with per-axis "spacings:", which the
/// NRRD spec forbids and NrrdIO rejects. Rewrite such a header into a temporary folder, with
/// the data file(s) given as absolute paths, and let ITK read that. The input is untouched.
/// The lines of a NRRD header, up to the blank line that ends it (without line ends); none
/// when it runs past 4096 lines or a line past 64 KiB.
std::optional<std::vector<std::string>> nrrd_header_lines(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::vector<std::string> lines;
    std::string line;
    while (std::getline(in, line)) {
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) break;
        if (lines.size() >= 4096 || line.size() > 65536) return std::nullopt;
        lines.push_back(line);
    }
    return lines;
}

/// The lower-case field name of a NRRD header line ("space directions" of
/// "space directions: ...").
std::string nrrd_key(const std::string& line) {
    return lower(line.substr(0, line.find(':')));
}

std::optional<std::string> patch_nrrd_header(const std::string& path, const fs::path& tmpdir) {
    const auto header = nrrd_header_lines(path);
    if (!header) return std::nullopt;
    const std::vector<std::string>& lines = *header;
    bool has_space = false, has_spacings = false, has_directions = false, has_data_file = false;
    for (const std::string& line : lines) {
        const std::string key = nrrd_key(line);
        has_space = has_space || key == "space";
        has_spacings = has_spacings || key == "spacings";
        has_directions = has_directions || key == "space directions";
        has_data_file = has_data_file || key == "data file" || key == "datafile";
    }
    if (!(has_space && has_spacings && !has_directions)) return std::nullopt;
    const fs::path dir = fs::absolute(fs::path(path)).parent_path();
    std::ostringstream out;
    for (size_t i = 0; i < lines.size(); ++i) {
        const std::string& l = lines[i];
        const std::string key = nrrd_key(l);
        if (key == "space") continue;  // keep the per-axis spacings, drop the conflicting space
        if (key == "data file" || key == "datafile") {
            std::string value = l.substr(l.find(':') + 1);
            while (!value.empty() && value.front() == ' ') value.erase(value.begin());
            if (value.rfind("LIST", 0) == 0) {
                out << l << "\n";
                for (size_t j = i + 1; j < lines.size(); ++j) out << (dir / lines[j]).string() << "\n";
                break;
            }
            out << "data file: " << (fs::path(value).is_absolute() ? fs::path(value) : dir / value).string()
                << "\n";
            continue;
        }
        out << l << "\n";
    }
    if (!has_data_file) {
        out << "data file: " << fs::absolute(fs::path(path)).string() << "\n";
        out << "line skip: " << lines.size() + 1 << "\n";  // the header and its blank line
    }
    out << "\n";
    const std::string patched = (tmpdir / "patched.nhdr").string();
    std::ofstream(patched, std::ios::binary) << out.str();
    return patched;
}

Volume read_raw(const std::string& path, const RawSpec& spec) {
    VolumeGeometry g;
    g.dims = spec.dims;
    g.spacing = spec.spacing;
    g.validate(path);
    const size_t bytes = g.voxel_count() * voxel_bytes(spec.type);
    std::error_code ec;
    const auto file_bytes = fs::file_size(path, ec);
    FATHOM_THROW_IF(bool(ec), Io, "%s: cannot read (%s)", path.c_str(), ec.message().c_str());
    FATHOM_THROW_IF(file_bytes != bytes, CorruptData,
                    "%s: the file has %zu bytes but --raw %d,%d,%d:%s needs %zu; check the "
                    "dimensions and voxel type",
                    path.c_str(), size_t(file_bytes), g.dims.x, g.dims.y, g.dims.z,
                    voxel_type_name(spec.type), bytes);
    check_allocation(path, g, voxel_bytes(spec.type), size_t(file_bytes));
    Volume vol(g, spec.type, path);
    std::ifstream in(path, std::ios::binary);
    in.read(reinterpret_cast<char*>(vol.bytes()), std::streamsize(bytes));
    FATHOM_THROW_IF(!in, Io, "%s: read failed", path.c_str());
    if (spec.big_endian && voxel_bytes(spec.type) > 1) {
        if (voxel_bytes(spec.type) == 2) {
            auto* p = vol.data<uint16_t>();
            for (size_t i = 0; i < vol.voxel_count(); ++i) p[i] = uint16_t((p[i] >> 8) | (p[i] << 8));
        } else {
            auto* p = vol.data<uint32_t>();
            for (size_t i = 0; i < vol.voxel_count(); ++i) p[i] = __builtin_bswap32(p[i]);
        }
    }
    if (spec.type == VoxelType::Float32) {
        const float* p = vol.data<float>();
        for (size_t i = 0; i < vol.voxel_count(); ++i)
            FATHOM_THROW_IF(!std::isfinite(p[i]), CorruptData,
                            "%s: voxel %zu is not a finite number", path.c_str(), i);
    }
    return vol;
}

std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> out;
    std::string cur;
    std::istringstream in(s);
    while (std::getline(in, cur, sep)) out.push_back(cur);
    if (!s.empty() && s.back() == sep) out.emplace_back();
    return out;
}

template <class T> T parse_number(const std::string& s, const char* what) {
    size_t used = 0;
    T v{};
    try {
        if constexpr (std::is_integral_v<T>) v = T(std::stoll(s, &used));
        else v = T(std::stod(s, &used));
    } catch (...) {
        used = 0;
    }
    FATHOM_THROW_IF(used == 0 || used != s.size(), InvalidArgument,
                    "--raw: %s '%s' is not a number (expected X,Y,Z:type:sx,sy,sz)", what,
                    s.c_str());
    return v;
}

}  // namespace

RawSpec parse_raw_spec(const std::string& text) {
    const auto parts = split(text, ':');
    FATHOM_THROW_IF(parts.size() < 3 || parts.size() > 4, InvalidArgument,
                    "--raw '%s': expected X,Y,Z:type:sx,sy,sz (e.g. 512,512,300:int16:0.7,0.7,1)",
                    text.c_str());
    RawSpec spec;
    const auto d = split(parts[0], ','), s = split(parts[2], ',');
    FATHOM_THROW_IF(d.size() != 3 || s.size() != 3, InvalidArgument,
                    "--raw '%s': give three dimensions and three spacings", text.c_str());
    for (int a = 0; a < 3; ++a) {
        const long long n = parse_number<long long>(d[size_t(a)], "dimension");
        FATHOM_THROW_IF(n <= 0 || n > (1 << 20), InvalidArgument,
                        "--raw: dimension %lld must be in 1..1048576", n);
        spec.dims[a] = int(n);
        spec.spacing[a] = parse_number<double>(s[size_t(a)], "spacing");
        FATHOM_THROW_IF(!(spec.spacing[a] > 0) || !std::isfinite(spec.spacing[a]),
                        InvalidArgument, "--raw: spacing must be positive");
    }
    spec.type = parse_voxel_type(parts[1], "--raw");
    if (parts.size() == 4) {
        FATHOM_THROW_IF(parts[3] != "be" && parts[3] != "le", InvalidArgument,
                        "--raw: the optional byte order must be 'le' or 'be'");
        spec.big_endian = parts[3] == "be";
    }
    return spec;
}

void check_volume_path(const std::string& path, const ReadOptions& options) {
    std::error_code ec;
    const auto status = fs::status(path, ec);
    FATHOM_THROW_IF(ec || !fs::exists(status), Io, "%s: no such file or folder", path.c_str());
    if (fs::is_directory(status)) {
        FATHOM_THROW_IF(bool(options.raw), InvalidArgument,
                        "%s: a folder; --raw reads one file of voxels", path.c_str());
        return;
    }
    // A volume is read more than once (its type sniffed, then parsed), which a pipe cannot
    // give, and a pipe with no writer would wait for ever.
    FATHOM_THROW_IF(!fs::is_regular_file(status), Unsupported,
                    "%s: not a regular file or a folder (a pipe, socket or device); give fathom "
                    "the volume's file",
                    path.c_str());
}

namespace {

/// Millimetres per unit of a NRRD header's "space units" (or, with "spacings", "units"):
/// ITK's reader takes every length as millimetres. 1 where the header names none (or "").
/// Throws CorruptData for a unit that is not a length, or for axes in different units.
double nrrd_length_unit(const std::string& path) {
    std::string units;
    // ITK has read the header by now; one it would refuse has no units to find here.
    for (const std::string& line : nrrd_header_lines(path).value_or(std::vector<std::string>{})) {
        const std::string key = nrrd_key(line);
        if (key == "space units" || (key == "units" && units.empty()))
            units = line.substr(line.find(':') + 1);
    }
    double scale = 0;
    for (size_t at = units.find('"'); at != std::string::npos; at = units.find('"', at + 1)) {
        const size_t end = units.find('"', at + 1);
        if (end == std::string::npos) break;
        const std::string unit = lower(units.substr(at + 1, end - at - 1));
        at = end;
        static const std::pair<const char*, double> kLengths[] = {
            {"", 1},      {"mm", 1},          {"millimeter", 1}, {"millimeters", 1},
            {"cm", 10},   {"centimeter", 10}, {"m", 1000},       {"meter", 1000},
            {"um", 1e-3}, {"micron", 1e-3},   {"microns", 1e-3}, {"micrometer", 1e-3},
            {"nm", 1e-6}};
        double f = 0;
        for (const auto& [name, mm] : kLengths)
            if (unit == name) f = mm;
        FATHOM_THROW_IF(f == 0, CorruptData,
                        "%s: field space units names \"%s\", which is not a length fathom knows "
                        "(mm, cm, m, um, nm)",
                        path.c_str(), unit.c_str());
        if (unit.empty()) continue;
        FATHOM_THROW_IF(scale != 0 && f != scale, Unsupported,
                        "%s: field space units mixes lengths (%s); give every axis one unit",
                        path.c_str(), units.c_str());
        scale = f;
    }
    return scale == 0 ? 1 : scale;
}

/// A NRRD volume with its lengths in millimetres (nrrd_length_unit).
Volume in_millimetres(Volume v, const std::string& header) {
    const double mm = nrrd_length_unit(header);
    if (mm != 1) {
        VolumeGeometry& g = v.geometry();
        g.spacing = g.spacing * mm;
        g.origin = g.origin * mm;
        g.validate(header);
    }
    return v;
}

/// v with `spacing` for its own, when given (checked as a header's would be).
Volume with_spacing(Volume v, const std::optional<Vec3d>& spacing, const std::string& path) {
    if (!spacing) return v;
    v.geometry().spacing = *spacing;
    v.geometry().validate(path + ": --spacing");
    return v;
}

/// read_volume without the rescale check.
Volume read_any(const std::string& path, const ReadOptions& options) {
    check_volume_path(path, options);
    FATHOM_THROW_IF(options.raw && options.spacing, InvalidArgument,
                    "--spacing and --raw: give the spacing in --raw's X,Y,Z:type:sx,sy,sz");
    if (options.raw) return read_raw(path, *options.raw);
    const std::optional<Vec3d>& spacing = options.spacing;
    if (fs::is_directory(path))
        return with_spacing(
            read_with_itk(ItkFormat::DicomSeries, path, false, {}, options.series_uid), spacing,
            path);

    const std::string name = lower(fs::path(path).filename().string());
    if (ends_with(name, ".nrrd") || ends_with(name, ".nhdr")) {
        const bool attached = ends_with(name, ".nrrd");
        try {
            return with_spacing(
                in_millimetres(read_with_itk(ItkFormat::Nrrd, path, attached), path), spacing,
                path);
        } catch (const Error& e) {
            if (std::string(e.what()).find("SpacingStatusScalarWithSpace") == std::string::npos)
                throw;
            TempDir tmp("a patched NRRD header");
            const auto patched = patch_nrrd_header(path, tmp.path);
            if (!patched) throw;
            return with_spacing(
                in_millimetres(read_with_itk(ItkFormat::Nrrd, *patched, false), path), spacing,
                path);
        }
    }
    if (ends_with(name, ".mha")) return read_with_itk(ItkFormat::MetaImage, path, true, spacing);
    if (ends_with(name, ".mhd")) return read_with_itk(ItkFormat::MetaImage, path, false, spacing);
    if (ends_with(name, ".nii") || ends_with(name, ".nii.gz"))
        return read_with_itk(ItkFormat::Nifti, path, true, spacing);
    if (ends_with(name, ".dcm") || ends_with(name, ".dcm.gz")) {
        // A single DICOM file: read the series it belongs to from its folder.
        return with_spacing(
            read_with_itk(ItkFormat::DicomSeries, fs::path(path).parent_path().string(), false, {},
                          options.series_uid),
            spacing, path);
    }
    FATHOM_THROW(Unsupported,
                    "%s: unknown file type; fathom reads .nrrd/.nhdr, .mha/.mhd, .nii/.nii.gz, "
                    ".fvb, DICOM folders, and raw voxels with --raw X,Y,Z:type:sx,sy,sz",
                    path.c_str());
}

}  // namespace

Volume read_volume(const std::string& path, const ReadOptions& options) {
    Volume v = read_any(path, options);
    // Every reader's rescale (fathom's NRRD keys, NIfTI scl_slope/scl_inter, DICOM
    // RescaleSlope/RescaleIntercept): one whose physical values 32-bit floats cannot carry
    // would render blank or fail later, far from its cause.
    check_rescale(v.rescale, v.type(), path, "rescale (slope, intercept)");
    return v;
}

}  // namespace fathom
