#include "core/dicom_recompress.h"

#include <gdcmImageChangeTransferSyntax.h>
#include <gdcmImageReader.h>
#include <gdcmImageWriter.h>
#include <gtest/gtest.h>

namespace fathom::test {

void recompress_dicom(const std::string& in, const std::string& out, const std::string& codec) {
    gdcm::ImageReader reader;
    reader.SetFileName(in.c_str());
    ASSERT_TRUE(reader.Read()) << in;
    gdcm::ImageChangeTransferSyntax change;
    change.SetTransferSyntax(codec == "rle" ? gdcm::TransferSyntax::RLELossless
                                            : gdcm::TransferSyntax::JPEGLSLossless);
    change.SetInput(reader.GetImage());
    ASSERT_TRUE(change.Change()) << in << " to " << codec;
    gdcm::ImageWriter writer;
    writer.SetFileName(out.c_str());
    writer.SetFile(reader.GetFile());
    writer.SetImage(change.GetOutput());
    ASSERT_TRUE(writer.Write()) << out;
}

}  // namespace fathom::test
