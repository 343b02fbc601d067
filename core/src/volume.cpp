#include <fathom/core/error.h>
#include <fathom/core/volume.h>

#include <cmath>
#include <limits>

namespace fathom {

size_t voxel_bytes(VoxelType type) {
    switch (type) {
    case VoxelType::UInt8: return 1;
    case VoxelType::Int16:
    case VoxelType::UInt16: return 2;
    case VoxelType::Float32: return 4;
    }
    return 0;
}

std::pair<double, double> voxel_limits(VoxelType type) {
    switch (type) {
        case VoxelType::UInt8:
            return {0.0, 255.0};
        case VoxelType::Int16:
            return {-32768.0, 32767.0};
        case VoxelType::UInt16:
            return {0.0, 65535.0};
        case VoxelType::Float32:
            break;
    }
    return {-double(std::numeric_limits<float>::max()), double(std::numeric_limits<float>::max())};
}

const char* voxel_type_name(VoxelType type) {
    switch (type) {
    case VoxelType::UInt8: return "uint8";
    case VoxelType::Int16: return "int16";
    case VoxelType::UInt16: return "uint16";
    case VoxelType::Float32: return "float32";
    }
    return "?";
}

VoxelType parse_voxel_type(const std::string& name, const std::string& field) {
    if (name == "uint8") return VoxelType::UInt8;
    if (name == "int16") return VoxelType::Int16;
    if (name == "uint16") return VoxelType::UInt16;
    if (name == "float32" || name == "float") return VoxelType::Float32;
    FATHOM_THROW(InvalidArgument,
                    "%s: unknown voxel type '%s'; use uint8, int16, uint16 or float32",
                    field.c_str(), name.c_str());
}

void VolumeGeometry::validate(const std::string& source) const {
    for (int a = 0; a < 3; ++a) {
        FATHOM_THROW_IF(dims[a] <= 0, CorruptData,
                        "%s: dimension %d is %d; every dimension must be at least 1",
                        source.c_str(), a, dims[a]);
        FATHOM_THROW_IF(dims[a] > (1 << 20), CorruptData,
                        "%s: dimension %d is %d, beyond the 1048576 fathom accepts",
                        source.c_str(), a, dims[a]);
        FATHOM_THROW_IF(!(spacing[a] > 0) || !std::isfinite(spacing[a]), CorruptData,
                        "%s: spacing %d is %g mm; spacing must be positive and finite",
                        source.c_str(), a, spacing[a]);
        // Far beyond any scan (a nanometre to a kilometre a voxel), and the volume's extent and
        // its square stay finite however many voxels it has.
        FATHOM_THROW_IF(spacing[a] < 1e-6 || spacing[a] > 1e6, CorruptData,
                        "%s: spacing %d is %g mm; fathom accepts 1e-06 to 1e+06 mm (is the unit "
                        "right?)",
                        source.c_str(), a, spacing[a]);
        FATHOM_THROW_IF(!std::isfinite(origin[a]), CorruptData, "%s: origin %d is not finite",
                        source.c_str(), a);
        FATHOM_THROW_IF(std::abs(origin[a]) > 1e9, CorruptData,
                        "%s: origin %d is %g mm; fathom accepts up to 1e+09 mm from the patient "
                        "origin (is the unit right?)",
                        source.c_str(), a, origin[a]);
    }
    // 2^40 voxels is far beyond any scan and keeps byte counts well inside size_t.
    FATHOM_THROW_IF(double(dims.x) * dims.y * dims.z > double(1ull << 40), CorruptData,
                    "%s: %d x %d x %d voxels is too many", source.c_str(), dims.x, dims.y,
                    dims.z);
    const double det = direction.determinant();
    FATHOM_THROW_IF(!(std::abs(std::abs(det) - 1.0) < 1e-3), CorruptData,
                    "%s: the direction cosines are not orthonormal (determinant %g)",
                    source.c_str(), det);
}

Volume::Volume(const VolumeGeometry& geometry, VoxelType type, const std::string& source)
    : m_geometry(geometry), m_type(type) {
    m_geometry.validate(source);
    m_data.resize(m_geometry.voxel_count() * voxel_bytes(type));
}

double Volume::stored(size_t n) const {
    return visit_voxels(*this, [n](const auto* p) { return double(p[n]); });
}

void check_rescale(const Rescale& r, VoxelType stored, const std::string& source,
                   const char* field) {
    FATHOM_THROW_IF(!std::isfinite(r.slope) || r.slope == 0 || !std::isfinite(r.intercept),
                    CorruptData,
                    "%s: field %s is invalid (slope %g, intercept %g): the slope must be finite "
                    "and non-zero, the intercept finite",
                    source.c_str(), field, r.slope, r.intercept);
    if (stored == VoxelType::Float32) return;
    const auto [lo, hi] = voxel_limits(stored);
    const double big = std::max(std::abs(r.to_physical(lo)), std::abs(r.to_physical(hi)));
    FATHOM_THROW_IF(big > 1e30 || std::abs(r.slope) < big * 0x1p-22, CorruptData,
                    "%s: field %s (slope %g, intercept %g) maps %s values to physical values up "
                    "to %g, which 32-bit floats cannot %s; correct the rescale in the header",
                    source.c_str(), field, r.slope, r.intercept, voxel_type_name(stored), big,
                    big > 1e30 ? "hold" : "tell apart one stored step");
}

void Volume::set_physical(size_t n, double value) {
    const double s = rescale.to_stored(value);
    auto put = [&](auto* p) {
        using T = std::remove_pointer_t<decltype(p)>;
        if constexpr (std::is_floating_point_v<T>) {
            p[n] = T(s);
        } else {
            const double lo = double(std::numeric_limits<T>::min());
            const double hi = double(std::numeric_limits<T>::max());
            p[n] = T(std::clamp(std::nearbyint(s), lo, hi));
        }
    };
    switch (m_type) {
    case VoxelType::UInt8: put(data<uint8_t>()); break;
    case VoxelType::Int16: put(data<int16_t>()); break;
    case VoxelType::UInt16: put(data<uint16_t>()); break;
    case VoxelType::Float32: put(data<float>()); break;
    }
}

std::pair<double, double> Volume::stored_range() const {
    return visit_voxels(*this, [&](const auto* p) {
        using T = std::remove_const_t<std::remove_pointer_t<decltype(p)>>;
        const size_t n = voxel_count();
        if (n == 0) return std::pair<double, double>(0, 0);
        T lo = p[0], hi = p[0];
        for (size_t i = 1; i < n; ++i) {
            lo = std::min(lo, p[i]);
            hi = std::max(hi, p[i]);
        }
        return std::pair<double, double>(double(lo), double(hi));
    });
}

std::pair<double, double> Volume::physical_range() const {
    auto [lo, hi] = stored_range();
    double a = rescale.to_physical(lo), b = rescale.to_physical(hi);
    return {std::min(a, b), std::max(a, b)};
}

}  // namespace fathom
