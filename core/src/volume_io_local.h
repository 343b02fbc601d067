#pragma once
// What the two translation units that see ITK share: volume_io.cpp (files, read_volume) and
// dicom_io.cpp (DICOM series). Only they include this header, since it includes ITK's.
#include <fathom/core/error.h>
#include <fathom/core/temp_files.h>
#include <fathom/core/volume.h>

#include <itkMacro.h>

#include <stdlib.h>
#include <filesystem>
#include <optional>
#include <string>

namespace fathom::io {

std::string lower(std::string s);
bool ends_with(const std::string& s, const std::string& suffix);
/// ITK messages carry a class prefix and NrrdIO a trace of nested calls: the one line that
/// says what is wrong.
std::string itk_reason(const itk::ExceptionObject& e);
/// Refuses sizes that cannot be real before anything is allocated.
void check_allocation(const std::string& source, const VolumeGeometry& g, size_t bytes_per_voxel,
                      size_t file_bytes_bound);
/// Rebuilds stored integers from rescaled values (floats, or the integers a DICOM reader
/// rescaled into) when slope/intercept undo exactly, into the narrowest integer type that holds
/// them; otherwise keeps the values. Instantiated for uint8_t, int8_t, uint16_t, int16_t and
/// float.
template <class P>
Volume from_physical(const std::string& source, const VolumeGeometry& g, const P* physical,
                     Rescale rescale);

/// A temporary folder of plain files, removed when it goes and when a signal stops the process.
struct TempDir {
    std::filesystem::path path;
    std::optional<TempFileRegistration> cleanup;
    TempDir() {
        std::string tmpl =
            (std::filesystem::temp_directory_path() / "fathom-dicom-XXXXXX").string();
        FATHOM_THROW_IF(::mkdtemp(tmpl.data()) == nullptr, Io,
                        "cannot create a temporary folder for gzip-wrapped DICOM files");
        path = tmpl;
        cleanup.emplace(tmpl, true);
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
};

/// Unwraps one .dcm.gz into `out`; refuses files that inflate beyond 2 GiB.
void gunzip_file(const std::filesystem::path& in, const std::filesystem::path& out);

/// The DICOM series `series_uid` of folder `dir` (its only one when the UID is empty).
Volume read_dicom_series(const std::string& dir, const std::string& series_uid);

}  // namespace fathom::io
