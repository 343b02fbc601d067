#pragma once
// Test data: DICOM slices recompressed through GDCM (the tests' only direct use of GDCM, kept
// in one file, as volume_io.cpp keeps the library's).
#include <string>

namespace fathom::test {

/// Writes DICOM file `in` to `out` with its pixel data recompressed losslessly: codec "rle"
/// (RLE Lossless) or "jpegls" (JPEG-LS Lossless). Fails the calling test when GDCM cannot.
void recompress_dicom(const std::string& in, const std::string& out, const std::string& codec);

}  // namespace fathom::test
