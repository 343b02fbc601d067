#pragma once
/// Small fixed-size vector and matrix types for geometry in patient space (mm).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

namespace fathom {

/// A 3-vector of T; used for positions (mm), directions and voxel indices.
template <class T>
struct Vec3 {
    T x{}, y{}, z{};
    constexpr Vec3() = default;
    constexpr Vec3(T x_, T y_, T z_) : x(x_), y(y_), z(z_) {}
    constexpr T& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
    constexpr const T& operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    constexpr Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
    constexpr Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
    constexpr Vec3 operator-() const { return {-x, -y, -z}; }
    constexpr Vec3 operator*(T s) const { return {x * s, y * s, z * s}; }
    constexpr Vec3 operator/(T s) const { return {x / s, y / s, z / s}; }
    constexpr Vec3 operator*(const Vec3& o) const { return {x * o.x, y * o.y, z * o.z}; }
    constexpr Vec3 operator/(const Vec3& o) const { return {x / o.x, y / o.y, z / o.z}; }
    constexpr Vec3& operator+=(const Vec3& o) { return *this = *this + o; }
    constexpr Vec3& operator-=(const Vec3& o) { return *this = *this - o; }
    constexpr Vec3& operator*=(T s) { return *this = *this * s; }
    constexpr bool operator==(const Vec3&) const = default;
};
using Vec3d = Vec3<double>;
using Vec3f = Vec3<float>;
using Vec3i = Vec3<int>;

template <class T> constexpr T dot(const Vec3<T>& a, const Vec3<T>& b) {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
template <class T> constexpr Vec3<T> cross(const Vec3<T>& a, const Vec3<T>& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
template <class T> inline T length(const Vec3<T>& a) { return std::sqrt(dot(a, a)); }
template <class T> inline Vec3<T> normalize(const Vec3<T>& a) {
    T l = length(a);
    return l > T(0) ? a / l : Vec3<T>{};
}
template <class T> constexpr Vec3<T> vmin(const Vec3<T>& a, const Vec3<T>& b) {
    return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)};
}
template <class T> constexpr Vec3<T> vmax(const Vec3<T>& a, const Vec3<T>& b) {
    return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)};
}

/// A 3×3 matrix, row-major. Direction matrices hold the patient-space direction of voxel
/// axis j in column j, as in ITK and DICOM.
struct Mat3 {
    std::array<double, 9> m{1, 0, 0, 0, 1, 0, 0, 0, 1};
    constexpr double& operator()(int r, int c) { return m[size_t(r * 3 + c)]; }
    constexpr double operator()(int r, int c) const { return m[size_t(r * 3 + c)]; }
    constexpr Vec3d operator*(const Vec3d& v) const {
        return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[3] * v.x + m[4] * v.y + m[5] * v.z,
                m[6] * v.x + m[7] * v.y + m[8] * v.z};
    }
    constexpr Mat3 operator*(const Mat3& o) const {
        Mat3 r;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) {
                double s = 0;
                for (int k = 0; k < 3; ++k) s += (*this)(i, k) * o(k, j);
                r(i, j) = s;
            }
        return r;
    }
    constexpr Mat3 transposed() const {
        Mat3 r;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) r(i, j) = (*this)(j, i);
        return r;
    }
    constexpr Vec3d column(int c) const { return {(*this)(0, c), (*this)(1, c), (*this)(2, c)}; }
    static constexpr Mat3 identity() { return Mat3{}; }
    static constexpr Mat3 from_columns(const Vec3d& a, const Vec3d& b, const Vec3d& c) {
        Mat3 r;
        for (int i = 0; i < 3; ++i) {
            r(i, 0) = a[i];
            r(i, 1) = b[i];
            r(i, 2) = c[i];
        }
        return r;
    }
    constexpr double determinant() const {
        return m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
               m[2] * (m[3] * m[7] - m[4] * m[6]);
    }
    /// General inverse; the caller must check the determinant is not ~0.
    Mat3 inverse() const;
};

inline double clamp01(double v) { return std::clamp(v, 0.0, 1.0); }
inline double lerp(double a, double b, double t) { return a + (b - a) * t; }

/// Trilinear interpolation of fetch(i, j, k) over a grid of n.x × n.y × n.z samples at the
/// continuous position p (samples at integers), clamped to the grid: positions past the edge
/// samples repeat them.
template <class Fetch>
double trilinear(const Fetch& fetch, const Vec3d& p, const Vec3i& n) {
    const double x = std::clamp(p.x, 0.0, double(n.x - 1));
    const double y = std::clamp(p.y, 0.0, double(n.y - 1));
    const double z = std::clamp(p.z, 0.0, double(n.z - 1));
    const int i0 = std::min(int(x), n.x - 1), j0 = std::min(int(y), n.y - 1), k0 = std::min(int(z), n.z - 1);
    const int i1 = std::min(i0 + 1, n.x - 1), j1 = std::min(j0 + 1, n.y - 1), k1 = std::min(k0 + 1, n.z - 1);
    const double fx = x - i0, fy = y - j0, fz = z - k0;
    const double c00 = lerp(fetch(i0, j0, k0), fetch(i1, j0, k0), fx);
    const double c10 = lerp(fetch(i0, j1, k0), fetch(i1, j1, k0), fx);
    const double c01 = lerp(fetch(i0, j0, k1), fetch(i1, j0, k1), fx);
    const double c11 = lerp(fetch(i0, j1, k1), fetch(i1, j1, k1), fx);
    return lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz);
}

}  // namespace fathom
