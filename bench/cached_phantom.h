#pragma once
// A phantom packed once to the temp folder and reused by later benchmark runs. A file left by
// an older fathom (another .fvb format version) is packed again.
#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/phantom.h>

#include <filesystem>
#include <string>

namespace fathom::bench {

inline std::string cached_phantom(const char* name, Vec3i dims, Vec3d spacing) {
    const std::string path = (std::filesystem::temp_directory_path() / name).string();
    bool usable = std::filesystem::exists(path);
    if (usable) {
        try {
            FvbReader probe(path);
        } catch (const Error&) {
            usable = false;
        }
    }
    if (!usable) {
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
