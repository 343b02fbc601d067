#include <fathom/core/huge_pages.h>

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

namespace fathom {

TEST(HugePages, AllocationsAreZeroedAlignedAndWritableAtEverySize) {
    for (size_t bytes : {size_t(0), size_t(1), size_t(4095), kHugePageBytes - 1, kHugePageBytes,
                         kHugePageBytes + 1, 3 * kHugePageBytes + 12345}) {
        auto* p = static_cast<uint8_t*>(huge_alloc(bytes));
        ASSERT_NE(p, nullptr) << bytes;
        EXPECT_EQ(reinterpret_cast<uintptr_t>(p) % 64, 0u) << bytes;
        if (bytes >= kHugePageBytes) {
            EXPECT_EQ(reinterpret_cast<uintptr_t>(p) % kHugePageBytes, 0u) << bytes;
        }
        size_t nonzero = 0;
        for (size_t i = 0; i < bytes; ++i) nonzero += p[i] != 0;
        EXPECT_EQ(nonzero, 0u) << bytes;
        for (size_t i = 0; i < bytes; ++i) p[i] = uint8_t(i * 7);
        for (size_t i = 0; i < bytes; i += 4093) ASSERT_EQ(p[i], uint8_t(i * 7)) << bytes;
        huge_free(p, bytes);
    }
}

TEST(HugePages, AdviceOnAnotherAllocatorsBufferKeepsItsContents) {
    // A library's buffer (here operator new's): unaligned, smaller and larger than a huge
    // page, advised before and after it is written. Advice must change no byte and touch
    // nothing outside the buffer (the sanitizer build checks that).
    for (size_t bytes : {size_t(0), size_t(100), kHugePageBytes - 3, 5 * kHugePageBytes + 777}) {
        std::vector<uint8_t> v(bytes + 1);
        uint8_t* p = v.data() + 1;  // not aligned to anything
        advise_huge_pages(p, bytes);
        for (size_t i = 0; i < bytes; ++i) p[i] = uint8_t(i * 13 + 1);
        advise_huge_pages(p, bytes);
        for (size_t i = 0; i < bytes; i += 4091) ASSERT_EQ(p[i], uint8_t(i * 13 + 1)) << bytes;
        if (bytes) {
            ASSERT_EQ(p[bytes - 1], uint8_t((bytes - 1) * 13 + 1));
        }
    }
    advise_huge_pages(nullptr, 0);
}

TEST(HugePages, ImpossibleSizesThrowInsteadOfWrapping) {
    EXPECT_THROW(huge_alloc(size_t(-1)), std::bad_alloc);
    EXPECT_THROW(huge_alloc(size_t(-1) - kHugePageBytes), std::bad_alloc);
    EXPECT_THROW(HugePageAllocator<double>().allocate(size_t(-1) / 4), std::bad_alloc);
}

TEST(HugePages, VectorsKeepTheirContentsAcrossGrowth) {
    std::vector<float, HugePageAllocator<float>> v;
    for (int i = 0; i < 2000000; ++i) v.push_back(float(i));  // crosses the huge-page size
    for (int i = 0; i < 2000000; i += 999) ASSERT_EQ(v[size_t(i)], float(i));
    v.resize(10);
    v.shrink_to_fit();
    EXPECT_EQ(v.back(), 9.0f);
}

}  // namespace fathom
