#pragma once
// Parsing of the command line's small value syntaxes, and the exit-code policy.
#include <fathom/core/error.h>
#include <fathom/core/math.h>

#include <string>
#include <utility>
#include <vector>

namespace fathom::cli {

/// Exit codes: 0 success, 2 usage error, 3 bad input, 1 anything else.
enum Exit { kOk = 0, kFailure = 1, kUsage = 2, kBadInput = 3 };

/// Maps a library error to an exit code.
int exit_code_for(const Error& e);

/// "a,b,c" → a vector; InvalidArgument naming `flag` otherwise.
Vec3d parse_vec3(const std::string& text, const std::string& flag);
/// "X,Y,Z" → positive integers.
Vec3i parse_dims(const std::string& text, const std::string& flag);
/// "WxH" → width and height.
void parse_size(const std::string& text, int& width, int& height);
/// "r,g,b" in sRGB 0..1, or "#rrggbb", or "black"/"white" → linear RGB.
Vec3d parse_srgb_color(const std::string& text, const std::string& flag);

/// InvalidArgument naming `flag` unless `path` ends with `ext` (any case), which is what the
/// command writes there ("a .fvb file"), so no file is named for another format than it holds.
void check_output_extension(const std::string& path, const std::string& ext, const char* flag);

/// A finite number, the whole of `text`; InvalidArgument naming `flag` otherwise.
double to_double(const std::string& text, const std::string& flag);

/// "a,b,c" → {"a", "b", "c"} (empty parts kept, so callers can refuse them by name).
std::vector<std::string> split_list(const std::string& text);

/// Warns (one line on stderr; the command goes on) when TFs whose ramps are in Hounsfield units
/// (`hu_tfs`: the presets a command is about to use; none, no warning) meet a volume whose
/// values are not HU: one whose modality is known and is not CT, or whose units are unknown
/// and whose values reach no air (none below -500; CT air is -1000 HU). Such an image shows a
/// box or nothing where the preset's name promises skin or bone. `remedy` ends the line.
void warn_if_not_hounsfield(const char* command, const std::string& file,
                            const std::vector<std::string>& hu_tfs, const std::string& modality,
                            const std::string& units, double lo, double hi, const char* remedy);

/// The command line as typed (set once by main), for reports that say how they were made.
void set_command_line(int argc, char** argv);
const std::string& command_line();


}  // namespace fathom::cli

#include <fathom/core/volume_io.h>

namespace fathom {
class FvbReader;
}

namespace CLI {
class App;
class Validator;
}

namespace fathom::cli {

/// Checks for numeric options (CLI11's PositiveNumber and NonNegativeNumber print their range
/// up to DBL_MAX in full): "must be greater than 0, got -2", "is not a number: 'abc'".
CLI::Validator positive_number();
/// Any finite number (CLI11's ranges let NaN through).
CLI::Validator finite_number();
CLI::Validator non_negative_number();

/// The options every command that reads a volume shares: --raw, --series and --spacing.
struct InputOptions {
    std::string raw;
    std::string series;
    std::string spacing;
    ReadOptions resolve() const;
    /// InvalidArgument when an option cannot apply to input `path`: --series for anything but a
    /// DICOM folder (it used to be ignored without a word), or with --raw.
    void check(const std::string& path) const;
};
void add_input_options(CLI::App& sub, InputOptions& in);

/// Reads a volume file, DICOM folder or (decoded at full resolution) a .fvb file.
Volume load_volume(const std::string& path, const InputOptions& in);

}  // namespace fathom::cli
