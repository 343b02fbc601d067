#include <fathom/core/error.h>
#include <fathom/core/text_file.h>

#include "test_util.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace fathom {
namespace {

/// The Error that f throws, or a failure.
template <class F>
std::string error_of(F f) {
    try {
        f();
    } catch (const Error& e) {
        return e.what();
    }
    ADD_FAILURE() << "no error";
    return {};
}

TEST(TextFile, FreeSpaceIsCheckedAgainstTheOutputsDisk) {
    // unpack and the NRRD writer call it before any work: an output its disk cannot hold.
    const std::string dir = test::scratch_dir("space");
    const std::string out = dir + "/big.nrrd";
    EXPECT_NO_THROW(check_free_space(out, 1.0));
    const std::string msg = error_of([&] { check_free_space(out, 1e18); });
    EXPECT_NE(msg.find(out), std::string::npos) << msg;
    EXPECT_NE(msg.find("1000000000.0 GB"), std::string::npos) << msg;
    EXPECT_NE(msg.find("GB free"), std::string::npos) << msg;
    EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(TextFile, AnOutputThatIsItsInputByAnyNameIsRefused) {
    const std::string dir = test::scratch_dir("input");
    const std::string in = dir + "/scan.nrrd";
    test::write_file(in, "bytes");
    std::filesystem::create_symlink(in, dir + "/link.nrrd");
    for (const std::string& out : {in, dir + "/./scan.nrrd", dir + "/link.nrrd"}) {
        const std::string msg = error_of([&] { check_not_input(out, in, "-o"); });
        EXPECT_NE(msg.find("never overwrites its input"), std::string::npos) << out << ": " << msg;
    }
    EXPECT_NO_THROW(check_not_input(dir + "/other.nrrd", in, "-o"));
    EXPECT_EQ(test::read_file(in), "bytes");
}

}  // namespace
}  // namespace fathom
