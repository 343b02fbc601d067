#include <fathom/core/camera.h>
#include <fathom/core/error.h>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace fathom {

Ray Camera::ray(double px, double py, int width, int height) const {
    return CameraRays(*this, width, height).ray(px, py);
}

CameraRays::CameraRays(const Camera& c, int width, int height)
    : m_eye(c.eye), m_forward(normalize(c.target - c.eye)), m_right(normalize(cross(m_forward, c.up))),
      m_up(cross(m_right, m_forward)), m_width(width), m_height(height), m_perspective(c.perspective),
      m_aspect(double(width) / double(height)),
      m_h(c.perspective ? 2.0 * std::tan(0.5 * c.fov_deg * std::numbers::pi / 180.0) : 0.0),
      m_view_height_mm(c.view_height_mm) {}

Ray CameraRays::ray(double px, double py) const {
    // Pixel centres; screen x grows to the right, screen y grows downward (row 0 on top).
    const double sx = ((px + 0.5) / m_width - 0.5);
    const double sy = (0.5 - (py + 0.5) / m_height);
    if (m_perspective) {
        const Vec3d dir = normalize(m_forward + m_right * (sx * m_h * m_aspect) + m_up * (sy * m_h));
        return {m_eye, dir};
    }
    const Vec3d origin =
        m_eye + m_right * (sx * m_view_height_mm * m_aspect) + m_up * (sy * m_view_height_mm);
    return {origin, m_forward};
}

bool CameraRays::pixel_bounds(const Vec3d* points, int count, double bounds[4]) const {
    // ray() inverted: a point's screen coordinates are those of every ray through it (its
    // projection along m_forward, or from the eye), and the projection of a convex hull in
    // front of the eye is the hull of its points' projections.
    bounds[0] = bounds[2] = 1e300;
    bounds[1] = bounds[3] = -1e300;
    for (int i = 0; i < count; ++i) {
        const Vec3d v = points[i] - m_eye;
        // The view's height in mm at the point: fixed, or growing with its depth.
        const double z = dot(v, m_forward);
        if (m_perspective && !(z > 1e-6)) return false;
        const double height = m_perspective ? z * m_h : m_view_height_mm;
        const double sx = dot(v, m_right) / (height * m_aspect), sy = dot(v, m_up) / height;
        const double px = (sx + 0.5) * m_width - 0.5, py = (0.5 - sy) * m_height - 0.5;
        if (!std::isfinite(px) || !std::isfinite(py)) return false;
        bounds[0] = std::min(bounds[0], px);
        bounds[1] = std::max(bounds[1], px);
        bounds[2] = std::min(bounds[2], py);
        bounds[3] = std::max(bounds[3], py);
    }
    return true;
}

Camera Camera::orbit(const VolumeGeometry& g, double azimuth_deg, double elevation_deg,
                     double zoom, bool perspective, double fov_deg, double aspect) {
    FATHOM_THROW_IF(!(aspect > 0) || !std::isfinite(aspect), InvalidArgument,
                    "image aspect ratio must be positive, got %g", aspect);
    FATHOM_THROW_IF(!(zoom > 0) || !std::isfinite(zoom), InvalidArgument,
                    "--zoom must be a positive number, got %g", zoom);
    FATHOM_THROW_IF(perspective && !(fov_deg > 0 && fov_deg < 170), InvalidArgument,
                    "--perspective: the field of view must be in (0, 170) degrees, got %g",
                    fov_deg);
    FATHOM_THROW_IF(!std::isfinite(azimuth_deg) || !std::isfinite(elevation_deg), InvalidArgument,
                    "--azimuth and --elevation must be finite, got %g and %g", azimuth_deg,
                    elevation_deg);
    // Whole turns first: in radians a huge angle overflows (1e308° to inf, a NaN camera).
    const double az = std::fmod(azimuth_deg, 360.0) * std::numbers::pi / 180.0;
    const double el = elevation_deg * std::numbers::pi / 180.0;
    // LPS: the anterior direction is −y, superior +z, the patient's left +x.
    const Vec3d toward_eye{std::cos(el) * std::sin(az), -std::cos(el) * std::cos(az), std::sin(el)};
    const Vec3d up{-std::sin(el) * std::sin(az), std::sin(el) * std::cos(az), std::cos(el)};
    const double radius = g.radius();
    Camera c;
    c.target = g.centre();
    c.up = up;
    c.perspective = perspective;
    c.fov_deg = fov_deg;
    if (perspective) {
        const double dist = radius / std::sin(0.5 * fov_deg * std::numbers::pi / 180.0) / zoom;
        c.eye = c.target + toward_eye * std::max(dist, 1e-3);
    } else {
        c.eye = c.target + toward_eye * (2.0 * radius + 1.0);
        // Frame the projected corners of the volume (voxel faces) on the screen axes.
        const Vec3d right = normalize(cross(-toward_eye, up));
        double half_w = 0, half_h = 0;
        for (int corner = 0; corner < 8; ++corner) {
            const Vec3d ijk{(corner & 1) ? g.dims.x - 0.5 : -0.5, (corner & 2) ? g.dims.y - 0.5 : -0.5,
                            (corner & 4) ? g.dims.z - 0.5 : -0.5};
            const Vec3d d = g.index_to_patient(ijk) - c.target;
            half_w = std::max(half_w, std::abs(dot(d, right)));
            half_h = std::max(half_h, std::abs(dot(d, up)));
        }
        c.view_height_mm = 2.04 * std::max(half_h, half_w / aspect) / zoom;
    }
    return c;
}

}  // namespace fathom
