// Readers and the NRRD writer: round-trips, and a clear error for every malformed input.
#include "core/dicom_recompress.h"
#include "test_util.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/image.h>
#include <fathom/core/volume_io.h>

#include <gtest/gtest.h>

#include <sys/stat.h>
#include <zlib.h>
#include <algorithm>
#include <cstring>
#include <filesystem>
#include <functional>

namespace fathom {

using test::read_file;
using test::scratch_dir;
using test::write_file;

namespace {

Volume ramp_volume(VoxelType type, Vec3i dims) {
    VolumeGeometry g;
    g.dims = dims;
    g.spacing = {0.7, 0.8, 2.5};
    g.origin = {-100.25, 50.5, -600.75};
    const double c = std::cos(0.4), s = std::sin(0.4);
    g.direction = Mat3::from_columns({c, 0, -s}, {0, 1, 0}, {s, 0, c});
    Volume v(g, type);
    v.rescale = type == VoxelType::UInt16 ? Rescale{1, -1024} : Rescale{};
    v.modality = "CT";
    v.units = "HU";
    for (size_t i = 0; i < v.voxel_count(); ++i) {
        switch (type) {
        case VoxelType::UInt8: v.data<uint8_t>()[i] = uint8_t(i * 7); break;
        case VoxelType::Int16: v.data<int16_t>()[i] = int16_t(int(i * 37) - 32768); break;
        case VoxelType::UInt16: v.data<uint16_t>()[i] = uint16_t(i * 131); break;
        case VoxelType::Float32: v.data<float>()[i] = float(i) * 0.25f - 7.0f; break;
        }
    }
    // The integer types' extremes must survive too.
    if (type == VoxelType::Int16) {
        v.data<int16_t>()[0] = -32768;
        v.data<int16_t>()[1] = 32767;
    }
    return v;
}

std::string nrrd_header(const std::string& sizes, const std::string& type = "short",
                        const std::string& extra = "") {
    return "NRRD0004\ntype: " + type + "\ndimension: 3\nsizes: " + sizes +
           "\nspacings: 1 1 1\nencoding: raw\nendian: little\n" + extra + "\n";
}

void expect_error(const std::string& path, ErrorCode code, const std::string& must_contain) {
    try {
        read_volume(path);
        ADD_FAILURE() << "no error for " << path;
    } catch (const Error& e) {
        EXPECT_EQ(int(e.code()), int(code)) << e.what();
        EXPECT_NE(std::string(e.what()).find(must_contain), std::string::npos) << e.what();
    }
}

/// The .dcm files of a folder, by name.
std::vector<std::filesystem::path> dcm_files(const std::string& dir) {
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.path().extension() == ".dcm") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    return files;
}

}  // namespace

class NrrdRoundTrip : public testing::TestWithParam<VoxelType> {};

TEST_P(NrrdRoundTrip, WriteThenReadIsExact) {
    const Volume v = ramp_volume(GetParam(), {13, 7, 5});
    const std::string path = scratch_dir("nrrd") + "/v.nrrd";
    write_nrrd(path, v);
    const Volume r = read_volume(path);
    ASSERT_EQ(r.dims(), v.dims());
    // A float volume of whole numbers may come back narrowed; compare physical values.
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(r.geometry().spacing[a], v.geometry().spacing[a], 1e-12);
        EXPECT_NEAR(r.geometry().origin[a], v.geometry().origin[a], 1e-12);
    }
    for (int i = 0; i < 9; ++i) EXPECT_NEAR(r.geometry().direction.m[size_t(i)], v.geometry().direction.m[size_t(i)], 1e-12);
    EXPECT_EQ(r.modality, "CT");
    EXPECT_EQ(r.units, "HU");
    if (GetParam() != VoxelType::Float32) {
        EXPECT_EQ(r.type(), GetParam());
        EXPECT_EQ(r.rescale.slope, v.rescale.slope);
        EXPECT_EQ(r.rescale.intercept, v.rescale.intercept);
        EXPECT_EQ(0, std::memcmp(r.bytes(), v.bytes(), v.byte_count()));
    }
    for (size_t i = 0; i < v.voxel_count(); ++i)
        ASSERT_EQ(r.rescale.to_physical(r.stored(i)), v.rescale.to_physical(v.stored(i))) << i;
}

INSTANTIATE_TEST_SUITE_P(AllTypes, NrrdRoundTrip,
                         testing::Values(VoxelType::UInt8, VoxelType::Int16, VoxelType::UInt16,
                                         VoxelType::Float32),
                         [](const testing::TestParamInfo<VoxelType>& info) {
                             return std::string(voxel_type_name(info.param));
                         });

TEST(NrrdWriter, LeavesNoFileUntilCommitted) {
    const std::string dir = scratch_dir("slab");
    VolumeGeometry g;
    g.dims = {4, 4, 4};
    {
        NrrdSlabWriter w(dir + "/v.nrrd", g, VoxelType::Int16, {}, "CT", "HU");
        std::vector<int16_t> slice(16, 5);
        w.write_slices(slice.data(), slice.size() * 2);
        EXPECT_THROW(w.commit(), Error);  // 1 of 4 slices
    }
    EXPECT_TRUE(std::filesystem::is_empty(dir)) << "a partial file was left behind";
}

TEST(RawReader, ReadsLittleAndBigEndian) {
    const std::string dir = scratch_dir("raw");
    std::string le, be;
    for (int i = 0; i < 24; ++i) {
        const int16_t v = int16_t(i * 1000 - 12000);
        le.push_back(char(v & 0xff));
        le.push_back(char((v >> 8) & 0xff));
        be.push_back(char((v >> 8) & 0xff));
        be.push_back(char(v & 0xff));
    }
    write_file(dir + "/le.raw", le);
    write_file(dir + "/be.raw", be);
    ReadOptions o;
    o.raw = parse_raw_spec("2,3,4:int16:0.5,0.5,2");
    const Volume a = read_volume(dir + "/le.raw", o);
    o.raw = parse_raw_spec("2,3,4:int16:0.5,0.5,2:be");
    const Volume b = read_volume(dir + "/be.raw", o);
    for (size_t i = 0; i < 24; ++i) {
        EXPECT_EQ(a.data<int16_t>()[i], int16_t(int(i) * 1000 - 12000));
        EXPECT_EQ(b.data<int16_t>()[i], a.data<int16_t>()[i]);
    }
    EXPECT_EQ(a.geometry().spacing.z, 2.0);
}

TEST(RawReader, RejectsWrongSizeAndBadSpec) {
    const std::string dir = scratch_dir("raw");
    write_file(dir + "/v.raw", std::string(47, '\0'));
    ReadOptions o;
    o.raw = parse_raw_spec("2,3,4:int16:1,1,1");
    try {
        read_volume(dir + "/v.raw", o);
        ADD_FAILURE();
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ErrorCode::CorruptData);
        EXPECT_NE(std::string(e.what()).find("47 bytes"), std::string::npos) << e.what();
    }
    EXPECT_THROW(parse_raw_spec("2,3:int16:1,1,1"), Error);
    EXPECT_THROW(parse_raw_spec("2,3,4:int64:1,1,1"), Error);
    EXPECT_THROW(parse_raw_spec("2,3,4:int16:1,0,1"), Error);
    EXPECT_THROW(parse_raw_spec("2,x,4:int16:1,1,1"), Error);
    EXPECT_THROW(parse_raw_spec("99999999999,1,1:int16:1,1,1"), Error);
}

TEST(BadInput, MissingFileAndUnknownType) {
    const std::string dir = scratch_dir("bad");
    expect_error(dir + "/nope.nrrd", ErrorCode::Io, "nope.nrrd");
    write_file(dir + "/v.xyz", "hello");
    expect_error(dir + "/v.xyz", ErrorCode::Unsupported, "v.xyz");
}

TEST(BadInput, PipesAreRefusedWithoutWaiting) {
    // A named pipe with no writer made every reader (ITK's, the .fvb sniffing, the image
    // reader) wait for ever; and the readers open a file more than once, which a pipe cannot
    // give.
    const std::string dir = scratch_dir("fifo");
    const std::string fifo = dir + "/scan.nrrd";
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    expect_error(fifo, ErrorCode::Unsupported, "scan.nrrd: not a regular file");
    EXPECT_FALSE(is_fvb_file(fifo));
    for (const auto& read : std::vector<std::function<void()>>{[&] { FvbReader r(fifo); },
                                                               [&] { (void)read_image(fifo); }}) {
        try {
            read();
            ADD_FAILURE() << "a pipe was read";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ErrorCode::Unsupported) << e.what();
            EXPECT_NE(std::string(e.what()).find("not a regular file"), std::string::npos)
                << e.what();
        }
    }
    // --raw reads a file, not a folder.
    ReadOptions raw;
    raw.raw = RawSpec{};
    try {
        read_volume(dir, raw);
        ADD_FAILURE() << "--raw read a folder";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ErrorCode::InvalidArgument) << e.what();
    }
}

TEST(BadInput, NrrdTruncatedWrongHeaderHugeDims) {
    const std::string dir = scratch_dir("bad");
    write_file(dir + "/trunc.nrrd", nrrd_header("16 16 16") + std::string(1000, '\1'));
    expect_error(dir + "/trunc.nrrd", ErrorCode::CorruptData, "trunc.nrrd");
    write_file(dir + "/magic.nrrd", "NRRX0004\ntype: short\n\n" + std::string(64, '\0'));
    expect_error(dir + "/magic.nrrd", ErrorCode::CorruptData, "magic.nrrd");
    write_file(dir + "/huge.nrrd", nrrd_header("4000000000 4000000000 4000000000") + "xx");
    expect_error(dir + "/huge.nrrd", ErrorCode::CorruptData, "huge.nrrd");
    write_file(dir + "/big.nrrd", nrrd_header("100000 100000 100000") + "xx");
    expect_error(dir + "/big.nrrd", ErrorCode::CorruptData, "big.nrrd");
    write_file(dir + "/neg.nrrd", nrrd_header("-5 16 16") + std::string(512, '\0'));
    expect_error(dir + "/neg.nrrd", ErrorCode::CorruptData, "neg.nrrd");
    write_file(dir + "/empty.nrrd", "");
    expect_error(dir + "/empty.nrrd", ErrorCode::CorruptData, "empty.nrrd");
    write_file(dir + "/rgb.nrrd",
               "NRRD0004\ntype: uchar\ndimension: 4\nsizes: 3 4 4 4\nencoding: raw\n\n" +
                   std::string(192, '\0'));
    expect_error(dir + "/rgb.nrrd", ErrorCode::Unsupported, "rgb.nrrd");
}

TEST(VolumeIo, NrrdLengthsInOtherUnitsAreReadAsMillimetres) {
    // ITK's NRRD reader takes every length as millimetres whatever "space units" says: a
    // volume in centimetres read ten times too small, one in microns a thousand times too big.
    const std::string dir = scratch_dir("units");
    const std::string head =
        "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 4 4\nendian: little\nencoding: raw\n";
    const std::string voxels(4 * 4 * 4 * 2, '\0');
    const std::string space =
        "space: left-posterior-superior\n"
        "space directions: (0.5,0,0) (0,0.5,0) (0,0,2)\n"
        "space origin: (1,2,3)\n";
    const struct {
        const char* name;
        std::string fields;
        double mm;  // per unit; 0: refused
        ErrorCode error;
    } cases[] = {
        {"none", space, 1, {}},
        {"mm", space + "space units: \"mm\" \"mm\" \"mm\"\n", 1, {}},
        {"cm", space + "space units: \"cm\" \"cm\" \"cm\"\n", 10, {}},
        {"microns", space + "space units: \"microns\" \"microns\" \"microns\"\n", 1e-3, {}},
        {"per-axis", "spacings: 0.5 0.5 2\nunits: \"cm\" \"cm\" \"cm\"\n", 10, {}},
        {"seconds", space + "space units: \"mm\" \"mm\" \"s\"\n", 0, ErrorCode::CorruptData},
        {"mixed", space + "space units: \"mm\" \"cm\" \"mm\"\n", 0, ErrorCode::Unsupported},
    };
    for (const auto& c : cases) {
        const std::string path = dir + "/" + c.name + ".nrrd";
        write_file(path, head + c.fields + "\n" + voxels);
        if (c.mm == 0) {
            expect_error(path, c.error, std::string(c.name) + ".nrrd");
            continue;
        }
        const VolumeGeometry g = read_volume(path).geometry();
        EXPECT_NEAR(g.spacing.x, 0.5 * c.mm, 1e-12) << c.name;
        EXPECT_NEAR(g.spacing.z, 2 * c.mm, 1e-12) << c.name;
        if (c.fields.find("origin") != std::string::npos) {
            EXPECT_NEAR(g.origin.z, 3 * c.mm, 1e-12) << c.name;
        }
    }
}

TEST(BadInput, NrrdInt32OutOfRangeIsRefusedInRangeIsNarrowed) {
    const std::string dir = scratch_dir("bad");
    std::string data(4 * 8, '\0');
    int32_t vals[8] = {-1207, 3382, 0, 1, 2, 3, 4, 5};
    std::memcpy(data.data(), vals, sizeof vals);
    write_file(dir + "/ok.nrrd", nrrd_header("2 2 2", "int") + data);
    const Volume v = read_volume(dir + "/ok.nrrd");
    EXPECT_EQ(v.type(), VoxelType::Int16);
    EXPECT_EQ(v.physical(0, 0, 0), -1207);
    EXPECT_EQ(v.physical(1, 0, 0), 3382);
    vals[0] = 100000;
    std::memcpy(data.data(), vals, sizeof vals);
    write_file(dir + "/wide.nrrd", nrrd_header("2 2 2", "int") + data);
    expect_error(dir + "/wide.nrrd", ErrorCode::Unsupported, "wide.nrrd");
}

TEST(BadInput, ARescaleThatFloatsCannotCarryIsRefusedOnReading) {
    // Slope 1e308: `info` printed value ranges of -inf..inf and a mean of nan.
    const std::string dir = scratch_dir("bad");
    const std::string voxels(2 * 2 * 2 * 2, '\1');
    write_file(dir + "/ok.nrrd",
               nrrd_header("2 2 2", "short",
                           "fathom_rescale_slope:=2\nfathom_rescale_intercept:=-1024\n") +
                   voxels);
    EXPECT_EQ(read_volume(dir + "/ok.nrrd").rescale.slope, 2);
    write_file(dir + "/far.nrrd",
               nrrd_header("2 2 2", "short",
                           "fathom_rescale_slope:=1e308\nfathom_rescale_intercept:=3\n") +
                   voxels);
    expect_error(dir + "/far.nrrd", ErrorCode::CorruptData, "far.nrrd: field rescale");
}

TEST(BadInput, MetaImageTruncatedAndWrongHeader) {
    const std::string dir = scratch_dir("bad");
    const std::string hdr = "ObjectType = Image\nNDims = 3\nDimSize = 32 32 32\n"
                            "ElementType = MET_SHORT\nElementDataFile = LOCAL\n";
    write_file(dir + "/trunc.mha", hdr + std::string(100, '\0'));
    expect_error(dir + "/trunc.mha", ErrorCode::CorruptData, "trunc.mha");
    write_file(dir + "/junk.mha", "this is not a metaimage header\n");
    expect_error(dir + "/junk.mha", ErrorCode::CorruptData, "junk.mha");
    write_file(dir + "/huge.mha",
               "ObjectType = Image\nNDims = 3\nDimSize = 900000 900000 900000\n"
               "ElementType = MET_SHORT\nElementDataFile = LOCAL\nxx");
    expect_error(dir + "/huge.mha", ErrorCode::CorruptData, "huge.mha");
}

TEST(VolumeIo, CompressedMetaImageReadsLikeTheUncompressedOne) {
    // CompressedData = True followed by CompressedDataSize (as ITK and Slicer write them): the
    // truncation check took CompressedDataSize for CompressedData and refused the file as
    // truncated (its zlib stream is shorter than the voxels).
    const std::string dir = scratch_dir("mha_zlib");
    std::string voxels(2 * 4 * 3 * 5, '\0');
    for (size_t i = 0; i < voxels.size(); i += 2) voxels[i] = char(i * 7);
    uLongf packed_size = compressBound(uLong(voxels.size()));
    std::string packed(packed_size, '\0');
    ASSERT_EQ(compress(reinterpret_cast<Bytef*>(packed.data()), &packed_size,
                       reinterpret_cast<const Bytef*>(voxels.data()), uLong(voxels.size())),
              Z_OK);
    packed.resize(packed_size);
    const std::string header =
        "ObjectType = Image\nNDims = 3\nDimSize = 4 3 5\nElementType = MET_SHORT\n";
    write_file(dir + "/plain.mha", header + "ElementDataFile = LOCAL\n" + voxels);
    write_file(dir + "/zlib.mha", header + "CompressedData = True\nCompressedDataSize = " +
                                      std::to_string(packed.size()) +
                                      "\nElementDataFile = LOCAL\n" + packed);
    const Volume plain = read_volume(dir + "/plain.mha"), zipped = read_volume(dir + "/zlib.mha");
    ASSERT_EQ(zipped.dims(), plain.dims());
    EXPECT_EQ(std::memcmp(zipped.bytes(), plain.bytes(), plain.byte_count()), 0);
}

TEST(BadInput, MetaImageHeaderFieldsAreCheckedBeforeItkReadsThem) {
    // ITK's MetaImage reader hung on NDims = -1, read NDims = 3.5 as 3, and printed its own
    // lines before failing on NDims = 4 or a missing field. Each is refused first, by field.
    const std::string dir = scratch_dir("bad");
    const std::string voxels(2 * 2 * 2 * 2, '\0');
    auto mha = [&](const std::string& name, const std::string& nd, const std::string& dims,
                   const std::string& type, const std::string& extra = "") {
        const std::string path = dir + "/" + name + ".mha";
        write_file(path, "ObjectType = Image\n" + nd + dims + extra + type +
                             "ElementDataFile = LOCAL\n" + voxels);
        return path;
    };
    const std::string nd3 = "NDims = 3\n", dims = "DimSize = 2 2 2\n",
                      type = "ElementType = MET_SHORT\n";
    EXPECT_EQ(read_volume(mha("ok", nd3, dims, type)).dims(), Vec3i(2, 2, 2));
    const struct {
        std::string path, says;
        ErrorCode code = ErrorCode::CorruptData;
    } bad[] = {
        {mha("minus", "NDims = -1\n", dims, type), "field NDims is '-1'"},
        {mha("half", "NDims = 3.5\n", dims, type), "field NDims is '3.5'"},
        {mha("four", "NDims = 4\n", "DimSize = 2 2 2 1\n", type), "field NDims is '4'"},
        {mha("huge", "NDims = 18446744073709551615\n", dims, type), "field NDims"},
        {mha("nond", "", dims, type), "field NDims is missing"},
        {mha("short", nd3, "DimSize = 2 2\n", type), "field DimSize is '2 2'"},
        {mha("zero", nd3, "DimSize = 2 0 2\n", type), "field DimSize"},
        {mha("nodims", nd3, "", type), "field DimSize is missing"},
        {mha("spacing", nd3, dims, type, "ElementSpacing = 1 nan 1\n"), "field ElementSpacing"},
        // MetaIO said only "File cannot be read ... Invalid argument" for these.
        {mha("matrix", nd3, dims, type, "TransformMatrix = nan 0 0 0 1 0 0 0 1\n"),
         "field TransformMatrix"},
        {mha("matrix6", nd3, dims, type, "TransformMatrix = 1 0 0 0 1 0\n"),
         "field TransformMatrix"},
        {mha("offset", nd3, dims, type, "Offset = inf 0 0\n"), "field Offset"},
        {mha("centre", nd3, dims, type, "CenterOfRotation = nan nan nan\n"),
         "field CenterOfRotation"},
        {mha("notype", nd3, dims, ""), "field ElementType is missing"},
        {mha("type", nd3, dims, "ElementType = MET_FOO\n"), "field ElementType is 'MET_FOO'",
         ErrorCode::Unsupported},
    };
    for (const auto& c : bad) expect_error(c.path, c.code, c.path + ": " + c.says);
}

TEST(BadInput, NiftiFloatVoxelsMustBeFinite) {
    // ITK's NIfTI reader handed back a NaN voxel as 0 (water, in a CT) without a word, where
    // every other reader refuses it. 2.6 MB of float32, so that the check crosses the chunks
    // it reads in (1 MiB, or 256 KiB inflated), also with the voxels at an offset that splits
    // values between chunks.
    const std::string dir = scratch_dir("nifti_floats");
    const int nx = 128, ny = 128, nz = 40;
    auto nii = [&](int vox_offset, std::vector<float> voxels, bool big_endian) {
        std::string h(size_t(vox_offset), '\0');
        auto put = [&](size_t at, auto v) {
            std::memcpy(&h[at], &v, sizeof v);
            if (big_endian) std::reverse(h.begin() + long(at), h.begin() + long(at + sizeof v));
        };
        put(0, int32_t(348));
        const int16_t dim[8] = {3, int16_t(nx), int16_t(ny), int16_t(nz), 1, 1, 1, 1};
        for (int i = 0; i < 8; ++i) put(40 + 2 * size_t(i), dim[i]);
        put(70, int16_t(16));  // DT_FLOAT
        put(72, int16_t(32));
        for (int i = 0; i < 8; ++i) put(76 + 4 * size_t(i), 1.0f);  // pixdim
        put(108, float(vox_offset));
        put(112, 1.0f);
        std::memcpy(&h[344], "n+1\0", 4);
        std::string data(reinterpret_cast<const char*>(voxels.data()), voxels.size() * 4);
        if (big_endian)
            for (size_t i = 0; i < data.size(); i += 4) std::reverse(&data[i], &data[i] + 4);
        return h + data;
    };
    std::vector<float> ramp(size_t(nx) * ny * nz);
    for (size_t i = 0; i < ramp.size(); ++i) ramp[i] = float(i % 3000) - 1000.0f;
    const struct {
        const char* name;
        int vox_offset;
        size_t at;  // the voxel made non-finite; SIZE_MAX: none
        float value;
        bool big_endian = false;
    } cases[] = {{"ok", 352, SIZE_MAX, 0},
                 {"nan", 352, 5, NAN},
                 {"inf", 352, 400000, INFINITY},
                 {"split-ok", 354, SIZE_MAX, 0},
                 {"split-nan", 354, 300000, -NAN},
                 {"big-ok", 352, SIZE_MAX, 0, true},
                 {"big-inf", 352, 654000, -INFINITY, true}};
    for (const auto& c : cases) {
        std::vector<float> voxels = ramp;
        if (c.at != SIZE_MAX) voxels[c.at] = c.value;
        const std::string bytes = nii(c.vox_offset, voxels, c.big_endian);
        const std::string plain = dir + "/" + c.name + ".nii", packed = plain + ".gz";
        write_file(plain, bytes);
        gzFile gz = gzopen(packed.c_str(), "wb");
        ASSERT_NE(gz, nullptr);
        gzwrite(gz, bytes.data(), unsigned(bytes.size()));
        gzclose(gz);
        for (const std::string& path : {plain, packed}) {
            if (c.at == SIZE_MAX) {
                EXPECT_EQ(read_volume(path).dims(), Vec3i(nx, ny, nz)) << path;
            } else {
                expect_error(path, ErrorCode::CorruptData,
                             "voxel " + std::to_string(c.at) + " is not a finite number");
            }
        }
    }
}

TEST(BadInput, NiftiTruncatedWrongHeaderHugeDims) {
    const std::string dir = scratch_dir("bad");
    // A minimal NIfTI-1 single-file header: sizeof_hdr, dim[], datatype, bitpix, vox_offset.
    std::string h(352, '\0');
    auto put32 = [&](size_t off, int32_t v) { std::memcpy(&h[off], &v, 4); };
    auto put16 = [&](size_t off, int16_t v) { std::memcpy(&h[off], &v, 2); };
    auto putf = [&](size_t off, float v) { std::memcpy(&h[off], &v, 4); };
    put32(0, 348);
    put16(40, 3);
    put16(42, 16);
    put16(44, 16);
    put16(46, 16);
    put16(70, 4);   // DT_SIGNED_SHORT
    put16(72, 16);  // bitpix
    putf(76, 1);
    putf(80, 1);
    putf(84, 1);
    putf(88, 1);
    putf(108, 352);  // vox_offset
    putf(112, 1);    // scl_slope
    std::memcpy(&h[344], "n+1\0", 4);
    write_file(dir + "/ok.nii", h + std::string(16 * 16 * 16 * 2, '\0'));
    EXPECT_NO_THROW(read_volume(dir + "/ok.nii"));
    write_file(dir + "/trunc.nii", h + std::string(1000, '\0'));
    expect_error(dir + "/trunc.nii", ErrorCode::CorruptData, "trunc.nii");
    std::string bad = h;
    std::memcpy(&bad[344], "xxxx", 4);
    std::memcpy(&bad[0], "\x01\x02\x03\x04", 4);
    write_file(dir + "/magic.nii", bad + std::string(16 * 16 * 16 * 2, '\0'));
    expect_error(dir + "/magic.nii", ErrorCode::CorruptData, "magic.nii");
    std::string huge = h;
    std::memcpy(&huge[42], "\xff\x7f\xff\x7f\xff\x7f", 6);  // 32767^3
    write_file(dir + "/huge.nii", huge + "xx");
    expect_error(dir + "/huge.nii", ErrorCode::CorruptData, "huge.nii");
    // A gzip stream cut in half.
    const std::string full = read_file(dir + "/ok.nii");
    gzFile gz = gzopen((dir + "/ok.nii.gz").c_str(), "wb");
    gzwrite(gz, full.data(), unsigned(full.size()));
    gzclose(gz);
    const std::string z = read_file(dir + "/ok.nii.gz");
    write_file(dir + "/cut.nii.gz", z.substr(0, z.size() / 2));
    expect_error(dir + "/cut.nii.gz", ErrorCode::CorruptData, "cut.nii.gz");
}

TEST(BadInput, DicomFolderWithoutImagesAndCorruptGzip) {
    const std::string dir = scratch_dir("dcm");
    write_file(dir + "/a.dcm", "not dicom at all");
    expect_error(dir, ErrorCode::CorruptData, dir);
    const std::string gzdir = scratch_dir("dcmgz");
    write_file(gzdir + "/a.dcm.gz", "\x1f\x8b\x08\x00garbage");
    expect_error(gzdir, ErrorCode::CorruptData, "a.dcm.gz");
}

TEST(BadInput, DicomTruncatedSlice) {
    FATHOM_REQUIRE_DATA(lidc, "lidc_chest_ct_dicom");
    const std::string dir = scratch_dir("lidc");
    int n = 0;
    for (const auto& e : std::filesystem::directory_iterator(lidc)) {
        if (e.path().extension() != ".dcm" || n >= 3) continue;
        std::string bytes = read_file(e.path().string());
        if (n == 1) bytes.resize(bytes.size() / 2);
        write_file(dir + "/" + e.path().filename().string(), bytes);
        ++n;
    }
    try {
        read_volume(dir);
        ADD_FAILURE() << "a truncated slice was accepted";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ErrorCode::CorruptData) << e.what();
    }
}

TEST(BadInput, DicomSeriesWithAnUnreadableSlice) {
    // A slice whose header is cut off is no slice of the series to GDCM; without a check the
    // other 127 were stacked at their mean spacing (1.008 mm), the slices past the gap
    // misplaced by up to a millimetre.
    FATHOM_REQUIRE_DATA(lidc, "lidc_chest_ct_dicom");
    const std::string dir = scratch_dir("lidc_gap");
    const std::vector<std::filesystem::path> slices = dcm_files(lidc);
    ASSERT_GT(slices.size(), 10u);
    const std::string cut = slices[5].filename().string();
    for (const auto& p : slices) {
        std::string bytes = read_file(p.string());
        if (p.filename() == cut) bytes.resize(1000);
        write_file(dir + "/" + p.filename().string(), bytes);
    }
    expect_error(dir, ErrorCode::CorruptData, "a slice is missing");
    expect_error(dir, ErrorCode::CorruptData, cut);
    // The same folder without that file: the gap is still refused.
    std::filesystem::remove(dir + "/" + cut);
    expect_error(dir, ErrorCode::CorruptData, "a slice is missing");
}

TEST(BadInput, DicomFilesThatGdcmAssertsOnAreRefusedByName) {
    // Debian's GDCM aborts (an assertion, SIGABRT) while scanning a folder that holds a file
    // with a file meta element of no valid VR, a meta value longer than the file, or a
    // SamplesPerPixel of 0, 2 or above 4: found by mutating LIDC slices. Each is refused,
    // naming the slice and the element; so are a colour image and an element longer than the
    // file.
    FATHOM_REQUIRE_DATA(lidc, "lidc_chest_ct_dicom");
    const std::string dir = scratch_dir("lidc_meta");
    const std::vector<std::filesystem::path> slices = dcm_files(lidc);
    ASSERT_GT(slices.size(), 10u);
    for (const auto& p : slices) std::filesystem::copy_file(p, dir + "/" + p.filename().string());
    const std::string name = slices[7].filename().string(), path = dir + "/" + name;
    const std::string original = read_file(path);
    // SamplesPerPixel in LIDC's implicit VR data set: the tag, a 4-byte length of 2, the value.
    const std::string spp("\x28\x00\x02\x00\x02\x00\x00\x00", 8);
    const struct {
        std::string find;  // bytes as LIDC writes them
        size_t at;         // where the change starts, from the start of `find`
        std::string to, says;
        ErrorCode code = ErrorCode::CorruptData;
    } edits[] = {
        {std::string("\x02\x00\x10\x00UI", 6), 4, "(I",
         ": file meta element (0002,0010) has no valid"},
        {std::string("\x02\x00\x01\x00OB", 6), 8, std::string("\x02\x00\xca\x00", 4),
         ": file meta element (0002,0001) claims 13238274 bytes"},
        {spp, 8, std::string("\x21\x00", 2), ": field SamplesPerPixel is 33"},
        // Rows with a length of 2.4 GB: GDCM allocated and zeroed it before finding the file
        // short (ten seconds and 2.4 GB of memory for one slice).
        {std::string("\x28\x00\x10\x00\x02\x00\x00\x00", 8), 4, std::string("\x00\x00\x00\x90", 4),
         ": element (0028,0010) claims 2415919104 bytes, past the file's end"},
        {spp, 8, std::string("\x02\x00", 2), ": field SamplesPerPixel is 2"},
        {spp, 8, std::string("\x03\x00", 2), " has 3 samples per pixel (colour)",
         ErrorCode::Unsupported},
    };
    for (const auto& e : edits) {
        std::string bytes = original;
        const size_t at = bytes.find(e.find);
        ASSERT_NE(at, std::string::npos) << "LIDC's slice changed";
        bytes.replace(at + e.at, e.to.size(), e.to);
        write_file(path, bytes);
        expect_error(dir, e.code, "slice " + name + e.says);
    }
}

TEST(VolumeIo, DicomSeriesMixingCompressedAndUncompressedSlices) {
    // Slices recompressed losslessly (RLE and JPEG-LS, through GDCM) among uncompressed ones
    // read to the same voxels; a compressed slice whose stream is cut short is refused with
    // its name (the series reader's own error named no file, and GDCM printed its source
    // lines before it).
    FATHOM_REQUIRE_DATA(lidc, "lidc_chest_ct_dicom");
    const std::string dir = scratch_dir("lidc_mixed");
    const std::vector<std::filesystem::path> slices = dcm_files(lidc);
    ASSERT_GT(slices.size(), 10u);
    for (size_t i = 0; i < slices.size(); ++i) {
        const std::string out = dir + "/" + slices[i].filename().string();
        if (i % 3 == 0)
            test::recompress_dicom(slices[i].string(), out, i % 2 ? "rle" : "jpegls");
        else
            std::filesystem::copy_file(slices[i], out);
    }
    const Volume original = read_volume(lidc), mixed = read_volume(dir);
    ASSERT_EQ(mixed.dims(), original.dims());
    ASSERT_EQ(mixed.byte_count(), original.byte_count());
    EXPECT_EQ(std::memcmp(mixed.bytes(), original.bytes(), mixed.byte_count()), 0);
    EXPECT_EQ(mixed.rescale.intercept, original.rescale.intercept);
    // Cut one compressed slice's stream short (its header intact).
    const std::string cut = slices[6].filename().string();
    std::string bytes = read_file(dir + "/" + cut);
    bytes.resize(bytes.size() - bytes.size() / 4);
    write_file(dir + "/" + cut, bytes);
    expect_error(dir, ErrorCode::CorruptData, "slice " + cut + ": its pixel data");
}

TEST(BadInput, DicomSliceOfAnotherSizeOrPixelSpacing) {
    // One slice with its Rows halved, or its PixelSpacing changed (implicit VR, as LIDC is).
    FATHOM_REQUIRE_DATA(lidc, "lidc_chest_ct_dicom");
    struct Edit {
        const char* folder;
        std::string from, to, message;
    };
    const Edit edits[] = {
        {"lidc_rows", std::string("\x28\x00\x10\x00\x02\x00\x00\x00\x00\x02", 10),
         std::string("\x28\x00\x10\x00\x02\x00\x00\x00\x00\x01", 10), "512 x 256 pixels"},
        {"lidc_spacing", "0.78125\\0.78125", "0.80000\\0.80000", "another PixelSpacing"},
    };
    for (const Edit& edit : edits) {
        const std::string dir = scratch_dir(edit.folder);
        std::vector<std::filesystem::path> slices;
        for (const auto& e : std::filesystem::directory_iterator(lidc))
            if (e.path().extension() == ".dcm") slices.push_back(e.path());
        std::sort(slices.begin(), slices.end());
        ASSERT_GT(slices.size(), 10u);
        for (size_t i = 0; i < slices.size(); ++i) {
            std::string bytes = read_file(slices[i].string());
            if (i == 7) {
                const size_t at = bytes.find(edit.from);
                ASSERT_NE(at, std::string::npos) << edit.folder << ": not in " << slices[i];
                bytes.replace(at, edit.from.size(), edit.to);
            }
            write_file(dir + "/" + slices[i].filename().string(), bytes);
        }
        expect_error(dir, ErrorCode::CorruptData, edit.message);
        expect_error(dir, ErrorCode::CorruptData, slices[7].filename().string());
    }
}

TEST(VolumeIo, DicomSliceWithItsOwnRescaleKeepsItsValues) {
    // Series whose slices share one rescale are read in GDCM's integer output type; one slice
    // with another slope (here 0.5, so its values are not integers) must send the series down
    // the float path, where every slice is rescaled by its own tags.
    FATHOM_REQUIRE_DATA(lidc, "lidc_chest_ct_dicom");
    const std::string dir = scratch_dir("lidc_rescale");
    int edited = 0;
    for (const auto& e : std::filesystem::directory_iterator(lidc)) {
        if (e.path().extension() != ".dcm") continue;
        std::string bytes = read_file(e.path().string());
        if (!edited) {
            // RescaleSlope (0028,1053), implicit VR: tag, 4-byte length 2, value "1 ".
            const std::string slope(
                "\x28\x00\x53\x10\x02\x00\x00\x00"
                "1 ",
                10);
            const size_t at = bytes.find(slope);
            ASSERT_NE(at, std::string::npos) << "no RescaleSlope of 1 in " << e.path();
            bytes.replace(at + 8, 2, ".5");
            edited = 1;
        }
        write_file(dir + "/" + e.path().filename().string(), bytes);
    }
    const Volume a = read_volume(lidc), b = read_volume(dir);
    ASSERT_EQ(a.dims(), b.dims());
    const size_t slice = size_t(a.dims().x) * size_t(a.dims().y);
    const double intercept = -1000;  // LIDC's RescaleIntercept
    int changed = 0;
    for (int z = 0; z < a.dims().z; ++z) {
        bool same = true;
        for (size_t i = 0; i < slice && same; ++i)
            same = a.rescale.to_physical(a.stored(size_t(z) * slice + i)) ==
                   b.rescale.to_physical(b.stored(size_t(z) * slice + i));
        if (same) continue;
        ++changed;
        for (size_t i = 0; i < slice; ++i) {
            const size_t v = size_t(z) * slice + i;
            const double raw = a.rescale.to_physical(a.stored(v)) - intercept;
            ASSERT_NEAR(b.rescale.to_physical(b.stored(v)), 0.5 * raw + intercept, 1e-3)
                << "slice " << z << " voxel " << i;
        }
    }
    EXPECT_EQ(changed, 1);
}

}  // namespace fathom
