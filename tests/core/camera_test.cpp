#include <fathom/core/camera.h>
#include <fathom/core/error.h>

#include <gtest/gtest.h>

namespace fathom {

namespace {
VolumeGeometry cube() {
    VolumeGeometry g;
    g.dims = {64, 64, 64};
    g.spacing = {1, 1, 1};
    g.origin = {-31.5, -31.5, -31.5};
    return g;
}
void expect_near(const Vec3d& a, const Vec3d& b, double tol = 1e-9) {
    EXPECT_NEAR(a.x, b.x, tol);
    EXPECT_NEAR(a.y, b.y, tol);
    EXPECT_NEAR(a.z, b.z, tol);
}
}  // namespace

// LPS patient space: anterior is −y, the patient's left +x, superior +z.
TEST(Camera, AnteriorViewFacesThePatientHeadUp) {
    const Camera c = Camera::orbit(cube(), 0, 0);
    const Ray centre = c.ray(49.5, 49.5, 100, 100);
    expect_near(centre.dir, {0, 1, 0});  // looks posterior
    EXPECT_LT(c.eye.y, 0);               // stands anterior
    // A pixel right of centre is displaced toward the patient's left (+x), one above toward +z.
    EXPECT_GT(c.ray(90, 50, 100, 100).origin.x, centre.origin.x);
    EXPECT_GT(c.ray(50, 10, 100, 100).origin.z, centre.origin.z);
}

TEST(Camera, LeftAndSuperiorViews) {
    const Camera left = Camera::orbit(cube(), 90, 0);
    expect_near(normalize(left.target - left.eye), {-1, 0, 0});
    const Camera top = Camera::orbit(cube(), 0, 90);
    expect_near(normalize(top.target - top.eye), {0, 0, -1});
}

TEST(Camera, OrthographicViewFramesTheProjectedVolume) {
    // A tall body-shaped volume seen from the front fills the image height, not the sphere.
    VolumeGeometry g;
    g.dims = {100, 60, 400};
    g.spacing = {2, 2, 2};
    const Camera c = Camera::orbit(g, 0, 0, 1.0);
    EXPECT_NEAR(c.view_height_mm, 800 * 1.02, 1e-6);  // 400 voxels of 2 mm, 2 % margin
    EXPECT_GT(length(c.eye - c.target), g.radius());     // the eye is outside the volume
    EXPECT_NEAR(Camera::orbit(g, 0, 0, 2.0).view_height_mm, 400 * 1.02, 1e-6);
    // A wide image of the same view is limited by height; a narrow one by width.
    EXPECT_NEAR(Camera::orbit(g, 0, 0, 1.0, false, 30, 2.0).view_height_mm, 816, 1e-6);
    EXPECT_NEAR(Camera::orbit(g, 0, 0, 1.0, false, 30, 0.1).view_height_mm, 200 * 1.02 / 0.1, 1e-6);
    // Every corner projects inside the frame from any direction.
    for (double az : {0.0, 37.0, 90.0, 200.0})
        for (double el : {-60.0, 0.0, 45.0, 90.0}) {
            const Camera o = Camera::orbit(g, az, el);
            const Vec3d f = normalize(o.target - o.eye), r = normalize(cross(f, o.up));
            const Vec3d u = cross(r, f);
            for (int k = 0; k < 8; ++k) {
                const Vec3d p = g.index_to_patient({(k & 1) ? 99.5 : -0.5, (k & 2) ? 59.5 : -0.5,
                                                    (k & 4) ? 399.5 : -0.5}) - o.target;
                EXPECT_LE(std::abs(dot(p, u)), o.view_height_mm / 2 + 1e-9);
                EXPECT_LE(std::abs(dot(p, r)), o.view_height_mm / 2 + 1e-9);
            }
        }
}

TEST(Camera, PerspectiveRaysDivergeFromTheEye) {
    const Camera c = Camera::orbit(cube(), 0, 0, 1.0, true, 40);
    const Ray a = c.ray(0, 0, 64, 64), b = c.ray(63, 63, 64, 64);
    expect_near(a.origin, c.eye);
    expect_near(b.origin, c.eye);
    EXPECT_NEAR(length(a.dir), 1.0, 1e-12);
    // Corner rays span the field of view vertically (up to pixel-centre offsets).
    const double half = std::acos(dot(c.ray(31.5, 0, 64, 64).dir, normalize(c.target - c.eye)));
    EXPECT_NEAR(half * 180 / 3.141592653589793, 20.0 * 63.0 / 64.0, 0.5);
}

TEST(Camera, RejectsNonsense) {
    EXPECT_THROW(Camera::orbit(cube(), 0, 0, 0.0), Error);
    EXPECT_THROW(Camera::orbit(cube(), 0, 0, 1.0, true, 0.0), Error);
}

}  // namespace fathom
