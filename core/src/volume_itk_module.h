#pragma once
// The interface of the ITK module (volume_itk.cpp and dicom_io.cpp), which volume_io.cpp loads
// with dlopen the first time a volume needs ITK: NRRD, MetaImage, NIfTI and DICOM. ITK and
// GDCM are 23 shared libraries, whose loading and static set-up (GDCM builds its DICOM
// dictionaries) cost every process about 36 ms before any work; a render of a .fvb or of a
// phantom never needs them.
//
// The module is built from this tree with core linked in, so the interface passes fathom's
// C++ types; kItkAbi changes when they or this header do. Exceptions never cross it: the
// module returns what it caught in ItkResult and volume_io.cpp throws it again.
#include <fathom/core/error.h>
#include <fathom/core/volume.h>

#include <cstddef>
#include <string>

/// File name of the module, looked for where the OpenImageIO module is (image_oiio_module.h).
#define FATHOM_ITK_MODULE "libfathom_volume_itk.so"

namespace fathom::io {

/// The version of this interface; the module and the executable must agree on it.
constexpr int kItkAbi = 1;

enum class ItkFormat : int { Nrrd, MetaImage, Nifti, DicomSeries };

struct ItkRequest {
    ItkFormat format = ItkFormat::Nrrd;
    const char* path = nullptr;      ///< a file, or the folder of a DICOM series
    bool attached_data = false;      ///< the voxels are in `path` (its size bounds the header's)
    const Vec3d* spacing = nullptr;  ///< replaces the file's spacing, when not null
    const char* series_uid = "";     ///< the DICOM series to read ("": the folder's only one)
    /// Makes a temporary folder that the executable removes when the read returns, or when a
    /// signal stops the process; its path goes to `path`. False (with `path` holding why) when
    /// no folder could be made.
    bool (*make_temp_dir)(void* context, const char* purpose, std::string* path) = nullptr;
    void* context = nullptr;
};

struct ItkResult {
    enum Status : int { Ok, FathomError, OutOfMemory, OtherError };
    Status status = OtherError;
    ErrorCode code = ErrorCode::CorruptData;  ///< with FathomError
    std::string message;                      ///< with FathomError and OtherError
};

}  // namespace fathom::io

extern "C" {
/// kItkAbi of the module.
typedef int (*FathomItkAbi)();
/// Reads what `request` names into *volume, or says in *result why not.
typedef void (*FathomItkRead)(const fathom::io::ItkRequest* request, fathom::Volume* volume,
                              fathom::io::ItkResult* result);
}
