// The ITK module's readers: NRRD, MetaImage and NIfTI through ITK (DICOM series are
// dicom_io.cpp's), and the module's entry points (volume_itk_module.h says why it is a
// module). With dicom_io.cpp the only translation units that see ITK or GDCM headers: they
// are slow to compile and define macros we do not want elsewhere (DESIGN.md, Debian facts).
#include "volume_itk_local.h"
#include "volume_itk_module.h"

#include <fathom/core/error.h>
#include <fathom/core/huge_pages.h>

#include <itkImage.h>
#include <itkImageIOBase.h>
#include <itkMetaDataObject.h>
#include <itkMetaImageIO.h>
#include <itkNiftiImageIO.h>
#include <itkNrrdImageIO.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <new>
#include <optional>
#include <sstream>

namespace fs = std::filesystem;

namespace fathom {

namespace io {

using IOComponent = itk::IOComponentEnum;

/// ITK messages carry a class prefix and NrrdIO a trace of nested calls; keep one line that
/// says what is wrong.
std::string itk_reason(const itk::ExceptionObject& e) {
    std::vector<std::string> lines;
    std::istringstream in(e.GetDescription());
    std::string l, last_nrrd;
    while (std::getline(in, l)) {
        while (!l.empty() && (l.back() == ' ' || l.back() == '\r')) l.pop_back();
        if (l.empty()) continue;
        if (l.rfind("[nrrd]", 0) == 0) {
            const size_t c = l.find(": ", 7);
            last_nrrd =
                c == std::string::npos ? l.substr(std::min<size_t>(7, l.size())) : l.substr(c + 2);
            continue;
        }
        // "itk::ERROR: NrrdImageIO(0x...): Method: text" -> "text" (also "ITK ERROR: ...")
        for (int i = 0; i < 2; ++i) {
            const size_t c = l.find("): ");
            if ((l.rfind("itk::ERROR", 0) == 0 || l.rfind("ITK ERROR", 0) == 0) &&
                c != std::string::npos)
                l = l.substr(c + 3);
        }
        lines.push_back(l);
    }
    if (!last_nrrd.empty()) return last_nrrd;
    std::string out;
    for (const auto& x : lines) out += (out.empty() ? "" : "; ") + x;
    return out.empty() ? std::string("unknown ITK error") : out;
}

/// The narrowest integer voxel type that holds every integer in [lo, hi]; Float32 when none.
VoxelType narrowest_integer_type(double lo, double hi) {
    if (lo >= 0 && hi <= 255) return VoxelType::UInt8;
    if (lo >= -32768 && hi <= 32767) return VoxelType::Int16;
    if (lo >= 0 && hi <= 65535) return VoxelType::UInt16;
    return VoxelType::Float32;
}

/// A volume of `type` with `rescale` whose voxel i holds value(i), converted to the type.
template <class Value>
Volume filled_volume(const std::string& source, const VolumeGeometry& g, VoxelType type,
                     Rescale rescale, const Value& value) {
    const size_t n = g.voxel_count();
    Volume vol(g, type, source);
    vol.rescale = rescale;
    visit_voxels(vol, [&](auto* dst) {
        using D = std::remove_pointer_t<decltype(dst)>;
        for (size_t i = 0; i < n; ++i) dst[i] = D(value(i));
    });
    return vol;
}

/// Stores `values` (physical = slope*stored + intercept, stored possibly fractional) in the
/// narrowest of the four voxel types that holds them exactly, else float32.
template <class T>
Volume store_narrowed(const std::string& source, const VolumeGeometry& g, const T* src,
                      Rescale rescale, bool refuse_inexact) {
    const size_t n = g.voxel_count();
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    bool integral = true;
    for (size_t i = 0; i < n; ++i) {
        const double v = double(src[i]);
        FATHOM_THROW_IF(!std::isfinite(v), CorruptData, "%s: voxel %zu is not a finite number",
                        source.c_str(), i);
        lo = std::min(lo, v);
        hi = std::max(hi, v);
        if (!std::is_integral_v<T> && integral && v != std::nearbyint(v)) integral = false;
    }
    if (n == 0) lo = hi = 0;
    const VoxelType type = integral ? narrowest_integer_type(lo, hi) : VoxelType::Float32;
    FATHOM_THROW_IF(integral && type == VoxelType::Float32 && refuse_inexact, Unsupported,
                    "%s: integer voxels span %.0f..%.0f, which fits none of uint8, "
                    "int16 or uint16; rescale the data to 16 bits first",
                    source.c_str(), lo, hi);
    return filled_volume(source, g, type, rescale, [&](size_t i) { return src[i]; });
}

/// Rebuilds stored integers from rescaled values (floats, or the integers a DICOM reader
/// rescaled into) when slope/intercept undo exactly, into the narrowest integer type that holds
/// them; otherwise keeps the values.
template <class P>
Volume from_physical(const std::string& source, const VolumeGeometry& g, const P* physical,
                     Rescale rescale) {
    const size_t n = g.voxel_count();
    const bool undoable = rescale.slope != 0 && std::isfinite(rescale.slope) &&
                          std::isfinite(rescale.intercept) &&
                          !(rescale.slope == 1 && rescale.intercept == 0);
    if constexpr (std::is_integral_v<P> && sizeof(P) <= 2) {
        // Integers from a DICOM reader: at most 65 536 distinct values, so each present value
        // is undone once, by the same formula as below, and the voxels are looked up.
        if (undoable) {
            constexpr int64_t first = std::numeric_limits<P>::min();
            constexpr size_t count = size_t(1) << (8 * sizeof(P));
            std::vector<uint8_t> present(count, 0);
            for (size_t i = 0; i < n; ++i) present[size_t(int64_t(physical[i]) - first)] = 1;
            std::vector<double> stored(count, 0.0);
            bool exact = true;
            double lo = n ? std::numeric_limits<double>::infinity() : 0.0, hi = n ? -lo : 0.0;
            for (size_t k = 0; k < count && exact; ++k) {
                if (!present[k]) continue;
                const double p = double(int64_t(k) + first);
                const double st = std::nearbyint(rescale.to_stored(p)),
                             back = rescale.to_physical(st);
                exact = std::abs(back - p) <= 1e-4 * std::max(1.0, std::abs(back));
                stored[k] = st;
                lo = std::min(lo, st);
                hi = std::max(hi, st);
            }
            const VoxelType type = exact ? narrowest_integer_type(lo, hi) : VoxelType::Float32;
            if (type != VoxelType::Float32)
                return filled_volume(source, g, type, rescale, [&](size_t i) {
                    return stored[size_t(int64_t(physical[i]) - first)];
                });
        }
        return store_narrowed(source, g, physical, Rescale{}, false);
    }
    if (undoable) {
        const auto stored = [&](size_t i) {
            return std::nearbyint(rescale.to_stored(physical[i]));
        };
        // One pass checks and ranges the stored values; filled_volume computes them again as
        // it writes, so no volume-sized buffer sits between.
        bool exact = true;
        double lo = n ? std::numeric_limits<double>::infinity() : 0.0, hi = n ? -lo : 0.0;
        for (size_t i = 0; i < n && exact; ++i) {
            const double s = stored(i), back = rescale.to_physical(s);
            exact = std::abs(back - double(physical[i])) <= 1e-4 * std::max(1.0, std::abs(back));
            lo = std::min(lo, s);
            hi = std::max(hi, s);
        }
        const VoxelType type = exact ? narrowest_integer_type(lo, hi) : VoxelType::Float32;
        if (type != VoxelType::Float32) return filled_volume(source, g, type, rescale, stored);
    }
    return store_narrowed(source, g, physical, Rescale{}, false);
}

template Volume from_physical<uint8_t>(const std::string&, const VolumeGeometry&, const uint8_t*,
                                       Rescale);
template Volume from_physical<int8_t>(const std::string&, const VolumeGeometry&, const int8_t*,
                                      Rescale);
template Volume from_physical<uint16_t>(const std::string&, const VolumeGeometry&, const uint16_t*,
                                        Rescale);
template Volume from_physical<int16_t>(const std::string&, const VolumeGeometry&, const int16_t*,
                                       Rescale);
template Volume from_physical<float>(const std::string&, const VolumeGeometry&, const float*,
                                     Rescale);

}  // namespace io

using namespace io;

namespace {

VolumeGeometry geometry_from_io(const std::string& source, itk::ImageIOBase& io) {
    const unsigned nd = io.GetNumberOfDimensions();
    FATHOM_THROW_IF(nd < 2 || nd > 4, Unsupported, "%s: %u-dimensional images are not volumes",
                    source.c_str(), nd);
    if (nd == 4)
        FATHOM_THROW_IF(io.GetDimensions(3) != 1, Unsupported,
                        "%s: a 4-D series with %zu time points; extract one 3-D volume first",
                        source.c_str(), size_t(io.GetDimensions(3)));
    VolumeGeometry g;
    Vec3d cols[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    for (unsigned a = 0; a < std::min(nd, 3u); ++a) {
        const auto d = io.GetDimensions(a);
        FATHOM_THROW_IF(d == 0 || d > (1u << 20), CorruptData,
                        "%s: dimension %u is %zu; fix the header's size field", source.c_str(), a,
                        size_t(d));
        g.dims[int(a)] = int(d);
        g.spacing[int(a)] = io.GetSpacing(a);
        g.origin[int(a)] = io.GetOrigin(a);
        const std::vector<double> dir = io.GetDirection(a);
        for (unsigned r = 0; r < std::min<size_t>(3, dir.size()); ++r) cols[a][int(r)] = dir[r];
    }
    if (nd == 2) g.dims.z = 1;
    g.direction = Mat3::from_columns(cols[0], cols[1], cols[2]);
    return g;
}

std::string meta_string(const itk::MetaDataDictionary& dict, const std::string& key) {
    std::string v;
    itk::ExposeMetaData<std::string>(dict, key, v);
    return v;
}

/// A buffer of integers of another type than the four stored ones, narrowed.
template <class Src>
Volume copy_buffer(const std::string& source, const VolumeGeometry& g, const HugeVector<char>& buf,
                   Rescale rescale) {
    return store_narrowed(source, g, reinterpret_cast<const Src*>(buf.data()), rescale, true);
}

/// What fathom needs from a NIfTI-1 header besides what ITK reads.
struct NiftiHeader {
    int datatype = 0;
    double slope = 0, intercept = 0;
};

/// NIfTI-1 sanity before ITK sees the file (ITK accepts short files and bad magic), and the
/// header fields needed to keep stored integers beside scl_slope/scl_inter.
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

/// A MetaImage header: its `key = value` lines up to ElementDataFile (within the file's first
/// 64 KiB), keys in lower case, and where the data after them starts.
struct MetaImageHeader {
    std::map<std::string, std::string> field;
    size_t data_at = 0;
};

/// What ITK's MetaImage reader would hang on (NDims = -1), misread (NDims = 3.5 as 3) or answer
/// with its own lines on stdout before failing: refused first, by field. Returns the header.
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

/// MetaImage with ElementDataFile = LOCAL, uncompressed: the data after the header must be
/// complete.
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

/// While it lives, std::cout and std::cerr print nothing: ITK's MetaImage library writes its
/// own lines there ("MetaImage: Read: Cannot open data file") before it fails, and what they
/// say is in the one message fathom gives.
class QuietStreams {
  public:
    QuietStreams() : m_out(std::cout.rdbuf(&m_null)), m_err(std::cerr.rdbuf(&m_null)) {}
    ~QuietStreams() {
        std::cout.rdbuf(m_out);
        std::cerr.rdbuf(m_err);
    }
    QuietStreams(const QuietStreams&) = delete;
    QuietStreams& operator=(const QuietStreams&) = delete;

  private:
    struct Null : std::streambuf {
        int overflow(int c) override { return traits_type::not_eof(c); }
    } m_null;
    std::streambuf *m_out, *m_err;
};

/// Reads `path` with `io`; `spacing`, when given, replaces the file's (in its own units).
Volume read_with_io(const std::string& path, itk::ImageIOBase::Pointer io, bool attached_data,
                    const std::optional<Vec3d>& spacing = {}) {
    const QuietStreams quiet;
    std::optional<NiftiHeader> nifti;
    if (dynamic_cast<itk::NiftiImageIO*>(io.GetPointer()))
        nifti = check_nifti(path, spacing.has_value());
    std::optional<MetaImageHeader> meta;
    if (dynamic_cast<itk::MetaImageIO*>(io.GetPointer())) meta = check_metaimage_header(path);
    io->SetFileName(path);
    try {
        io->ReadImageInformation();
    } catch (const itk::ExceptionObject& e) {
        FATHOM_THROW(CorruptData, "%s: unreadable header: %s", path.c_str(), itk_reason(e).c_str());
    }
    FATHOM_THROW_IF(io->GetNumberOfComponents() != 1, Unsupported,
                    "%s: %u components per voxel; fathom renders scalar volumes only", path.c_str(),
                    io->GetNumberOfComponents());
    VolumeGeometry g = geometry_from_io(path, *io);
    if (spacing) g.spacing = *spacing;
    const size_t comp = io->GetComponentSize();
    std::error_code ec;
    const size_t file_bytes = attached_data ? size_t(fs::file_size(path, ec)) : 0;
    check_allocation(path, g, comp, ec ? 0 : file_bytes);
    if (meta) check_metaimage(path, *meta, size_t(io->GetImageSizeInBytes()));

    const unsigned nd = io->GetNumberOfDimensions();
    itk::ImageIORegion region(nd);
    for (unsigned a = 0; a < nd; ++a) {
        region.SetIndex(a, 0);
        region.SetSize(a, io->GetDimensions(a));
    }
    io->SetIORegion(region);
    // The four stored types are read straight into the volume (on huge pages, which fault in
    // 10x faster than 4 KiB pages); other types into a buffer (likewise), then converted.
    const IOComponent ct = io->GetComponentType();
    const bool native =
        ct == IOComponent::UCHAR || ct == IOComponent::SHORT || ct == IOComponent::USHORT;
    FATHOM_THROW_IF(size_t(io->GetImageSizeInBytes()) != g.voxel_count() * comp, CorruptData,
                    "%s: the reader would return %zu bytes, expected %zu", path.c_str(),
                    size_t(io->GetImageSizeInBytes()), g.voxel_count() * comp);
    Volume vol;
    HugeVector<char> buf;
    try {
        if (native) {
            vol = Volume(g,
                         ct == IOComponent::UCHAR   ? VoxelType::UInt8
                         : ct == IOComponent::SHORT ? VoxelType::Int16
                                                    : VoxelType::UInt16,
                         path);
            io->Read(vol.bytes());
        } else {
            buf.resize(g.voxel_count() * comp);
            io->Read(buf.data());
        }
    } catch (const itk::ExceptionObject& e) {
        FATHOM_THROW(CorruptData, "%s: cannot read the voxel data: %s", path.c_str(),
                     itk_reason(e).c_str());
    } catch (const std::bad_alloc&) {
        FATHOM_THROW(OutOfBudget, "%s: not enough memory for the voxel data", path.c_str());
    }

    const auto& dict = io->GetMetaDataDictionary();
    Rescale rescale;
    std::string modality = "OT", units;
    // fathom's own NRRD keys (written by write_nrrd) carry the rescale and units.
    if (const std::string s = meta_string(dict, "fathom_rescale_slope"); !s.empty()) {
        rescale.slope = std::atof(s.c_str());
        rescale.intercept = std::atof(meta_string(dict, "fathom_rescale_intercept").c_str());
        FATHOM_THROW_IF(!(rescale.slope != 0) || !std::isfinite(rescale.slope) ||
                            !std::isfinite(rescale.intercept),
                        CorruptData, "%s: field fathom_rescale_slope/intercept is invalid",
                        path.c_str());
    }
    if (const std::string m = meta_string(dict, "fathom_modality"); !m.empty()) modality = m;
    units = meta_string(dict, "fathom_units");

    switch (ct) {
        case IOComponent::UCHAR:
        case IOComponent::USHORT:
        case IOComponent::SHORT:
            vol.rescale = rescale;
            break;
        case IOComponent::CHAR:
            vol = copy_buffer<int8_t>(path, g, buf, rescale);
            break;
        case IOComponent::UINT:
            vol = copy_buffer<uint32_t>(path, g, buf, rescale);
            break;
        case IOComponent::INT:
            vol = copy_buffer<int32_t>(path, g, buf, rescale);
            break;
        case IOComponent::ULONG:
        case IOComponent::ULONGLONG:
            vol = copy_buffer<uint64_t>(path, g, buf, rescale);
            break;
        case IOComponent::LONG:
        case IOComponent::LONGLONG:
            vol = copy_buffer<int64_t>(path, g, buf, rescale);
            break;
        case IOComponent::FLOAT:
        case IOComponent::DOUBLE: {
            HugeVector<float> f(g.voxel_count());
            if (io->GetComponentType() == IOComponent::FLOAT)
                std::memcpy(f.data(), buf.data(), f.size() * 4);
            else
                for (size_t i = 0; i < f.size(); ++i)
                    f[i] = float(reinterpret_cast<double*>(buf.data())[i]);
            buf.clear();
            buf.shrink_to_fit();
            Rescale r = rescale;
            // ITK's NIfTI reader applies scl_slope/scl_inter and hands back floats; undo that to
            // keep the stored integers beside their rescale.
            if (nifti) {
                const bool integer_on_disk = nifti->datatype != 16 && nifti->datatype != 64;
                if (integer_on_disk && nifti->slope != 0 && std::isfinite(nifti->slope))
                    r = Rescale{nifti->slope,
                                std::isfinite(nifti->intercept) ? nifti->intercept : 0.0};
            }
            vol = from_physical(path, g, f.data(), r);
            break;
        }
        default:
            FATHOM_THROW(Unsupported, "%s: voxel component type %s is not supported", path.c_str(),
                         io->GetComponentTypeAsString(io->GetComponentType()).c_str());
    }
    vol.modality = modality;
    vol.units = units;
    return vol;
}

/// The read a request names.
Volume read_request(const ItkRequest& r) {
    const std::string path = r.path;
    const std::optional<Vec3d> spacing =
        r.spacing ? std::optional<Vec3d>(*r.spacing) : std::optional<Vec3d>();
    switch (r.format) {
        case ItkFormat::Nrrd:
            return read_with_io(path, itk::NrrdImageIO::New().GetPointer(), r.attached_data,
                                spacing);
        case ItkFormat::MetaImage:
            return read_with_io(path, itk::MetaImageIO::New().GetPointer(), r.attached_data,
                                spacing);
        case ItkFormat::Nifti:
            return read_with_io(path, itk::NiftiImageIO::New().GetPointer(), r.attached_data,
                                spacing);
        case ItkFormat::DicomSeries:
            return read_dicom_series(path, r.series_uid ? r.series_uid : "");
    }
    FATHOM_THROW(Unsupported, "%s: no ITK reader for format %d", path.c_str(), int(r.format));
}

/// The request being read on this thread (for host_temp_dir).
thread_local const ItkRequest* t_request = nullptr;

/// fathom_itk_read: every exception becomes a result.
void serve(const ItkRequest& request, Volume& volume, ItkResult& result) {
    t_request = &request;
    try {
        volume = read_request(request);
        result.status = ItkResult::Ok;
    } catch (const Error& e) {
        result.status = ItkResult::FathomError;
        result.code = e.code();
        result.message = e.what();
    } catch (const itk::ExceptionObject& e) {
        result.status = ItkResult::FathomError;
        result.code = ErrorCode::CorruptData;
        result.message = std::string(request.path) + ": " + itk_reason(e);
    } catch (const std::bad_alloc&) {
        result.status = ItkResult::OutOfMemory;
    } catch (const std::exception& e) {
        result.status = ItkResult::OtherError;
        result.message = e.what();
    } catch (...) {
        result.status = ItkResult::OtherError;
        result.message = std::string(request.path) + ": unknown error in the ITK module";
    }
    t_request = nullptr;
}

}  // namespace

fs::path io::host_temp_dir(const char* purpose) {
    std::string path;
    const bool made = t_request && t_request->make_temp_dir &&
                      t_request->make_temp_dir(t_request->context, purpose, &path);
    FATHOM_THROW_IF(!made, Io, "%s",
                    path.empty() ? "cannot create a temporary folder" : path.c_str());
    return path;
}

}  // namespace fathom

extern "C" {

__attribute__((visibility("default"))) int fathom_itk_abi() {
    return fathom::io::kItkAbi;
}

__attribute__((visibility("default"))) void fathom_itk_read(const fathom::io::ItkRequest* request,
                                                            fathom::Volume* volume,
                                                            fathom::io::ItkResult* result) {
    fathom::serve(*request, *volume, *result);
}

}  // extern "C"
