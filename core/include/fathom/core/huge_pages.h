#pragma once
/// Memory for large buffers (block pool slabs, block tables), backed by transparent huge pages
/// where the kernel offers them (THP "madvise" or "always"); elsewhere it is plain memory.
/// Touching fresh memory page by page is costly under virtualization: on the project's VM a
/// 64 MiB buffer took 147 ms to fault in with 4 KiB pages and 5 ms with 2 MiB pages
/// (BENCHMARKS.md, "Huge pages").
#include <cstddef>
#include <new>
#include <vector>

namespace fathom {

/// Requests of at least this many bytes are mapped on their own, 2 MiB-aligned and rounded up
/// to whole 2 MiB pages, and advised for huge pages (so a buffer may hold up to 2 MiB more
/// physical memory than it asked for, once its last page is touched); smaller ones come from
/// operator new.
inline constexpr size_t kHugePageBytes = size_t(2) << 20;

/// `bytes` of zeroed memory (fresh mappings are zero; small requests are zeroed here), aligned
/// to 64 bytes at least. Throws std::bad_alloc.
void* huge_alloc(size_t bytes);
/// Frees what huge_alloc(bytes) returned, given the same `bytes`.
void huge_free(void* p, size_t bytes) noexcept;
/// Advises the whole 2 MiB pages inside [p, p + bytes) for huge pages: for a large buffer
/// that a library allocated, before its pages are first touched. Advice only.
void advise_huge_pages(void* p, size_t bytes) noexcept;

/// A standard allocator over huge_alloc, for std::vector.
template <class T>
struct HugePageAllocator {
    using value_type = T;
    HugePageAllocator() noexcept = default;
    template <class U>
    HugePageAllocator(const HugePageAllocator<U>&) noexcept {}
    T* allocate(size_t n) {
        if (n > size_t(-1) / sizeof(T)) throw std::bad_alloc();
        return static_cast<T*>(huge_alloc(n * sizeof(T)));
    }
    void deallocate(T* p, size_t n) noexcept { huge_free(p, n * sizeof(T)); }
    template <class U>
    bool operator==(const HugePageAllocator<U>&) const noexcept {
        return true;
    }
};

/// A std::vector whose large buffers are on huge pages.
template <class T>
using HugeVector = std::vector<T, HugePageAllocator<T>>;

}  // namespace fathom
