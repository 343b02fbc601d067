// The header checks that come before ITK sees a NIfTI-1 or MetaImage file (volume_io_local.h):
// ITK accepts, misreads or hangs on headers that these refuse by field. Plain C++ and zlib;
// the ITK module (volume_itk.cpp) calls them.
#include "volume_io_local.h"

#include <fathom/core/error.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <string>

namespace fs = std::filesystem;

namespace fathom::io {

NiftiHeader check_nifti(const std::string& path, bool spacing_given) {
    gzFile f = gzopen(path.c_str(), "rb");
    FATHOM_THROW_IF(!f, Io, "%s: cannot open", path.c_str());
    unsigned char h[348];
    const int got = gzread(f, h, sizeof h);
    gzclose(f);
    FATHOM_THROW_IF(got != int(sizeof h), CorruptData,
                    "%s: shorter than a NIfTI-1 header (348 bytes)", path.c_str());
    int32_t sizeof_hdr;
    std::memcpy(&sizeof_hdr, h, 4);
    FATHOM_THROW_IF(sizeof_hdr != 348 && __builtin_bswap32(uint32_t(sizeof_hdr)) != 348,
                    CorruptData, "%s: field sizeof_hdr is %d, not 348: not a NIfTI-1 file",
                    path.c_str(), sizeof_hdr);
    const bool swap = sizeof_hdr != 348;
    FATHOM_THROW_IF(std::memcmp(h + 344, "n+1", 4) != 0, CorruptData,
                    "%s: field magic is not \"n+1\": not a single-file NIfTI-1 image",
                    path.c_str());
    uint32_t raw;
    std::memcpy(&raw, h + 108, 4);
    if (swap) raw = __builtin_bswap32(raw);
    float vox_offset;
    std::memcpy(&vox_offset, &raw, 4);
    FATHOM_THROW_IF(!(vox_offset >= 348 && vox_offset < 1e9f), CorruptData,
                    "%s: field vox_offset is %g", path.c_str(), double(vox_offset));
    auto rd16 = [&](int off) {
        uint16_t v;
        std::memcpy(&v, h + off, 2);
        return swap ? int16_t((v >> 8) | (v << 8)) : int16_t(v);
    };
    const int ndim = rd16(40), bitpix = rd16(72);
    FATHOM_THROW_IF(ndim < 1 || ndim > 7, CorruptData, "%s: field dim[0] is %d; it must be 1..7",
                    path.c_str(), ndim);
    FATHOM_THROW_IF(bitpix <= 0 || bitpix % 8 != 0, CorruptData, "%s: field bitpix is %d",
                    path.c_str(), bitpix);
    // niftilib prints its own line for a datatype it does not know, and ITK reads the others
    // as vectors or complex numbers.
    const int datatype = rd16(70);
    struct Scalar {
        int datatype, bitpix;
    };
    static constexpr Scalar kScalars[] = {{2, 8},   {4, 16},   {8, 32},   {16, 32},   {64, 64},
                                          {256, 8}, {512, 16}, {768, 32}, {1024, 64}, {1280, 64}};
    int scalar_bits = 0;
    for (const Scalar& t : kScalars)
        if (t.datatype == datatype) scalar_bits = t.bitpix;
    const bool other_known = datatype == 32 || datatype == 128 || datatype == 1536 ||
                             datatype == 1792 || datatype == 2048 || datatype == 2304;
    FATHOM_THROW_IF(other_known, Unsupported,
                    "%s: field datatype is %d (complex, RGB or 128-bit voxels); fathom renders "
                    "scalar volumes only",
                    path.c_str(), datatype);
    FATHOM_THROW_IF(
        scalar_bits == 0, CorruptData,
        "%s: field datatype is %d, which NIfTI-1 does not define: the header is corrupt",
        path.c_str(), datatype);
    FATHOM_THROW_IF(bitpix != scalar_bits, CorruptData,
                    "%s: field bitpix is %d where datatype %d has %d bits: the header is corrupt",
                    path.c_str(), bitpix, datatype, scalar_bits);
    double image_bytes = bitpix / 8.0;
    for (int d = 1; d <= ndim; ++d) {
        const int n = rd16(40 + 2 * d);
        FATHOM_THROW_IF(n < 1, CorruptData, "%s: field dim[%d] is %d", path.c_str(), d, n);
        image_bytes *= n;
    }
    FATHOM_THROW_IF(image_bytes > double(physical_memory_bytes()), CorruptData,
                    "%s: the header declares %.0f bytes of voxels, more than this machine's memory",
                    path.c_str(), image_bytes);
    const size_t need = size_t(vox_offset) + size_t(image_bytes);
    size_t have = 0;
    // Floating-point voxels are checked here, as every other reader checks them: ITK's NIfTI
    // reader hands back a NaN as 0 (water, in a CT), without a word.
    const int float_bytes = datatype == 16 ? 4 : datatype == 64 ? 8 : 0;
    unsigned char carry[8];
    int carried = 0;
    auto check_one = [&](const unsigned char* bytes, size_t end_offset) {
        unsigned char b[8];
        std::memcpy(b, bytes, size_t(float_bytes));
        if (swap) std::reverse(b, b + float_bytes);
        double v;
        if (float_bytes == 4) {
            float f;
            std::memcpy(&f, b, 4);
            v = f;
        } else {
            std::memcpy(&v, b, 8);
        }
        FATHOM_THROW_IF(!std::isfinite(v), CorruptData, "%s: voxel %zu is not a finite number",
                        path.c_str(), (end_offset - size_t(vox_offset)) / size_t(float_bytes) - 1);
    };
    auto check_floats = [&](size_t offset, const char* data, size_t n) {
        // The bytes of this chunk (at file offset `offset`) that lie among the voxels; a value
        // split between chunks waits in `carry`.
        size_t at = std::max(offset, size_t(vox_offset));
        const size_t end = std::min(offset + n, need);
        const auto* p = reinterpret_cast<const unsigned char*>(data);
        while (at < end && carried > 0) {
            carry[carried++] = p[at++ - offset];
            if (carried == float_bytes) {
                carried = 0;
                check_one(carry, at);
            }
        }
        // In runs of 1024 values, by their exponent bits (all set: NaN or infinity), without a
        // branch per value; a run that holds one is walked value by value for the message.
        const uint64_t mask = float_bytes == 4 ? (swap ? 0x0000807full : 0x7f800000ull)
                                               : (swap ? 0xf07full : 0x7ff0000000000000ull);
        while (at + size_t(float_bytes) <= end) {
            const size_t count = std::min<size_t>(1024, (end - at) / size_t(float_bytes));
            const unsigned char* q = p + (at - offset);
            bool bad = false;
            if (float_bytes == 4) {
                for (size_t i = 0; i < count; ++i) {
                    uint32_t w;
                    std::memcpy(&w, q + 4 * i, 4);
                    bad |= (w & uint32_t(mask)) == uint32_t(mask);
                }
            } else {
                for (size_t i = 0; i < count; ++i) {
                    uint64_t w;
                    std::memcpy(&w, q + 8 * i, 8);
                    bad |= (w & mask) == mask;
                }
            }
            if (bad)
                for (size_t i = 0; i < count; ++i)
                    check_one(q + i * size_t(float_bytes), at + (i + 1) * size_t(float_bytes));
            at += count * size_t(float_bytes);
        }
        while (at < end) carry[carried++] = p[at++ - offset];
    };
    if (ends_with(lower(path), ".gz")) {
        // Inflate only as far as the voxels reach: ITK reads no further.
        inflate(path, std::numeric_limits<size_t>::max(), [&](const char* data, size_t n) {
            if (float_bytes) check_floats(have, data, n);
            have += n;
            return have < need;
        });
    } else {
        std::error_code ec;
        have = size_t(fs::file_size(path, ec));
        if (float_bytes && !ec && have >= need) {
            std::ifstream in(path, std::ios::binary);
            std::vector<char> buf(1 << 20);
            for (size_t offset = 0; offset < need;) {
                in.read(buf.data(), std::streamsize(buf.size()));
                const size_t n = size_t(in.gcount());
                if (n == 0) break;
                check_floats(offset, buf.data(), n);
                offset += n;
            }
        }
    }
    FATHOM_THROW_IF(have < need, CorruptData,
                    "%s: the file holds %zu bytes but its header needs %zu; it is truncated",
                    path.c_str(), have, need);
    auto rdf = [&](int off) {
        uint32_t v;
        std::memcpy(&v, h + off, 4);
        if (swap) v = __builtin_bswap32(v);
        float f32;
        std::memcpy(&f32, &v, 4);
        return double(f32);
    };
    // ITK takes the voxel-to-patient matrix apart by SVD (vnl_svd), which aborts on a value
    // that is not finite and does not return for one near the float range: the fields it is
    // built from must be finite and within a kilometre. pixdim gives the spacing in every
    // case; the quaternion and offsets count with a qform_code, the rows with an sform_code.
    constexpr double kGeometryLimit = 1e6;
    auto check_geometry = [&](int off, const char* field, int index) {
        const double v = rdf(off);
        FATHOM_THROW_IF(!std::isfinite(v) || std::abs(v) > kGeometryLimit, CorruptData,
                        "%s: field %s[%d] is %g; it must be finite and within ±%g: the header is "
                        "corrupt",
                        path.c_str(), field, index, v, kGeometryLimit);
    };
    for (int d = 1; d <= ndim; ++d) check_geometry(76 + 4 * d, "pixdim", d);
    // A spacing of 0 says it is unknown: niftilib would take 1 mm without a word, and a body
    // would render stretched or squashed.
    for (int d = 1; d <= std::min(ndim, 3) && !spacing_given; ++d)
        FATHOM_THROW_IF(
            !(rdf(76 + 4 * d) > 0), CorruptData,
            "%s: field pixdim[%d] is %g: the voxel spacing is missing or invalid; give it with "
            "--spacing SX,SY,SZ (mm)",
            path.c_str(), d, rdf(76 + 4 * d));
    if (rd16(252) > 0) {  // qform_code
        for (int i = 0; i < 3; ++i) check_geometry(256 + 4 * i, "quatern_bcd", i);
        for (int i = 0; i < 3; ++i) check_geometry(268 + 4 * i, "qoffset_xyz", i);
    }
    if (rd16(254) > 0) {  // sform_code
        static constexpr const char* kRows[3] = {"srow_x", "srow_y", "srow_z"};
        for (int r = 0; r < 3; ++r)
            for (int i = 0; i < 4; ++i) check_geometry(280 + 16 * r + 4 * i, kRows[r], i);
    }
    return {rd16(70), rdf(112), rdf(116)};
}

MetaImageHeader check_metaimage_header(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::string head(64 << 10, '\0');
    in.read(head.data(), std::streamsize(head.size()));
    head.resize(size_t(in.gcount()));
    MetaImageHeader header;
    std::map<std::string, std::string>& field = header.field;
    bool ended = false;
    for (size_t at = 0; at < head.size() && !ended;) {
        const size_t eol = std::min(head.find('\n', at), head.size());
        const std::string line = head.substr(at, eol - at);
        at = eol + 1;
        const size_t eq = line.find('=');
        if (eq == std::string::npos) continue;
        auto trim = [](std::string t) {
            t.erase(0, t.find_first_not_of(" \t"));
            while (!t.empty() && (t.back() == ' ' || t.back() == '\t' || t.back() == '\r'))
                t.pop_back();
            return t;
        };
        const std::string key = lower(trim(line.substr(0, eq)));
        field[key] = trim(line.substr(eq + 1));
        ended = key == "elementdatafile";
        header.data_at = std::min(at, head.size());
    }
    FATHOM_THROW_IF(!ended, CorruptData,
                    "%s: no ElementDataFile field in the first 64 KiB: not a MetaImage header",
                    path.c_str());
    auto need = [&](const char* key, const char* name) -> const std::string& {
        const auto it = field.find(key);
        FATHOM_THROW_IF(it == field.end(), CorruptData, "%s: field %s is missing", path.c_str(),
                        name);
        return it->second;
    };
    auto numbers = [](const std::string& text) {
        std::vector<double> v;
        std::istringstream ss(text);
        std::string tok;
        while (ss >> tok) {
            double x = 0;
            const auto r = std::from_chars(tok.data(), tok.data() + tok.size(), x);
            v.push_back(r.ec == std::errc() && r.ptr == tok.data() + tok.size() ? x : NAN);
        }
        return v;
    };
    const std::string& nd_text = need("ndims", "NDims");
    const std::vector<double> nd = numbers(nd_text);
    FATHOM_THROW_IF(nd.size() != 1 || !(nd[0] >= 1 && nd[0] <= 3) || nd[0] != std::floor(nd[0]),
                    CorruptData,
                    "%s: field NDims is '%s'; fathom reads images of 1 to 3 dimensions",
                    path.c_str(), nd_text.c_str());
    const size_t n = size_t(nd[0]);
    // The geometry too: MetaIO fails on a number it cannot parse with only "File cannot be
    // read ... Invalid argument", naming no field.
    struct Numeric {
        const char* key;
        const char* name;
        size_t count;
    };
    const Numeric numeric[] = {{"dimsize", "DimSize", n},
                               {"elementspacing", "ElementSpacing", n},
                               {"elementsize", "ElementSize", n},
                               {"offset", "Offset", n},
                               {"position", "Position", n},
                               {"origin", "Origin", n},
                               {"centerofrotation", "CenterOfRotation", n},
                               {"transformmatrix", "TransformMatrix", n * n},
                               {"rotation", "Rotation", n * n},
                               {"orientation", "Orientation", n * n}};
    for (const auto& [key, name, count] : numeric) {
        if (std::string(key) != "dimsize" && !field.count(key)) continue;
        const std::string& text = need(key, name);
        const std::vector<double> v = numbers(text);
        bool ok = v.size() == count;
        for (double x : v)
            ok = ok && std::isfinite(x) &&
                 (std::string(key) != "dimsize" ||
                  (x >= 1 && x <= 2147483647.0 && x == std::floor(x)));
        FATHOM_THROW_IF(!ok, CorruptData, "%s: field %s is '%s'; it needs %zu %s (NDims%s)",
                        path.c_str(), name, text.c_str(), count,
                        std::string(key) == "dimsize" ? "positive whole numbers" : "finite numbers",
                        count == n ? "" : " squared");
    }
    const std::string& type = need("elementtype", "ElementType");
    static const char* const kTypes[] = {
        "MET_CHAR", "MET_UCHAR", "MET_SHORT", "MET_USHORT", "MET_INT",       "MET_UINT",
        "MET_LONG", "MET_ULONG", "MET_FLOAT", "MET_DOUBLE", "MET_LONG_LONG", "MET_ULONG_LONG"};
    bool known = false;
    for (const char* t : kTypes) known = known || type == t;
    FATHOM_THROW_IF(!known, Unsupported,
                    "%s: field ElementType is '%s'; fathom reads MET_CHAR, MET_UCHAR, MET_SHORT, "
                    "MET_USHORT, MET_INT, MET_UINT, MET_LONG, MET_ULONG, MET_LONG_LONG, "
                    "MET_ULONG_LONG, MET_FLOAT and MET_DOUBLE",
                    path.c_str(), type.c_str());
    return header;
}

void check_metaimage(const std::string& path, const MetaImageHeader& header, size_t image_bytes) {
    const auto compressed = header.field.find("compresseddata");
    if (compressed != header.field.end() && lower(compressed->second) == "true") return;
    if (lower(header.field.at("elementdatafile")) != "local") return;
    std::error_code ec;
    const size_t total = size_t(fs::file_size(path, ec));
    const size_t data = ec || total < header.data_at ? 0 : total - header.data_at;
    FATHOM_THROW_IF(data < image_bytes, CorruptData,
                    "%s: %zu bytes of voxel data follow the header, %zu are needed; the file is "
                    "truncated",
                    path.c_str(), data, image_bytes);
}

}  // namespace fathom::io
