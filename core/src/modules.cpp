#include "modules_local.h"

#include <fathom/core/error.h>

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <vector>

namespace fathom::detail {

namespace {

std::string executable_dir() {
    std::error_code ec;
    const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    return ec ? std::string() : exe.parent_path().string();
}

}  // namespace

void* open_module(const char* file, const char* const* symbols, void** addresses,
                  std::string& tried, std::string& failure) {
    std::vector<std::string> dirs;
    if (const char* env = std::getenv("FATHOM_MODULE_DIR"); env && *env) {
        dirs.push_back(env);
    } else {
        dirs.push_back(executable_dir());
#ifdef FATHOM_MODULE_BUILD_DIR
        dirs.push_back(FATHOM_MODULE_BUILD_DIR);
#endif
    }
    tried.clear();
    failure.clear();
    for (const std::string& dir : dirs) {
        if (dir.empty()) continue;
        const std::string path = dir + "/" + file;
        tried += (tried.empty() ? "" : ", ") + dir;
        if (!std::filesystem::exists(path)) continue;
        void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
        if (!handle) {
            const char* e = ::dlerror();
            failure = format(" (%s)", e ? e : "dlopen failed");
            continue;
        }
        bool all = true;
        for (size_t i = 0; symbols[i]; ++i) {
            addresses[i] = ::dlsym(handle, symbols[i]);
            all = all && addresses[i];
        }
        if (all) return handle;  // never closed: the libraries keep global state
        failure = format(" (%s lacks its entry points)", path.c_str());
    }
    return nullptr;
}

}  // namespace fathom::detail
