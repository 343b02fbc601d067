#include <fathom/core/error.h>
#include <fathom/core/temp_files.h>
#include <fathom/core/text_file.h>

#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace fathom {

void write_text_atomic(const std::string& path, const std::string& text) {
    const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
    const TempFileRegistration on_signal(tmp);  // removed if the process is stopped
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

void check_output_path(const std::string& path) {
    namespace fs = std::filesystem;
    FATHOM_THROW_IF(path.empty(), InvalidArgument, "the output file name is empty");
    std::error_code ec;
    FATHOM_THROW_IF(fs::is_directory(fs::path(path), ec), Io,
                    "%s: is a folder; give the output a file name", path.c_str());
    fs::path dir = fs::path(path).parent_path();
    if (dir.empty()) dir = ".";
    const fs::file_status st = fs::status(dir, ec);
    FATHOM_THROW_IF(!fs::exists(st), Io,
                    "%s: cannot create: folder '%s' does not exist; create it first", path.c_str(),
                    dir.c_str());
    FATHOM_THROW_IF(!fs::is_directory(st), Io, "%s: cannot create: '%s' is not a folder",
                    path.c_str(), dir.c_str());
    FATHOM_THROW_IF(::access(dir.c_str(), W_OK | X_OK) != 0, Io,
                    "%s: cannot create in folder '%s' (%s); check that it is writable",
                    path.c_str(), dir.c_str(), std::strerror(errno));
}

void check_free_space(const std::string& path, double bytes) {
    std::filesystem::path dir = std::filesystem::path(path).parent_path();
    if (dir.empty()) dir = ".";
    struct statvfs fs {};
    if (::statvfs(dir.c_str(), &fs) != 0) return;
    const double free_bytes = double(fs.f_bavail) * double(fs.f_frsize);
    // In the unit that shows both figures (a small output on a full disk is not "0.0 GB").
    const double unit = std::max(bytes, free_bytes) >= 1e9 ? 1e9 : 1e6;
    FATHOM_THROW_IF(bytes > free_bytes, Io,
                    "%s: the output needs %.1f %s and its folder's disk has %.1f %s free; free "
                    "space or write elsewhere",
                    path.c_str(), bytes / unit, unit == 1e9 ? "GB" : "MB", free_bytes / unit,
                    unit == 1e9 ? "GB" : "MB");
}

void check_not_input(const std::string& path, const std::string& input, const char* flag) {
    std::error_code ec;
    FATHOM_THROW_IF(std::filesystem::equivalent(path, input, ec), InvalidArgument,
                    "%s '%s' is the input %s; write the output elsewhere (fathom never "
                    "overwrites its input)",
                    flag, path.c_str(), input.c_str());
}

}  // namespace fathom
