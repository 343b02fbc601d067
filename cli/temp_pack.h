#pragma once
// A lossless .fvb packed from a plain volume for the renderers that read block pools.
#include "options.h"

#include <fathom/core/temp_files.h>

#include <memory>
#include <string>

namespace fathom::cli {

/// Packs `in` into a temporary .fvb under TMPDIR (with a progress bar on a terminal), and
/// removes it when destroyed.
struct TempPack {
    std::string path;
    std::unique_ptr<TempFileRegistration> on_signal;  ///< path goes if the process is stopped
    TempPack(const std::string& in, const InputOptions& input);
    ~TempPack();
    TempPack(const TempPack&) = delete;
    TempPack& operator=(const TempPack&) = delete;
};

}  // namespace fathom::cli
