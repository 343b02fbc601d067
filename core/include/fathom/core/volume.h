#pragma once
/// A scalar volume in patient space: stored integers (or floats) plus the linear rescale
/// that maps them to physical units (HU for CT).
#include <fathom/core/huge_pages.h>
#include <fathom/core/math.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace fathom {

/// How voxels are stored in memory.
enum class VoxelType : uint8_t { UInt8, Int16, UInt16, Float32 };

/// Bytes per voxel of a type.
size_t voxel_bytes(VoxelType type);
/// The smallest and largest value a voxel of an integer type holds (±FLT_MAX for Float32).
std::pair<double, double> voxel_limits(VoxelType type);
/// "uint8", "int16", "uint16" or "float32".
const char* voxel_type_name(VoxelType type);
/// Parses a voxel type name; throws InvalidArgument naming `field` otherwise.
VoxelType parse_voxel_type(const std::string& name, const std::string& field);

/// Where the voxels sit in patient space (LPS, mm), as in ITK and DICOM.
/// Voxel (i,j,k) has its centre at origin + direction * (spacing ⊙ (i,j,k)).
struct VolumeGeometry {
    Vec3i dims{0, 0, 0};            ///< voxels along each index axis
    Vec3d spacing{1, 1, 1};         ///< mm between voxel centres
    Vec3d origin{0, 0, 0};          ///< patient position of voxel (0,0,0)'s centre, mm
    Mat3 direction = Mat3::identity();  ///< column j: patient direction of index axis j

    size_t voxel_count() const { return size_t(dims.x) * size_t(dims.y) * size_t(dims.z); }
    /// Continuous index → patient position (mm).
    Vec3d index_to_patient(const Vec3d& ijk) const { return origin + direction * (ijk * spacing); }
    /// Patient position (mm) → continuous index. Voxel centres are at integers.
    Vec3d patient_to_index(const Vec3d& p) const {
        return (direction.transposed() * (p - origin)) / spacing;
    }
    /// Patient-space centre of the volume's extent.
    Vec3d centre() const {
        return index_to_patient(Vec3d(dims.x - 1, dims.y - 1, dims.z - 1) * 0.5);
    }
    /// Half the diagonal of the volume's extent (voxel faces, not centres), mm.
    double radius() const {
        return 0.5 * length(Vec3d(dims.x, dims.y, dims.z) * spacing);
    }
    /// The smallest spacing, mm.
    double min_spacing() const { return std::min({spacing.x, spacing.y, spacing.z}); }
    /// Throws InvalidArgument/CorruptData (naming `source`) for empty or absurd geometry.
    void validate(const std::string& source) const;
};

/// stored → physical: physical = slope · stored + intercept.
struct Rescale {
    double slope = 1.0;
    double intercept = 0.0;
    double to_physical(double stored) const { return slope * stored + intercept; }
    double to_stored(double physical) const { return (physical - intercept) / slope; }
};

/// Throws Error(CorruptData) naming `source` and `field` unless physical = slope·stored +
/// intercept is usable for every value of integer type `stored`: slope finite and non-zero,
/// intercept finite, physical values within ±1e30 (the renderer works in 32-bit floats), and
/// one stored step at least 2^-22 of the largest |physical| (so 32-bit floats keep neighbouring
/// stored values apart). A float32 `stored` is checked for the first two only.
void check_rescale(const Rescale& rescale, VoxelType stored, const std::string& source,
                   const char* field);

/// A volume held in memory, x fastest, then y, then z.
class Volume {
  public:
    Volume() = default;
    /// Allocates zeroed voxels; throws InvalidArgument on bad geometry.
    Volume(const VolumeGeometry& geometry, VoxelType type, const std::string& source = "volume");

    const VolumeGeometry& geometry() const { return m_geometry; }
    VolumeGeometry& geometry() { return m_geometry; }
    const Vec3i& dims() const { return m_geometry.dims; }
    VoxelType type() const { return m_type; }
    size_t voxel_count() const { return m_geometry.voxel_count(); }

    Rescale rescale;              ///< stored → physical
    std::string modality = "OT";  ///< DICOM modality: "CT", "MR", "OT" (other)
    std::string units;            ///< physical units, "HU" for CT; empty when unknown

    std::byte* bytes() { return m_data.data(); }
    const std::byte* bytes() const { return m_data.data(); }
    size_t byte_count() const { return m_data.size(); }

    template <class T> T* data() { return reinterpret_cast<T*>(m_data.data()); }
    template <class T> const T* data() const { return reinterpret_cast<const T*>(m_data.data()); }

    size_t index(int i, int j, int k) const {
        return (size_t(k) * size_t(m_geometry.dims.y) + size_t(j)) * size_t(m_geometry.dims.x) +
               size_t(i);
    }
    /// Stored value of voxel n (linear index).
    double stored(size_t n) const;
    /// Physical value of voxel (i,j,k).
    double physical(int i, int j, int k) const { return rescale.to_physical(stored(index(i, j, k))); }
    /// Sets voxel n from a physical value, rounding and clamping to the stored type.
    void set_physical(size_t n, double value);

    /// Minimum and maximum stored values.
    std::pair<double, double> stored_range() const;
    /// Minimum and maximum physical values.
    std::pair<double, double> physical_range() const;

  private:
    VolumeGeometry m_geometry;
    VoxelType m_type = VoxelType::Int16;
    HugeVector<std::byte> m_data;  ///< huge pages: volumes are large
};

/// Calls f(T* voxels) with the volume's stored type: const T* for a const volume, T* (to write
/// them) for a mutable one.
template <class V, class F>
requires std::is_same_v<std::remove_const_t<V>, Volume>
decltype(auto) visit_voxels(V& v, F&& f) {
    switch (v.type()) {
        case VoxelType::UInt8:
            return f(v.template data<uint8_t>());
        case VoxelType::Int16:
            return f(v.template data<int16_t>());
        case VoxelType::UInt16:
            return f(v.template data<uint16_t>());
        default:
            return f(v.template data<float>());
    }
}

}  // namespace fathom
