#include <fathom/core/color.h>
#include <fathom/core/error.h>
#include <fathom/core/transfer_function.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <optional>
#include <utility>

namespace fathom {

namespace {

using Json = nlohmann::json;

// Limits on untrusted TF files: anything larger is hostile or a mistake.
constexpr std::uintmax_t k_max_file_bytes = 16u << 20;
constexpr double k_max_abs_value = 1e9;
constexpr double k_max_step_mm = 1e3;
constexpr size_t k_max_components = 256;
constexpr size_t k_max_points = 65536;

// Resampling of overlapping components: split a piece while its midpoint colour is further
// than this (linear RGB, any channel) from the straight line, at most this deep.
constexpr double k_color_tolerance = 1e-3;
constexpr int k_max_subdivision = 6;

// ---- piecewise-linear evaluation ---------------------------------------------------------

// Samples sorted points at v. The right-continuous value (at a step: the later point) unless
// `left_limit`, which gives the limit from below (at a step: the earlier point). NaN samples
// as the first point.
TfPoint sample(const std::vector<TfPoint>& pts, double v, bool left_limit) {
    const auto by_value_lt = [](const TfPoint& p, double x) { return p.value < x; };
    const auto by_value_gt = [](double x, const TfPoint& p) { return x < p.value; };
    if (std::isnan(v)) return pts.front();
    const auto it = left_limit ? std::lower_bound(pts.begin(), pts.end(), v, by_value_lt)
                               : std::upper_bound(pts.begin(), pts.end(), v, by_value_gt);
    if (it == pts.begin()) return pts.front();
    if (it == pts.end()) return pts.back();
    const TfPoint& b = *it;
    // Exact at the end points, and exact where a == b, so constant pieces stay constant.
    if (left_limit && b.value == v) return b;
    const TfPoint& a = *std::prev(it);
    const double t = (v - a.value) / (b.value - a.value);
    TfPoint r;
    r.value = v;
    r.rgb = a.rgb + (b.rgb - a.rgb) * t;
    r.alpha = a.alpha + (b.alpha - a.alpha) * t;
    return r;
}

bool same(const TfPoint& a, const TfPoint& b) {
    return a.rgb == b.rgb && a.alpha == b.alpha;
}

// ---- components ---------------------------------------------------------------------------

// A component is itself a sorted piecewise-linear RGBA map (linear RGB). Components add:
// alpha = min(1, Σ αᵢ), colour = Σ αᵢ cᵢ / Σ αᵢ.
using Component = std::vector<TfPoint>;

Component ramp(double from, double to, double alpha, const Vec3d& rgb) {
    Component c{{from, rgb, 0.0}, {to, rgb, alpha}};
    if (from > to) std::swap(c[0], c[1]);
    return c;
}

Component trapezoid(double lo, double top_lo, double top_hi, double hi, double alpha,
                    const Vec3d& rgb) {
    return {{lo, rgb, 0.0}, {top_lo, rgb, alpha}, {top_hi, rgb, alpha}, {hi, rgb, 0.0}};
}

struct Mix {
    double weight = 0;  // Σ αᵢ, not clamped
    Vec3d weighted{};   // Σ αᵢ cᵢ
};

Mix mix_at(const std::vector<Component>& comps, double v, bool left_limit) {
    Mix m;
    for (const Component& c : comps) {
        const TfPoint p = sample(c, v, left_limit);
        m.weight += p.alpha;
        m.weighted += p.rgb * p.alpha;
    }
    return m;
}

// The colour of the mixture where its weight vanishes, as the limit from inside the open piece
// around `inside`: every αᵢ is linear there and 0 at v, so αᵢ(inside) are the right weights for
// the colours cᵢ(v).
std::optional<Vec3d> limit_color(const std::vector<Component>& comps, double v, bool left_limit,
                                 double inside) {
    double w = 0;
    Vec3d sum{};
    for (const Component& c : comps) {
        const double a = sample(c, inside, false).alpha;
        w += a;
        sum += sample(c, v, left_limit).rgb * a;
    }
    if (!(w > 0)) return std::nullopt;
    return sum / w;
}

struct Node {
    double value = 0;
    double alpha = 0;
    std::optional<Vec3d> rgb;
};

Node node_at(const std::vector<Component>& comps, double v, bool left_limit,
             std::optional<double> inside) {
    const Mix m = mix_at(comps, v, left_limit);
    Node n{v, std::min(1.0, m.weight), std::nullopt};
    if (m.weight > 0)
        n.rgb = m.weighted / m.weight;
    else if (inside)
        n.rgb = limit_color(comps, v, left_limit, *inside);
    return n;
}

void subdivide(const std::vector<Component>& comps, const Node& a, const Node& b, int depth,
               std::vector<TfPoint>& out) {
    if (depth >= k_max_subdivision) return;
    const double mid = 0.5 * (a.value + b.value);
    if (!(mid > a.value && mid < b.value)) return;
    const Mix m = mix_at(comps, mid, false);
    if (!(m.weight > 0)) return;
    const Vec3d c = m.weighted / m.weight;
    const Vec3d straight = (*a.rgb + *b.rgb) * 0.5;
    const Vec3d d = c - straight;
    if (std::max({std::abs(d.x), std::abs(d.y), std::abs(d.z)}) <= k_color_tolerance) return;
    const Node n{mid, std::min(1.0, m.weight), c};
    subdivide(comps, a, n, depth + 1, out);
    out.push_back({mid, c, n.alpha});
    subdivide(comps, n, b, depth + 1, out);
}

// Resamples the sum of the components as control points at the union of their breakpoints,
// plus the points where Σα crosses 1 (so the clamp is exact), plus midpoints where the mixed
// colour bends away from a straight line. Alpha is exact; colour is within k_color_tolerance.
std::vector<TfPoint> combine(const std::vector<Component>& comps) {
    if (comps.size() == 1) return comps.front();

    std::vector<double> xs;
    for (const Component& c : comps)
        for (const TfPoint& p : c) xs.push_back(p.value);
    std::sort(xs.begin(), xs.end());
    xs.erase(std::unique(xs.begin(), xs.end()), xs.end());

    // Σα is linear on each open piece; where it crosses 1 the clamp adds a knee.
    std::vector<double> knees;
    for (size_t j = 0; j + 1 < xs.size(); ++j) {
        const double w0 = mix_at(comps, xs[j], false).weight;
        const double w1 = mix_at(comps, xs[j + 1], true).weight;
        if ((w0 < 1.0 && w1 > 1.0) || (w0 > 1.0 && w1 < 1.0)) {
            const double x = xs[j] + (1.0 - w0) / (w1 - w0) * (xs[j + 1] - xs[j]);
            if (x > xs[j] && x < xs[j + 1]) knees.push_back(x);
        }
    }
    xs.insert(xs.end(), knees.begin(), knees.end());
    std::sort(xs.begin(), xs.end());

    // For each breakpoint its left limit and its value, in order.
    std::vector<Node> nodes;
    nodes.reserve(xs.size() * 2);
    for (size_t j = 0; j < xs.size(); ++j) {
        std::optional<double> before, after;
        if (j > 0) before = 0.5 * (xs[j - 1] + xs[j]);
        if (j + 1 < xs.size()) after = 0.5 * (xs[j] + xs[j + 1]);
        nodes.push_back(node_at(comps, xs[j], true, before));
        nodes.push_back(node_at(comps, xs[j], false, after));
    }
    // Where nothing is visible the colour is invisible too: carry the neighbouring colour
    // through, so transparent stretches do not bend the colours of the visible ones.
    std::optional<Vec3d> carry;
    for (Node& n : nodes) {
        if (n.rgb)
            carry = n.rgb;
        else
            n.rgb = carry;
    }
    carry.reset();
    for (auto it = nodes.rbegin(); it != nodes.rend(); ++it) {
        if (it->rgb)
            carry = it->rgb;
        else
            it->rgb = carry;
    }
    for (Node& n : nodes)
        if (!n.rgb) n.rgb = comps.front().front().rgb;  // all transparent

    std::vector<TfPoint> out;
    for (size_t j = 0; j < xs.size(); ++j) {
        const Node& left = nodes[2 * j];
        const Node& right = nodes[2 * j + 1];
        const TfPoint l{left.value, *left.rgb, left.alpha};
        const TfPoint r{right.value, *right.rgb, right.alpha};
        if (!same(l, r)) out.push_back(l);
        out.push_back(r);
        if (j + 1 < xs.size()) subdivide(comps, right, nodes[2 * j + 2], 0, out);
    }
    return out;
}

// ---- JSON ----------------------------------------------------------------------------------

struct Parser {
    const std::string& source;

    [[noreturn]] void fail(const std::string& path, const std::string& what) const {
        throw Error(ErrorCode::CorruptData,
                    detail::format("transfer function '%s': %s: %s", source.c_str(), path.c_str(),
                                   what.c_str()));
    }

    void check_keys(const Json& obj, const std::string& path,
                    std::initializer_list<const char*> allowed) const {
        for (const auto& item : obj.items()) {
            const bool known = std::any_of(allowed.begin(), allowed.end(),
                                           [&](const char* k) { return item.key() == k; });
            if (known) continue;
            std::string list;
            for (const char* k : allowed) list += (list.empty() ? "" : ", ") + std::string(k);
            fail(path.empty() ? item.key() : path + "." + item.key(),
                 "unknown key; allowed keys here are: " + list);
        }
    }

    const Json& require(const Json& obj, const std::string& path, const char* key) const {
        const auto it = obj.find(key);
        if (it == obj.end()) fail(path.empty() ? key : path + "." + key, "required key missing");
        return *it;
    }

    double number(const Json& j, const std::string& path, double lo, double hi) const {
        if (!j.is_number()) fail(path, std::string("expected a number, got ") + j.type_name());
        const double d = j.get<double>();
        if (!std::isfinite(d)) fail(path, "must be a finite number");
        if (d < lo || d > hi)
            fail(path, detail::format("%g is outside the allowed range [%g, %g]", d, lo, hi));
        return d;
    }

    double value(const Json& j, const std::string& path) const {
        return number(j, path, -k_max_abs_value, k_max_abs_value);
    }

    double alpha(const Json& j, const std::string& path) const { return number(j, path, 0, 1); }

    // An sRGB colour, [r, g, b] in 0..1 or "#rrggbb"; returned as linear RGB.
    Vec3d color(const Json& j, const std::string& path) const {
        const char* allowed = "expected an sRGB colour as [r, g, b] in 0..1 or \"#rrggbb\"";
        if (j.is_string()) {
            const std::string s = j.get<std::string>();
            const bool ok =
                s.size() == 7 && s[0] == '#' && std::all_of(s.begin() + 1, s.end(), [](char c) {
                    return std::isxdigit(static_cast<unsigned char>(c)) != 0;
                });
            if (!ok) fail(path, "bad hex colour \"" + s + "\"; " + allowed);
            Vec3d srgb;
            for (int i = 0; i < 3; ++i)
                srgb[i] = double(std::stoi(s.substr(size_t(1 + 2 * i), 2), nullptr, 16)) / 255.0;
            return srgb_to_linear(srgb);
        }
        if (!j.is_array() || j.size() != 3)
            fail(path, std::string(allowed) + ", got " +
                           (j.is_array() ? detail::format("an array of %zu", j.size())
                                         : std::string(j.type_name())));
        Vec3d srgb;
        for (int i = 0; i < 3; ++i)
            srgb[i] = number(j[size_t(i)], detail::format("%s[%d]", path.c_str(), i), 0, 1);
        return srgb_to_linear(srgb);
    }

    Vec3d optional_color(const Json& obj, const std::string& path) const {
        const auto it = obj.find("color");
        return it == obj.end() ? Vec3d{1, 1, 1} : color(*it, path + ".color");
    }

    Component component(const Json& j, const std::string& path) const {
        if (!j.is_object()) fail(path, std::string("expected an object, got ") + j.type_name());
        const Json& type = require(j, path, "type");
        if (!type.is_string())
            fail(path + ".type", std::string("expected a string, got ") + type.type_name());
        const std::string t = type.get<std::string>();
        if (t == "ramp") {
            check_keys(j, path, {"type", "from", "to", "alpha", "color"});
            const double from = value(require(j, path, "from"), path + ".from");
            const double to = value(require(j, path, "to"), path + ".to");
            const double a = alpha(require(j, path, "alpha"), path + ".alpha");
            if (from == to) fail(path, "a ramp needs \"from\" != \"to\"");
            return ramp(from, to, a, optional_color(j, path));
        }
        if (t == "trapezoid") {
            check_keys(j, path, {"type", "lo", "top_lo", "top_hi", "hi", "alpha", "color"});
            const double lo = value(require(j, path, "lo"), path + ".lo");
            const double top_lo = value(require(j, path, "top_lo"), path + ".top_lo");
            const double top_hi = value(require(j, path, "top_hi"), path + ".top_hi");
            const double hi = value(require(j, path, "hi"), path + ".hi");
            const double a = alpha(require(j, path, "alpha"), path + ".alpha");
            if (!(lo <= top_lo && top_lo <= top_hi && top_hi <= hi && lo < hi))
                fail(path, detail::format("breakpoints lo=%g, top_lo=%g, top_hi=%g, hi=%g must "
                                          "satisfy lo <= top_lo <= top_hi <= hi and lo < hi",
                                          lo, top_lo, top_hi, hi));
            return trapezoid(lo, top_lo, top_hi, hi, a, optional_color(j, path));
        }
        fail(path + ".type", "unknown component type \"" + t + "\"; allowed: ramp, trapezoid");
    }

    TfPoint point(const Json& j, const std::string& path) const {
        if (!j.is_object()) fail(path, std::string("expected an object, got ") + j.type_name());
        check_keys(j, path, {"value", "color", "alpha"});
        TfPoint p;
        p.value = value(require(j, path, "value"), path + ".value");
        p.alpha = alpha(require(j, path, "alpha"), path + ".alpha");
        p.rgb = optional_color(j, path);
        return p;
    }

    TransferFunction parse(const std::string& text, const std::string& default_name) const {
        Json doc;
        try {
            doc = Json::parse(text);
        } catch (const Json::parse_error& e) {
            fail(detail::format("byte %zu", size_t(e.byte)),
                 std::string("invalid JSON: ") + e.what());
        } catch (const Json::exception& e) {
            fail("(document)", std::string("invalid JSON: ") + e.what());
        }
        if (!doc.is_object())
            fail("(top level)", std::string("expected a JSON object, got ") + doc.type_name());
        check_keys(doc, "", {"name", "description", "reference_step_mm", "components", "points"});

        std::string name = default_name;
        if (const auto it = doc.find("name"); it != doc.end()) {
            if (!it->is_string())
                fail("name", std::string("expected a string, got ") + it->type_name());
            name = it->get<std::string>();
        }
        if (const auto it = doc.find("description"); it != doc.end() && !it->is_string())
            fail("description", std::string("expected a string, got ") + it->type_name());
        double step = 1.0;
        if (const auto it = doc.find("reference_step_mm"); it != doc.end()) {
            step = number(*it, "reference_step_mm", 0, k_max_step_mm);
            if (!(step > 0)) fail("reference_step_mm", "must be greater than 0");
        }

        std::vector<Component> comps;
        const auto cit = doc.find("components");
        const auto pit = doc.find("points");
        if (cit == doc.end() && pit == doc.end())
            fail("(top level)", "empty transfer function: give \"components\" and/or \"points\"");
        if (cit != doc.end()) {
            if (!cit->is_array())
                fail("components", std::string("expected an array, got ") + cit->type_name());
            if (cit->size() > k_max_components)
                fail("components", detail::format("%zu components; at most %zu are allowed",
                                                  cit->size(), k_max_components));
            for (size_t i = 0; i < cit->size(); ++i)
                comps.push_back(component((*cit)[i], detail::format("components[%zu]", i)));
        }
        if (pit != doc.end()) {
            if (!pit->is_array())
                fail("points", std::string("expected an array, got ") + pit->type_name());
            if (pit->size() > k_max_points)
                fail("points", detail::format("%zu points; at most %zu are allowed", pit->size(),
                                              k_max_points));
            Component pts;
            for (size_t i = 0; i < pit->size(); ++i)
                pts.push_back(point((*pit)[i], detail::format("points[%zu]", i)));
            std::stable_sort(pts.begin(), pts.end(),
                             [](const TfPoint& a, const TfPoint& b) { return a.value < b.value; });
            if (!pts.empty()) comps.push_back(std::move(pts));
        }
        if (comps.empty())
            fail(cit != doc.end() ? "components" : "points",
                 "empty transfer function: give at least one component or point");
        return TransferFunction(combine(comps), step, name);
    }
};

// ---- presets -------------------------------------------------------------------------------

Vec3d srgb_hex(unsigned rgb) {
    return srgb_to_linear(
        Vec3d{double((rgb >> 16) & 0xff), double((rgb >> 8) & 0xff), double(rgb & 0xff)} / 255.0);
}

TransferFunction make_preset(const std::string& name) {
    const Vec3d white{1, 1, 1};
    std::vector<Component> comps;
    if (name == "bone") {
        // ANCHORS.md "bone": 0 up to 200 HU, ramping to 0.8 at 700 HU, white.
        comps.push_back(ramp(200, 700, 0.8, white));
    } else if (name == "skin") {
        // ANCHORS.md "skin": the peers' opacity points; skin-toned up to -100 HU, white from
        // 700 HU, the colour blending linearly (in linear RGB) in between.
        const Vec3d skin = srgb_hex(0xe8b890);
        const auto between = [&](double v) { return skin + (white - skin) * ((v + 100) / 800); };
        comps.push_back({{-500, skin, 0.0},
                         {-300, skin, 0.05},
                         {-100, skin, 0.2},
                         {50, between(50), 0.05},
                         {200, between(200), 0.05},
                         {700, white, 0.8}});
    } else if (name == "bodybag") {
        // The bag's plastic (~-100 HU) is thinner than a voxel and partial-volumes with air
        // to about -600..-300 HU: show that band as a translucent bluish-grey sheet, and let a
        // faint skeleton show through. Skin and fat (-120..-30 HU) stay clear.
        comps.push_back(trapezoid(-750, -550, -250, -150, 0.12, srgb_hex(0xa8b8cc)));
        comps.push_back(ramp(300, 1200, 0.2, srgb_hex(0xf2ecdc)));
    } else if (name == "vessels") {
        // Contrast-filled vessels (200..400 HU) in red; spongy bone overlaps that range and
        // shows red too, unavoidably for a 1-D TF. Dense cortical bone shows faint white.
        comps.push_back(trapezoid(150, 230, 450, 600, 0.7, srgb_hex(0xc81e1e)));
        comps.push_back(ramp(700, 1500, 0.15, white));
    } else if (name == "soft") {
        // Fat faint yellow, muscle and parenchyma red-brown and semi-transparent, bone faint.
        comps.push_back(trapezoid(-150, -120, -60, -30, 0.02, srgb_hex(0xf0d878)));
        comps.push_back(trapezoid(-10, 20, 80, 120, 0.06, srgb_hex(0xa84030)));
        comps.push_back(ramp(300, 1000, 0.3, srgb_hex(0xf4f0e4)));
    } else {
        std::string list;
        for (const std::string& n : TransferFunction::preset_names())
            list += (list.empty() ? "" : ", ") + n;
        throw Error(ErrorCode::InvalidArgument,
                    detail::format("unknown transfer function preset '%s'; presets are: %s",
                                   name.c_str(), list.c_str()));
    }
    return TransferFunction(combine(comps), 1.0, name);
}

}  // namespace

TransferFunction::TransferFunction(std::vector<TfPoint> points, double reference_step_mm,
                                   std::string name)
    : m_points(std::move(points)), m_reference_step_mm(reference_step_mm), m_name(std::move(name)) {
    FATHOM_THROW_IF(m_points.empty(), InvalidArgument,
                    "transfer function '%s' has no control points", m_name.c_str());
    FATHOM_THROW_IF(!(std::isfinite(m_reference_step_mm) && m_reference_step_mm > 0),
                    InvalidArgument, "transfer function '%s': reference step %g mm must be > 0",
                    m_name.c_str(), m_reference_step_mm);
    for (size_t i = 0; i < m_points.size(); ++i) {
        const TfPoint& p = m_points[i];
        FATHOM_THROW_IF(!std::isfinite(p.value), InvalidArgument,
                        "transfer function '%s': point %zu has a non-finite value", m_name.c_str(),
                        i);
        FATHOM_THROW_IF(!(p.alpha >= 0 && p.alpha <= 1), InvalidArgument,
                        "transfer function '%s': point %zu has alpha %g outside [0, 1]",
                        m_name.c_str(), i, p.alpha);
        for (int c = 0; c < 3; ++c)
            FATHOM_THROW_IF(!(std::isfinite(p.rgb[c]) && p.rgb[c] >= 0), InvalidArgument,
                            "transfer function '%s': point %zu has colour component %g; "
                            "linear RGB must be finite and >= 0",
                            m_name.c_str(), i, p.rgb[c]);
    }
    // Stable, so that points given at one value keep their order and form a step.
    std::stable_sort(m_points.begin(), m_points.end(),
                     [](const TfPoint& a, const TfPoint& b) { return a.value < b.value; });
}

TransferFunction TransferFunction::from_json(const std::string& text, const std::string& source) {
    return Parser{source}.parse(text, "custom");
}

TransferFunction TransferFunction::from_file(const std::string& path) {
    std::error_code ec;
    const auto status = std::filesystem::status(path, ec);
    FATHOM_THROW_IF(!std::filesystem::exists(status), Io,
                    "cannot read transfer function '%s': no such file", path.c_str());
    FATHOM_THROW_IF(std::filesystem::is_directory(status), Io,
                    "cannot read transfer function '%s': it is a directory", path.c_str());
    std::ifstream in(path, std::ios::binary);
    FATHOM_THROW_IF(!in, Io, "cannot read transfer function '%s': %s", path.c_str(),
                    std::strerror(errno));
    // Read at most one byte past the limit, so pipes and growing files are bounded too.
    std::string text;
    char buf[65536];
    while (in.read(buf, sizeof buf) || in.gcount() > 0) {
        text.append(buf, size_t(in.gcount()));
        FATHOM_THROW_IF(text.size() > k_max_file_bytes, CorruptData,
                        "transfer function '%s' is larger than %ju bytes; that is not a "
                        "transfer function",
                        path.c_str(), k_max_file_bytes);
    }
    FATHOM_THROW_IF(in.bad(), Io, "cannot read transfer function '%s': read error", path.c_str());
    return Parser{path}.parse(text, std::filesystem::path(path).stem().string());
}

TransferFunction TransferFunction::preset(const std::string& name) {
    return make_preset(name);
}

std::vector<std::string> TransferFunction::preset_names() {
    return {"bodybag", "skin", "bone", "vessels", "soft"};
}

bool TransferFunction::is_preset(const std::string& name) {
    const auto names = preset_names();
    return std::find(names.begin(), names.end(), name) != names.end();
}

TransferFunction TransferFunction::load(const std::string& preset_or_path) {
    if (is_preset(preset_or_path)) return preset(preset_or_path);
    std::error_code ec;
    const bool looks_like_path = preset_or_path.find('/') != std::string::npos ||
                                 std::filesystem::path(preset_or_path).has_extension() ||
                                 std::filesystem::exists(preset_or_path, ec);
    if (!looks_like_path) return preset(preset_or_path);  // throws, listing the presets
    return from_file(preset_or_path);
}

Rgba TransferFunction::evaluate(double v) const {
    if (m_points.empty()) return {};
    const TfPoint p = sample(m_points, v, false);
    return {p.rgb.x, p.rgb.y, p.rgb.z, p.alpha};
}

// Linear pieces make both checks exact: a piecewise-linear function is 0 (constant) on
// [lo, hi] iff it is so at lo, at hi and at both sides of every knot inside.
bool TransferFunction::transparent_over(double lo, double hi) const {
    if (m_points.empty()) return true;
    if (std::isnan(lo) || std::isnan(hi)) return false;
    if (lo > hi) std::swap(lo, hi);
    if (evaluate(lo).a != 0.0 || evaluate(hi).a != 0.0) return false;
    auto it = std::upper_bound(m_points.begin(), m_points.end(), lo,
                               [](double x, const TfPoint& p) { return x < p.value; });
    for (; it != m_points.end() && it->value <= hi; ++it)
        if (it->alpha != 0.0) return false;
    return true;
}

bool TransferFunction::constant_over(double lo, double hi) const {
    if (m_points.empty()) return true;
    if (std::isnan(lo) || std::isnan(hi)) return false;
    if (lo > hi) std::swap(lo, hi);
    const TfPoint ref = sample(m_points, lo, false);
    if (!same(ref, sample(m_points, hi, false))) return false;
    auto it = std::upper_bound(m_points.begin(), m_points.end(), lo,
                               [](double x, const TfPoint& p) { return x < p.value; });
    for (; it != m_points.end() && it->value <= hi; ++it)
        if (!same(ref, *it)) return false;
    return true;
}

}  // namespace fathom
