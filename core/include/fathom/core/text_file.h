#pragma once
/// Small text outputs (stats JSON, CSV, plot scripts) written whole or not at all.
#include <string>

namespace fathom {

/// Writes `text` to a temporary file beside `path`, then renames it into place, so a failed
/// write never leaves a partial file. Throws Error(Io) naming the file.
void write_text_atomic(const std::string& path, const std::string& text);

/// Throws Error(Io) naming `path` unless a file can be created there: its folder exists, is a
/// folder and is writable, and `path` is not itself a folder. Commands call it for each output
/// before any work, so a mistyped output path costs no render or decode.
void check_output_path(const std::string& path);

/// Throws Error(Io) naming `path` when its folder's disk has fewer than `bytes` free, so a
/// large output is refused at once rather than after minutes of work, when the disk runs out.
/// Does nothing when the free space cannot be read.
void check_free_space(const std::string& path, double bytes);

/// Throws Error(InvalidArgument) when output `path` (given with `flag`) is the file `input`
/// by any name (another spelling of the path, a link), so no command overwrites its input.
void check_not_input(const std::string& path, const std::string& input, const char* flag);

}  // namespace fathom
