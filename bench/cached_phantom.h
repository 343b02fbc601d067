#pragma once
// Where the benchmarks find real scans, and a phantom or a scan packed once to the temp folder and
// reused by later benchmark runs. A file left by an older fathom (another .fvb format version) is
// packed again.
#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/phantom.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace fathom::bench {

/// The folder of real scans: $FATHOM_DATA when set, else ../shared/data (run from the
/// repository root).
inline std::string data_root() {
    const char* env = std::getenv("FATHOM_DATA");
    return env && *env ? env : "../shared/data";
}

/// Whether `path` is a .fvb this fathom reads.
inline bool readable_fvb(const std::string& path) {
    if (!std::filesystem::exists(path)) return false;
    try {
        FvbReader probe(path);
    } catch (const Error&) {
        return false;
    }
    return true;
}

/// The scan at `source` (a volume file or DICOM folder) packed losslessly as temp/`name`.
inline std::string cached_scan(const char* name, const std::string& source) {
    const std::string path = (std::filesystem::temp_directory_path() / name).string();
    if (!readable_fvb(path)) pack_file(source, {}, path);
    return path;
}

inline std::string cached_phantom(const char* name, Vec3i dims, Vec3d spacing) {
    const std::string path = (std::filesystem::temp_directory_path() / name).string();
    if (!readable_fvb(path)) {
        PhantomSpec spec;
        spec.dims = dims;
        spec.spacing = spacing;
        const std::string nrrd = path + ".nrrd";
        write_body_phantom(nrrd, spec);
        pack_file(nrrd, {}, path);
        std::filesystem::remove(nrrd);
    }
    return path;
}

}  // namespace fathom::bench
