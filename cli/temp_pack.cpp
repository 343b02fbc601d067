#include "temp_pack.h"
#include "progress.h"

#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>

#include <unistd.h>

#include <cstdlib>
#include <filesystem>

namespace fathom::cli {

TempPack::TempPack(const std::string& in, const InputOptions& input) {
    static int counter = 0;
    // TMPDIR (else /tmp) holds the packed volume: about half the raw voxels' bytes.
    std::error_code ec;
    const std::filesystem::path dir = std::filesystem::temp_directory_path(ec);
    const char* tmpdir = std::getenv("TMPDIR");
    FATHOM_THROW_IF(bool(ec), Io,
                    "%s: no folder to pack it into for rendering (TMPDIR '%s': %s); set TMPDIR "
                    "to a folder with room for about half its raw size, or pack it once with "
                    "fathom pack and render the .fvb",
                    in.c_str(), tmpdir ? tmpdir : "", ec.message().c_str());
    path = (dir / ("fathom-render-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) +
                   ".fvb"))
               .string();
    on_signal = std::make_unique<TempFileRegistration>(path);
    Progress progress("pack");
    PackOptions p;
    p.progress = [&](size_t done, size_t total) { progress.update(double(done), double(total)); };
    pack_file(in, input.resolve(), path, p);
}

TempPack::~TempPack() {
    std::error_code ec;
    std::filesystem::remove(path, ec);
}

}  // namespace fathom::cli
