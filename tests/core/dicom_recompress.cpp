#include "core/dicom_recompress.h"

#include <gdcmImageChangeTransferSyntax.h>
#include <gdcmImageReader.h>
#include <gdcmImageWriter.h>
#include <gdcmReader.h>
#include <gdcmWriter.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <sstream>

namespace fathom::test {

std::vector<std::pair<double, std::string>> slices_by_z(const std::string& dir) {
    std::vector<std::pair<double, std::string>> slices;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
        if (e.path().extension() != ".dcm") continue;
        gdcm::Reader reader;
        reader.SetFileName(e.path().c_str());
        const gdcm::Tag ipp(0x0020, 0x0032);
        EXPECT_TRUE(reader.ReadUpToTag(ipp)) << e.path();
        const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
        const gdcm::ByteValue* bv =
            ds.FindDataElement(ipp) ? ds.GetDataElement(ipp).GetByteValue() : nullptr;
        EXPECT_NE(bv, nullptr) << e.path() << " has no ImagePositionPatient";
        if (!bv) continue;
        std::string text(bv->GetPointer(), bv->GetLength());
        std::replace(text.begin(), text.end(), '\\', ' ');
        std::istringstream in(text);
        double x = 0, y = 0, z = 0;
        in >> x >> y >> z;
        slices.push_back({z, e.path().string()});
    }
    std::sort(slices.begin(), slices.end());
    return slices;
}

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
