// Procedural CT phantoms. The body phantom is a list of anatomical structures, each an
// approximate signed distance field (mm) with concentric layers of constant HU, painted outer
// to inner with box-filter coverage; then hashed noise. See phantom.h for the contract.
#include <fathom/core/phantom.h>

#include <fathom/core/error.h>
#include <fathom/core/parallel.h>
#include <fathom/core/volume_io.h>

#include "phantom_anatomy_local.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace fathom {

namespace {

using namespace phantom;

// ---------------------------------------------------------------------------------------------
// Hashing. Noise comes from a hash of (seed, i, j, k) so that any split of the volume into
// slabs, rows or threads gives the same voxels.

constexpr uint64_t splitmix64(uint64_t x) {
    x += 0x9e3779b97f4a7c15ull;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

/// Sum of the four 16-bit quarters of a hash, centred: Irwin–Hall(4), variance 65536²/3.
inline float centred_quarter_sum(uint64_t h) {
    const uint32_t s = uint32_t(h & 0xffff) + uint32_t((h >> 16) & 0xffff) +
                       uint32_t((h >> 32) & 0xffff) + uint32_t(h >> 48);
    return float(int32_t(s) - 131070);
}

// ---------------------------------------------------------------------------------------------
// The scene: anatomy placed in a volume, and the per-slice plans.

struct Scene {
    Anatomy anatomy;
    Vec3i dims;
    float x0 = 0, y0 = 0, z0 = 0;  ///< model position of voxel (0,0,0)
    float dx = 1, dy = 1, dz = 1;  ///< model mm per voxel step
    float w = 1, inv_w = 1;        ///< antialiasing width (model mm)
    float margin = 1;              ///< bounds slack covering the antialiased edge
    uint64_t seed_key = 0;
    float noise_scale = 0;  ///< HU per unit of centred_quarter_sum
};

Scene make_scene(const PhantomSpec& spec) {
    FATHOM_THROW_IF(!(spec.noise_hu >= 0) || !std::isfinite(spec.noise_hu), InvalidArgument,
                    "phantom: noise_hu is %g; it must be a finite standard deviation >= 0 HU",
                    spec.noise_hu);
    const VolumeGeometry g = body_phantom_geometry(spec);
    Scene sc;
    sc.anatomy = build_anatomy();
    sc.dims = spec.dims;
    const Box& bb = sc.anatomy.bounds;
    // The patient's midline (x = 0) and mid-coronal plane (y = 0) sit on the volume's centre
    // axis; z is centred on the bag. Then a uniform scale fits the bag with a border of air.
    const Vec3f mc{0, 0, 0.5f * (bb.lo.z + bb.hi.z)};
    const Vec3f ext{2 * std::max(-bb.lo.x, bb.hi.x), 2 * std::max(-bb.lo.y, bb.hi.y),
                    bb.hi.z - bb.lo.z};
    double s = std::numeric_limits<double>::max();
    for (int a = 0; a < 3; ++a) s = std::min(s, 0.96 * spec.dims[a] * spec.spacing[a] / ext[a]);
    sc.x0 = float(mc.x + g.origin.x / s);
    sc.y0 = float(mc.y + g.origin.y / s);
    sc.z0 = float(mc.z + g.origin.z / s);
    sc.dx = float(spec.spacing.x / s);
    sc.dy = float(spec.spacing.y / s);
    sc.dz = float(spec.spacing.z / s);
    // One antialiasing width for every edge direction: the geometric mean voxel size.
    const double w_patient = std::cbrt(spec.spacing.x * spec.spacing.y * spec.spacing.z);
    sc.w = float(w_patient / s);
    sc.inv_w = 1.0f / sc.w;
    sc.margin = sc.w;
    // Physical thicknesses that must stay visible whatever the scale.
    Structure& bag = sc.anatomy.structures[sc.anatomy.handles.bag];
    bag.layers[0].sheet = float(std::max(1.5, w_patient) / s);
    for (Part& p : sc.anatomy.structures[sc.anatomy.handles.metal].parts) {
        p.ra = p.rb = std::max(p.ra, 0.75f * sc.w);
        p.box = part_box(p);
        sc.anatomy.structures[sc.anatomy.handles.metal].box = p.box;
    }
    sc.seed_key = splitmix64(spec.seed ^ 0x66617468'6f6d2121ull);
    sc.noise_scale = float(spec.noise_hu * std::sqrt(3.0) / 65536.0);
    return sc;
}

/// A part as seen by one slice: its xy bounds there and its cross-section if it is a tube.
struct SlicePart {
    const Part* part;
    float xlo, xhi, ylo, yhi;
    float cx = 0, cy = 0, a = 0, b = 0, rc = 0, dz = 0;
};

struct SliceItem {
    const Structure* st;
    float ylo, yhi;
    uint32_t first, count;
};

struct SlicePlan {
    float z = 0;
    std::vector<SliceItem> items;
    std::vector<SlicePart> parts;
};

SlicePlan plan_slice(const Scene& sc, int k) {
    SlicePlan plan;
    const float z = sc.z0 + float(k) * sc.dz;
    const float m = sc.margin;
    plan.z = z;
    for (const Structure& st : sc.anatomy.structures) {
        const float sm = m + st.layers[0].sheet;
        if (z < st.box.lo.z - sm || z > st.box.hi.z + sm) continue;
        SliceItem item{&st, std::numeric_limits<float>::max(), -std::numeric_limits<float>::max(),
                       uint32_t(plan.parts.size()), 0};
        for (const Part& p : st.parts) {
            if (z < p.box.lo.z - sm || z > p.box.hi.z + sm) continue;
            SlicePart sp{&p, p.box.lo.x - sm, p.box.hi.x + sm, p.box.lo.y - sm, p.box.hi.y + sm};
            if (p.shape == Shape::Tube || p.shape == Shape::Bag) {
                const TubeKey key = interpolate(p.keys, z);
                sp.cx = key.cx;
                sp.cy = key.cy;
                sp.a = key.a;
                sp.b = key.b;
                sp.dz = std::max(p.keys.front().z - z, z - p.keys.back().z);
                if (p.shape == Shape::Tube) {
                    const float grow = 1 + sm / std::min(sp.a, sp.b);
                    sp.xlo = sp.cx - grow * sp.a;
                    sp.xhi = sp.cx + grow * sp.a;
                    sp.ylo = sp.cy - grow * sp.b;
                    sp.yhi = sp.cy + grow * sp.b;
                } else {
                    sp.rc = p.corner * std::min(sp.a, sp.b);
                    sp.xlo = sp.cx - sp.a - sm;
                    sp.xhi = sp.cx + sp.a + sm;
                    sp.ylo = sp.cy - sp.b - sm;
                    sp.yhi = sp.cy + sp.b + sm;
                }
            }
            item.ylo = std::min(item.ylo, sp.ylo);
            item.yhi = std::max(item.yhi, sp.yhi);
            plan.parts.push_back(sp);
            ++item.count;
        }
        if (item.count > 0) plan.items.push_back(item);
    }
    return plan;
}

// ---------------------------------------------------------------------------------------------
// Rendering one row (fixed j, k) of the body phantom.

struct Span {
    const SlicePart* sp;
    int i0, i1;
};

/// Half width at height dy of a rounded rectangle (half sizes hx, hy, corner radius rc), or -1.
inline float rounded_rect_half_width(float hx, float hy, float rc, float dy) {
    dy = std::abs(dy);
    if (dy > hy) return -1;
    if (dy <= hy - rc) return hx;
    const float t = dy - (hy - rc);
    return hx - rc + std::sqrt(std::max(0.0f, rc * rc - t * t));
}

class RowRenderer {
  public:
    explicit RowRenderer(const Scene& sc)
        : m_sc(sc),
          m_nx(sc.dims.x),
          m_value(size_t(m_nx)),
          m_d(size_t(m_nx)),
          m_union(size_t(m_nx) * kMaxLayers) {}

    void render(const SlicePlan& plan, int j, int k, int16_t* out) {
        const float y = m_sc.y0 + float(j) * m_sc.dy;
        std::fill(m_value.begin(), m_value.end(), hu::air);
        for (const SliceItem& item : plan.items) {
            if (y < item.ylo || y > item.yhi) continue;
            paint_structure(plan, item, y);
        }
        add_noise(j, k, out);
    }

  private:
    int to_i0(float x) const { return std::max(0, int(std::ceil((x - m_sc.x0) / m_sc.dx))); }
    int to_i1(float x) const {
        return std::min(m_nx - 1, int(std::floor((x - m_sc.x0) / m_sc.dx)));
    }

    /// The x-intervals of a part that this row must evaluate (0, 1 or 2 of them).
    int spans(const SlicePart& sp, float y, float z, float sm, Span* out) const {
        const Part& p = *sp.part;
        float xlo = sp.xlo, xhi = sp.xhi;
        if (p.shape == Shape::Tube) {
            const float grow = 1 + sm / std::min(sp.a, sp.b);
            const float t = (y - sp.cy) / (grow * sp.b);
            if (t * t >= 1) return 0;
            const float hw = grow * sp.a * std::sqrt(1 - t * t);
            xlo = sp.cx - hw;
            xhi = sp.cx + hw;
        } else if (p.shape == Shape::Ellipsoid && p.axis_aligned) {
            const float grow = 1 + sm / std::min({p.r.x, p.r.y, p.r.z});
            const float ty = (y - p.c.y) / (grow * p.r.y), tz = (z - p.c.z) / (grow * p.r.z);
            const float t = 1 - ty * ty - tz * tz;
            if (t <= 0) return 0;
            const float hw = grow * p.r.x * std::sqrt(t);
            xlo = p.c.x - hw;
            xhi = p.c.x + hw;
        } else if (p.shape == Shape::Bag) {
            // Only near the sheet: the bag's inside is air and needs no work.
            const float e = sm + 0.5f * m_sc.anatomy.structures[0].layers[0].sheet;
            const float dy = y - sp.cy;
            const float outer = rounded_rect_half_width(sp.a + e, sp.b + e, sp.rc + e, dy);
            if (outer < 0) return 0;
            const bool full = sp.dz > -e || std::abs(dy) >= sp.b - e;
            const float inner =
                full ? -1
                     : rounded_rect_half_width(sp.a - e, sp.b - e, std::max(0.0f, sp.rc - e), dy);
            if (inner <= 0) {
                out[0] = {&sp, to_i0(sp.cx - outer), to_i1(sp.cx + outer)};
                return out[0].i0 <= out[0].i1 ? 1 : 0;
            }
            int n = 0;
            Span l{&sp, to_i0(sp.cx - outer), to_i1(sp.cx - inner)};
            Span r{&sp, to_i0(sp.cx + inner), to_i1(sp.cx + outer)};
            if (l.i0 <= l.i1) out[n++] = l;
            if (r.i0 <= r.i1) out[n++] = r;
            return n;
        }
        out[0] = {&sp, to_i0(xlo), to_i1(xhi)};
        return out[0].i0 <= out[0].i1 ? 1 : 0;
    }

    /// Writes the part's signed distance (model mm) for voxels i0..i1 of this row into m_d.
    void evaluate(const Span& s, float y, float z) {
        const SlicePart& sp = *s.sp;
        const Part& p = *sp.part;
        float* d = m_d.data();
        const float x0 = m_sc.x0, dx = m_sc.dx;
        switch (p.shape) {
            case Shape::Ellipsoid: {
                const float py = y - p.c.y, pz = z - p.c.z;
                const Vec3f& r0 = p.rot[0];
                const Vec3f& r1 = p.rot[1];
                const Vec3f& r2 = p.rot[2];
                const float q0 = r0.y * py + r0.z * pz, q1 = r1.y * py + r1.z * pz,
                            q2 = r2.y * py + r2.z * pz;
                const float ia = 1 / p.r.x, ib = 1 / p.r.y, ic = 1 / p.r.z;
                const float rmin = std::min({p.r.x, p.r.y, p.r.z});
                for (int i = s.i0; i <= s.i1; ++i) {
                    const float px = x0 + float(i) * dx - p.c.x;
                    const float a = (q0 + r0.x * px) * ia, b = (q1 + r1.x * px) * ib,
                                c = (q2 + r2.x * px) * ic;
                    const float k0 = std::sqrt(a * a + b * b + c * c);
                    const float k1 = std::sqrt(a * a * ia * ia + b * b * ib * ib + c * c * ic * ic);
                    d[i] = k1 > 1e-6f ? k0 * (k0 - 1) / k1 : -rmin;
                }
                break;
            }
            case Shape::Capsule: {
                const Vec3f ba = p.e - p.c;
                const float inv = 1 / std::max(dot(ba, ba), 1e-12f);
                const float py = y - p.c.y, pz = z - p.c.z;
                const float c0 = py * ba.y + pz * ba.z;
                const float dr = p.rb - p.ra;
                for (int i = s.i0; i <= s.i1; ++i) {
                    const float px = x0 + float(i) * dx - p.c.x;
                    const float h = std::clamp((c0 + px * ba.x) * inv, 0.0f, 1.0f);
                    const float ex = px - ba.x * h, ey = py - ba.y * h, ez = pz - ba.z * h;
                    d[i] = std::sqrt(ex * ex + ey * ey + ez * ez) - (p.ra + dr * h);
                }
                break;
            }
            case Shape::Tube: {
                const float ia = 1 / sp.a, ib = 1 / sp.b;
                const float py = (y - sp.cy) * ib, dz = sp.dz;
                const float rmin = std::min(sp.a, sp.b);
                for (int i = s.i0; i <= s.i1; ++i) {
                    const float px = (x0 + float(i) * dx - sp.cx) * ia;
                    const float k0 = std::sqrt(px * px + py * py);
                    const float k1 = std::sqrt(px * px * ia * ia + py * py * ib * ib);
                    const float d2 = k1 > 1e-6f ? k0 * (k0 - 1) / k1 : -rmin;
                    d[i] =
                        dz <= 0 ? std::max(d2, dz) : (d2 > 0 ? std::sqrt(d2 * d2 + dz * dz) : dz);
                }
                break;
            }
            case Shape::Bag: {
                const float qy = std::abs(y - sp.cy) - (sp.b - sp.rc), dz = sp.dz;
                const float qy0 = std::max(qy, 0.0f);
                for (int i = s.i0; i <= s.i1; ++i) {
                    const float qx = std::abs(x0 + float(i) * dx - sp.cx) - (sp.a - sp.rc);
                    const float qx0 = std::max(qx, 0.0f);
                    const float d2 =
                        std::sqrt(qx0 * qx0 + qy0 * qy0) + std::min(std::max(qx, qy), 0.0f) - sp.rc;
                    d[i] =
                        dz <= 0 ? std::max(d2, dz) : (d2 > 0 ? std::sqrt(d2 * d2 + dz * dz) : dz);
                }
                break;
            }
        }
        if (p.cut) {
            const float c = p.cut_n.y * y + p.cut_n.z * z - p.cut_o;
            for (int i = s.i0; i <= s.i1; ++i)
                d[i] = std::max(d[i], c + p.cut_n.x * (x0 + float(i) * dx));
        }
    }

    /// Blends a layer of `hu` into the row where the distances `d` (already offset) cover it.
    void paint(const Layer& layer, const float* d, float off, int i0, int i1) {
        float* v = m_value.data();
        const float inv_w = m_sc.inv_w;
        const float h = layer.hu;
        if (layer.sheet > 0) {
            const float hs = 0.5f * layer.sheet, hw = 0.5f * m_sc.w;
            for (int i = i0; i <= i1; ++i) {
                const float di = d[i] + off;
                const float c =
                    std::max(0.0f, std::min(di + hw, hs) - std::max(di - hw, -hs)) * inv_w;
                v[i] += (h - v[i]) * c;
            }
        } else {
            for (int i = i0; i <= i1; ++i) {
                const float c = std::clamp(0.5f - (d[i] + off) * inv_w, 0.0f, 1.0f);
                v[i] += (h - v[i]) * c;
            }
        }
    }

    void paint_structure(const SlicePlan& plan, const SliceItem& item, float y) {
        const Structure& st = *item.st;
        const float sm = m_sc.margin + st.layers[0].sheet;
        m_spans.clear();
        int u0 = m_nx, u1 = -1;
        for (uint32_t n = 0; n < item.count; ++n) {
            const SlicePart& sp = plan.parts[item.first + n];
            if (y < sp.ylo || y > sp.yhi) continue;
            Span s[2];
            const int ns = spans(sp, y, plan.z, sm, s);
            for (int q = 0; q < ns; ++q) {
                m_spans.push_back(s[q]);
                u0 = std::min(u0, s[q].i0);
                u1 = std::max(u1, s[q].i1);
            }
        }
        if (m_spans.empty()) return;
        const size_t nl = st.layers.size();
        bool disjoint = true;
        for (size_t a = 0; a < m_spans.size() && disjoint; ++a)
            for (size_t b = a + 1; b < m_spans.size(); ++b)
                if (m_spans[a].i0 <= m_spans[b].i1 && m_spans[b].i0 <= m_spans[a].i1) {
                    disjoint = false;
                    break;
                }
        if (disjoint) {
            for (const Span& s : m_spans) {
                evaluate(s, y, plan.z);
                for (size_t l = 0; l < nl; ++l)
                    paint(st.layers[l], m_d.data(), s.sp->part->off[l], s.i0, s.i1);
            }
            return;
        }
        // Overlapping parts: each layer is the union (minimum distance) over the parts.
        constexpr float far = std::numeric_limits<float>::max();
        for (size_t l = 0; l < nl; ++l)
            std::fill(m_union.begin() + ptrdiff_t(l) * m_nx + u0,
                      m_union.begin() + ptrdiff_t(l) * m_nx + u1 + 1, far);
        for (const Span& s : m_spans) {
            evaluate(s, y, plan.z);
            for (size_t l = 0; l < nl; ++l) {
                float* u = m_union.data() + l * size_t(m_nx);
                const float off = s.sp->part->off[l];
                for (int i = s.i0; i <= s.i1; ++i) u[i] = std::min(u[i], m_d[size_t(i)] + off);
            }
        }
        for (size_t l = 0; l < nl; ++l)
            paint(st.layers[l], m_union.data() + l * size_t(m_nx), 0, u0, u1);
    }

    void add_noise(int j, int k, int16_t* out) const {
        const uint64_t row = m_sc.seed_key ^ (uint64_t(k) << 42) ^ (uint64_t(j) << 21);
        const float scale = m_sc.noise_scale;
        for (int i = 0; i < m_nx; ++i) {
            const float n = centred_quarter_sum(splitmix64(row ^ uint64_t(i))) * scale;
            const float v = std::clamp(m_value[size_t(i)] + n, -32768.0f, 32767.0f);
            out[i] = int16_t(int32_t(v + 32768.5f) - 32768);  // round half up; v + 32768.5 > 0
        }
    }

    const Scene& m_sc;
    int m_nx;
    std::vector<float> m_value, m_d, m_union;
    std::vector<Span> m_spans;
};

VolumeGeometry centred_geometry(Vec3i dims, Vec3d spacing, const char* source) {
    VolumeGeometry g;
    g.dims = dims;
    g.spacing = spacing;
    g.origin = Vec3d(dims.x - 1, dims.y - 1, dims.z - 1) * spacing * -0.5;
    g.validate(source);
    return g;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

VolumeGeometry body_phantom_geometry(const PhantomSpec& spec) {
    return centred_geometry(spec.dims, spec.spacing, "body phantom");
}

void generate_body_phantom(const PhantomSpec& spec,
                           const std::function<void(int, int, const int16_t*)>& slab,
                           const std::function<void(int, int)>& progress) {
    FATHOM_THROW_IF(!slab, InvalidArgument, "generate_body_phantom: no slab callback given");
    FATHOM_THROW_IF(spec.slab_slices < 0, InvalidArgument,
                    "phantom: slab_slices is %d; use 0 (automatic) or a positive count",
                    spec.slab_slices);
    const Scene sc = make_scene(spec);
    const Vec3i n = spec.dims;
    const size_t slice = size_t(n.x) * size_t(n.y);
    // About 16 MiB per slab group (at most 32 slices); the cores share out its rows, so even
    // one slice keeps them busy.
    int group = spec.slab_slices;
    if (group == 0) group = int(std::clamp<size_t>((size_t(16) << 20) / (slice * 2), 1, 32));
    group = std::min(group, n.z);
    std::vector<int16_t> buffer(slice * static_cast<size_t>(group));
    std::vector<SlicePlan> plans(static_cast<size_t>(group));
    for (int k0 = 0; k0 < n.z; k0 += group) {
        const int k1 = std::min(n.z, k0 + group);
        const int count = k1 - k0;
        parallel_for(0, size_t(count), 1, [&](size_t b, size_t e) {
            for (size_t s = b; s < e; ++s) plans[s] = plan_slice(sc, k0 + int(s));
        });
        parallel_for(0, size_t(count) * size_t(n.y), 8, [&](size_t b, size_t e) {
            RowRenderer rr(sc);
            for (size_t r = b; r < e; ++r) {
                const int s = int(r / size_t(n.y)), j = int(r % size_t(n.y));
                rr.render(plans[size_t(s)], j, k0 + s,
                          buffer.data() + size_t(s) * slice + size_t(j) * size_t(n.x));
            }
        });
        slab(k0, k1, buffer.data());
        if (progress) progress(k1, n.z);
    }
}

Volume make_body_phantom(const PhantomSpec& spec) {
    Volume v(body_phantom_geometry(spec), VoxelType::Int16, "body phantom");
    v.rescale = Rescale{};
    v.modality = "CT";
    v.units = "HU";
    const size_t slice = size_t(spec.dims.x) * size_t(spec.dims.y);
    int16_t* dst = v.data<int16_t>();
    generate_body_phantom(spec, [&](int k0, int k1, const int16_t* src) {
        std::memcpy(dst + size_t(k0) * slice, src, size_t(k1 - k0) * slice * sizeof(int16_t));
    });
    return v;
}

void write_body_phantom(const std::string& path, const PhantomSpec& spec,
                        const std::function<void(int, int)>& progress) {
    NrrdSlabWriter writer(path, body_phantom_geometry(spec), VoxelType::Int16, Rescale{}, "CT",
                          "HU");
    const size_t slice = size_t(spec.dims.x) * size_t(spec.dims.y);
    generate_body_phantom(
        spec,
        [&](int k0, int k1, const int16_t* src) {
            writer.write_slices(src, size_t(k1 - k0) * slice * sizeof(int16_t));
        },
        progress);
    writer.commit();
}

Volume make_sphere_phantom(Vec3i dims, Vec3d spacing, double radius_mm, double inside,
                           double outside) {
    FATHOM_THROW_IF(!(radius_mm > 0) || !std::isfinite(radius_mm), InvalidArgument,
                    "sphere phantom: radius %g mm must be positive", radius_mm);
    Volume v(centred_geometry(dims, spacing, "sphere phantom"), VoxelType::Float32,
             "sphere phantom");
    v.modality = "CT";
    v.units = "HU";
    float* p = v.data<float>();
    const VolumeGeometry& g = v.geometry();
    const Vec3d c = g.centre();
    const double smin = g.min_spacing();
    parallel_for(0, size_t(dims.z), 1, [&](size_t b, size_t e) {
        for (size_t k = b; k < e; ++k)
            for (int j = 0; j < dims.y; ++j)
                for (int i = 0; i < dims.x; ++i) {
                    const Vec3d d = g.index_to_patient(Vec3d(i, j, double(k))) - c;
                    const double r = length(d);
                    // The voxel size along the radial (gradient) direction.
                    const double voxel = r > 0 ? length(d * spacing) / r : smin;
                    // A ramp two voxels either side of R: trilinear interpolation then
                    // reproduces the linear ramp, so the mid-value iso-surface is the sphere.
                    const double t = clamp01(0.5 - (r - radius_mm) / (4.0 * voxel));
                    p[v.index(i, j, int(k))] = float(lerp(outside, inside, t));
                }
    });
    return v;
}

Volume make_corner_marker_phantom(Vec3i dims, Vec3d spacing, double value) {
    Volume v(centred_geometry(dims, spacing, "corner marker phantom"), VoxelType::Int16,
             "corner marker phantom");
    v.modality = "CT";
    v.units = "HU";
    const int cx = std::max(1, dims.x / 5), cy = std::max(1, dims.y / 5),
              cz = std::max(1, dims.z / 5);
    const size_t n = v.voxel_count();
    for (size_t q = 0; q < n; ++q) v.set_physical(q, -1000);
    for (int k = dims.z - cz; k < dims.z; ++k)
        for (int j = 0; j < cy; ++j)
            for (int i = dims.x - cx; i < dims.x; ++i) v.set_physical(v.index(i, j, k), value);
    return v;
}

Volume make_extremes_phantom(Vec3i dims, uint64_t seed) {
    Volume v(centred_geometry(dims, Vec3d(1, 1, 1), "extremes phantom"), VoxelType::Int16,
             "extremes phantom");
    v.modality = "CT";
    v.units = "HU";
    // A few plane waves with hashed directions and phases, overdriven by 20 % so that the
    // int16 limits are reached over whole plateaus, not only at isolated voxels.
    constexpr int waves = 4;
    std::array<Vec3d, waves> freq;
    std::array<double, waves> phase;
    uint64_t h = splitmix64(seed);
    for (int w = 0; w < waves; ++w) {
        for (int a = 0; a < 3; ++a) {
            h = splitmix64(h);
            freq[size_t(w)][a] = (double(h >> 11) * 0x1p-53 - 0.5) * 0.3;  // rad per voxel
        }
        h = splitmix64(h);
        phase[size_t(w)] = double(h >> 11) * 0x1p-53 * 6.283185307179586;
    }
    int16_t* p = v.data<int16_t>();
    parallel_for(0, size_t(dims.z), 1, [&](size_t b, size_t e) {
        for (size_t k = b; k < e; ++k)
            for (int j = 0; j < dims.y; ++j)
                for (int i = 0; i < dims.x; ++i) {
                    double s = 0;
                    for (int w = 0; w < waves; ++w)
                        s += std::sin(dot(freq[size_t(w)], Vec3d(i, j, double(k))) +
                                      phase[size_t(w)]);
                    const double val = std::clamp(1.2 * 32768.0 * s / 2.0, -32768.0, 32767.0);
                    p[v.index(i, j, int(k))] = int16_t(std::lround(val));
                }
    });
    // Guarantee both limits even in tiny volumes.
    const size_t n = v.voxel_count();
    p[0] = std::numeric_limits<int16_t>::min();
    if (n > 1) p[n - 1] = std::numeric_limits<int16_t>::max();
    return v;
}

}  // namespace fathom
