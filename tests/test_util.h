#pragma once
// Shared helpers for the test suite: scratch folders, the real-data folder, the CLI.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace fathom::test {

/// The folder of real scans: $FATHOM_DATA, else ../shared/data beside the checkout.
inline std::string data_dir() {
    if (const char* env = std::getenv("FATHOM_DATA")) return env;
    return FATHOM_DATA_DIR;
}

/// Path of a dataset file, or "" when the data folder is absent.
inline std::string data_path(const std::string& rel) {
    const std::filesystem::path p = std::filesystem::path(data_dir()) / rel;
    return std::filesystem::exists(p) ? p.string() : std::string();
}

#define FATHOM_REQUIRE_DATA(var, rel)                                                          \
    const std::string var = ::fathom::test::data_path(rel);                                    \
    if (var.empty())                                                                           \
    GTEST_SKIP() << "real-scan folder not found (" << ::fathom::test::data_dir() << "/" << rel \
                 << "); set FATHOM_DATA to the shared/data folder to run this test"

/// This process's folder of scratch folders. test_main.cpp removes it after the run when
/// every test passed; after a failure it is kept, and named, for a look.
inline std::filesystem::path scratch_root() {
    return std::filesystem::path(testing::TempDir()) /
           ("fathom-tests-" + std::to_string(::getpid()));
}

/// A fresh scratch folder for one test (or for a fixture that tests share), under
/// scratch_root().
inline std::string scratch_dir(const std::string& name) {
    const auto* info = testing::UnitTest::GetInstance()->current_test_info();
    std::filesystem::path p =
        scratch_root() / (std::string(info->test_suite_name()) + "-" + info->name() + "-" + name);
    std::filesystem::remove_all(p);
    std::filesystem::create_directories(p);
    return p.string();
}

inline void write_file(const std::string& path, const std::string& bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), std::streamsize(bytes.size()));
}

inline std::string read_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

/// Result of running the fathom executable.
struct RunResult {
    int exit_code = -1;
    std::string out;  ///< stdout and stderr together
};

/// Runs `fathom ARGS` through the shell; args are passed as they are.
inline RunResult run_fathom(const std::string& args) {
    const std::string cmd = std::string("'") + FATHOM_EXE + "' " + args + " 2>&1";
    RunResult r;
    FILE* p = ::popen(cmd.c_str(), "r");
    if (!p) return r;
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
    const int status = ::pclose(p);
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return r;
}

}  // namespace fathom::test
