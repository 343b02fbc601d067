// Volume readers: NRRD, MetaImage, NIfTI and raw files, and read_volume (DICOM series are
// dicom_io.cpp's). With dicom_io.cpp the only translation units that see ITK or GDCM
// headers: they are slow to compile and define macros we do not want elsewhere (DESIGN.md,
// Debian facts).
#include "volume_io_local.h"

#include <fathom/core/error.h>
#include <fathom/core/huge_pages.h>
#include <fathom/core/temp_files.h>
#include <fathom/core/volume_io.h>

#include <itkImage.h>
#include <itkImageIOBase.h>
#include <itkMetaDataObject.h>
#include <itkMetaImageIO.h>
#include <itkNiftiImageIO.h>
#include <itkNrrdImageIO.h>

#include <zlib.h>

#include <unistd.h>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

namespace fs = std::filesystem;

namespace fathom {

namespace io {

using IOComponent = itk::IOComponentEnum;

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
    return s;
}

bool ends_with(const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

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
            last_nrrd = c == std::string::npos ? l.substr(std::min<size_t>(7, l.size())) : l.substr(c + 2);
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

size_t physical_memory_bytes() {
    const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
    return pages > 0 && page > 0 ? size_t(pages) * size_t(page) : size_t(1) << 34;
}

/// Refuses sizes that cannot be real before anything is allocated.
void check_allocation(const std::string& source, const VolumeGeometry& g, size_t bytes_per_voxel,
                      size_t file_bytes_bound) {
    g.validate(source);
    const double bytes = double(g.voxel_count()) * double(bytes_per_voxel);
    FATHOM_THROW_IF(bytes > double(physical_memory_bytes()) * 0.8, CorruptData,
                    "%s: the header declares %d x %d x %d voxels (%.1f GiB), more than this "
                    "machine's memory; the header is probably corrupt",
                    source.c_str(), g.dims.x, g.dims.y, g.dims.z, bytes / double(1ull << 30));
    // gzip cannot exceed ~1032:1, so an attached-data file this small cannot hold the voxels.
    FATHOM_THROW_IF(file_bytes_bound > 0 && bytes > double(file_bytes_bound) * 1100.0 + 1e6,
                    CorruptData,
                    "%s: the header declares %d x %d x %d voxels but the file has only %zu "
                    "bytes; the file is truncated or its header is corrupt",
                    source.c_str(), g.dims.x, g.dims.y, g.dims.z, file_bytes_bound);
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

/// Streams the inflated bytes of a gzip file to `sink(data, n)`, which returns false to stop
/// early (or throws). Throws CorruptData on a damaged or truncated stream, or past `limit`
/// bytes.
template <class Sink>
void inflate(const std::string& path, size_t limit, const Sink& sink) {
    gzFile f = gzopen(path.c_str(), "rb");
    FATHOM_THROW_IF(!f, Io, "%s: cannot open", path.c_str());
    std::vector<char> buf(1 << 18);
    size_t total = 0;
    for (;;) {
        const int n = gzread(f, buf.data(), unsigned(buf.size()));
        if (n < 0) {
            int err = 0;
            const std::string msg = gzerror(f, &err);
            gzclose(f);
            FATHOM_THROW(CorruptData, "%s: the gzip stream is corrupt (%s)", path.c_str(), msg.c_str());
        }
        if (n == 0) break;
        total += size_t(n);
        if (total > limit) {
            gzclose(f);
            FATHOM_THROW(CorruptData, "%s: inflates beyond %zu bytes; refusing", path.c_str(), limit);
        }
        bool more;
        try {
            more = sink(buf.data(), size_t(n));
        } catch (...) {  // the sink's refusal: the stream is still open
            gzclose(f);
            throw;
        }
        if (!more) {
            gzclose(f);
            return;
        }
    }
    // gzread returns 0 early on a truncated stream; gzclose reports that as an error.
    FATHOM_THROW_IF(gzclose(f) != Z_OK, CorruptData, "%s: the gzip stream is truncated",
                    path.c_str());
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
        FATHOM_THROW(CorruptData, "%s: unreadable header: %s", path.c_str(),
                        itk_reason(e).c_str());
    }
    FATHOM_THROW_IF(io->GetNumberOfComponents() != 1, Unsupported,
                    "%s: %u components per voxel; fathom renders scalar volumes only",
                    path.c_str(), io->GetNumberOfComponents());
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
        FATHOM_THROW(OutOfBudget, "%s: not enough memory for the voxel data",
                        path.c_str());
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

// ---- NRRD headers that NrrdIO refuses ----

/// Some classic datasets (VTK's headsq) combine "space:" with per-axis "spacings:", which the
/// NRRD spec forbids and NrrdIO rejects. Rewrite such a header into a temporary folder, with
/// the data file(s) given as absolute paths, and let ITK read that. The input is untouched.
/// The lines of a NRRD header, up to the blank line that ends it (without line ends); none
/// when it runs past 4096 lines or a line past 64 KiB.
std::optional<std::vector<std::string>> nrrd_header_lines(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::vector<std::string> lines;
    std::string line;
    while (std::getline(in, line)) {
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) break;
        if (lines.size() >= 4096 || line.size() > 65536) return std::nullopt;
        lines.push_back(line);
    }
    return lines;
}

/// The lower-case field name of a NRRD header line ("space directions" of
/// "space directions: ...").
std::string nrrd_key(const std::string& line) {
    return lower(line.substr(0, line.find(':')));
}

std::optional<std::string> patch_nrrd_header(const std::string& path, const fs::path& tmpdir) {
    const auto header = nrrd_header_lines(path);
    if (!header) return std::nullopt;
    const std::vector<std::string>& lines = *header;
    bool has_space = false, has_spacings = false, has_directions = false, has_data_file = false;
    for (const std::string& line : lines) {
        const std::string key = nrrd_key(line);
        has_space = has_space || key == "space";
        has_spacings = has_spacings || key == "spacings";
        has_directions = has_directions || key == "space directions";
        has_data_file = has_data_file || key == "data file" || key == "datafile";
    }
    if (!(has_space && has_spacings && !has_directions)) return std::nullopt;
    const fs::path dir = fs::absolute(fs::path(path)).parent_path();
    std::ostringstream out;
    for (size_t i = 0; i < lines.size(); ++i) {
        const std::string& l = lines[i];
        const std::string key = nrrd_key(l);
        if (key == "space") continue;  // keep the per-axis spacings, drop the conflicting space
        if (key == "data file" || key == "datafile") {
            std::string value = l.substr(l.find(':') + 1);
            while (!value.empty() && value.front() == ' ') value.erase(value.begin());
            if (value.rfind("LIST", 0) == 0) {
                out << l << "\n";
                for (size_t j = i + 1; j < lines.size(); ++j) out << (dir / lines[j]).string() << "\n";
                break;
            }
            out << "data file: " << (fs::path(value).is_absolute() ? fs::path(value) : dir / value).string()
                << "\n";
            continue;
        }
        out << l << "\n";
    }
    if (!has_data_file) {
        out << "data file: " << fs::absolute(fs::path(path)).string() << "\n";
        out << "line skip: " << lines.size() + 1 << "\n";  // the header and its blank line
    }
    out << "\n";
    const std::string patched = (tmpdir / "patched.nhdr").string();
    std::ofstream(patched, std::ios::binary) << out.str();
    return patched;
}

Volume read_raw(const std::string& path, const RawSpec& spec) {
    VolumeGeometry g;
    g.dims = spec.dims;
    g.spacing = spec.spacing;
    g.validate(path);
    const size_t bytes = g.voxel_count() * voxel_bytes(spec.type);
    std::error_code ec;
    const auto file_bytes = fs::file_size(path, ec);
    FATHOM_THROW_IF(bool(ec), Io, "%s: cannot read (%s)", path.c_str(), ec.message().c_str());
    FATHOM_THROW_IF(file_bytes != bytes, CorruptData,
                    "%s: the file has %zu bytes but --raw %d,%d,%d:%s needs %zu; check the "
                    "dimensions and voxel type",
                    path.c_str(), size_t(file_bytes), g.dims.x, g.dims.y, g.dims.z,
                    voxel_type_name(spec.type), bytes);
    check_allocation(path, g, voxel_bytes(spec.type), size_t(file_bytes));
    Volume vol(g, spec.type, path);
    std::ifstream in(path, std::ios::binary);
    in.read(reinterpret_cast<char*>(vol.bytes()), std::streamsize(bytes));
    FATHOM_THROW_IF(!in, Io, "%s: read failed", path.c_str());
    if (spec.big_endian && voxel_bytes(spec.type) > 1) {
        if (voxel_bytes(spec.type) == 2) {
            auto* p = vol.data<uint16_t>();
            for (size_t i = 0; i < vol.voxel_count(); ++i) p[i] = uint16_t((p[i] >> 8) | (p[i] << 8));
        } else {
            auto* p = vol.data<uint32_t>();
            for (size_t i = 0; i < vol.voxel_count(); ++i) p[i] = __builtin_bswap32(p[i]);
        }
    }
    if (spec.type == VoxelType::Float32) {
        const float* p = vol.data<float>();
        for (size_t i = 0; i < vol.voxel_count(); ++i)
            FATHOM_THROW_IF(!std::isfinite(p[i]), CorruptData,
                            "%s: voxel %zu is not a finite number", path.c_str(), i);
    }
    return vol;
}

std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> out;
    std::string cur;
    std::istringstream in(s);
    while (std::getline(in, cur, sep)) out.push_back(cur);
    if (!s.empty() && s.back() == sep) out.emplace_back();
    return out;
}

template <class T> T parse_number(const std::string& s, const char* what) {
    size_t used = 0;
    T v{};
    try {
        if constexpr (std::is_integral_v<T>) v = T(std::stoll(s, &used));
        else v = T(std::stod(s, &used));
    } catch (...) {
        used = 0;
    }
    FATHOM_THROW_IF(used == 0 || used != s.size(), InvalidArgument,
                    "--raw: %s '%s' is not a number (expected X,Y,Z:type:sx,sy,sz)", what,
                    s.c_str());
    return v;
}

}  // namespace

// Unwraps one .dcm.gz into `out`; refuses files that inflate beyond 2 GiB.
void io::gunzip_file(const fs::path& in, const fs::path& out) {
    std::ofstream o(out, std::ios::binary);
    inflate(in.string(), size_t(1) << 31, [&](const char* data, size_t n) {
        o.write(data, std::streamsize(n));
        return true;
    });
    FATHOM_THROW_IF(!o, Io, "%s: cannot write the unwrapped copy", in.c_str());
}

RawSpec parse_raw_spec(const std::string& text) {
    const auto parts = split(text, ':');
    FATHOM_THROW_IF(parts.size() < 3 || parts.size() > 4, InvalidArgument,
                    "--raw '%s': expected X,Y,Z:type:sx,sy,sz (e.g. 512,512,300:int16:0.7,0.7,1)",
                    text.c_str());
    RawSpec spec;
    const auto d = split(parts[0], ','), s = split(parts[2], ',');
    FATHOM_THROW_IF(d.size() != 3 || s.size() != 3, InvalidArgument,
                    "--raw '%s': give three dimensions and three spacings", text.c_str());
    for (int a = 0; a < 3; ++a) {
        const long long n = parse_number<long long>(d[size_t(a)], "dimension");
        FATHOM_THROW_IF(n <= 0 || n > (1 << 20), InvalidArgument,
                        "--raw: dimension %lld must be in 1..1048576", n);
        spec.dims[a] = int(n);
        spec.spacing[a] = parse_number<double>(s[size_t(a)], "spacing");
        FATHOM_THROW_IF(!(spec.spacing[a] > 0) || !std::isfinite(spec.spacing[a]),
                        InvalidArgument, "--raw: spacing must be positive");
    }
    spec.type = parse_voxel_type(parts[1], "--raw");
    if (parts.size() == 4) {
        FATHOM_THROW_IF(parts[3] != "be" && parts[3] != "le", InvalidArgument,
                        "--raw: the optional byte order must be 'le' or 'be'");
        spec.big_endian = parts[3] == "be";
    }
    return spec;
}

void check_volume_path(const std::string& path, const ReadOptions& options) {
    std::error_code ec;
    const auto status = fs::status(path, ec);
    FATHOM_THROW_IF(ec || !fs::exists(status), Io, "%s: no such file or folder", path.c_str());
    if (fs::is_directory(status)) {
        FATHOM_THROW_IF(bool(options.raw), InvalidArgument,
                        "%s: a folder; --raw reads one file of voxels", path.c_str());
        return;
    }
    // A volume is read more than once (its type sniffed, then parsed), which a pipe cannot
    // give, and a pipe with no writer would wait for ever.
    FATHOM_THROW_IF(!fs::is_regular_file(status), Unsupported,
                    "%s: not a regular file or a folder (a pipe, socket or device); give fathom "
                    "the volume's file",
                    path.c_str());
}

namespace {

/// Millimetres per unit of a NRRD header's "space units" (or, with "spacings", "units"):
/// ITK's reader takes every length as millimetres. 1 where the header names none (or "").
/// Throws CorruptData for a unit that is not a length, or for axes in different units.
double nrrd_length_unit(const std::string& path) {
    std::string units;
    // ITK has read the header by now; one it would refuse has no units to find here.
    for (const std::string& line : nrrd_header_lines(path).value_or(std::vector<std::string>{})) {
        const std::string key = nrrd_key(line);
        if (key == "space units" || (key == "units" && units.empty()))
            units = line.substr(line.find(':') + 1);
    }
    double scale = 0;
    for (size_t at = units.find('"'); at != std::string::npos; at = units.find('"', at + 1)) {
        const size_t end = units.find('"', at + 1);
        if (end == std::string::npos) break;
        const std::string unit = lower(units.substr(at + 1, end - at - 1));
        at = end;
        static const std::pair<const char*, double> kLengths[] = {
            {"", 1},      {"mm", 1},          {"millimeter", 1}, {"millimeters", 1},
            {"cm", 10},   {"centimeter", 10}, {"m", 1000},       {"meter", 1000},
            {"um", 1e-3}, {"micron", 1e-3},   {"microns", 1e-3}, {"micrometer", 1e-3},
            {"nm", 1e-6}};
        double f = 0;
        for (const auto& [name, mm] : kLengths)
            if (unit == name) f = mm;
        FATHOM_THROW_IF(f == 0, CorruptData,
                        "%s: field space units names \"%s\", which is not a length fathom knows "
                        "(mm, cm, m, um, nm)",
                        path.c_str(), unit.c_str());
        if (unit.empty()) continue;
        FATHOM_THROW_IF(scale != 0 && f != scale, Unsupported,
                        "%s: field space units mixes lengths (%s); give every axis one unit",
                        path.c_str(), units.c_str());
        scale = f;
    }
    return scale == 0 ? 1 : scale;
}

/// A NRRD volume with its lengths in millimetres (nrrd_length_unit).
Volume in_millimetres(Volume v, const std::string& header) {
    const double mm = nrrd_length_unit(header);
    if (mm != 1) {
        VolumeGeometry& g = v.geometry();
        g.spacing = g.spacing * mm;
        g.origin = g.origin * mm;
        g.validate(header);
    }
    return v;
}

/// v with `spacing` for its own, when given (checked as a header's would be).
Volume with_spacing(Volume v, const std::optional<Vec3d>& spacing, const std::string& path) {
    if (!spacing) return v;
    v.geometry().spacing = *spacing;
    v.geometry().validate(path + ": --spacing");
    return v;
}

/// read_volume without the rescale check.
Volume read_any(const std::string& path, const ReadOptions& options) {
    check_volume_path(path, options);
    FATHOM_THROW_IF(options.raw && options.spacing, InvalidArgument,
                    "--spacing and --raw: give the spacing in --raw's X,Y,Z:type:sx,sy,sz");
    if (options.raw) return read_raw(path, *options.raw);
    const std::optional<Vec3d>& spacing = options.spacing;
    if (fs::is_directory(path))
        return with_spacing(read_dicom_series(path, options.series_uid), spacing, path);

    const std::string name = lower(fs::path(path).filename().string());
    try {
        if (ends_with(name, ".nrrd") || ends_with(name, ".nhdr")) {
            const bool attached = ends_with(name, ".nrrd");
            try {
                return with_spacing(
                    in_millimetres(
                        read_with_io(path, itk::NrrdImageIO::New().GetPointer(), attached), path),
                    spacing, path);
            } catch (const Error& e) {
                if (std::string(e.what()).find("SpacingStatusScalarWithSpace") == std::string::npos)
                    throw;
                TempDir tmp;
                const auto patched = patch_nrrd_header(path, tmp.path);
                if (!patched) throw;
                return with_spacing(
                    in_millimetres(
                        read_with_io(*patched, itk::NrrdImageIO::New().GetPointer(), false), path),
                    spacing, path);
            }
        }
        if (ends_with(name, ".mha"))
            return read_with_io(path, itk::MetaImageIO::New().GetPointer(), true, spacing);
        if (ends_with(name, ".mhd"))
            return read_with_io(path, itk::MetaImageIO::New().GetPointer(), false, spacing);
        if (ends_with(name, ".nii") || ends_with(name, ".nii.gz"))
            return read_with_io(path, itk::NiftiImageIO::New().GetPointer(), true, spacing);
        if (ends_with(name, ".dcm") || ends_with(name, ".dcm.gz")) {
            // A single DICOM file: read the series it belongs to from its folder.
            return with_spacing(
                read_dicom_series(fs::path(path).parent_path().string(), options.series_uid),
                spacing, path);
        }
    } catch (const itk::ExceptionObject& e) {
        FATHOM_THROW(CorruptData, "%s: %s", path.c_str(), itk_reason(e).c_str());
    }
    FATHOM_THROW(Unsupported,
                    "%s: unknown file type; fathom reads .nrrd/.nhdr, .mha/.mhd, .nii/.nii.gz, "
                    ".fvb, DICOM folders, and raw voxels with --raw X,Y,Z:type:sx,sy,sz",
                    path.c_str());
}

}  // namespace

Volume read_volume(const std::string& path, const ReadOptions& options) {
    Volume v = read_any(path, options);
    // Every reader's rescale (fathom's NRRD keys, NIfTI scl_slope/scl_inter, DICOM
    // RescaleSlope/RescaleIntercept): one whose physical values 32-bit floats cannot carry
    // would render blank or fail later, far from its cause.
    check_rescale(v.rescale, v.type(), path, "rescale (slope, intercept)");
    return v;
}

}  // namespace fathom
