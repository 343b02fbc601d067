#include "test_util.h"

#include <cstdlib>
#include <iostream>
#include <system_error>

int main(int argc, char** argv) {
    testing::InitGoogleTest(&argc, argv);
    const int failed = RUN_ALL_TESTS();
    // The scratch folders go with a passing run; a failing one keeps them for a look.
    const std::filesystem::path root = fathom::test::scratch_root();
    std::error_code ec;
    if (!std::filesystem::exists(root, ec)) return failed;
    if (failed || std::getenv("FATHOM_KEEP_SCRATCH"))
        std::cerr << "scratch folders kept in " << root.string() << "\n";
    else
        std::filesystem::remove_all(root, ec);
    return failed;
}
