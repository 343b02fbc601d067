#pragma once
// What the volume readers share: volume_io.cpp (in core: raw files, read_volume, the ITK
// module's loading) and the ITK module's volume_itk.cpp and dicom_io.cpp. No ITK here; the
// module's own declarations are in volume_itk_local.h.
#include <fathom/core/error.h>
#include <fathom/core/temp_files.h>
#include <fathom/core/volume.h>

#include <zlib.h>

#include <stdlib.h>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace fathom::io {

std::string lower(std::string s);
bool ends_with(const std::string& s, const std::string& suffix);
/// Bytes of physical memory (16 GiB when the system does not say).
size_t physical_memory_bytes();
/// Refuses sizes that cannot be real before anything is allocated.
void check_allocation(const std::string& source, const VolumeGeometry& g, size_t bytes_per_voxel,
                      size_t file_bytes_bound);

/// Streams the inflated bytes of a gzip file to `sink(data, n)`, which returns false to stop
/// early (or throws). Throws CorruptData on a damaged or truncated stream, or past `limit`
/// bytes.
template <class Sink>
void inflate(const std::string& path, size_t limit, const Sink& sink) {
    gzFile f = gzopen(path.c_str(), "rb");
    FATHOM_THROW_IF(!f, Io, "%s: cannot open", path.c_str());
    std::vector<char> buf(1 << 18);
    size_t total = 0;
    for (;;) {
        const int n = gzread(f, buf.data(), unsigned(buf.size()));
        if (n < 0) {
            int err = 0;
            const std::string msg = gzerror(f, &err);
            gzclose(f);
            FATHOM_THROW(CorruptData, "%s: the gzip stream is corrupt (%s)", path.c_str(),
                         msg.c_str());
        }
        if (n == 0) break;
        total += size_t(n);
        if (total > limit) {
            gzclose(f);
            FATHOM_THROW(CorruptData, "%s: inflates beyond %zu bytes; refusing", path.c_str(),
                         limit);
        }
        bool more;
        try {
            more = sink(buf.data(), size_t(n));
        } catch (...) {  // the sink's refusal: the stream is still open
            gzclose(f);
            throw;
        }
        if (!more) {
            gzclose(f);
            return;
        }
    }
    // gzread returns 0 early on a truncated stream; gzclose reports that as an error.
    FATHOM_THROW_IF(gzclose(f) != Z_OK, CorruptData, "%s: the gzip stream is truncated",
                    path.c_str());
}

/// What fathom needs from a NIfTI-1 header besides what ITK reads.
struct NiftiHeader {
    int datatype = 0;
    double slope = 0, intercept = 0;
};
/// NIfTI-1 sanity before ITK sees the file (ITK accepts short files and bad magic), and the
/// header fields needed to keep stored integers beside scl_slope/scl_inter.
NiftiHeader check_nifti(const std::string& path, bool spacing_given);

/// A MetaImage header: its `key = value` lines up to ElementDataFile (within the file's first
/// 64 KiB), keys in lower case, and where the data after them starts.
struct MetaImageHeader {
    std::map<std::string, std::string> field;
    size_t data_at = 0;
};
/// What ITK's MetaImage reader would hang on (NDims = -1), misread (NDims = 3.5 as 3) or answer
/// with its own lines on stdout before failing: refused first, by field. Returns the header.
MetaImageHeader check_metaimage_header(const std::string& path);
/// MetaImage with ElementDataFile = LOCAL, uncompressed: the data after the header must be
/// complete.
void check_metaimage(const std::string& path, const MetaImageHeader& header, size_t image_bytes);

/// Unwraps one .dcm.gz into `out`; refuses files that inflate beyond 2 GiB.
void gunzip_file(const std::filesystem::path& in, const std::filesystem::path& out);

/// A temporary folder of plain files, removed when it goes and when a signal stops the process.
/// Made by the executable only: the ITK module asks it for one (ItkRequest::make_temp_dir), so
/// that the executable's signal handler knows the folder.
struct TempDir {
    std::filesystem::path path;
    std::optional<TempFileRegistration> cleanup;
    explicit TempDir(const char* purpose) {
        std::string tmpl = (std::filesystem::temp_directory_path() / "fathom-io-XXXXXX").string();
        FATHOM_THROW_IF(::mkdtemp(tmpl.data()) == nullptr, Io,
                        "cannot create a temporary folder for %s", purpose);
        path = tmpl;
        cleanup.emplace(tmpl, true);
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
};

}  // namespace fathom::io
