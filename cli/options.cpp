#include "options.h"

#include <fathom/core/color.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <sstream>
#include <vector>

namespace fathom::cli {

int exit_code_for(const Error& e) {
    switch (e.code()) {
    case ErrorCode::InvalidArgument: return kUsage;
    case ErrorCode::CorruptData:
    case ErrorCode::Unsupported:
    case ErrorCode::Io:
    case ErrorCode::OutOfBudget: return kBadInput;
    }
    return kFailure;
}

namespace {
std::vector<std::string> split_commas(const std::string& text) {
    std::vector<std::string> parts;
    std::string cur;
    std::istringstream in(text);
    while (std::getline(in, cur, ',')) parts.push_back(cur);
    if (!text.empty() && text.back() == ',') parts.emplace_back();
    return parts;
}

}  // namespace

void check_output_extension(const std::string& path, const std::string& ext, const char* flag) {
    std::string tail = path.size() >= ext.size() ? path.substr(path.size() - ext.size()) : "";
    for (char& c : tail) c = char(std::tolower(static_cast<unsigned char>(c)));
    FATHOM_THROW_IF(tail != ext, InvalidArgument,
                    "%s '%s': the command writes a %s file; name it *%s", flag, path.c_str(),
                    ext.c_str(), ext.c_str());
}

double to_double(const std::string& s, const std::string& flag) {
    size_t used = 0;
    double v = 0;
    try {
        v = std::stod(s, &used);
    } catch (...) {
        used = 0;
    }
    FATHOM_THROW_IF(used == 0 || used != s.size() || !std::isfinite(v), InvalidArgument,
                    "%s: '%s' is not a finite number", flag.c_str(), s.c_str());
    return v;
}

std::vector<std::string> split_list(const std::string& text) {
    return split_commas(text);
}

void warn_if_not_hounsfield(const char* command, const std::string& file,
                            const std::vector<std::string>& hu_tfs, const std::string& modality,
                            const std::string& units, double lo, double hi, const char* remedy) {
    if (hu_tfs.empty() || units == "HU" || modality == "CT") return;
    const bool known_other = !modality.empty() && modality != "OT";
    if (!known_other && lo <= -500) return;  // air is there: CT values without a units tag
    const bool many = hu_tfs.size() > 1;
    std::string names;
    for (const std::string& n : hu_tfs) names += (names.empty() ? "'" : ", '") + n + "'";
    const std::string what =
        known_other ? "this volume is " + modality : "this volume's values reach no air";
    std::fprintf(stderr,
                 "fathom %s: warning: %s: TF%s %s %s in Hounsfield units (CT), but %s (values "
                 "%g..%g, %s), so the image%s will not show the tissue %s named for; %s\n",
                 command, file.c_str(), many ? "s" : "", names.c_str(), many ? "are" : "is",
                 what.c_str(), lo, hi, units.empty() ? "units unknown" : units.c_str(),
                 many ? "s" : "", many ? "they are" : "it is", remedy);
}

namespace {
std::string g_command_line;
}

void set_command_line(int argc, char** argv) {
    g_command_line.clear();
    for (int i = 0; i < argc; ++i) {
        std::string a = i == 0 ? std::string("fathom") : std::string(argv[i]);
        const bool plain = !a.empty() && a.find_first_of(" \t'\"$`\\") == std::string::npos;
        g_command_line += (i ? " " : "") + (plain ? a : "'" + a + "'");
    }
}

const std::string& command_line() {
    return g_command_line;
}

Vec3d parse_vec3(const std::string& text, const std::string& flag) {
    const auto parts = split_commas(text);
    FATHOM_THROW_IF(parts.size() != 3, InvalidArgument,
                    "%s '%s': expected three comma-separated numbers", flag.c_str(), text.c_str());
    return {to_double(parts[0], flag), to_double(parts[1], flag), to_double(parts[2], flag)};
}

Vec3i parse_dims(const std::string& text, const std::string& flag) {
    const Vec3d v = parse_vec3(text, flag);
    Vec3i d;
    for (int a = 0; a < 3; ++a) {
        FATHOM_THROW_IF(v[a] != std::floor(v[a]) || v[a] < 1 || v[a] > (1 << 20), InvalidArgument,
                        "%s '%s': dimensions must be whole numbers in 1..1048576", flag.c_str(),
                        text.c_str());
        d[a] = int(v[a]);
    }
    return d;
}

void parse_size(const std::string& text, int& width, int& height) {
    const auto x = text.find('x');
    FATHOM_THROW_IF(x == std::string::npos, InvalidArgument,
                    "--size '%s': expected WIDTHxHEIGHT, e.g. 1024x1024", text.c_str());
    const double w = to_double(text.substr(0, x), "--size");
    const double h = to_double(text.substr(x + 1), "--size");
    FATHOM_THROW_IF(w != std::floor(w) || h != std::floor(h) || w < 1 || h < 1 || w > 32768 ||
                        h > 32768,
                    InvalidArgument, "--size '%s': width and height must be whole numbers in 1..32768",
                    text.c_str());
    width = int(w);
    height = int(h);
}

Vec3d parse_srgb_color(const std::string& text, const std::string& flag) {
    Vec3d srgb;
    if (text == "black") srgb = {0, 0, 0};
    else if (text == "white") srgb = {1, 1, 1};
    else if (!text.empty() && text[0] == '#') {
        FATHOM_THROW_IF(text.size() != 7 ||
                            text.find_first_not_of("0123456789abcdefABCDEF", 1) != std::string::npos,
                        InvalidArgument, "%s '%s': expected #rrggbb", flag.c_str(), text.c_str());
        for (int c = 0; c < 3; ++c)
            srgb[c] = double(std::stoi(text.substr(size_t(1 + 2 * c), 2), nullptr, 16)) / 255.0;
    } else {
        srgb = parse_vec3(text, flag);
        for (int c = 0; c < 3; ++c)
            FATHOM_THROW_IF(srgb[c] < 0 || srgb[c] > 1, InvalidArgument,
                            "%s '%s': sRGB components must be in [0, 1]", flag.c_str(), text.c_str());
    }
    return srgb_to_linear(srgb);
}

}  // namespace fathom::cli

#include <CLI/CLI.hpp>
#include <fathom/codec/fvb.h>

namespace fathom::cli {

ReadOptions InputOptions::resolve() const {
    ReadOptions r;
    if (!raw.empty()) r.raw = parse_raw_spec(raw);
    r.series_uid = series;
    if (!spacing.empty()) {
        const Vec3d s = parse_vec3(spacing, "--spacing");
        for (int a = 0; a < 3; ++a)
            FATHOM_THROW_IF(!(s[a] > 0), InvalidArgument,
                            "--spacing '%s': every spacing must be positive (mm)", spacing.c_str());
        r.spacing = s;
    }
    return r;
}

void InputOptions::check(const std::string& path) const {
    // (--spacing with --raw is read_volume's to refuse.)
    FATHOM_THROW_IF(!spacing.empty() && raw.empty() && is_fvb_file(path), InvalidArgument,
                    "--spacing: '%s' is a .fvb file, which keeps the spacing it was packed with; "
                    "give --spacing to 'fathom pack'",
                    path.c_str());
    if (series.empty()) return;
    FATHOM_THROW_IF(!raw.empty(), InvalidArgument,
                    "--series and --raw: a raw file holds no series");
    std::error_code ec;
    FATHOM_THROW_IF(!std::filesystem::is_directory(path, ec), InvalidArgument,
                    "--series picks a series of a DICOM folder, and '%s' is a file; leave it out",
                    path.c_str());
}

namespace {

/// Which finite numbers a number_check takes.
enum class Sign { Any, NonNegative, Positive };

/// A finite number with the given sign.
CLI::Validator number_check(Sign sign, const char* name) {
    return CLI::Validator(
        [sign](std::string& text) -> std::string {
            double v = 0;
            try {
                v = to_double(text, "");
            } catch (const Error&) {
                return "is not a finite number: '" + text + "'";
            }
            if (sign == Sign::Positive && !(v > 0)) return "must be greater than 0, got " + text;
            if (sign == Sign::NonNegative && !(v >= 0)) return "must be at least 0, got " + text;
            return {};
        },
        name, name);
}

}  // namespace

CLI::Validator positive_number() {
    return number_check(Sign::Positive, "POSITIVE");
}
CLI::Validator finite_number() {
    return number_check(Sign::Any, "NUMBER");
}
CLI::Validator non_negative_number() {
    return number_check(Sign::NonNegative, "NONNEGATIVE");
}

void add_input_options(CLI::App& sub, InputOptions& in) {
    sub.add_option("--raw", in.raw,
                   "Read FILE as headerless voxels: X,Y,Z:type:sx,sy,sz[:be] with type uint8, "
                   "int16, uint16 or float32 and spacing in mm");
    sub.add_option("--series", in.series, "SeriesInstanceUID to read from a DICOM folder");
    sub.add_option("--spacing", in.spacing,
                   "Voxel spacing SX,SY,SZ in mm instead of the file's: for a file that gives "
                   "none (a NIfTI pixdim of 0) or a wrong one");
}

}  // namespace fathom::cli

namespace fathom::cli {

Volume load_volume(const std::string& path, const InputOptions& in) {
    if (in.raw.empty() && is_fvb_file(path)) return FvbReader(path).decode_volume(16);
    return read_volume(path, in.resolve());
}

}  // namespace fathom::cli
