// The body phantom's anatomy (phantom_anatomy_local.h): each structure of the 1.8 m adult,
// built from ellipsoids, capsules, tubes and a bag in model millimetres.
#include "phantom_anatomy_local.h"

#include <fathom/core/error.h>

#include <algorithm>
#include <cmath>
#include <utility>

namespace fathom::phantom {

namespace {

inline Vec3f mirror(Vec3f p, float side) {
    return {p.x * side, p.y, p.z};
}

}  // namespace

TubeKey interpolate(const std::vector<TubeKey>& keys, float z) {
    if (z <= keys.front().z) return keys.front();
    if (z >= keys.back().z) return keys.back();
    size_t n = 1;
    while (keys[n].z < z) ++n;
    const TubeKey& a = keys[n - 1];
    const TubeKey& b = keys[n];
    const float t = (z - a.z) / (b.z - a.z);
    auto l = [t](float u, float v) { return u + (v - u) * t; };
    return {z, l(a.cx, b.cx), l(a.cy, b.cy), l(a.a, b.a), l(a.b, b.b)};
}

Box part_box(const Part& p) {
    Box b;
    switch (p.shape) {
        case Shape::Ellipsoid: {
            Vec3f h;
            for (int a = 0; a < 3; ++a) {
                float s = 0;
                for (int j = 0; j < 3; ++j)
                    s += (p.rot[size_t(j)][a] * p.r[j]) * (p.rot[size_t(j)][a] * p.r[j]);
                h[a] = std::sqrt(s);
            }
            b.lo = p.c - h;
            b.hi = p.c + h;
            break;
        }
        case Shape::Capsule: {
            const float r = std::max(p.ra, p.rb);
            const Vec3f rr{r, r, r};
            b.lo = vmin(p.c, p.e) - rr;
            b.hi = vmax(p.c, p.e) + rr;
            break;
        }
        case Shape::Tube:
        case Shape::Bag:
            for (const TubeKey& k : p.keys) {
                Box kb;
                kb.lo = {k.cx - k.a, k.cy - k.b, k.z};
                kb.hi = {k.cx + k.a, k.cy + k.b, k.z};
                b.add(kb);
            }
            break;
    }
    return b;
}

/// The xy bounds of a part's cross-section at height z (conservative), or an empty box.
Box section_box(const Part& p, float z) {
    Box b;
    if (z < p.box.lo.z || z > p.box.hi.z) return b;
    if (p.shape == Shape::Tube || p.shape == Shape::Bag) {
        const TubeKey k = interpolate(p.keys, z);
        b.lo = {k.cx - k.a, k.cy - k.b, z};
        b.hi = {k.cx + k.a, k.cy + k.b, z};
    } else if (p.shape == Shape::Ellipsoid && p.axis_aligned) {
        const float t = (z - p.c.z) / p.r.z;
        const float s = std::sqrt(std::max(0.0f, 1 - t * t));
        b.lo = {p.c.x - p.r.x * s, p.c.y - p.r.y * s, z};
        b.hi = {p.c.x + p.r.x * s, p.c.y + p.r.y * s, z};
    } else {
        b = p.box;
    }
    return b;
}

namespace {

// ---------------------------------------------------------------------------------------------
// Building the anatomy.

class AnatomyBuilder {
  public:
    /// Starts a new structure; it is painted over every structure begun before it.
    void begin(std::string name, std::vector<Layer> layers) {
        FATHOM_CHECK(!layers.empty() && layers.size() <= size_t(kMaxLayers));
        m_structures.push_back({std::move(name), std::move(layers), {}, {}});
    }

    Part& ellipsoid(Vec3f c, Vec3f r) {
        Part& p = add(Shape::Ellipsoid);
        p.c = c;
        p.r = r;
        return p;
    }

    /// An ellipsoid with semi-axes r along u, along v made orthogonal to u, and along u × v.
    Part& oriented(Vec3f c, Vec3f u, Vec3f v, Vec3f r) {
        Part& p = ellipsoid(c, r);
        u = normalize(u);
        Vec3f w = normalize(cross(u, v));
        v = cross(w, u);
        p.rot = {u, v, w};
        p.axis_aligned = false;
        return p;
    }

    Part& capsule(Vec3f a, Vec3f b, float ra, float rb) {
        Part& p = add(Shape::Capsule);
        p.c = a;
        p.e = b;
        p.ra = ra;
        p.rb = rb;
        return p;
    }

    /// Capsules joining consecutive points (x mirrored by `side`), tapering between radii.
    void chain(const std::vector<Pt>& pts, float side = 1) {
        for (size_t n = 1; n < pts.size(); ++n) {
            const Pt& a = pts[n - 1];
            const Pt& b = pts[n];
            capsule({a.x * side, a.y, a.z}, {b.x * side, b.y, b.z}, a.r, b.r);
        }
    }

    /// A vertical tube of elliptic cross-sections with flat ends at the first and last key.
    Part& tube(std::vector<TubeKey> keys, float side = 1) {
        Part& p = add(Shape::Tube);
        for (TubeKey& k : keys) k.cx *= side;
        p.keys = std::move(keys);
        return p;
    }

    Structure& current() { return m_structures.back(); }
    std::vector<Structure>& structures() { return m_structures; }

  private:
    Part& add(Shape shape) {
        Structure& s = m_structures.back();
        s.parts.emplace_back();
        Part& p = s.parts.back();
        p.shape = shape;
        for (size_t l = 0; l < s.layers.size(); ++l) p.off[l] = s.layers[l].offset;
        return p;
    }

    std::vector<Structure> m_structures;
};

std::vector<Layer> bone(float cortical, float spongy, float shell) {
    return {{cortical, 0}, {spongy, shell}};
}

/// The vertebral column: where each vertebral body sits.
struct Vertebra {
    float z, h, a, b, canal, spinous, transverse;
};

float spine_y(float z) {
    // Sagittal curve of the vertebral body centres: cervical lordosis, thoracic kyphosis,
    // lumbar lordosis.
    static const float zs[] = {990, 1030, 1100, 1170, 1250, 1330, 1400, 1460, 1500, 1550, 1600};
    static const float ys[] = {25, 18, 25, 35, 42, 40, 32, 22, 15, 10, 12};
    constexpr int n = 11;
    if (z <= zs[0]) return ys[0];
    for (int i = 1; i < n; ++i)
        if (z <= zs[i])
            return ys[i - 1] + (ys[i] - ys[i - 1]) * (z - zs[i - 1]) / (zs[i] - zs[i - 1]);
    return ys[n - 1];
}

std::vector<Vertebra> vertebrae() {
    std::vector<Vertebra> v;
    v.push_back({1592, 9, 14, 9, 9, 6, 30});  // C1
    for (int i = 2; i <= 7; ++i) {
        const float t = float(i - 2);
        v.push_back({1592 - 17.0f * float(i - 1), 12.5f + 0.3f * t, 15 + 0.8f * t, 11 + 0.5f * t, 8,
                     12 + 2.4f * t, 24});
    }
    for (int i = 1; i <= 12; ++i) {
        const float t = float(i - 1);
        v.push_back({1468 - 27.1f * t, 17 + 0.6f * t, 19 + 0.6f * t, 15 + 0.5f * t, 7, 22, 28});
    }
    for (int i = 1; i <= 5; ++i) {
        const float t = float(i - 1);
        v.push_back({1138 - 33.0f * t, 26, 26 + 0.5f * t, 20 + 0.3f * t, 10, 20,
                     34 + (i == 3 ? 6.0f : 0.0f)});
    }
    return v;
}

/// Index of the first thoracic vertebra in vertebrae().
constexpr int kT1 = 7;

void build_body(AnatomyBuilder& b) {
    // Skin, subcutaneous fat and muscle: one union of body parts, each with its own fat.
    b.begin("body", {{hu::skin, 0}, {hu::fat, 2}, {hu::muscle, 16}});
    auto fat = [](Part& p, float fat_mm) { p.off[2] = 2 + fat_mm; };
    fat(b.tube({{840, 0, 5, 150, 100},
                {880, 0, 5, 172, 112},
                {930, 0, 3, 178, 115},
                {1000, 0, 0, 160, 112},
                {1060, 0, -2, 150, 110},
                {1130, 0, -2, 158, 112},
                {1200, 0, 0, 166, 118},
                {1300, 0, 0, 172, 120},
                {1400, 0, 2, 172, 116},
                {1450, 0, 5, 162, 105},
                {1480, 0, 8, 128, 82},
                {1500, 0, 10, 85, 65}}),
        14);
    fat(b.tube({{1470, 0, 10, 62, 64}, {1540, 0, 10, 56, 62}, {1600, 0, 12, 58, 64}}), 8);
    fat(b.ellipsoid({0, 8, 1690}, {78, 100, 115}), 4);
    fat(b.ellipsoid({0, -40, 1605}, {60, 55, 60}), 5);
    fat(b.capsule({0, -92, 1665}, {0, -106, 1635}, 11, 11), 3);
    for (float side : {1.0f, -1.0f}) {
        fat(b.ellipsoid(mirror({185, 10, 1440}, side), {55, 60, 55}), 10);
        fat(b.tube({{870, 221, 0, 22, 32},
                    {880, 221, 0, 23, 33},
                    {1000, 218, 5, 33, 40},
                    {1130, 215, 14, 38, 42},
                    {1300, 212, 12, 42, 46},
                    {1430, 205, 10, 46, 52}},
                   side),
            7);
        fat(b.ellipsoid(mirror({221, -2, 778}, side), {16, 45, 88}), 3);
        fat(b.tube({{55, 88, 8, 30, 36},
                    {90, 86, 5, 32, 38},
                    {200, 86, 10, 40, 44},
                    {330, 87, 12, 52, 56},
                    {440, 88, 8, 50, 54},
                    {500, 88, 5, 52, 55},
                    {600, 90, 3, 62, 64},
                    {720, 92, 0, 74, 76},
                    {820, 95, 0, 84, 86},
                    {870, 97, 0, 86, 88}},
                   side),
            9);
        fat(b.ellipsoid(mirror({88, -78, 40}, side), {42, 122, 36}), 4);
    }
}

/// The body bag: a plastic sheet around the whole body with an air gap, following the body's
/// outline smoothed over ±150 mm of height (a bag drapes; it does not follow the neck).
void build_bag(AnatomyBuilder& b, const Structure& body) {
    constexpr float gap = 18, back_gap = 10, window = 150, step = 10;
    float z_lo = std::numeric_limits<float>::max(), z_hi = -z_lo;
    for (const Part& p : body.parts) {
        z_lo = std::min(z_lo, p.box.lo.z);
        z_hi = std::max(z_hi, p.box.hi.z);
    }
    std::vector<Box> rows;
    for (float z = z_lo; z <= z_hi + step; z += step) {
        Box s;
        for (const Part& p : body.parts) {
            const Box pb = section_box(p, std::min(z, z_hi));
            if (!pb.empty()) s.add(pb);
        }
        rows.push_back(s);
    }
    std::vector<TubeKey> keys;
    const int half = int(window / step);
    for (int n = 0; n < int(rows.size()); ++n) {
        Box s;
        for (int m = std::max(0, n - half); m <= std::min(int(rows.size()) - 1, n + half); ++m)
            if (!rows[size_t(m)].empty()) s.add(rows[size_t(m)]);
        const float hx = std::max(std::abs(s.lo.x), std::abs(s.hi.x)) + gap;
        const float y0 = s.lo.y - gap, y1 = s.hi.y + back_gap;
        keys.push_back({z_lo + float(n) * step, 0, 0.5f * (y0 + y1), hx, 0.5f * (y1 - y0)});
    }
    keys.front().z = z_lo - gap;
    keys.back().z = std::max(keys.back().z, z_hi) + gap;
    b.begin("bag", {{hu::plastic, 0, 1.5f}});
    Part& p = b.tube(std::move(keys));
    p.shape = Shape::Bag;
    p.corner = 0.45f;
}

void build_thorax(AnatomyBuilder& b) {
    b.begin("lungs", {{hu::lung, 0}});
    for (float side : {-1.0f, 1.0f}) {
        // The bases reach lowest posteriorly (the costophrenic recesses); the domes of the
        // diaphragm, painted next, cut them from below.
        b.tube({{1100, 92, 40, 42, 42},
                {1150, 85, 22, 58, 70},
                {1200, 80, 8, 62, 84},
                {1250, 78, 0, 62, 88},
                {1350, 70, 5, 56, 80},
                {1410, 55, 15, 38, 55},
                {1445, 42, 20, 18, 22},
                {1458, 40, 22, 6, 6}},
               side);
    }
    // The abdominal cavity and the diaphragm domes, painted over the lung bases.
    b.begin("abdominal_cavity", {{hu::muscle, 0}, {hu::visceral_fat, 4}});
    b.tube({{870, 0, -10, 80, 55},
            {920, 0, -12, 130, 80},
            {1000, 0, -12, 128, 82},
            {1060, -3, -10, 122, 80},
            {1120, -5, -8, 128, 84},
            {1150, -5, -5, 128, 84}});
    b.ellipsoid({-55, -5, 1120}, {80, 80, 88});
    b.ellipsoid({55, 0, 1110}, {78, 78, 80});

    b.begin("mediastinum", {{hu::epicardial_fat, 0}});
    b.tube({{1190, 10, -40, 55, 55},
            {1300, 5, -30, 40, 65},
            {1400, 0, -10, 28, 55},
            {1450, 0, 0, 22, 40},
            {1460, 0, 0, 10, 20}});

    b.begin("heart", {{hu::epicardial_fat, 0}, {hu::muscle - 5, 3}});
    b.oriented({22, -38, 1250}, {0.75f, -0.45f, -0.5f}, {0, 0, 1}, {62, 50, 45});
    b.begin("right_atrium", {{hu::ra, 0}});
    b.ellipsoid({-22, -38, 1262}, {17, 17, 22});
    b.begin("right_ventricle", {{hu::rv, 0}});
    b.ellipsoid({8, -66, 1240}, {24, 11, 20});
    b.begin("left_atrium", {{hu::la, 0}});
    b.ellipsoid({14, -14, 1272}, {20, 12, 15});
    b.begin("left_ventricle", {{hu::lv, 0}});
    b.oriented({40, -42, 1236}, {0.75f, -0.45f, -0.5f}, {0, 0, 1}, {30, 18, 17});
}

void build_vessels(AnatomyBuilder& b) {
    b.begin("ivc", {{hu::ivc, 0}});
    b.chain({{-20, 0, 940, 10},
             {-25, -5, 1050, 11},
             {-28, 0, 1150, 12},
             {-26, -25, 1225, 12},
             {-22, -36, 1255, 11}});
    b.begin("svc", {{hu::svc, 0}});
    b.chain({{-24, -30, 1405, 9}, {-25, -34, 1275, 10}});
    b.begin("brachiocephalic_vein", {{hu::brachiocephalic_vein, 0}});
    b.chain({{60, -48, 1445, 6}, {10, -48, 1430, 6.5f}, {-22, -32, 1410, 8}});

    b.begin("pulmonary_arteries", {{hu::pulmonary, 0}});
    b.chain({{10, -72, 1262, 12}, {14, -55, 1318, 13}});
    for (float side : {1.0f, -1.0f}) {
        b.chain({{14, -55, 1318, 11}, {45 * side, -20, 1328, 10}, {65 * side, 2, 1318, 8}});
        // Lobar and segmental branches fanning out from the hilum.
        const Vec3f hilum{65 * side, 2, 1318};
        const Vec3f tips[] = {{95, -40, 1390}, {110, 30, 1380},  {120, -50, 1280},
                              {125, 45, 1250}, {105, -10, 1200}, {90, 60, 1180}};
        for (const Vec3f& t : tips) {
            const Vec3f tip{t.x * side, t.y, t.z};
            const Vec3f mid = (hilum + tip) * 0.5f + Vec3f{0, 0, 5};
            b.chain({{hilum.x, hilum.y, hilum.z, 6},
                     {mid.x, mid.y, mid.z, 4},
                     {tip.x, tip.y, tip.z, 2}});
        }
    }

    b.begin("aorta", {{hu::aorta, 0}});
    b.chain({{10, -38, 1262, 13},
             {4, -42, 1310, 15},
             {1, -38, 1370, 15},
             {6, -25, 1405, 13},
             {18, 0, 1412, 12},
             {28, 18, 1395, 12},
             {30, 20, 1340, 12},
             {28, 18, 1250, 11.5f},
             {22, 10, 1170, 11},
             {12, -5, 1120, 10.5f},
             {8, -12, 1040, 10}});

    b.begin("arteries", {{hu::artery, 0}});
    // Arch branches: brachiocephalic trunk, carotids, subclavians.
    b.chain({{2, -30, 1405, 7}, {-12, -25, 1440, 7}});
    b.chain({{-12, -25, 1440, 4.5f}, {-25, -12, 1490, 4}, {-28, -2, 1560, 4}, {-25, 10, 1612, 3}});
    b.chain({{10, -20, 1410, 4.5f}, {25, -12, 1470, 4}, {28, -2, 1560, 4}, {25, 10, 1612, 3}});
    b.chain(
        {{-12, -25, 1440, 4.5f}, {-50, -8, 1462, 4.5f}, {-110, 0, 1456, 4}, {-170, 15, 1420, 4}});
    b.chain({{22, 8, 1408, 4.5f}, {50, -8, 1462, 4.5f}, {110, 0, 1456, 4}, {170, 15, 1420, 4}});
    // Abdominal branches: celiac trunk, hepatic, splenic, SMA, renals.
    b.chain({{8, -20, 1140, 3.5f}, {5, -35, 1150, 3.5f}, {-40, -30, 1150, 2.5f}});
    b.chain({{5, -35, 1150, 3}, {40, -10, 1140, 2.5f}, {72, 22, 1132, 2.5f}});
    b.chain({{8, -22, 1115, 3.5f}, {5, -48, 1080, 3}, {0, -55, 980, 2.5f}});
    b.chain({{8, -10, 1085, 3.5f}, {52, 30, 1062, 3}});
    b.chain({{8, -10, 1080, 3.5f}, {-52, 30, 1048, 3}});
    for (float side : {1.0f, -1.0f}) {
        // Common and external iliac arteries.
        b.chain(
            {{8 * side, -12, 1040, 8}, {45, -5, 975, 7}, {70, -25, 920, 6.5f}, {85, -40, 870, 6}},
            side);
    }
    b.begin("peripheral_arteries", {{hu::peripheral_artery, 0}});
    for (float side : {1.0f, -1.0f}) {
        b.chain({{85, -40, 870, 6},
                 {88, -30, 780, 5},
                 {88, -10, 650, 4.5f},
                 {86, 20, 560, 4},
                 {86, 45, 500, 4},
                 {86, 30, 420, 3},
                 {86, 10, 250, 2.5f},
                 {85, 0, 110, 2}},
                side);
        b.chain(
            {{170, 15, 1420, 4}, {205, 0, 1330, 3.5f}, {215, -10, 1140, 3}, {220, -5, 950, 2.5f}},
            side);
    }
}

void build_neck_and_airways(AnatomyBuilder& b) {
    b.begin("esophagus", {{hu::wall, 0}});
    b.chain({{0, -6, 1530, 6},
             {3, 0, 1460, 8},
             {8, 5, 1400, 9},
             {12, 12, 1340, 9},
             {15, 10, 1230, 9},
             {25, -10, 1175, 9},
             {40, -30, 1150, 9}});
    b.begin("thyroid", {{hu::thyroid, 0}});
    for (float side : {1.0f, -1.0f}) b.ellipsoid(mirror({18, -25, 1492}, side), {10, 12, 22});
    b.begin("jugular_veins", {{hu::blood, 0}});
    for (float side : {1.0f, -1.0f})
        b.chain({{40, -6, 1440, 8}, {40, -4, 1530, 7}, {35, 8, 1605, 6}}, side);

    b.begin("airways", {{hu::cartilage - 40, 0}, {hu::air, 2}});
    b.chain({{0, -20, 1545, 10}, {0, -26, 1470, 11}, {0, -18, 1400, 11}, {0, -6, 1350, 10}});
    b.chain({{0, -6, 1350, 8}, {-45, 10, 1310, 7}, {-70, 15, 1280, 5.5f}});
    b.chain({{0, -6, 1350, 7.5f}, {48, 15, 1300, 6.5f}, {75, 20, 1270, 5.5f}});
    b.chain({{-45, 10, 1310, 5}, {-80, -20, 1335, 4}});
    b.chain({{-70, 15, 1280, 4.5f}, {-85, 30, 1235, 4}});
    b.chain({{-70, 15, 1280, 4.5f}, {-72, -28, 1232, 4}});
    b.chain({{48, 15, 1300, 4.5f}, {85, -15, 1322, 4}});
    b.chain({{75, 20, 1270, 4.5f}, {90, 35, 1230, 4}});
    b.chain({{75, 20, 1270, 4.5f}, {80, -25, 1225, 4}});
    // Larynx, pharynx and nasal cavity: air without a cartilage wall.
    b.begin("upper_airway", {{hu::air, 0}});
    b.chain({{0, -20, 1540, 7},
             {0, -12, 1565, 8},
             {0, 4, 1585, 9},
             {0, 8, 1615, 9},
             {0, -5, 1638, 8},
             {0, -30, 1645, 8}});
}

void build_abdomen(AnatomyBuilder& b) {
    // Bowel first: the solid organs are painted over it where they touch.
    b.begin("small_bowel", {{hu::wall, 0}, {hu::bowel_content, 2.5f}});
    {
        std::vector<Pt> path;
        const float zs[] = {960, 985, 1010, 1035};
        for (int row = 0; row < 4; ++row) {
            for (int n = 0; n < 5; ++n) {
                const int m = (row % 2 == 0) ? n : 4 - n;
                path.push_back(
                    {-60 + 30.0f * float(m), (m % 2 == 0) ? -55.0f : -25.0f, zs[row], 13});
            }
        }
        b.chain(path);
    }
    b.begin("colon", {{hu::wall, 0}, {hu::feces, 3}});
    const std::vector<Pt> colon = {{-95, -20, 955, 25},  {-100, 0, 1010, 22},  {-98, 5, 1070, 22},
                                   {-85, -20, 1100, 20}, {-45, -62, 1065, 20}, {0, -68, 1055, 20},
                                   {45, -62, 1070, 20},  {92, -10, 1120, 20},  {105, 20, 1080, 18},
                                   {105, 20, 1000, 17},  {98, 0, 950, 17},     {60, -30, 925, 15},
                                   {20, -20, 935, 15},   {0, 20, 925, 17},     {0, 45, 905, 18},
                                   {0, 60, 860, 15},     {0, 65, 840, 8}};
    b.chain(colon);
    // Bowel gas floats anteriorly (−y) in a supine patient: air-fluid levels.
    b.begin("bowel_gas", {{hu::gas, 0}});
    for (size_t n : {size_t(0), size_t(3), size_t(4), size_t(5), size_t(11)}) {
        const Pt& p = colon[n];
        const Pt& q = colon[n + 1];
        Part& g = b.capsule({p.x, p.y, p.z}, {q.x, q.y, q.z}, p.r - 3, q.r - 3);
        g.cut = true;
        g.cut_n = {0, 1, 0};
        g.cut_o = std::min(p.y, q.y) - 0.35f * std::min(p.r, q.r);
    }
    {
        Part& g = b.capsule({-60, -55, 960}, {-30, -25, 960}, 10.5f, 10.5f);
        g.cut = true;
        g.cut_n = {0, 1, 0};
        g.cut_o = -50;
    }

    b.begin("bladder", {{hu::wall, 0}, {hu::urine, 3}});
    b.ellipsoid({0, -30, 905}, {40, 32, 30});
    b.begin("prostate", {{hu::pancreas, 0}});
    b.ellipsoid({0, 5, 862}, {18, 15, 15});

    b.begin("stomach", {{hu::wall, 0}, {hu::gut_fluid, 4}});
    b.ellipsoid({45, -35, 1130}, {45, 35, 50});
    b.begin("stomach_gas", {{hu::gas, 0}});
    {
        Part& g = b.ellipsoid({45, -35, 1130}, {41, 31, 46});
        g.cut = true;
        g.cut_n = {0, 1, 0};
        g.cut_o = -50;
    }
    b.begin("pancreas", {{hu::pancreas, 0}});
    b.chain({{70, 15, 1100, 12}, {30, -25, 1095, 13}, {0, -40, 1090, 14}, {-30, -35, 1085, 15}});
    b.begin("psoas", {{hu::muscle, 0}});
    for (float side : {1.0f, -1.0f})
        b.chain({{25, 45, 1140, 10}, {45, 30, 1040, 18}, {55, 20, 960, 22}, {70, -15, 880, 16}},
                side);
    b.begin("spleen", {{hu::spleen, 0}});
    b.oriented({85, 40, 1130}, {0.2f, 1, 0.3f}, {0, 0, 1}, {48, 52, 24});
    b.begin("perirenal_fat", {{hu::visceral_fat, 0}});
    b.oriented({70, 45, 1060}, {0.15f, 0.1f, 1}, {1, 0, 0}, {63, 35, 29});
    b.oriented({-70, 45, 1045}, {-0.15f, 0.1f, 1}, {1, 0, 0}, {63, 35, 29});
    b.begin("kidneys", {{hu::kidney, 0}});
    b.oriented({70, 45, 1060}, {0.15f, 0.1f, 1}, {1, 0, 0}, {55, 28, 22});
    b.oriented({-70, 45, 1045}, {-0.15f, 0.1f, 1}, {1, 0, 0}, {55, 28, 22});
    b.begin("renal_sinus_fat", {{hu::sinus_fat, 0}});
    b.ellipsoid({55, 40, 1060}, {11, 9, 22});
    b.ellipsoid({-55, 40, 1045}, {11, 9, 22});
    b.begin("liver", {{hu::liver, 0}});
    b.ellipsoid({-55, 0, 1115}, {75, 72, 75});
    b.ellipsoid({5, -40, 1140}, {50, 28, 30});
    b.begin("gallbladder", {{hu::bile, 0}});
    b.oriented({-45, -58, 1080}, {0.3f, -0.4f, 1}, {1, 0, 0}, {30, 15, 13});
}

void build_spine(AnatomyBuilder& b) {
    const std::vector<Vertebra> vs = vertebrae();
    // Spinal canal (CSF) and cord, painted before the bone around them.
    std::vector<TubeKey> canal, cord;
    canal.push_back({930, 0, 78, 6, 6});
    for (size_t n = vs.size(); n-- > 0;) {
        const Vertebra& v = vs[n];
        const float yc = spine_y(v.z) + v.b + v.canal;
        canal.push_back({v.z, 0, yc, v.canal, v.canal});
        if (v.z >= 1130)
            cord.push_back({v.z, 0, yc, v.z > 1480 ? 6.5f : 5.0f, v.z > 1480 ? 6.0f : 4.5f});
    }
    canal.push_back({1650, 0, 30, 14, 14});
    cord.push_back({1650, 0, 30, 9, 9});
    b.begin("spinal_canal", {{hu::csf, 0}});
    b.tube(canal);
    b.begin("spinal_cord", {{hu::cord, 0}});
    b.tube(cord);

    b.begin("discs", {{hu::disc, 0}});
    for (size_t n = 1; n < vs.size(); ++n) {
        const Vertebra& up = vs[n - 1];
        const Vertebra& lo = vs[n];
        if (n == 1) continue;  // no disc between atlas and axis
        const float z0 = lo.z + 0.5f * lo.h - 0.5f, z1 = up.z - 0.5f * up.h + 0.5f;
        const float a = 0.48f * (up.a + lo.a), bb = 0.48f * (up.b + lo.b);
        b.tube({{z0, 0, spine_y(z0), a, bb}, {z1, 0, spine_y(z1), a, bb}});
    }
    {
        const Vertebra& l5 = vs.back();
        const float z1 = l5.z - 0.5f * l5.h + 0.5f;
        b.tube({{z1 - 9, 0, spine_y(z1) + 8, 26, 19}, {z1, 0, spine_y(z1), 26, 19}});
    }

    b.begin("vertebrae", bone(hu::cortical - 300, hu::vertebral_spongy, 1.5f));
    for (const Vertebra& v : vs) {
        const float ys = spine_y(v.z);
        const float yb = ys + v.b, yc = yb + v.canal;
        const float px = v.canal + 3.5f;
        const float r = v.z > 1480 ? 3.0f : 4.0f;
        b.tube({{v.z - 0.5f * v.h, 0, ys, v.a, v.b}, {v.z + 0.5f * v.h, 0, ys, v.a, v.b}});
        const size_t first = b.current().parts.size();
        for (float side : {1.0f, -1.0f}) {
            // Pedicles and laminae are taller than thick: two capsules one above the other.
            for (float dz : {-0.2f * v.h, 0.2f * v.h}) {
                const float z = v.z + dz;
                b.capsule({px * side, yb - 4, z}, {px * side, yc + 2, z}, r, r);  // pedicle
                b.capsule({px * side, yc + 2, z}, {0, yc + v.canal + 3, z - 2}, r - 0.5f,
                          r - 0.5f);  // lamina
            }
            const float ty = v.z < 1470 && v.z > 1150 ? 10.0f : 4.0f;
            b.capsule({px * side, yc, v.z}, {(px + v.transverse) * side, yc + ty, v.z}, r + 0.5f,
                      r);  // transverse process
        }
        const float drop = v.z < 1470 && v.z > 1150 ? 0.8f : 0.3f;
        b.capsule({0, yc + v.canal + 3, v.z - 2},
                  {0, yc + v.canal + 3 + v.spinous, v.z - 2 - drop * v.spinous}, r, r);  // spinous
        auto& parts = b.current().parts;
        for (size_t n = first; n < parts.size(); ++n) parts[n].off[1] = 1.2f;
    }
}

void build_ribs(AnatomyBuilder& b) {
    const std::vector<Vertebra> vs = vertebrae();
    static const float ring_a[] = {60, 88, 110, 126, 136, 142, 145, 146, 145, 142, 136, 128};
    static const float ring_b[] = {70, 80, 87, 91, 93, 94, 95, 95, 94, 92, 88, 82};
    static const float drop[] = {25, 45, 60, 70, 80, 85, 90, 95, 95, 90, 70, 50};
    constexpr float pi = 3.14159265f;
    std::vector<std::vector<Pt>> bony, cartilage;
    for (int i = 0; i < 12; ++i) {
        const Vertebra& v = vs[size_t(kT1 + i)];
        const float ys = spine_y(v.z);
        const float A = ring_a[i], B = ring_b[i];
        const float yc = ys + 50 - B;
        const float th0 = 0.55f;
        float th_end = pi - std::asin(std::min(1.0f, 20 / A));
        if (i >= 7) th_end = 2.6f;
        if (i == 10) th_end = 1.9f;
        if (i == 11) th_end = 1.4f;
        const float th_cart = i < 10 ? th_end - 0.6f : 10;
        auto at = [&](float th) {
            const float t = std::max(0.0f, (th - th0) / (pi - th0));
            return Pt{A * std::sin(th), yc + B * std::cos(th), v.z - drop[i] * std::pow(t, 1.3f),
                      4.5f};
        };
        std::vector<Pt> bone_pts = {
            {v.a + 2, ys, v.z, 4.5f},
            {v.canal + 3.5f + v.transverse, ys + v.b + v.canal + 8, v.z, 4.5f}};
        std::vector<Pt> cart_pts;
        constexpr int steps = 8;
        for (int s = 0; s <= steps; ++s) {
            const float th = th0 + (th_end - th0) * float(s) / steps;
            if (th <= th_cart) {
                bone_pts.push_back(at(th));
            } else {
                if (cart_pts.empty()) cart_pts.push_back(bone_pts.back());
                cart_pts.push_back(at(th));
            }
        }
        bony.push_back(bone_pts);
        cartilage.push_back(cart_pts);
    }
    b.begin("costal_cartilage", {{hu::cartilage, 0}});
    for (float side : {1.0f, -1.0f})
        for (const auto& c : cartilage)
            if (c.size() > 1) b.chain(c, side);
    // A rib is about 12 mm tall and 7 mm thick: two capsule chains one above the other.
    b.begin("ribs", bone(hu::cortical - 200, hu::spongy + 50, 1.3f));
    for (float side : {1.0f, -1.0f})
        for (const auto& r : bony)
            for (float dz : {-2.8f, 2.8f}) {
                std::vector<Pt> pts = r;
                for (Pt& p : pts) {
                    p.z += dz;
                    p.r = 3.6f;
                }
                b.chain(pts, side);
            }

    b.begin("sternum", bone(hu::cortical - 200, hu::spongy + 50, 1.5f));
    b.tube({{1250, 0, -100, 4, 3},
            {1265, 0, -100, 10, 5},
            {1300, 0, -97, 15, 7},
            {1380, 0, -82, 16, 7},
            {1420, 0, -70, 28, 8},
            {1450, 0, -66, 25, 8}});
}

void build_limbs_and_girdles(AnatomyBuilder& b) {
    const std::vector<Layer> long_bone = bone(hu::dense_cortical, hu::spongy, 1.5f);
    // Shoulder girdle.
    b.begin("shoulder_girdle", bone(hu::cortical, hu::spongy, 1.5f));
    for (float side : {1.0f, -1.0f}) {
        b.oriented(mirror({112, 72, 1365}, side), {0.74f * side, -0.67f, 0}, {0, 0, 1},
                   {50, 75, 6});
        b.chain({{85, 95, 1405, 6}, {140, 70, 1440, 6}, {175, 40, 1462, 6}}, side);  // spine
        b.ellipsoid(mirror({163, 25, 1440}, side), {10, 14, 18});                    // glenoid
        b.chain(
            {{18, -70, 1452, 6}, {70, -78, 1462, 6.5f}, {130, -45, 1470, 6}, {168, 25, 1466, 6}},
            side);  // clavicle
    }
    // Pelvis: sacrum, iliac wings, acetabula and rami.
    b.begin("pelvis", bone(hu::cortical - 200, hu::spongy, 1.5f));
    b.oriented({0, 70, 930}, {0, -0.537f, 0.844f}, {1, 0, 0}, {65, 46, 16});
    b.capsule({0, 100, 880}, {0, 106, 858}, 6, 4);  // coccyx
    for (float side : {1.0f, -1.0f}) {
        b.oriented(mirror({85, 20, 990}, side), {80 * side, -105, 30}, {0, 0, 1}, {78, 50, 8});
        b.ellipsoid(mirror({80, 5, 935}, side), {30, 32, 32});  // ilium body above the acetabulum
        b.chain({{80, -30, 895, 9}, {5, -62, 878, 9}}, side);   // superior pubic ramus
        b.chain({{5, -56, 862, 9}, {55, -10, 845, 10}, {58, 15, 848, 12}, {80, 0, 885, 12}},
                side);  // inferior ramus, ischium
    }
    b.begin("joint_cartilage", {{hu::cartilage - 30, 0}});
    for (float side : {1.0f, -1.0f}) b.ellipsoid(mirror({90, -5, 905}, side), {27, 27, 27});

    b.begin("long_bones", long_bone);
    for (float side : {1.0f, -1.0f}) {
        // Femur.
        b.ellipsoid(mirror({90, -5, 905}, side), {24, 24, 24});
        b.capsule(mirror({90, -5, 905}, side), mirror({140, 5, 875}, side), 16, 16);
        b.ellipsoid(mirror({150, 10, 885}, side), {18, 22, 28});
        b.ellipsoid(mirror({122, 15, 850}, side), {10, 10, 10});
        b.capsule(mirror({142, 5, 870}, side), mirror({92, 8, 560}, side), 15, 14).off[1] = 6;
        b.ellipsoid(mirror({73, 12, 510}, side), {20, 28, 24});
        b.ellipsoid(mirror({111, 12, 510}, side), {20, 28, 24});
        b.ellipsoid(mirror({92, -35, 520}, side), {22, 9, 24});  // patella
        // Tibia and fibula.
        b.ellipsoid(mirror({92, 8, 470}, side), {38, 28, 16});
        b.capsule(mirror({92, 5, 460}, side), mirror({86, 0, 110}, side), 17, 11).off[1] = 5;
        b.ellipsoid(mirror({86, 0, 85}, side), {22, 20, 16});
        b.capsule(mirror({68, 0, 90}, side), mirror({66, 0, 65}, side), 7, 7);
        b.capsule(mirror({122, 18, 455}, side), mirror({110, 15, 75}, side), 7, 7).off[1] = 2.5f;
        // Foot.
        b.ellipsoid(mirror({86, 0, 68}, side), {17, 22, 14});    // talus
        b.ellipsoid(mirror({86, 10, 38}, side), {17, 28, 20});   // calcaneus
        b.ellipsoid(mirror({86, -30, 45}, side), {28, 25, 17});  // midfoot
        for (float dx : {-20.0f, -10.0f, 0.0f, 10.0f, 20.0f})
            b.capsule(mirror({86 + dx, -45, 38}, side), mirror({86 + 1.2f * dx, -165, 28}, side), 5,
                      4);
        // Humerus, radius, ulna, hand.
        b.ellipsoid(mirror({188, 12, 1440}, side), {23, 23, 23});
        b.capsule(mirror({192, 12, 1415}, side), mirror({215, 14, 1150}, side), 12, 11).off[1] = 5;
        b.ellipsoid(mirror({215, 14, 1128}, side), {28, 14, 14});
        b.ellipsoid(mirror({215, 30, 1128}, side), {10, 10, 14});  // olecranon
        b.capsule(mirror({215, 22, 1125}, side), mirror({220, 14, 870}, side), 7, 6).off[1] = 3;
        b.capsule(mirror({218, -6, 1110}, side), mirror({222, -14, 872}, side), 6, 7).off[1] = 3;
        b.ellipsoid(mirror({222, 0, 855}, side), {11, 22, 13});  // carpus
        for (float y : {-24.0f, -8.0f, 8.0f, 22.0f}) {
            b.capsule(mirror({222, y, 840}, side), mirror({222, y * 1.1f, 772}, side), 4, 3.5f);
            b.capsule(mirror({222, y * 1.1f, 768}, side), mirror({222, y * 1.1f, 705}, side), 3,
                      2.5f);
        }
    }
    b.begin("medullary_cavities", {{hu::marrow, 0}});
    for (float side : {1.0f, -1.0f}) {
        b.capsule(mirror({138, 5, 830}, side), mirror({95, 8, 600}, side), 9, 8.5f);
        b.capsule(mirror({91, 5, 420}, side), mirror({87, 0, 150}, side), 11, 6);
        b.capsule(mirror({194, 12, 1380}, side), mirror({213, 14, 1190}, side), 6.5f, 6);
    }
}

void build_head(AnatomyBuilder& b) {
    b.begin("maxilla", bone(hu::cortical - 200, hu::spongy + 50, 2));
    b.ellipsoid({0, -52, 1628}, {48, 32, 28});
    b.begin(
        "skull",
        {{hu::skull, 0}, {hu::diploe, 2}, {hu::skull, 4.5f}, {hu::csf, 6.5f}, {hu::brain, 8.5f}});
    {
        // Cranial vault cut by the sloping skull base (higher anteriorly over the orbits).
        Part& vault = b.ellipsoid({0, 8, 1700}, {70, 92, 95});
        const float slope = 75.0f / 140.0f;
        const float norm = std::sqrt(1 + slope * slope);
        vault.cut = true;
        vault.cut_n = {0, -slope / norm, -1 / norm};
        vault.cut_o = -(1700 - slope * 80) / norm;  // plane through (y=-80, z=1700)
    }
    b.begin("petrous_bones", {{hu::petrous, 0}});
    for (float side : {1.0f, -1.0f})
        b.oriented(mirror({36, 22, 1652}, side), {side, -1, 0}, {0, 0, 1}, {24, 10, 9});
    b.begin("ventricles", {{hu::csf, 0}});
    for (float side : {1.0f, -1.0f})
        b.oriented(mirror({13, 5, 1722}, side), {0.1f * side, 1, 0}, {0, 0, 1}, {30, 12, 7});
    b.ellipsoid({0, 15, 1700}, {3, 12, 8});
    b.begin("foramen_magnum", {{hu::csf, 0}, {hu::cord, 4}});
    b.capsule({0, 30, 1600}, {0, 30, 1662}, 14, 13);

    b.begin("mandible", bone(hu::cortical, hu::spongy + 50, 2.5f));
    for (float side : {1.0f, -1.0f})
        b.chain({{50, 20, 1645, 7},
                 {48, 12, 1600, 9},
                 {45, 5, 1570, 9},
                 {35, -35, 1565, 9},
                 {0, -62, 1562, 10}},
                side);
    b.begin("teeth", {{hu::enamel, 0}});
    for (float side : {1.0f, -1.0f}) {
        for (int n = 0; n < 7; ++n) {
            const float t = float(n) / 6.0f;  // incisor → molar
            const float x = 6 + 34 * std::sqrt(t), y = -58 + 50 * t;
            b.ellipsoid(mirror({x, y, 1583}, side), {4, 4.5f, 5});
            b.ellipsoid(mirror({x, y + 2, 1600}, side), {4, 4.5f, 5});
        }
    }
    b.begin("orbits", {{hu::fat + 20, 0}});
    for (float side : {1.0f, -1.0f}) b.ellipsoid(mirror({32, -55, 1675}, side), {18, 20, 15});
    b.begin("eyes", {{hu::wall, 0}, {hu::vitreous, 1.2f}});
    for (float side : {1.0f, -1.0f}) b.ellipsoid(mirror({32, -62, 1675}, side), {12, 12, 12});
    b.begin("sinuses", {{hu::air, 0}});
    for (float side : {1.0f, -1.0f}) b.ellipsoid(mirror({28, -50, 1632}, side), {14, 18, 16});
    b.ellipsoid({0, -48, 1642}, {7, 36, 20});    // nasal cavity
    b.ellipsoid({0, -75, 1715}, {13, 3.5f, 9});  // frontal sinus
}

}  // namespace

Anatomy build_anatomy() {
    AnatomyBuilder b;
    build_body(b);
    for (Part& p : b.current().parts) p.box = part_box(p);
    build_bag(b, b.structures().front());
    build_thorax(b);
    build_abdomen(b);
    build_vessels(b);
    build_neck_and_airways(b);
    build_spine(b);
    build_ribs(b);
    build_limbs_and_girdles(b);
    build_head(b);
    // A metal fragment (a bullet in the left thigh): the hard case for streak-free extremes.
    b.begin("metal_fragment", {{hu::metal, 0}});
    b.capsule({115, -30, 700}, {119, -22, 713}, 4.5f, 4.5f);

    Anatomy a;
    a.structures = std::move(b.structures());
    // The bag is built second (it needs the body's outline) but is painted first.
    std::rotate(a.structures.begin(), a.structures.begin() + 1, a.structures.begin() + 2);
    a.handles.bag = 0;
    a.handles.metal = a.structures.size() - 1;
    for (Structure& s : a.structures) {
        s.box = Box{};
        for (Part& p : s.parts) {
            p.box = part_box(p);
            s.box.add(p.box);
        }
    }
    a.bounds = a.structures[a.handles.bag].box;
    return a;
}

}  // namespace fathom::phantom
