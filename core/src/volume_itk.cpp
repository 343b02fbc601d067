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
#include <cmath>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <limits>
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
