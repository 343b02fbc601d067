#include "temp_pack.h"
#include "progress.h"

#include <fathom/codec/fvb.h>

#include <unistd.h>

#include <filesystem>

namespace fathom::cli {

TempPack::TempPack(const std::string& in, const InputOptions& input) {
    static int counter = 0;
    path =
        (std::filesystem::temp_directory_path() /
         ("fathom-render-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + ".fvb"))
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
