#pragma once
// Test data: DICOM slices recompressed through GDCM (the tests' only direct use of GDCM, kept
// in one file, as core/src/dicom_io.cpp keeps the library's).
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace fathom::test {

/// Writes DICOM file `in` to `out` with its pixel data recompressed losslessly: codec "rle"
/// (RLE Lossless) or "jpegls" (JPEG-LS Lossless). Fails the calling test when GDCM cannot.
void recompress_dicom(const std::string& in, const std::string& out, const std::string& codec);

/// Writes DICOM file `in` to `out` with element (group, elem) holding `value` (padded to an
/// even length with a space), or without that element when `value` is empty. Fails the
/// calling test when GDCM cannot.
void set_dicom_element(const std::string& in, const std::string& out, uint16_t group, uint16_t elem,
                       const std::string& value);

/// The .dcm files of folder `dir` with ImagePositionPatient's z, lowest first. Fails the
/// calling test for a file without one.
std::vector<std::pair<double, std::string>> slices_by_z(const std::string& dir);

}  // namespace fathom::test
