#pragma once
/// Cameras in patient space (LPS, mm).
#include <fathom/core/math.h>
#include <fathom/core/volume.h>

namespace fathom {

/// A ray with a unit direction; t is in mm.
struct Ray {
    Vec3d origin;
    Vec3d dir;
};

/// Orthographic or perspective pinhole camera.
struct Camera {
    Vec3d eye{0, -1, 0};
    Vec3d target{0, 0, 0};
    Vec3d up{0, 0, 1};
    bool perspective = false;
    double fov_deg = 30;       ///< vertical field of view (perspective)
    double view_height_mm = 100;  ///< height of the view (orthographic)

    /// Ray through the centre of pixel (px, py) of a width × height image; row 0 at the top.
    Ray ray(double px, double py, int width, int height) const;

    /// A camera orbiting the volume centre. Azimuth 0, elevation 0 is the anterior view
    /// with the head up, as if facing the patient (patient left on image right).
    /// Azimuth 90 looks from the patient's left; elevation 90 looks down from above the
    /// head. Zoom 1 fits the volume in the view: orthographic views frame the volume's
    /// projected extent (with a 2 % margin) for an image of `aspect` = width / height;
    /// perspective views fit its bounding sphere.
    static Camera orbit(const VolumeGeometry& g, double azimuth_deg, double elevation_deg,
                        double zoom = 1.0, bool perspective = false, double fov_deg = 30,
                        double aspect = 1.0);
};

/// The rays of one camera and image size, with the camera's basis worked out once: ray() gives
/// bit for bit what Camera::ray gives, for a fraction of its cost (renderers call it per pixel).
class CameraRays {
  public:
    CameraRays(const Camera& camera, int width, int height);
    /// Ray through the centre of pixel (px, py); row 0 at the top.
    Ray ray(double px, double py) const;
    /// A rectangle of continuous pixel coordinates (pixel centres at whole numbers),
    /// {x_lo, x_hi, y_lo, y_hi}, that holds every pixel whose ray meets the convex hull of
    /// the `count` points; false when there is none (a perspective camera with a point less
    /// than 1e-6 mm in front of the eye, or behind it).
    bool pixel_bounds(const Vec3d* points, int count, double bounds[4]) const;

  private:
    Vec3d m_eye, m_forward, m_right, m_up;
    int m_width, m_height;
    bool m_perspective;
    double m_aspect, m_h, m_view_height_mm;
};

}  // namespace fathom
