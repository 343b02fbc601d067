// Hostile headers: a fixed set of mutations of small NRRD, detached NRRD, MetaImage and NIfTI-1
// files (numbers replaced by extremes, lines dropped, repeated or inserted, bytes changed,
// files cut short), each read, and packed when it reads. Every one must end in a volume or in
// fathom's own Error: a crash, a hang (the test's timeout), or another exception fails it.
// The same for DICOM: slices of the LIDC CT with bytes of their headers changed or cut short.
// These mutations found a MetaImage NDims that hung ITK's reader, rescales that rendered
// blank, and NIfTI datatypes and MetaImage fields that made the libraries print lines of their
// own; the suite keeps them found.
#include "core/dicom_recompress.h"
#include "test_util.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/phantom.h>
#include <fathom/core/volume_io.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

namespace fathom {
namespace {

const char* const kNumbers[] = {"0",           "-1",  "1e308",      "-1e308",
                                "nan",         "inf", "2147483647", "4294967296",
                                "99999999999", "",    "abc",        "1e-320",
                                "65536",       "3",   "-0",         "0x10",
                                "1,2",         "2",   "100000",     "18446744073709551615"};
const char* const kLines[] = {"type: double",
                              "type: uint8",
                              "encoding: gzip",
                              "encoding: ascii",
                              "endian: big",
                              "dimension: 4",
                              "dimension: 2",
                              "data file: LIST",
                              "byte skip: -1",
                              "line skip: 99",
                              "sizes: 40 36 30 2",
                              "space directions: (0,0,0) (0,1.8,0) (0,0,3)",
                              "NDims = 2",
                              "NDims = 4",
                              "ElementType = MET_DOUBLE",
                              "CompressedData = True",
                              "HeaderSize = -1",
                              "ElementNumberOfChannels = 3",
                              "ElementDataFile = nothere.raw",
                              "TransformMatrix = 0 0 0 0 0 0 0 0 0"};

/// One mutation of a text header (the lines before `data_at`, which stay as they are after it).
std::string mutate_text(const std::string& file, size_t data_at, std::mt19937& rng) {
    std::vector<std::string> lines;
    for (size_t at = 0; at < data_at;) {
        const size_t eol = std::min(file.find('\n', at), data_at);
        lines.push_back(file.substr(at, eol - at));
        at = eol + 1;
    }
    auto pick = [&](size_t n) { return size_t(rng() % n); };
    for (int k = 0, n = 1 + int(pick(3)); k < n; ++k) {
        const size_t i = pick(lines.size());
        std::string& line = lines[i];
        switch (pick(5)) {
            case 0:
            case 1: {  // a number replaced
                std::vector<std::pair<size_t, size_t>> numbers;
                for (size_t at = 0; at < line.size();) {
                    if (std::isdigit(static_cast<unsigned char>(line[at])) || line[at] == '-') {
                        size_t end = at + 1;
                        while (end < line.size() && std::strchr("0123456789.e+-", line[end])) ++end;
                        numbers.push_back({at, end - at});
                        at = end;
                    } else {
                        ++at;
                    }
                }
                if (!numbers.empty()) {
                    const auto [at, len] = numbers[pick(numbers.size())];
                    line.replace(at, len, kNumbers[pick(std::size(kNumbers))]);
                }
                break;
            }
            case 2:
                lines.erase(lines.begin() + long(i));
                break;
            case 3:
                lines.insert(lines.begin() + long(i), kLines[pick(std::size(kLines))]);
                break;
            default:
                line.insert(pick(line.size() + 1), 1, char(rng() & 0xff));
                break;
        }
        if (lines.empty()) break;
    }
    std::string out;
    for (const std::string& l : lines) out += l + "\n";
    out += file.substr(std::min(data_at, file.size()));
    if (pick(5) == 0) out.resize(pick(out.size() + 1));
    return out;
}

/// One mutation of a NIfTI-1 header: up to three of its fields overwritten.
std::string mutate_nifti(std::string file, std::mt19937& rng) {
    struct Field {
        size_t offset;
        char type;  // 'h' int16, 'f' float, 'i' int32
        int count;
    };
    const Field fields[] = {{40, 'h', 8},  {70, 'h', 1},  {72, 'h', 1},   {76, 'f', 8},
                            {108, 'f', 1}, {112, 'f', 1}, {116, 'f', 1},  {252, 'h', 1},
                            {254, 'h', 1}, {256, 'f', 6}, {280, 'f', 12}, {0, 'i', 1}};
    const int16_t shorts[] = {0, -1, 1, 2, 3, 4, 7, 8, 16, 32, 64, 256, 512, 1024, 32767, -32768};
    const float floats[] = {0.0f,   -1.0f,  NAN,    INFINITY, 1e30f, -1e30f,
                            1e-30f, 352.0f, 348.0f, 1e9f,     0.5f,  2.0f};
    const int32_t ints[] = {348, 0, -1, 540, 1 << 24};
    for (int k = 0, n = 1 + int(rng() % 3); k < n; ++k) {
        const Field& f = fields[rng() % std::size(fields)];
        const size_t at = f.offset + size_t(rng() % unsigned(f.count)) * (f.type == 'h' ? 2 : 4);
        if (f.type == 'h')
            std::memcpy(&file[at], &shorts[rng() % std::size(shorts)], 2);
        else if (f.type == 'f')
            std::memcpy(&file[at], &floats[rng() % std::size(floats)], 4);
        else
            std::memcpy(&file[at], &ints[rng() % std::size(ints)], 4);
    }
    if (rng() % 6 == 0) file.resize(rng() % (file.size() + 1));
    return file;
}

/// The small phantom the mutated files are made of.
Volume base_phantom() {
    PhantomSpec spec;
    spec.dims = {20, 18, 15};
    spec.spacing = {3.6, 3.6, 6};
    return make_body_phantom(spec);
}

/// A small NIfTI-1 single file (int16) of v's voxels.
std::string nifti_of(const Volume& v) {
    std::string h(352, '\0');
    auto put = [&](size_t at, auto x) { std::memcpy(&h[at], &x, sizeof x); };
    put(0, int32_t(348));
    const int16_t dim[8] = {
        3, int16_t(v.dims().x), int16_t(v.dims().y), int16_t(v.dims().z), 1, 1, 1, 1};
    std::memcpy(&h[40], dim, sizeof dim);
    put(70, int16_t(4));   // datatype: int16
    put(72, int16_t(16));  // bitpix
    const float pixdim[8] = {1,
                             float(v.geometry().spacing.x),
                             float(v.geometry().spacing.y),
                             float(v.geometry().spacing.z),
                             1,
                             1,
                             1,
                             1};
    std::memcpy(&h[76], pixdim, sizeof pixdim);
    put(108, 352.0f);  // vox_offset
    put(112, 1.0f);    // scl_slope
    // Both orientations in use (qform_code, sform_code = scanner), so that mutations of the
    // quaternion and the rows reach the reader: the identity rotation, and rows of the spacing.
    put(252, int16_t(1));
    put(254, int16_t(1));
    for (int r = 0; r < 3; ++r) put(280 + 16 * r + 4 * r, pixdim[1 + r]);
    std::memcpy(&h[344], "n+1", 4);
    return h + std::string(reinterpret_cast<const char*>(v.bytes()), v.byte_count());
}

}  // namespace

TEST(BadInput, MutatedHeadersEndInAVolumeOrAnError) {
    const std::string dir = test::scratch_dir("mutations");
    const Volume v = base_phantom();
    write_nrrd(dir + "/base.nrrd", v);
    const std::string nrrd = test::read_file(dir + "/base.nrrd");
    const size_t nrrd_data = nrrd.find("\n\n") + 2;
    const std::string voxels = nrrd.substr(nrrd_data);
    test::write_file(dir + "/voxels.raw", voxels);
    const std::string nhdr = nrrd.substr(0, nrrd_data - 1) + "data file: voxels.raw\n\n";
    const std::string mha =
        "ObjectType = Image\nNDims = 3\nDimSize = 20 18 15\nElementSpacing = 3.6 3.6 6\n"
        "ElementType = MET_SHORT\nBinaryData = True\nBinaryDataByteOrderMSB = False\n"
        "ElementDataFile = LOCAL\n";
    const std::string nii = nifti_of(v);
    std::mt19937 rng(20261224);
    int read = 0, refused = 0;
    // Nothing but fathom's own message may reach the terminal: the readers' libraries
    // (MetaIO, niftilib) printed lines of their own before failing.
    testing::internal::CaptureStdout();
    testing::internal::CaptureStderr();
    for (int n = 0; n < 400; ++n) {
        const int kind = n % 4;
        std::string path, bytes;
        if (kind == 0) {
            path = dir + "/m.nrrd";
            bytes = mutate_text(nrrd, nrrd_data - 1, rng);
        } else if (kind == 1) {
            path = dir + "/m.nhdr";
            bytes = mutate_text(nhdr, nhdr.size(), rng);
        } else if (kind == 2) {
            path = dir + "/m.mha";
            bytes = mutate_text(mha + voxels, mha.size(), rng);
        } else {
            path = dir + "/m.nii";
            bytes = mutate_nifti(nii, rng);
        }
        test::write_file(path, bytes);
        try {
            const Volume m = read_volume(path);
            EXPECT_GT(m.voxel_count(), 0u) << n;
            EXPECT_TRUE(std::isfinite(m.rescale.slope) && std::isfinite(m.rescale.intercept)) << n;
            pack_volume(m, dir + "/m.fvb");
            ++read;
        } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find("m."), std::string::npos)
                << n << ": the message names no file: " << e.what();
            ++refused;
        } catch (const std::exception& e) {
            ADD_FAILURE() << n << ": not fathom's error: " << e.what() << "\n"
                          << bytes.substr(0, 400);
        }
    }
    const std::string out = testing::internal::GetCapturedStdout();
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(out + err, "");
    // Both outcomes occur, so the mutations neither all break the files nor all miss them.
    EXPECT_GT(read, 40);
    EXPECT_GT(refused, 40);
}

TEST(BadInput, NiftiOrientationsItkCannotTakeApartAreRefused) {
    // ITK's NIfTI reader takes the orientation matrix apart by SVD (vnl_svd), which aborted
    // the process on a value that is not finite and spun for minutes on one near the float
    // range. Each must end in fathom's error naming the file and the field.
    const std::string dir = test::scratch_dir("nifti_orientation");
    const std::string nii = nifti_of(base_phantom());
    const std::string path = dir + "/o.nii";
    test::write_file(path, nii);
    EXPECT_EQ(read_volume(path).dims(), Vec3i(20, 18, 15));  // the base file reads
    struct Case {
        size_t offset;
        float value;
        const char* field;
    };
    const Case cases[] = {{280 + 4, NAN, "srow_x[1]"},      {312 + 12, INFINITY, "srow_z[3]"},
                          {296 + 4, -1.7e38f, "srow_y[1]"}, {256, NAN, "quatern_bcd[0]"},
                          {272, 1e30f, "qoffset_xyz[1]"},   {84, NAN, "pixdim[2]"}};
    for (const Case& c : cases) {
        std::string bytes = nii;
        std::memcpy(&bytes[c.offset], &c.value, 4);
        test::write_file(path, bytes);
        try {
            read_volume(path);
            ADD_FAILURE() << c.field << " = " << c.value << " was read";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ErrorCode::CorruptData) << e.what();
            const std::string what = e.what();
            EXPECT_NE(what.find(path), std::string::npos) << what;
            EXPECT_NE(what.find(c.field), std::string::npos) << what;
        }
    }
}

TEST(BadInput, NiftiWithoutASpacingIsRefusedUnlessOneIsGiven) {
    // niftilib reads a pixdim of 0 as 1 mm without a word: a body would render squashed.
    const std::string dir = test::scratch_dir("mutations");
    const Volume v = base_phantom();
    std::string nii = nifti_of(v);
    const int16_t no_code = 0;
    std::memcpy(&nii[252], &no_code, 2);  // qform_code and sform_code 0: pixdim alone
    std::memcpy(&nii[254], &no_code, 2);
    const std::string path = dir + "/no_spacing.nii";
    for (const auto& [offset, field] : {std::pair{80, "pixdim[1]"}, std::pair{88, "pixdim[3]"}}) {
        std::string bytes = nii;
        const float zero = 0;
        std::memcpy(&bytes[size_t(offset)], &zero, 4);
        test::write_file(path, bytes);
        try {
            read_volume(path);
            ADD_FAILURE() << field << " = 0 was read";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ErrorCode::CorruptData) << e.what();
            const std::string what = e.what();
            EXPECT_NE(what.find(path), std::string::npos) << what;
            EXPECT_NE(what.find(field), std::string::npos) << what;
            EXPECT_NE(what.find("--spacing"), std::string::npos) << what;
        }
        ReadOptions given;
        given.spacing = Vec3d{0.5, 0.7, 2.5};
        const Volume read = read_volume(path, given);
        EXPECT_EQ(read.geometry().spacing, *given.spacing) << field;
        EXPECT_EQ(read.dims(), v.dims());
        ASSERT_EQ(read.byte_count(), v.byte_count());
        EXPECT_EQ(std::memcmp(read.bytes(), v.bytes(), v.byte_count()), 0) << field;
    }
    // The given spacing replaces a file's own too, and a nonsense one is refused.
    test::write_file(path, nii);
    ReadOptions given;
    given.spacing = Vec3d{1, 1, 1};
    EXPECT_EQ(read_volume(path, given).geometry().spacing, Vec3d(1, 1, 1));
    EXPECT_EQ(read_volume(path).geometry().spacing, Vec3d(3.6f, 3.6f, 6));
    given.spacing = Vec3d{1, 1, 1e9};
    EXPECT_THROW(read_volume(path, given), Error);
}

TEST(BadInput, MutatedDicomSlicesEndInAVolumeOrAnError) {
    // Debian's GDCM asserts (aborts the process) on some damaged files: this test dies if a
    // mutation reaches one that fathom does not check for first. A length past the file's end
    // made GDCM allocate and zero it (2.4 GB and ten seconds for one slice).
    FATHOM_REQUIRE_DATA(lidc, "lidc_chest_ct_dicom");
    // Six neighbouring slices, by ImagePositionPatient's z.
    const auto slices = test::slices_by_z(lidc);
    ASSERT_GT(slices.size(), 70u);
    std::vector<std::string> original;
    std::vector<std::string> names;
    for (size_t i = 60; i < 66; ++i) {
        original.push_back(test::read_file(slices[i].second));
        names.push_back(std::filesystem::path(slices[i].second).filename().string());
    }
    const std::string dir = test::scratch_dir("dicom_mutations");
    std::mt19937 rng(1224);
    int read = 0, refused = 0;
    for (int n = 0; n < 60; ++n) {
        const std::string folder = dir + "/c" + std::to_string(n);
        std::filesystem::create_directories(folder);
        std::vector<std::string> files = original;
        for (int k = 0, edits = 1 + int(rng() % 2); k < edits; ++k) {
            std::string& f = files[rng() % files.size()];
            const size_t pixels = f.find(std::string("\xe0\x7f\x10\x00", 4));
            const size_t end = pixels == std::string::npos ? f.size() : pixels + 12;
            if (end <= 140) continue;
            const size_t at = 132 + rng() % (end - 140);
            switch (rng() % 4) {
                case 0:
                    f.resize(rng() % f.size());
                    break;
                case 1:
                    f.replace(at, 4, rng() % 2 ? std::string(4, '\xff') : std::string(4, '\0'));
                    break;
                case 2:
                    f[at] = "-.0123456789e\\ +"[rng() % 16];
                    break;
                default:
                    for (int b = 0; b < 4; ++b) f[132 + rng() % (end - 140)] = char(rng() & 0xff);
            }
        }
        for (size_t i = 0; i < files.size(); ++i)
            test::write_file(folder + "/" + names[i], files[i]);
        try {
            const Volume v = read_volume(folder);
            EXPECT_GT(v.voxel_count(), 0u) << n;
            ++read;
        } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find(folder), std::string::npos)
                << n << ": the message names no folder: " << e.what();
            ++refused;
        } catch (const std::exception& e) {
            ADD_FAILURE() << n << ": not fathom's error: " << e.what();
        }
        std::filesystem::remove_all(folder);
    }
    EXPECT_GT(read, 5);
    EXPECT_GT(refused, 5);
}

}  // namespace fathom
