#include <fathom/core/camera.h>
#include <fathom/core/error.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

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

/// Whether o + d·t meets the box [lo, hi] for some t in [t_min, ∞) (slab test).
bool meets_box(const Ray& r, const Vec3d& lo, const Vec3d& hi, double t_min) {
    double t0 = t_min, t1 = 1e300;
    for (int a = 0; a < 3; ++a) {
        if (std::abs(r.dir[a]) < 1e-12) {
            if (r.origin[a] < lo[a] || r.origin[a] > hi[a]) return false;
            continue;
        }
        double ta = (lo[a] - r.origin[a]) / r.dir[a], tb = (hi[a] - r.origin[a]) / r.dir[a];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    return t0 <= t1;
}

TEST(CameraRays, PixelBoundsHoldEveryPixelWhoseRayMeetsTheHull) {
    // A box away from the view's centre, small in the frame, under orthographic and
    // perspective views from several sides: every pixel whose ray meets it lies in the
    // bounds, and the bounds are tight enough to leave most of the image out.
    const Vec3d lo{-20, 5, -3}, hi{-4, 30, 12};
    Vec3d corner[8];
    for (int c = 0; c < 8; ++c)
        corner[c] = {(c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z};
    const int w = 96, h = 64;
    int cases = 0;
    for (bool perspective : {false, true})
        for (double az : {0.0, 37.0, 150.0, 270.0})
            for (double el : {0.0, 40.0, -75.0}) {
                const Camera c = Camera::orbit(cube(), az, el, 0.8, perspective, 50, double(w) / h);
                const CameraRays rays(c, w, h);
                double b[4];
                ASSERT_TRUE(rays.pixel_bounds(corner, 8, b));
                int inside = 0, hits = 0;
                for (int y = 0; y < h; ++y)
                    for (int x = 0; x < w; ++x) {
                        const bool in = x >= b[0] - 1e-6 && x <= b[1] + 1e-6 && y >= b[2] - 1e-6 &&
                                        y <= b[3] + 1e-6;
                        inside += in;
                        // Orthographic rays meet the box's projection anywhere on their line.
                        if (meets_box(rays.ray(x, y), lo, hi, perspective ? 0.0 : -1e300)) {
                            ++hits;
                            EXPECT_TRUE(in) << "pixel " << x << "," << y << " az " << az << " el "
                                            << el << (perspective ? " perspective" : "");
                        }
                    }
                EXPECT_GT(hits, 0);
                EXPECT_LT(inside, w * h / 2) << "az " << az << " el " << el;
                ++cases;
            }
    EXPECT_EQ(cases, 24);
    // A point behind a perspective eye: no bound.
    const Camera c = Camera::orbit(cube(), 0, 0, 1.0, true, 40);
    const Vec3d behind[2] = {c.target, c.eye + (c.eye - c.target)};
    double b[4];
    EXPECT_FALSE(CameraRays(c, w, h).pixel_bounds(behind, 2, b));
    EXPECT_TRUE(CameraRays(c, w, h).pixel_bounds(behind, 1, b));
}

TEST(Camera, HugeAzimuthsAreWholeTurnsAway) {
    // In radians 1e308° overflows to infinity, which gave a camera of NaNs and a blank image.
    for (const double az : {1e308, -1e308, 36000000.0 + 30, 1e20}) {
        const Camera c = Camera::orbit(cube(), az, 20);
        const Camera same = Camera::orbit(cube(), std::fmod(az, 360.0), 20);
        expect_near(c.eye, same.eye);
        expect_near(c.up, same.up);
    }
    expect_near(Camera::orbit(cube(), 36000000.0 + 30, 0).eye, Camera::orbit(cube(), 30, 0).eye);
}

TEST(Camera, RejectsNonsense) {
    EXPECT_THROW(Camera::orbit(cube(), NAN, 0), Error);
    EXPECT_THROW(Camera::orbit(cube(), INFINITY, 0), Error);
    EXPECT_THROW(Camera::orbit(cube(), 0, 0, 0.0), Error);
    EXPECT_THROW(Camera::orbit(cube(), 0, 0, 1.0, true, 0.0), Error);
}

}  // namespace fathom
