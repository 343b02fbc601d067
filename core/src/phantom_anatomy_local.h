#pragma once
// The body phantom's anatomy: structures of approximate signed-distance parts in "model"
// millimetres, each with concentric layers of constant HU (phantom.cpp places and paints them).
#include <fathom/core/math.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace fathom::phantom {

// ---------------------------------------------------------------------------------------------
// Materials (HU). Contrast-filled vessels deliberately overlap spongy bone, as in CT angiography.

namespace hu {
constexpr float air = -1000, gas = -950, lung = -850, plastic = -100;
constexpr float fat = -100, visceral_fat = -90, epicardial_fat = -70, sinus_fat = -80;
constexpr float skin = 30, muscle = 50, wall = 40, brain = 35, cord = 35, csf = 8;
constexpr float liver = 60, spleen = 45, kidney = 30, pancreas = 45, thyroid = 90;
constexpr float bile = 5, urine = 8, gut_fluid = 15, bowel_content = 20, feces = -30;
constexpr float vitreous = 12, blood = 45, ivc = 80, cartilage = 120, disc = 90;
constexpr float aorta = 360, artery = 320, peripheral_artery = 260, pulmonary = 300;
constexpr float lv = 380, la = 360, rv = 270, ra = 240, svc = 420, brachiocephalic_vein = 500;
constexpr float cortical = 1500, dense_cortical = 1750, skull = 1650, petrous = 1900;
constexpr float spongy = 250, vertebral_spongy = 220, diploe = 400, marrow = -20;
constexpr float enamel = 2200, metal = 6000;
}  // namespace hu

// ---------------------------------------------------------------------------------------------
// Geometry. All anatomy is built in "model" millimetres for a 1.8 m adult: x = patient left,
// y = posterior, z = superior with the soles at z = 0. The scene scales it uniformly to fit.

constexpr int kMaxLayers = 6;

/// One material of a structure: painted where the structure's distance, moved `offset` mm
/// inward, covers the voxel. `sheet` > 0 makes it a sheet that thick (mm) on the surface.
struct Layer {
    float hu;
    float offset;
    float sheet = 0;
};

enum class Shape : uint8_t { Ellipsoid, Capsule, Tube, Bag };

/// Cross-section of a tube (ellipse semi-axes a, b) or a bag (rounded rectangle half sizes).
struct TubeKey {
    float z, cx, cy, a, b;
};

struct Box {
    Vec3f lo{std::numeric_limits<float>::max(), std::numeric_limits<float>::max(),
             std::numeric_limits<float>::max()};
    Vec3f hi{-std::numeric_limits<float>::max(), -std::numeric_limits<float>::max(),
             -std::numeric_limits<float>::max()};
    void add(const Box& o) {
        lo = vmin(lo, o.lo);
        hi = vmax(hi, o.hi);
    }
    bool empty() const { return lo.x > hi.x; }
};

/// A primitive with an approximate signed distance (negative inside), in model mm.
struct Part {
    Shape shape = Shape::Ellipsoid;
    Vec3f c{};             ///< ellipsoid centre, capsule start
    Vec3f e{};             ///< capsule end
    Vec3f r{1, 1, 1};      ///< ellipsoid semi-axes along its local axes
    float ra = 0, rb = 0;  ///< capsule radii at c and e
    std::array<Vec3f, 3> rot{Vec3f{1, 0, 0}, Vec3f{0, 1, 0}, Vec3f{0, 0, 1}};  ///< world→local
    bool axis_aligned = true;
    std::vector<TubeKey> keys;  ///< tube and bag cross-sections, increasing z
    float corner = 0;           ///< bag corner radius, as a fraction of min(half sizes)
    bool cut = false;           ///< keep only dot(cut_n, p) <= cut_o
    Vec3f cut_n{};
    float cut_o = 0;
    std::array<float, kMaxLayers> off{};  ///< layer offsets for this part (mm)
    Box box;                              ///< model bounds, no margin
};

struct Structure {
    std::string name;
    std::vector<Layer> layers;
    std::vector<Part> parts;
    Box box;
};

struct Pt {
    float x, y, z, r;
};
struct AnatomyHandles {
    size_t bag = 0;    ///< structure index of the body bag
    size_t metal = 0;  ///< structure index of the metal fragment
};

struct Anatomy {
    std::vector<Structure> structures;
    AnatomyHandles handles;
    Box bounds;  ///< of everything, bag included (model mm)
};

/// The cross-section keys' ellipse at height z (linear between keys, clamped at the ends).
TubeKey interpolate(const std::vector<TubeKey>& keys, float z);
/// A part's model bounds, without margin.
Box part_box(const Part& p);
/// The xy bounds of a part's cross-section at height z (conservative), or an empty box.
Box section_box(const Part& p, float z);
/// The whole body, the bag and the metal fragment, with their bounds.
Anatomy build_anatomy();

}  // namespace fathom::phantom
