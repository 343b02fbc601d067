#include <fathom/core/error.h>
#include <fathom/core/parallel.h>

#include <gtest/gtest.h>

#include <atomic>
#include <vector>

namespace fathom {

TEST(Parallel, ForCoversEveryIndexOnce) {
    for (int threads : {1, 2}) {
        ThreadLimit limit(threads);
        std::vector<std::atomic<int>> hits(10007);
        parallel_for(0, hits.size(), 64, [&](size_t b, size_t e) {
            EXPECT_LE(e - b, 64u);
            for (size_t i = b; i < e; ++i) ++hits[i];
        });
        for (auto& h : hits) ASSERT_EQ(h.load(), 1);
    }
}

TEST(Parallel, TilesCoverImageExactlyOnce) {
    const int w = 37, h = 23;
    std::vector<std::atomic<int>> hits(size_t(w * h));
    parallel_for_2d(w, h, 8, [&](int x0, int x1, int y0, int y1) {
        EXPECT_LE(x1 - x0, 8);
        EXPECT_LE(y1 - y0, 8);
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) ++hits[size_t(y * w + x)];
    });
    for (auto& c : hits) ASSERT_EQ(c.load(), 1);
}

TEST(Parallel, EmptyRangesCallNothing) {
    bool called = false;
    parallel_for(5, 5, 1, [&](size_t, size_t) { called = true; });
    parallel_for_2d(0, 10, 4, [&](int, int, int, int) { called = true; });
    EXPECT_FALSE(called);
}

TEST(Parallel, InvokeRunsBothAndRethrowsAfterBothStop) {
    // Each side may run loops of its own (the packer codes one row of blocks in a parallel
    // loop while the other side writes the previous row and reads the next slab).
    for (const int threads : {1, 2}) {
        ThreadLimit limit(threads);
        std::vector<std::atomic<int>> hits(1000);
        std::atomic<bool> b_ran{false};
        parallel_invoke(
            [&] {
                parallel_for(0, hits.size(), 7, [&](size_t i0, size_t i1) {
                    for (size_t i = i0; i < i1; ++i) ++hits[i];
                });
            },
            [&] { b_ran = true; });
        EXPECT_TRUE(b_ran);
        for (auto& c : hits) ASSERT_EQ(c.load(), 1);
        try {
            parallel_invoke([] {}, [] { throw Error(ErrorCode::Io, "read failed"); });
            ADD_FAILURE() << "not rethrown";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ErrorCode::Io);
            EXPECT_STREQ(e.what(), "read failed");
        }
    }
}

}  // namespace fathom
