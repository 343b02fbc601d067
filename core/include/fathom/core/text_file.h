#pragma once
/// Small text outputs (stats JSON, CSV, plot scripts) written whole or not at all.
#include <string>

namespace fathom {

/// Writes `text` to a temporary file beside `path`, then renames it into place, so a failed
/// write never leaves a partial file. Throws Error(Io) naming the file.
void write_text_atomic(const std::string& path, const std::string& text);

}  // namespace fathom
