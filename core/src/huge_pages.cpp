#include <fathom/core/huge_pages.h>

#include <cstdint>
#include <cstring>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace fathom {

namespace {
size_t round_up(size_t v, size_t to) {
    return (v + to - 1) / to * to;
}
constexpr size_t kSmallAlign = 64;
}  // namespace

void* huge_alloc(size_t bytes) {
    if (bytes > (size_t(-1) >> 1)) throw std::bad_alloc();  // so the rounding below cannot wrap
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    if (bytes >= kHugePageBytes) {
        // Map one huge page more than needed and trim both ends, so the buffer starts on a
        // 2 MiB boundary and spans whole huge pages: its tail too is backed by one, not by
        // 4 KiB pages faulted in one at a time.
        const size_t len = round_up(bytes, kHugePageBytes), span = len + kHugePageBytes;
        void* raw = mmap(nullptr, span, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
        if (raw == MAP_FAILED) throw std::bad_alloc();
        const uintptr_t start = reinterpret_cast<uintptr_t>(raw);
        const uintptr_t aligned = round_up(start, kHugePageBytes);
        if (aligned > start) munmap(raw, aligned - start);
        const uintptr_t end = start + span, used_end = aligned + len;
        if (end > used_end) munmap(reinterpret_cast<void*>(used_end), end - used_end);
        void* p = reinterpret_cast<void*>(aligned);
        madvise(p, len, MADV_HUGEPAGE);  // advice only: without THP the pages are small
        return p;
    }
#endif
    void* p = ::operator new(bytes ? bytes : 1, std::align_val_t(kSmallAlign));
    std::memset(p, 0, bytes);
    return p;
}

void huge_free(void* p, size_t bytes) noexcept {
    if (!p) return;
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    if (bytes >= kHugePageBytes) {
        munmap(p, round_up(bytes, kHugePageBytes));
        return;
    }
#endif
    ::operator delete(p, std::align_val_t(kSmallAlign));
}

void advise_huge_pages(void* p, size_t bytes) noexcept {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    const uintptr_t begin = round_up(reinterpret_cast<uintptr_t>(p), kHugePageBytes);
    const uintptr_t end =
        (reinterpret_cast<uintptr_t>(p) + bytes) / kHugePageBytes * kHugePageBytes;
    if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
    (void)p, (void)bytes;
#endif
}

}  // namespace fathom
