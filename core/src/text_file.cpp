#include <fathom/core/error.h>
#include <fathom/core/text_file.h>

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace fathom {

void write_text_atomic(const std::string& path, const std::string& text) {
    const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
    {
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        FATHOM_THROW_IF(!out, Io, "%s: cannot create (%s); check that its folder exists and is writable",
                        path.c_str(), std::strerror(errno));
        out << text;
        out.close();
        if (!out) {
            std::remove(tmp.c_str());
            FATHOM_THROW(Io, "%s: write failed (disk full?)", path.c_str());
        }
    }
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) std::remove(tmp.c_str());
    FATHOM_THROW_IF(bool(ec), Io, "%s: cannot rename into place (%s)", path.c_str(), ec.message().c_str());
}

}  // namespace fathom
