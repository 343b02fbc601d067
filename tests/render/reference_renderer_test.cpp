// The oracle's own properties: background for an empty TF, analytic depth, step
// convergence, orientation, numerical safety and thread determinism.
#include <fathom/core/error.h>
#include <fathom/core/parallel.h>
#include <fathom/core/phantom.h>
#include <fathom/render/compare.h>
#include <fathom/render/reference_renderer.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

namespace fathom {

namespace {

TransferFunction opaque_above(double threshold) {
    // α jumps from 0 to 1 at the threshold: an iso-surface.
    return TransferFunction({{threshold, {1, 1, 1}, 0.0}, {threshold, {1, 1, 1}, 1.0}}, 1.0, "opaque");
}

RenderSettings small(int w = 48, int h = 48) {
    RenderSettings s;
    s.width = w;
    s.height = h;
    return s;
}

bool all_finite(const Image& img) {
    for (float v : img.rgba)
        if (!std::isfinite(v)) return false;
    return true;
}

/// Centroid (pixels) of the pixels whose alpha exceeds 0.5.
Vec3d centroid(const Image& img) {
    double sx = 0, sy = 0, n = 0;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x)
            if (img.pixel(x, y)[3] > 0.5f) {
                sx += x;
                sy += y;
                ++n;
            }
    return {n ? sx / n : -1, n ? sy / n : -1, n};
}

}  // namespace

TEST(ReferenceRenderer, TransparentTfGivesExactlyTheBackground) {
    const Volume v = make_sphere_phantom({24, 24, 24}, {1, 1, 1}, 8);
    const TransferFunction clear({{-2000, {1, 0, 0}, 0.0}, {2000, {0, 1, 0}, 0.0}});
    RenderSettings s = small();
    s.background = {0.2, 0.4, 0.6};
    s.shade = true;
    const Image img = render_reference(v, clear, Camera::orbit(v.geometry(), 30, 20), s);
    for (int y = 0; y < s.height; ++y)
        for (int x = 0; x < s.width; ++x) {
            const float* p = img.pixel(x, y);
            ASSERT_EQ(p[0], 0.2f);
            ASSERT_EQ(p[1], 0.4f);
            ASSERT_EQ(p[2], 0.6f);
            ASSERT_EQ(p[3], 0.0f);
        }
}

TEST(ReferenceRenderer, OpaqueSphereHitsAtAnalyticDepthWithinHalfAStep) {
    const double radius = 14;
    const Volume v = make_sphere_phantom({48, 48, 48}, {1, 1, 1}, radius, 1000, -1000);
    const Vec3d c = v.geometry().centre();
    for (double step : {0.5, 1.3}) {
        for (bool persp : {false, true}) {
            RenderSettings s = small(64, 64);
            s.step = {step, false};
            const Camera cam = Camera::orbit(v.geometry(), 37, 23, 1.0, persp, 35);
            std::vector<double> depth;
            render_reference(v, opaque_above(0), cam, s, nullptr, &depth);
            int checked = 0;
            for (int y = 0; y < s.height; ++y)
                for (int x = 0; x < s.width; ++x) {
                    const Ray r = cam.ray(x, y, s.width, s.height);
                    // Analytic ray/sphere intersection.
                    const Vec3d oc = r.origin - c;
                    const double b = dot(oc, r.dir), cc = dot(oc, oc) - radius * radius;
                    const double disc = b * b - cc;
                    // Skip grazing rays (within a voxel of the silhouette), where the
                    // one-voxel antialiased edge legitimately moves the surface.
                    if (disc < 0 || std::sqrt(disc) < 4.0) continue;
                    const double t = -b - std::sqrt(disc);
                    const double d = depth[size_t(y * s.width + x)];
                    ASSERT_TRUE(std::isfinite(d)) << x << "," << y;
                    // Half a step, plus 0.05 voxel for trilinear curvature error.
                    ASSERT_NEAR(d, t, 0.5 * step + 0.05) << "pixel " << x << "," << y;
                    ++checked;
                }
            EXPECT_GT(checked, 250);
        }
    }
}

TEST(ReferenceRenderer, HalvingTheStepChangesLittleWithOpacityCorrection) {
    PhantomSpec spec;
    spec.dims = {96, 72, 192};
    spec.spacing = {4, 4, 9};
    const Volume body = make_body_phantom(spec);
    for (const char* preset : {"skin", "bone", "bodybag"}) {
        const TransferFunction tf = TransferFunction::preset(preset);
        RenderSettings s = small(96, 128);
        s.step = {0.5, true};
        const Camera cam = Camera::orbit(body.geometry(), 0, 0);
        const Image coarse = render_reference(body, tf, cam, s);
        s.step = {0.25, true};
        const Image fine = render_reference(body, tf, cam, s);
        const ImageDiff d = compare_images(coarse, fine);
        EXPECT_LT(d.delta_e_rms, 0.5) << preset;
        // Without the correction the same change is visible: the test can fail.
        const Image fine_uncorrected = render_reference(
            body, TransferFunction(tf.points(), tf.reference_step_mm() * 0.5, "x"), cam, s);
        EXPECT_GT(compare_images(coarse, fine_uncorrected).delta_e_rms, d.delta_e_rms) << preset;
    }
}

TEST(ReferenceRenderer, MarkerAppearsWherePatientAnatomySays) {
    // Marker in the patient's left-anterior-superior corner.
    const Volume v = make_corner_marker_phantom({40, 40, 40}, {1, 1, 1});
    const TransferFunction tf = opaque_above(0);
    const int n = 64;
    auto where = [&](double az, double el) {
        return centroid(render_reference(v, tf, Camera::orbit(v.geometry(), az, el), small(n, n)));
    };
    const Vec3d anterior = where(0, 0);
    ASSERT_GT(anterior.z, 0);
    EXPECT_GT(anterior.x, n / 2);  // patient's left on the viewer's right
    EXPECT_LT(anterior.y, n / 2);  // superior at the top
    const Vec3d left = where(90, 0);
    EXPECT_LT(left.x, n / 2);  // from the left side, anterior is on the viewer's left
    EXPECT_LT(left.y, n / 2);
    const Vec3d superior = where(0, 90);
    EXPECT_GT(superior.x, n / 2);  // looking down at the head, patient's left on the right
    EXPECT_GT(superior.y, n / 2);  // with posterior at the top, anterior at the bottom
}

TEST(ReferenceRenderer, AnisotropicObliqueVolumeLooksRightInPatientSpace) {
    // The same ball sampled on a rotated, anisotropic grid renders the same silhouette.
    const Volume iso = make_sphere_phantom({40, 40, 40}, {1, 1, 1}, 12);
    Volume aniso = make_sphere_phantom({80, 80, 10}, {0.5, 0.5, 4}, 12);
    {
        // Rotate the grid about the ball's centre: an oblique acquisition of the same ball.
        VolumeGeometry& g = aniso.geometry();
        const Vec3d centre = g.centre();
        const double c1 = std::cos(0.5), s1 = std::sin(0.5), c2 = std::cos(0.3), s2 = std::sin(0.3);
        const Mat3 rz = Mat3::from_columns({c1, s1, 0}, {-s1, c1, 0}, {0, 0, 1});
        const Mat3 rx = Mat3::from_columns({1, 0, 0}, {0, c2, s2}, {0, -s2, c2});
        g.direction = rz * rx;
        g.origin = centre - g.direction * (Vec3d(79, 79, 9) * 0.5 * g.spacing);
    }
    const TransferFunction tf = opaque_above(0);
    const Camera cam = Camera::orbit(iso.geometry(), 0, 0, 1.2);
    const Vec3d a = centroid(render_reference(iso, tf, cam, small(64, 64)));
    Camera cam2 = cam;
    cam2.target = aniso.geometry().centre();
    cam2.eye = cam.eye - cam.target + cam2.target;
    const Vec3d b = centroid(render_reference(aniso, tf, cam2, small(64, 64)));
    EXPECT_NEAR(a.z, b.z, 0.12 * a.z);  // silhouette area (pixels)
    EXPECT_NEAR(a.x, b.x, 0.5);
    EXPECT_NEAR(a.y, b.y, 0.5);
}

TEST(ReferenceRenderer, NoNanOrInfOnHardCases) {
    const TransferFunction bone = TransferFunction::preset("bone");
    const TransferFunction step_tf = opaque_above(100);
    struct Case {
        const char* name;
        Volume vol;
    };
    std::vector<Case> cases;
    cases.push_back({"extremes", make_extremes_phantom({17, 19, 23}, 3)});
    cases.push_back({"one-voxel-thick", make_sphere_phantom({33, 31, 1}, {1, 1, 1}, 10)});
    cases.push_back({"anisotropic", make_sphere_phantom({40, 40, 6}, {0.3, 0.3, 5}, 5)});
    cases.push_back({"not-multiple-of-16", make_sphere_phantom({17, 33, 9}, {1, 1, 1}, 6)});
    for (const Case& c : cases) {
        for (const TransferFunction* tf : {&bone, &step_tf}) {
            for (bool shade : {false, true}) {
                RenderSettings s = small(24, 24);
                s.shade = shade;
                // Axis-aligned rays (0/1 directions), oblique, grazing, and inside.
                for (auto [az, el] : {std::pair{0.0, 0.0}, {90.0, 0.0}, {0.0, 90.0}, {33.0, 47.0}}) {
                    for (double stepv : {0.01, 0.5, 50.0}) {
                        s.step = {stepv, true};
                        // A step longer than the volume is across is refused (no ray would
                        // take a sample); a large one within it is a hard case.
                        if (stepv * c.vol.geometry().min_spacing() >
                            2 * c.vol.geometry().radius()) {
                            EXPECT_THROW(
                                render_reference(c.vol, *tf,
                                                 Camera::orbit(c.vol.geometry(), az, el), s),
                                Error);
                            continue;
                        }
                        const Image img =
                            render_reference(c.vol, *tf, Camera::orbit(c.vol.geometry(), az, el), s);
                        ASSERT_TRUE(all_finite(img)) << c.name << " az " << az << " step " << stepv;
                    }
                }
                s.step = {2 * c.vol.geometry().radius(), false};  // the longest step taken
                Camera inside;
                inside.eye = c.vol.geometry().centre();
                inside.target = inside.eye + Vec3d(1, 0.3, 0.2);
                inside.perspective = true;
                inside.fov_deg = 90;
                ASSERT_TRUE(all_finite(render_reference(c.vol, *tf, inside, s))) << c.name << " inside";
                s.mode = RenderMode::Mip;
                ASSERT_TRUE(all_finite(render_reference(c.vol, *tf, inside, s))) << c.name << " mip";
            }
        }
    }
}

TEST(ReferenceRenderer, BitIdenticalForOneAndTwoThreads) {
    PhantomSpec spec;
    spec.dims = {48, 40, 96};
    spec.spacing = {8, 8, 18};
    const Volume body = make_body_phantom(spec);
    RenderSettings s = small(61, 47);  // partial tiles on both axes
    s.shade = true;
    const Camera cam = Camera::orbit(body.geometry(), 20, 10, 1.0, true, 40);
    const TransferFunction tf = TransferFunction::preset("skin");
    Image one, two;
    {
        ThreadLimit t(1);
        one = render_reference(body, tf, cam, s);
    }
    {
        ThreadLimit t(2);
        two = render_reference(body, tf, cam, s);
    }
    ASSERT_EQ(one.rgba.size(), two.rgba.size());
    EXPECT_EQ(0, std::memcmp(one.rgba.data(), two.rgba.data(), one.rgba.size() * sizeof(float)));
}

TEST(ReferenceRenderer, MipShowsTheMaximum) {
    const Volume v = make_sphere_phantom({32, 32, 32}, {1, 1, 1}, 10, 500, -1000);
    const TransferFunction ramp({{-1000, {1, 1, 1}, 0.0}, {1000, {1, 1, 1}, 1.0}});
    RenderSettings s = small(32, 32);
    s.mode = RenderMode::Mip;
    const Image img = render_reference(v, ramp, Camera::orbit(v.geometry(), 0, 0, 2.0), s);
    // Through the centre the maximum is the interior value 500: α = 0.75.
    EXPECT_NEAR(img.pixel(16, 16)[3], 0.75, 0.01);
}

TEST(ReferenceRenderer, RejectsBadSettings) {
    const Volume v = make_sphere_phantom({8, 8, 8}, {1, 1, 1}, 3);
    const TransferFunction tf = TransferFunction::preset("bone");
    RenderSettings s = small();
    s.width = 0;
    EXPECT_THROW(render_reference(v, tf, Camera::orbit(v.geometry(), 0, 0), s), Error);
    s = small();
    s.step = {-1, false};
    EXPECT_THROW(render_reference(v, tf, Camera::orbit(v.geometry(), 0, 0), s), Error);
    // A step longer than the volume is across (8 mm cube: 13.9 mm) leaves every ray without a
    // sample: refused, where one just shorter is taken.
    EXPECT_THROW(StepSize({14, false}).resolve_mm(v.geometry()), Error);
    EXPECT_DOUBLE_EQ(StepSize({13, false}).resolve_mm(v.geometry()), 13);
    EXPECT_THROW(StepSize::parse("fast"), Error);
    EXPECT_DOUBLE_EQ(StepSize::parse("0.25mm").value, 0.25);
    EXPECT_TRUE(StepSize::parse("0.5vox").in_voxels);
}

}  // namespace fathom
