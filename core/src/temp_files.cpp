#include <fathom/core/temp_files.h>

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <filesystem>

namespace fathom {

namespace {

constexpr int kSlots = 64;
constexpr size_t kPathBytes = 4096;

/// A registered path; the signal handler reads only slots in state kTaken (a lock-free
/// atomic, so reading it is async-signal-safe).
struct Slot {
    std::atomic<int> state{0};
    bool folder = false;
    char path[kPathBytes] = {};
};
constexpr int kFree = 0, kWriting = 1, kTaken = 2;
static_assert(std::atomic<int>::is_always_lock_free);

Slot g_slots[kSlots];

/// Removes the plain files of folder `path`, then the folder, with system calls only
/// (async-signal-safe in practice: getdents64 reads the entries without opendir's malloc).
void remove_folder(const char* path) {
    const int fd = ::open(path, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd >= 0) {
        alignas(8) char buf[4096];
        for (;;) {
            const ssize_t n = ::getdents64(fd, buf, sizeof buf);
            if (n <= 0) break;
            for (ssize_t at = 0; at < n;) {
                const auto* e = reinterpret_cast<const dirent64*>(buf + at);
                at += e->d_reclen;
                if (std::strcmp(e->d_name, ".") != 0 && std::strcmp(e->d_name, "..") != 0)
                    ::unlinkat(fd, e->d_name, 0);
            }
        }
        ::close(fd);
    }
    ::rmdir(path);
}

extern "C" void remove_temp_files(int sig) {
    for (Slot& s : g_slots) {
        if (s.state.load(std::memory_order_acquire) != kTaken) continue;
        if (s.folder)
            remove_folder(s.path);
        else
            ::unlink(s.path);
    }
    ::signal(sig, SIG_DFL);
    ::raise(sig);
}

}  // namespace

TempFileRegistration::TempFileRegistration(const std::string& path, bool folder) {
    std::error_code ec;
    const std::string abs = std::filesystem::absolute(path, ec).string();
    if (ec || abs.size() + 1 > kPathBytes) return;
    for (int i = 0; i < kSlots; ++i) {
        int expected = kFree;
        if (!g_slots[i].state.compare_exchange_strong(expected, kWriting)) continue;
        std::memcpy(g_slots[i].path, abs.c_str(), abs.size() + 1);
        g_slots[i].folder = folder;
        g_slots[i].state.store(kTaken, std::memory_order_release);
        m_slot = i;
        return;
    }
}

TempFileRegistration::~TempFileRegistration() {
    if (m_slot >= 0) g_slots[m_slot].state.store(kFree, std::memory_order_release);
}

void install_temp_file_cleanup() {
    // SIGABRT too: a library's failed assertion (GDCM's, on some damaged DICOM files) aborts,
    // and the abort should leave no temporary file either. SIGSEGV and the like stay with the
    // default (and with the sanitizers' own handlers in the test builds).
    for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGABRT}) {
        struct sigaction old {};
        if (::sigaction(sig, nullptr, &old) != 0 || old.sa_handler == SIG_IGN) continue;
        struct sigaction sa {};
        sa.sa_handler = remove_temp_files;
        sigemptyset(&sa.sa_mask);
        ::sigaction(sig, &sa, nullptr);
    }
}

}  // namespace fathom
