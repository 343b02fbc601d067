// libFuzzer target for the .fvb reader: any bytes must give a clean fathom::Error or a
// successful decode, never a crash, a hang or an out-of-bounds read.
#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>

namespace {
/// The reader maps files, so each input goes through one scratch file, removed at exit. A
/// plain array: no destructor runs before the atexit handler.
const char* scratch_path() {
    static char path[1024] = {};
    if (!path[0]) {
        std::snprintf(path, sizeof path, "%s/fathom-fuzz-%d.fvb",
                      std::filesystem::temp_directory_path().string().c_str(), int(::getpid()));
        std::atexit([] { std::remove(path); });
    }
    return path;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const char* path = scratch_path();
    FILE* f = std::fopen(path, "wb");
    if (!f) return 0;
    std::fwrite(data, 1, size, f);
    std::fclose(f);
    try {
        const fathom::FvbReader r(path);
        if (r.block_count() > 4096) return 0;  // keep each input fast
        alignas(64) int32_t out[fathom::kBlockVoxels];
        for (size_t b = 0; b < r.block_count(); ++b)
            for (int n : {1, 2, 4, 8, 16}) r.decode(b, n, out);
    } catch (const fathom::Error&) {
    }
    return 0;
}
