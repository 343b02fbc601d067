#include "core/dicom_recompress.h"

#include <gdcmImageChangeTransferSyntax.h>
#include <gdcmImageReader.h>
#include <gdcmImageWriter.h>
#include <gdcmReader.h>
#include <gdcmWriter.h>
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

void set_dicom_element(const std::string& in, const std::string& out, uint16_t group, uint16_t elem,
                       const std::string& value) {
    gdcm::Reader reader;
    reader.SetFileName(in.c_str());
    ASSERT_TRUE(reader.Read()) << in;
    gdcm::DataSet& ds = reader.GetFile().GetDataSet();
    const gdcm::Tag tag(group, elem);
    if (value.empty()) {
        ds.Remove(tag);
    } else {
        std::string v = value;
        if (v.size() % 2) v += ' ';
        gdcm::DataElement de(tag);
        de.SetVR(gdcm::VR::DS);
        de.SetByteValue(v.data(), uint32_t(v.size()));
        ds.Replace(de);
    }
    gdcm::Writer writer;
    writer.SetFileName(out.c_str());
    writer.SetFile(reader.GetFile());
    ASSERT_TRUE(writer.Write()) << out;
}

}  // namespace fathom::test
