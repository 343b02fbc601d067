#pragma once
// What the ITK module's two translation units share: volume_itk.cpp (NRRD, MetaImage, NIfTI,
// and the module's entry points) and dicom_io.cpp (DICOM series). Only they include this
// header, since it includes ITK's.
#include "volume_io_local.h"

#include <itkMacro.h>

#include <filesystem>
#include <string>

namespace fathom::io {

/// ITK messages carry a class prefix and NrrdIO a trace of nested calls: the one line that
/// says what is wrong.
std::string itk_reason(const itk::ExceptionObject& e);
/// Rebuilds stored integers from rescaled values (floats, or the integers a DICOM reader
/// rescaled into) when slope/intercept undo exactly, into the narrowest integer type that holds
/// them; otherwise keeps the values. Instantiated for uint8_t, int8_t, uint16_t, int16_t and
/// float.
template <class P>
Volume from_physical(const std::string& source, const VolumeGeometry& g, const P* physical,
                     Rescale rescale);

/// A temporary folder from the executable (ItkRequest::make_temp_dir), removed when the
/// current read returns. Throws Io when none can be made.
std::filesystem::path host_temp_dir(const char* purpose);

/// The DICOM series `series_uid` of folder `dir` (its only one when the UID is empty).
Volume read_dicom_series(const std::string& dir, const std::string& series_uid);

}  // namespace fathom::io
