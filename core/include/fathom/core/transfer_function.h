#pragma once
/// 1-D transfer functions: piecewise-linear RGBA over physical data values (HU for CT).
#include <fathom/core/math.h>

#include <string>
#include <vector>

namespace fathom {

/// One control point. Colour is linear RGB; alpha is the opacity of one reference step.
struct TfPoint {
    double value = 0;  ///< physical units
    Vec3d rgb{1, 1, 1};
    double alpha = 0;
};

/// Linear RGB colour with opacity, not premultiplied.
struct Rgba {
    double r = 0, g = 0, b = 0, a = 0;
};

/// A piecewise-linear RGBA map. Below the first point and above the last the end values
/// continue as constants.
class TransferFunction {
  public:
    TransferFunction() = default;
    /// Points need not be sorted; equal values make a step. Throws InvalidArgument on NaN,
    /// alpha outside [0,1] or an empty list.
    TransferFunction(std::vector<TfPoint> points, double reference_step_mm = 1.0,
                     std::string name = "custom");

    /// Parses the JSON format documented in README (components or points, sRGB colours).
    /// Unknown keys and bad values throw Error(CorruptData) naming `source` and the key.
    static TransferFunction from_json(const std::string& text, const std::string& source);
    /// Reads a JSON file; Error(Io) when it cannot be read.
    static TransferFunction from_file(const std::string& path);
    /// A built-in CT preset: bodybag, skin, bone, vessels, soft. InvalidArgument otherwise.
    static TransferFunction preset(const std::string& name);
    static std::vector<std::string> preset_names();
    /// Whether `name` is one of preset_names() (whose ramps are in HU).
    static bool is_preset(const std::string& name);
    /// A preset name or a .json path.
    static TransferFunction load(const std::string& preset_or_path);

    /// Colour and opacity (per reference step) at physical value v. At a step the later point
    /// holds; NaN evaluates as the lowest point.
    Rgba evaluate(double v) const;
    /// True when alpha is 0 everywhere on [lo, hi].
    bool transparent_over(double lo, double hi) const;
    /// True when colour and alpha are constant on [lo, hi].
    bool constant_over(double lo, double hi) const;

    const std::vector<TfPoint>& points() const { return m_points; }
    /// The step length (mm) at which the alphas hold; other steps are opacity-corrected.
    double reference_step_mm() const { return m_reference_step_mm; }
    const std::string& name() const { return m_name; }

  private:
    std::vector<TfPoint> m_points;
    double m_reference_step_mm = 1.0;
    std::string m_name = "empty";
};

}  // namespace fathom
