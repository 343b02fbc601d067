// libFuzzer target for the .fvb reader: any bytes must give a clean fathom::Error or a
// successful decode, never a crash, a hang or an out-of-bounds read.
#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>

#include <cstdint>
#include <cstdio>
#include <string>
#include <unistd.h>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static const std::string path = "/tmp/fathom-fuzz-" + std::to_string(::getpid()) + ".fvb";
    FILE* f = std::fopen(path.c_str(), "wb");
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
