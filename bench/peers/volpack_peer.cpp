// VolPack (Lacroute and Levoy's shear-warp renderer, Debian's libvolpack1) on fathom's scene:
// the orbit framing of `fathom render --frames orbit:N` (Camera::orbit, orthographic), the TF of
// a fathom preset or .json file, fathom's Blinn-Phong weights with a headlight (ambient 0.3,
// diffuse 0.7, specular 0.25, shininess 32, two-sided), opacity per 1 mm corrected to the
// smallest voxel spacing, and early termination at 0.99. A developer's benchmark beside
// ANCHORS.md's VolPack figures, run by bench/peers/render_peers.py --volpack; never a test.
//
// What VolPack itself fixes (ANCHORS.md): one sample per slice along the principal axis, voxels
// classified in 256 bins of the volume's range (16 HU for a CT of -1024..3071), opacity and
// colour in 8 bits, orthographic views only, scanlines of at most 1024 voxels, and a
// classification pass (vpClassifyVolume, timed apart) after every TF change. Normals are
// VolPack's 13-bit codes of central differences of the stored int16 values in mm (better than
// vpVolumeNormals' 8-bit differences, so VolPack's shading is not handicapped here).
//
//   volpack_peer VOLUME --tf bone --size 512 --views 36 -o DIR [--save 0,9,18,27] [--unshaded]
//
// writes DIR/volpack_NNN.png for the saved views (sRGB, like fathom's PNGs) and prints one JSON
// object: the classification, normal and per-frame times in ms.
#include <fathom/core/camera.h>
#include <fathom/core/error.h>
#include <fathom/core/image.h>
#include <fathom/core/transfer_function.h>
#include <fathom/core/volume_io.h>

#include <volpack.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

namespace {

using fathom::Vec3d;

/// One voxel as VolPack reads it: field 0 the normal code, field 1 the classification bin.
struct Voxel {
    uint16_t normal;
    uint8_t bin;
    uint8_t pad;
};

constexpr int kNormalField = 0, kBinField = 1, kBins = 256;
/// Materials: the TF colour's red, green and blue (weights from the bin), and the white
/// specular highlight (weight 1), so that colour = c·(0.3 + 0.7·n·l) + 0.25·(n·h)^32 as in
/// fathom's renderers.
constexpr int kMaterials = 4;
constexpr double kAmbient = 0.3, kDiffuse = 0.7, kSpecular = 0.25, kShininess = 32;

double ms_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// Fails with VolPack's message for `what` unless r is VP_OK.
void check(vpContext* vpc, vpResult r, const char* what) {
    if (r != VP_OK)
        throw fathom::Error(fathom::ErrorCode::Unsupported, std::string("VolPack ") + what + ": " +
                                                                vpGetErrorString(vpGetError(vpc)));
}

/// The VolPack voxels of `v`: bins over the physical range and normal codes of its gradient.
std::vector<Voxel> make_voxels(const fathom::Volume& v, double lo, double bin_width) {
    const auto& g = v.geometry();
    const int nx = g.dims.x, ny = g.dims.y, nz = g.dims.z;
    // Physical values once, as floats (exact for 16-bit stored values with a whole slope and
    // intercept, and half the memory of doubles for a 512³ volume).
    std::vector<float> phys(v.voxel_count());
    for (size_t n = 0; n < phys.size(); ++n) phys[n] = float(v.rescale.to_physical(v.stored(n)));
    std::vector<Voxel> out(v.voxel_count());
    const auto at = [&](int i, int j, int k) {
        i = std::clamp(i, 0, nx - 1);
        j = std::clamp(j, 0, ny - 1);
        k = std::clamp(k, 0, nz - 1);
        return phys[v.index(i, j, k)];
    };
    for (int k = 0; k < nz; ++k)
        for (int j = 0; j < ny; ++j)
            for (int i = 0; i < nx; ++i) {
                const size_t n = v.index(i, j, k);
                const double gx = (at(i + 1, j, k) - at(i - 1, j, k)) / (2 * g.spacing.x),
                             gy = (at(i, j + 1, k) - at(i, j - 1, k)) / (2 * g.spacing.y),
                             gz = (at(i, j, k + 1) - at(i, j, k - 1)) / (2 * g.spacing.z);
                const double len = std::sqrt(gx * gx + gy * gy + gz * gz);
                Voxel& o = out[n];
                o.normal = len > 1e-9 ? uint16_t(vpNormalIndex(gx / len, gy / len, gz / len)) : 0;
                o.bin = uint8_t(std::clamp(std::lround((phys[n] - lo) / bin_width), 0L, 255L));
                o.pad = 0;
            }
    return out;
}

/// Row-major 4×4 for vpSetMatrix.
void set_matrix(vpContext* vpc, int which, const double m[4][4]) {
    vpMatrix4 vm;
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) vm[r][c] = m[r][c];
    check(vpc, vpCurrentMatrix(vpc, which), "vpCurrentMatrix");
    check(vpc, vpSetMatrix(vpc, vm), "vpSetMatrix");
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"VolPack (shear-warp) on fathom's orbit scene, for render_peers.py"};
    std::string path, tf_name = "bone", out_dir;
    std::vector<int> save;
    int size = 512, views = 36;
    app.add_option("VOLUME", path, "Volume file (fathom unpack's NRRD, or any fathom reads)")
        ->required();
    app.add_option("--tf", tf_name, "A fathom TF preset or .json file");
    app.add_option("--size", size, "Image width and height")->check(CLI::Range(16, 4096));
    app.add_option("--views", views, "Views in the orbit")->check(CLI::Range(1, 3600));
    app.add_option("-o,--output", out_dir, "Folder for the saved views")->required();
    app.add_option("--save", save, "Views to write as PNG, e.g. 0,9,18,27 (default: none)")
        ->delimiter(',')
        ->check(CLI::Range(0, 3599));
    bool unshaded = false;
    app.add_flag("--unshaded", unshaded, "The TF colour alone (ambient 1, no diffuse or specular)");
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e) == 0 ? 0 : 2;  // usage errors exit 2, as fathom's do
    }
    try {
        const fathom::TransferFunction tf = fathom::TransferFunction::load(tf_name);
        // The peer links fathom_core only, whose readers take plain volumes.
        FATHOM_THROW_IF(std::filesystem::path(path).extension() == ".fvb", Unsupported,
                        "%s: a .fvb; give the peer `fathom unpack %s --level 16 -o FILE.nrrd`'s "
                        "output (render_peers.py does)",
                        path.c_str(), path.c_str());
        const fathom::Volume v = fathom::read_volume(path);
        const auto& g = v.geometry();
        const Vec3d dims(g.dims.x, g.dims.y, g.dims.z);
        for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b)
                FATHOM_THROW_IF(std::abs(g.direction(a, b) - (a == b ? 1.0 : 0.0)) > 1e-9,
                                Unsupported,
                                "%s: its index axes are not the patient axes; the peer supports "
                                "only those (resample it first)",
                                path.c_str());
        FATHOM_THROW_IF(std::max({g.dims.x, g.dims.y, g.dims.z}) > VP_MAX_VOLUME_DIM, Unsupported,
                        "%s: %dx%dx%d: VolPack renders scanlines of at most %d voxels",
                        path.c_str(), g.dims.x, g.dims.y, g.dims.z, VP_MAX_VOLUME_DIM);
        for (const int f : save)
            FATHOM_THROW_IF(f >= views, InvalidArgument,
                            "--save: view %d is past the orbit's last (%d); give views below "
                            "--views",
                            f, views - 1);
        std::filesystem::create_directories(out_dir);

        // Classification bins over the physical range.
        const auto [lo, hi] = v.physical_range();
        const double bin_width = std::max(hi - lo, 1.0) / (kBins - 1);
        auto t0 = std::chrono::steady_clock::now();
        std::vector<Voxel> voxels = make_voxels(v, lo, bin_width);
        const double normals_ms = ms_since(t0);

        vpContext* vpc = vpCreateContext();
        check(vpc, vpSetVolumeSize(vpc, g.dims.x, g.dims.y, g.dims.z), "vpSetVolumeSize");
        check(vpc, vpSetVoxelSize(vpc, sizeof(Voxel), 2, 2, 1), "vpSetVoxelSize");
        check(vpc, vpSetVoxelField(vpc, kNormalField, 2, 0, VP_NORM_MAX), "vpSetVoxelField");
        check(vpc, vpSetVoxelField(vpc, kBinField, 1, 2, kBins - 1), "vpSetVoxelField");
        const int sx = int(sizeof(Voxel)), sy = sx * g.dims.x, sz = sy * g.dims.y;
        check(vpc,
              vpSetRawVoxels(vpc, voxels.data(), int(voxels.size() * sizeof(Voxel)), sx, sy, sz),
              "vpSetRawVoxels");

        // Opacity per voxel: the TF's α per reference step, corrected to one slice of the
        // smallest spacing (VolPack corrects it further for the view's shear).
        static float opacity[kBins], weights[kBins][kMaterials];
        const double exponent = g.min_spacing() / tf.reference_step_mm();
        for (int b = 0; b < kBins; ++b) {
            const fathom::Rgba c = tf.evaluate(lo + b * bin_width);
            opacity[b] = float(c.a >= 1 ? 1.0 : 1.0 - std::pow(1.0 - c.a, exponent));
            weights[b][0] = float(c.r);
            weights[b][1] = float(c.g);
            weights[b][2] = float(c.b);
            weights[b][3] = 1.0f;
        }
        check(vpc, vpSetClassifierTable(vpc, 0, kBinField, opacity, sizeof(opacity)),
              "vpSetClassifierTable");
        check(vpc, vpSetd(vpc, VP_MIN_VOXEL_OPACITY, 0.5 / VP_OPACITY_MAX), "vpSetd");
        check(vpc, vpSetd(vpc, VP_MAX_RAY_OPACITY, 0.99), "vpSetd");
        static float shade[VP_NORM_MAX + 1][kMaterials][3];
        check(vpc,
              vpSetLookupShader(vpc, 3, kMaterials, kNormalField, &shade[0][0][0], sizeof(shade),
                                kBinField, &weights[0][0], sizeof(weights)),
              "vpSetLookupShader");
        for (int m = 0; m < kMaterials; ++m) {
            const double ch[3] = {m == 0 ? 1.0 : 0.0, m == 1 ? 1.0 : 0.0, m == 2 ? 1.0 : 0.0};
            const double s = m == 3 && !unshaded ? kSpecular : 0.0;
            const double ambient = unshaded ? 1.0 : kAmbient, diffuse = unshaded ? 0.0 : kDiffuse;
            check(vpc,
                  vpSetMaterial(vpc, VP_MATERIAL0 + m, VP_AMBIENT, VP_BOTH_SIDES, ambient * ch[0],
                                ambient * ch[1], ambient * ch[2]),
                  "vpSetMaterial");
            check(vpc,
                  vpSetMaterial(vpc, VP_MATERIAL0 + m, VP_DIFFUSE, VP_BOTH_SIDES, diffuse * ch[0],
                                diffuse * ch[1], diffuse * ch[2]),
                  "vpSetMaterial");
            check(vpc, vpSetMaterial(vpc, VP_MATERIAL0 + m, VP_SPECULAR, VP_BOTH_SIDES, s, s, s),
                  "vpSetMaterial");
            check(
                vpc,
                vpSetMaterial(vpc, VP_MATERIAL0 + m, VP_SHINYNESS, VP_BOTH_SIDES, kShininess, 0, 0),
                "vpSetMaterial");
        }
        // The headlight: world +z is toward the viewer (vpShadeTable's viewpoint).
        check(vpc, vpCurrentMatrix(vpc, VP_MODEL), "vpCurrentMatrix");
        check(vpc, vpIdentityMatrix(vpc), "vpIdentityMatrix");
        check(vpc, vpSetLight(vpc, VP_LIGHT0, VP_DIRECTION, 0, 0, 1), "vpSetLight");
        check(vpc, vpSetLight(vpc, VP_LIGHT0, VP_COLOR, 1, 1, 1), "vpSetLight");
        check(vpc, vpEnable(vpc, VP_LIGHT0, 1), "vpEnable");
        check(vpc, vpEnable(vpc, VP_LIGHT_BOTH_SIDES, 1), "vpEnable");

        t0 = std::chrono::steady_clock::now();
        check(vpc, vpClassifyVolume(vpc), "vpClassifyVolume");
        const double classify_ms = ms_since(t0);

        std::vector<unsigned char> pixels(size_t(size) * size_t(size) * 3);
        check(vpc, vpSetImage(vpc, pixels.data(), size, size, size * 3, VP_RGB), "vpSetImage");
        const double identity[4][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};
        set_matrix(vpc, VP_VIEW, identity);
        set_matrix(vpc, VP_PROJECT, identity);
        const int maxdim = std::max({g.dims.x, g.dims.y, g.dims.z});
        std::vector<double> frames_ms;
        for (int f = 0; f < views; ++f) {
            const fathom::Camera cam = fathom::Camera::orbit(g, 360.0 * f / views, 0);
            const Vec3d forward = fathom::normalize(cam.target - cam.eye);
            const Vec3d right = fathom::normalize(fathom::cross(forward, cam.up));
            const Vec3d up = fathom::cross(right, forward);
            // World axes: right, up, toward the eye. The normals are in patient axes, so the
            // shade table sees the rotation alone.
            const Vec3d rows[3] = {right, up, forward};
            double rot[4][4] = {};
            for (int r = 0; r < 3; ++r) {
                rot[r][0] = rows[r].x;
                rot[r][1] = rows[r].y;
                rot[r][2] = rows[r].z;
            }
            rot[3][3] = 1;
            // VolPack's object space: voxel i at (i - n/2) / maxdim. Patient p = origin +
            // spacing·i; world = R·(p - target); clip = world / half extents.
            const double half[3] = {cam.view_height_mm / 2, cam.view_height_mm / 2, g.radius() * 2};
            double model[4][4] = {};
            for (int r = 0; r < 3; ++r) {
                double t = 0;
                for (int a = 0; a < 3; ++a) {
                    const double o = g.origin[a] + g.spacing[a] * dims[a] * 0.5 - cam.target[a];
                    model[r][a] = rows[r][a] * g.spacing[a] * maxdim / half[r];
                    t += rows[r][a] * o;
                }
                model[r][3] = t / half[r];
            }
            model[3][3] = 1;
            // VolPack's warp puts pixel x's centre where fathom has x + 1/2 (on y they agree):
            // half a pixel to the left, which was measured to lower ΔE against fathom's
            // reference from 4.77 to 4.45 (LIDC bone, 512², anterior).
            model[0][3] -= 1.0 / size;
            const auto t1 = std::chrono::steady_clock::now();
            set_matrix(vpc, VP_MODEL, rot);
            check(vpc, vpShadeTable(vpc), "vpShadeTable");
            set_matrix(vpc, VP_MODEL, model);
            check(vpc, vpRenderClassifiedVolume(vpc), "vpRenderClassifiedVolume");
            frames_ms.push_back(ms_since(t1));
            if (std::find(save.begin(), save.end(), f) == save.end()) continue;
            // VolPack's rows run bottom to top; its values are linear intensities.
            fathom::Image img(size, size);
            for (int y = 0; y < size; ++y)
                for (int x = 0; x < size; ++x) {
                    const unsigned char* s = &pixels[(size_t(size - 1 - y) * size + x) * 3];
                    float* d = img.pixel(x, y);
                    for (int c = 0; c < 3; ++c) d[c] = s[c] / 255.0f;
                    d[3] = 1;
                }
            char name[32];
            std::snprintf(name, sizeof name, "volpack_%03d.png", f);
            fathom::write_image((std::filesystem::path(out_dir) / name).string(), img);
        }
        vpDestroyContext(vpc);
        nlohmann::json j;
        j["peer"] = "VolPack 1.0b3 (Debian libvolpack1), one thread";
        j["normals_ms"] = normals_ms;
        j["classify_ms"] = classify_ms;
        j["frames_ms"] = frames_ms;
        j["bin_width"] = bin_width;
        j["bins_from"] = lo;
        std::cout << j.dump() << "\n";
    } catch (const std::exception& e) {
        std::cerr << "volpack_peer: " << e.what() << "\n";
        return 1;
    }
    return 0;
}
