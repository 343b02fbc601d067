// The fathom executable: exit codes (0 ok, 2 usage, 3 bad input), outputs, no partial files.
#include "test_util.h"

#include <fathom/codec/fvb.h>

#include <gtest/gtest.h>
#include <zlib.h>
#include <nlohmann/json.hpp>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <set>

namespace fathom {

using test::run_fathom;
using test::scratch_dir;
using test::write_file;

namespace fs = std::filesystem;

namespace {
/// A small phantom shared by the CLI tests, written once.
const std::string& small_phantom() {
    static const std::string path = [] {
        const std::string dir = scratch_dir("phantom");
        const std::string p = dir + "/body.nrrd";
        const auto r = run_fathom("phantom --dims 48,40,96 --spacing 8,8,18 --seed 3 -o '" + p + "'");
        EXPECT_EQ(r.exit_code, 0) << r.out;
        return p;
    }();
    return path;
}
/// Runs `fathom ARGS`, expecting exit code `code` and `needs` in what it prints.
void expect_refused(const std::string& args, int code, const std::string& needs) {
    const auto r = run_fathom(args);
    EXPECT_EQ(r.exit_code, code) << args << "\n" << r.out;
    EXPECT_NE(r.out.find(needs), std::string::npos) << args << "\n" << r.out;
}
}  // namespace

TEST(Cli, HelpForEverySubcommand) {
    for (const char* sub : {"", "info", "phantom", "render", "compare", "pack", "unpack", "bench",
                            "bench report"}) {
        const auto r = run_fathom(std::string(sub) + " --help");
        EXPECT_EQ(r.exit_code, 0) << sub << r.out;
        EXPECT_NE(r.out.find("Usage"), std::string::npos) << sub << r.out;
    }
}

TEST(Cli, UsageErrorsExitTwo) {
    EXPECT_EQ(run_fathom("").exit_code, 2);
    EXPECT_EQ(run_fathom("frobnicate").exit_code, 2);
    const auto unknown = run_fathom("render x.nrrd -o y.png --no-such-flag");
    EXPECT_EQ(unknown.exit_code, 2);
    // One message in the common form, naming the subcommand and the flag.
    EXPECT_NE(unknown.out.find("fathom render: error:"), std::string::npos) << unknown.out;
    EXPECT_NE(unknown.out.find("--no-such-flag"), std::string::npos) << unknown.out;
    EXPECT_EQ(run_fathom("render x.nrrd").exit_code, 2);  // no -o
    const std::string& p = small_phantom();
    const std::string out = scratch_dir("o") + "/x.png";
    EXPECT_EQ(run_fathom("render '" + p + "' -o '" + out + "' --size 10by10").exit_code, 2);
    EXPECT_EQ(run_fathom("render '" + p + "' -o '" + out + "' --step -1").exit_code, 2);
    EXPECT_EQ(run_fathom("render '" + p + "' -o '" + out + "' --tf nosuchpreset").exit_code, 2);
    const auto same_point =
        run_fathom("render '" + p + "' -o '" + out + "' --eye 1,2,3 --target 1,2,3");
    EXPECT_EQ(same_point.exit_code, 2);
    EXPECT_NE(same_point.out.find("same point"), std::string::npos) << same_point.out;
    EXPECT_EQ(run_fathom("phantom --dims 0,4,4 -o '" + out + ".nrrd'").exit_code, 2);
    // Numbers out of their range: the flag, what it needs and what was given, in one short line.
    for (const auto& [args, needs] :
         {std::pair<std::string, std::string>{"render '" + p + "' -o '" + out + "' --zoom -1",
                                              "--zoom: must be greater than 0, got -1"},
          {"render '" + p + "' -o '" + out + "' --zoom 2x", "--zoom: is not a finite number: '2x'"},
          {"pack '" + p + "' -o '" + out + ".fvb' --lossy --max-error 0",
           "--max-error: must be greater than 0, got 0"},
          {"phantom --dims 4,4,4 --threads -1 -o '" + out + ".nrrd'",
           "--threads: must be at least 0, got -1"}}) {
        const auto r = run_fathom(args);
        EXPECT_EQ(r.exit_code, 2) << args;
        EXPECT_NE(r.out.find(needs), std::string::npos) << args << "\n" << r.out;
        EXPECT_LT(r.out.size(), 300u) << r.out;
    }
    EXPECT_FALSE(fs::exists(out));
    EXPECT_FALSE(fs::exists(out + ".fvb"));
    EXPECT_FALSE(fs::exists(out + ".nrrd"));
}

TEST(Cli, RenderRefusesNonFiniteAnglesAndCamerasOutOfReach) {
    // CLI11's ranges let NaN through, and huge coordinates overflow the camera's arithmetic:
    // each once rendered a blank image with exit code 0.
    const std::string& p = small_phantom();
    const std::string out = scratch_dir("camera") + "/x.png";
    const std::string base = "render '" + p + "' -o '" + out + "' --size 16x16 ";
    for (const auto& [args, needs] :
         {std::pair<std::string, std::string>{"--azimuth nan", "--azimuth: is not a finite number"},
          {"--azimuth inf", "--azimuth: is not a finite number"},
          {"--elevation nan", "--elevation: is not a finite number"},
          {"--perspective nan", "--perspective: is not a finite number"},
          {"--eye 1e308,0,0 --target 0,0,0", "--eye: 1e+308 mm is beyond"},
          {"--eye 0,0,0 --target 0,-2e6,0", "--target: -2e+06 mm is beyond"},
          {"--eye 0,-500,0 --target 0,0,0 --up 0,0,0", "--up: give a direction"},
          {"--frames orbit:3:x", "--frames 'orbit:3:x': expected orbit:N"},
          {"--frames orbit:", "--frames 'orbit:': expected orbit:N"}}) {
        expect_refused(base + args, 2, needs);
    }
    EXPECT_FALSE(fs::exists(out));
    // Huge but finite components of up are a direction like any other.
    const auto up = run_fathom(base + "--eye 0,-5000,0 --target 0,0,0 --up 0,1e300,1e308");
    EXPECT_EQ(up.exit_code, 0) << up.out;
}

TEST(Cli, RenderRefusesOptionsItWouldIgnore) {
    // Each of these rendered as if the option were not there, exit 0.
    const std::string& p = small_phantom();
    const std::string out = scratch_dir("ignored") + "/x.png";
    const std::string base = "render '" + p + "' -o '" + out + "' --size 16x16 ";
    for (const auto& [args, needs] :
         {std::pair<std::string, std::string>{"--reference --skip embree",
                                              "--skip applies to the fast renderer"},
          {"--reference --no-bricks", "--no-bricks applies to the fast renderer"},
          {"--reference --fixed-step", "--fixed-step applies to the fast renderer"},
          {"--reference --interp min", "--interp with --reference needs --budget"},
          {"--mip --shade", "--mip and --shade"},
          {"--up 0,1,0", "--up goes with --eye and --target"}}) {
        expect_refused(base + args, 2, needs);
    }
    EXPECT_FALSE(fs::exists(out));
    // Where they apply they are taken.
    EXPECT_EQ(run_fathom(base + "--reference --interp min --budget 64KiB").exit_code, 0);
    EXPECT_EQ(run_fathom(base + "--eye 0,-2000,0 --target 0,0,0 --up 0,0,1").exit_code, 0);
}

TEST(Cli, RenderChecksItsOutputsBeforeAnyWork) {
    // A mistyped output folder fails at once, before the volume is read or a frame rendered,
    // and leaves nothing behind: not the image when only --stats is wrong, not the first
    // frames of an orbit.
    const std::string& p = small_phantom();
    const std::string dir = scratch_dir("outputs");
    const std::string missing = dir + "/no-such-folder";
    for (const auto& [args, needs] :
         {std::pair<std::string, std::string>{"-o '" + missing + "/x.png'",
                                              "folder '" + missing + "' does not exist"},
          {"-o '" + dir + "/x.png' --stats '" + missing + "/s.json'", "does not exist"},
          {"-o '" + dir + "/x.png' --stats '" + dir + "'", "is a folder"},
          {"-o '" + dir + "/x.png' --frames orbit:3 --stats '" + missing + "/s.json'",
           "does not exist"}}) {
        const auto r = run_fathom("render '" + p + "' --size 16x16 " + args);
        EXPECT_EQ(r.exit_code, 3) << args << "\n" << r.out;
        EXPECT_NE(r.out.find(needs), std::string::npos) << args << "\n" << r.out;
        // The volume was not packed: no "packing" or render line, one error line.
        EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
    }
    const auto bmp = run_fathom("render '" + p + "' --size 16x16 -o '" + dir + "/x.bmp'");
    EXPECT_EQ(bmp.exit_code, 2) << bmp.out;
    std::set<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
    EXPECT_TRUE(names.empty()) << *names.begin();
    const auto unpack = run_fathom("unpack '" + p + "' -o '" + missing + "/u.nrrd'");
    EXPECT_EQ(unpack.exit_code, 3) << unpack.out;
    EXPECT_NE(unpack.out.find("does not exist"), std::string::npos) << unpack.out;
}

TEST(Cli, NoCommandOverwritesItsInput) {
    // An output that is the input by another spelling or through a link used to replace it:
    // `pack body.nrrd -o body.nrrd` turned the scan into a .fvb, `unpack x.fvb -o x.fvb` the
    // archive into NRRD, `compare a.png b.png --heatmap a.png` the image into its heat map.
    const std::string dir = scratch_dir("same");
    const std::string nrrd = dir + "/body.nrrd", fvb = dir + "/body.fvb", png = dir + "/a.png";
    fs::copy_file(small_phantom(), nrrd);
    ASSERT_EQ(run_fathom("pack '" + nrrd + "' -o '" + fvb + "'").exit_code, 0);
    ASSERT_EQ(run_fathom("render '" + fvb + "' -o '" + png + "' --size 16x16").exit_code, 0);
    fs::create_symlink(nrrd, dir + "/link.nrrd");
    const std::string scan = test::read_file(nrrd), archive = test::read_file(fvb),
                      image = test::read_file(png);
    for (const std::string& args :
         {"pack '" + nrrd + "' -o '" + nrrd + "'",
          "pack '" + nrrd + "' -o '" + dir + "/./body.nrrd'",
          "pack '" + dir + "/link.nrrd' -o '" + nrrd + "'",
          "pack '" + fvb + "' -o '" + dir + "/../" + fs::path(dir).filename().string() +
              "/body.fvb' --lossy --ratio 4",
          "unpack '" + fvb + "' -o '" + fvb + "'",
          "compare '" + png + "' '" + png + "' --heatmap '" + dir + "/./a.png'",
          "render '" + nrrd + "' -o '" + dir + "/b.png' --stats '" + nrrd + "'",
          "render '" + nrrd + "' -o '" + dir + "/b.png' --stats '" + dir + "/b.png'"}) {
        const auto r = run_fathom(args);
        EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.out;
        EXPECT_TRUE(r.out.find("never overwrites its input") != std::string::npos ||
                    r.out.find("the image's file too") != std::string::npos)
            << args << "\n"
            << r.out;
    }
    EXPECT_EQ(test::read_file(nrrd), scan);
    EXPECT_EQ(test::read_file(fvb), archive);
    EXPECT_EQ(test::read_file(png), image);
    EXPECT_FALSE(fs::exists(dir + "/b.png"));
}

TEST(Cli, OutputsAreNamedForWhatTheyHoldAndSeriesIsForFolders) {
    // `pack -o x.png` wrote a .fvb named .png, `phantom`/`unpack -o x.png` a NRRD; --series
    // on a file was ignored without a word. Each is a usage error now, before any work.
    const std::string& p = small_phantom();
    const std::string dir = scratch_dir("names");
    for (const auto& [args, needs] :
         {std::pair<std::string, std::string>{"pack '" + p + "' -o '" + dir + "/x.png'",
                                              "writes a .fvb file"},
          {"phantom --dims 8,8,8 -o '" + dir + "/x.png'", "writes a .nrrd file"},
          {"unpack '" + p + "' -o '" + dir + "/x.fvb'", "writes a .nrrd file"},
          {"render '" + p + "' -o '" + dir + "/x.png' --series 1.2.3", "--series picks a series"},
          {"info '" + p + "' --series 1.2.3", "--series picks a series"},
          {"pack '" + p + "' -o '" + dir + "/x.fvb' --series 1.2.3", "--series picks a series"}}) {
        expect_refused(args, 2, needs);
    }
    EXPECT_TRUE(fs::is_empty(dir));
    // A phantom the disk cannot hold (2^40 voxels, 2.2 TB) is refused before it is written.
    if (fs::space(dir).available < (uint64_t(1) << 41)) {
        const auto big = run_fathom("phantom --dims 1048576,1048576,1 -o '" + dir + "/big.nrrd'");
        EXPECT_EQ(big.exit_code, 3) << big.out;
        EXPECT_NE(big.out.find("GB free"), std::string::npos) << big.out;
        EXPECT_TRUE(fs::is_empty(dir));
    }
    // Extensions in any case.
    EXPECT_EQ(run_fathom("phantom --dims 8,8,8 -o '" + dir + "/x.NRRD'").exit_code, 0);
}

TEST(Cli, SpacingReplacesTheFilesAndIsRefusedWhereItCannotApply) {
    const std::string& p = small_phantom();
    const std::string dir = scratch_dir("spacing");
    const auto info = run_fathom("info '" + p + "' --spacing 0.5,0.75,2.5");
    EXPECT_EQ(info.exit_code, 0) << info.out;
    EXPECT_NE(info.out.find("0.5 x 0.75 x 2.5 mm"), std::string::npos) << info.out;
    ASSERT_EQ(run_fathom("pack '" + p + "' -o '" + dir + "/p.fvb'").exit_code, 0);
    for (const auto& [args, needs] :
         {std::pair<std::string, std::string>{
              "render '" + dir + "/p.fvb' -o '" + dir + "/x.png' --spacing 1,1,1",
              "keeps the spacing it was packed with"},
          {"info '" + p + "' --spacing 0,1,1", "every spacing must be positive"},
          {"info '" + p + "' --spacing 1,1", "three comma-separated numbers"},
          {"info '" + p + "' --spacing 1,1,1 --raw 8,8,8:int16:1,1,1", "--spacing and --raw"}}) {
        expect_refused(args, 2, needs);
    }
    EXPECT_FALSE(fs::exists(dir + "/x.png"));
}

TEST(Cli, StoppedCommandsLeaveNoTemporaryFiles) {
    // `kill` (SIGTERM) while a command holds a temporary file: a render's temporary .fvb of a
    // plain volume (hundreds of MB for a full body, and the packer's own temporary file) and
    // a phantom's unfinished output were left behind, and so was the folder of a gzip-wrapped
    // DICOM series' unwrapped slices. Each case waits until its temporary file
    // exists, stops the command, and checks that nothing is left but what was there before.
    const std::string dir = scratch_dir("stopped");
    const std::string tmp = dir + "/tmp", out = dir + "/out";
    fs::create_directories(tmp);
    fs::create_directories(out);
    const std::string exe = std::string("'") + FATHOM_EXE + "'";
    const std::string& p = small_phantom();
    // A gzip-wrapped "DICOM series" whose slices inflate to 1.2 GB of zeros: `info` unwraps
    // them into a temporary folder before it looks inside, so the folder must go too.
    const std::string dcm = dir + "/dcmgz";
    fs::create_directories(dcm);
    const std::string zeros(size_t(8) << 20, '\0');
    for (int i = 0; i < 150; ++i) {
        const std::string name = dcm + "/s" + std::to_string(1000 + i) + ".dcm.gz";
        gzFile gz = gzopen(name.c_str(), "wb");
        ASSERT_NE(gz, nullptr);
        ASSERT_EQ(gzwrite(gz, zeros.data(), unsigned(zeros.size())), int(zeros.size()));
        gzclose(gz);
    }
    const struct Case {
        std::string args, watch;  // what to run, and the folder its temporary file appears in
        int signal = SIGTERM;
    } cases[] = {
        {"render '" + p + "' -o '" + out + "/x.png' --size 4096x4096 --shade", tmp},
        {"phantom --dims 512,512,1200 -o '" + out + "/big.nrrd'", out},
        {"info '" + dcm + "'", tmp},
        // An abort, as a library's failed assertion gives (GDCM on some damaged files).
        {"render '" + p + "' -o '" + out + "/x.png' --size 4096x4096 --shade", tmp, SIGABRT},
    };
    for (const Case& c : cases) {
        const std::string script = "TMPDIR='" + tmp + "' " + exe + " " + c.args +
                                   " >/dev/null 2>&1 & pid=$!; i=0; while [ $i -lt 4000 ] && "
                                   "[ -z \"$(ls -A '" +
                                   c.watch +
                                   "')\" ]; do sleep 0.005; "
                                   "i=$((i+1)); done; seen=$(ls -A '" +
                                   c.watch + "' | wc -l); kill -" + std::to_string(c.signal) +
                                   " $pid 2>/dev/null; wait $pid; "
                                   "echo \"$? $seen\"";
        FILE* f = ::popen(script.c_str(), "r");
        ASSERT_NE(f, nullptr);
        char line[64] = {};
        ASSERT_NE(std::fgets(line, sizeof line, f), nullptr) << c.args;
        ::pclose(f);
        int status = 0, seen = 0;
        ASSERT_EQ(std::sscanf(line, "%d %d", &status, &seen), 2) << line;
        if (status == 0) continue;  // it finished before it could be stopped: nothing to check
        EXPECT_EQ(status, 128 + c.signal) << c.args;
        EXPECT_GT(seen, 0) << c.args;
        EXPECT_TRUE(fs::is_empty(tmp)) << c.args << ": " << fs::directory_iterator(tmp)->path();
        EXPECT_TRUE(fs::is_empty(out)) << c.args << ": " << fs::directory_iterator(out)->path();
    }
}

TEST(Cli, PngNeedsNoModuleAndOtherFormatsNameTheMissingOne) {
    // PNG goes through libpng; EXR and TIFF through the OpenImageIO module, loaded on use.
    const std::string& p = small_phantom();
    const std::string dir = scratch_dir("module");
    ::setenv("FATHOM_MODULE_DIR", (dir + "/nowhere").c_str(), 1);
    const auto png = run_fathom("render '" + p + "' -o '" + dir + "/a.png' --size 32x32");
    const auto exr = run_fathom("render '" + p + "' -o '" + dir + "/a.exr' --size 32x32");
    ::unsetenv("FATHOM_MODULE_DIR");
    EXPECT_EQ(png.exit_code, 0) << png.out;
    EXPECT_EQ(exr.exit_code, 3) << exr.out;
    EXPECT_NE(exr.out.find("libfathom_image_oiio.so"), std::string::npos) << exr.out;
    EXPECT_NE(exr.out.find("FATHOM_MODULE_DIR"), std::string::npos) << exr.out;
    std::set<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
    EXPECT_EQ(names, std::set<std::string>{"a.png"});  // no EXR, no temporary file
    // Found in the build folder by default.
    const auto found = run_fathom("render '" + p + "' -o '" + dir + "/b.exr' --size 32x32");
    EXPECT_EQ(found.exit_code, 0) << found.out;
    EXPECT_TRUE(fs::exists(dir + "/b.exr"));
}

TEST(Cli, VolumeFilesNeedTheItkModuleAndFvbFilesDoNot) {
    // NRRD, MetaImage, NIfTI and DICOM go through the ITK module, loaded on the first such
    // read; a .fvb, a phantom and fathom's own raw NRRD files never load it.
    const std::string& p = small_phantom();
    const std::string dir = scratch_dir("itk_module");
    const std::string mha = dir + "/cube.mha", fvb = dir + "/body.fvb";
    write_file(mha,
               "ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementType = MET_SHORT\n"
               "ElementSpacing = 1 1 2\nElementDataFile = LOCAL\n" +
                   std::string(4 * 4 * 4 * 2, '\x01'));
    ASSERT_EQ(run_fathom("pack '" + p + "' -o '" + fvb + "'").exit_code, 0);
    ::setenv("FATHOM_MODULE_DIR", (dir + "/nowhere").c_str(), 1);
    const auto mha_info = run_fathom("info '" + mha + "'");
    const auto fvb_info = run_fathom("info '" + fvb + "'");
    const auto fvb_render = run_fathom("render '" + fvb + "' -o '" + dir + "/a.png' --size 32x32");
    const auto nrrd_render = run_fathom("render '" + p + "' -o '" + dir + "/b.png' --size 32x32");
    ::unsetenv("FATHOM_MODULE_DIR");
    EXPECT_EQ(mha_info.exit_code, 3) << mha_info.out;
    EXPECT_NE(mha_info.out.find(mha), std::string::npos) << mha_info.out;
    EXPECT_NE(mha_info.out.find("libfathom_volume_itk.so"), std::string::npos) << mha_info.out;
    EXPECT_NE(mha_info.out.find("FATHOM_MODULE_DIR"), std::string::npos) << mha_info.out;
    EXPECT_EQ(fvb_info.exit_code, 0) << fvb_info.out;
    EXPECT_EQ(fvb_render.exit_code, 0) << fvb_render.out;
    EXPECT_EQ(nrrd_render.exit_code, 0) << nrrd_render.out;
    // A damaged module (not a shared object at all) is named with the loader's complaint.
    const std::string broken = dir + "/broken";
    fs::create_directories(broken);
    write_file(broken + "/libfathom_volume_itk.so", "not an ELF file");
    ::setenv("FATHOM_MODULE_DIR", broken.c_str(), 1);
    const auto damaged = run_fathom("info '" + mha + "'");
    ::unsetenv("FATHOM_MODULE_DIR");
    EXPECT_EQ(damaged.exit_code, 3) << damaged.out;
    EXPECT_NE(damaged.out.find("libfathom_volume_itk.so"), std::string::npos) << damaged.out;
    EXPECT_NE(damaged.out.find(broken), std::string::npos) << damaged.out;
    // Found in the build folder by default.
    const auto found = run_fathom("info '" + mha + "'");
    EXPECT_EQ(found.exit_code, 0) << found.out;
    EXPECT_NE(found.out.find("4 x 4 x 4"), std::string::npos) << found.out;
}

TEST(Cli, BenchReportRefusesBadArgumentsWithExitTwo) {
    const std::string& p = small_phantom();
    const std::string out = scratch_dir("rep") + "/report";
    const std::string base = "bench report '" + p + "' -o '" + out + "' ";
    for (const char* bad : {"--ratios 0.5", "--ratios 1,x", "--ratios ''", "--sizes 0",
                            "--sizes 12.5", "--strategies best", "--interps cubic",
                            "--tfs nosuchtf", "--views 0", "--views 1000", "--repeats -1",
                            "--no-such-flag", "--dataset 'a b'", "--step -1"}) {
        const auto r = run_fathom(base + bad);
        EXPECT_EQ(r.exit_code, 2) << bad << "\n" << r.out;
        EXPECT_FALSE(fs::exists(out)) << bad;
    }
    EXPECT_EQ(run_fathom("bench").exit_code, 2);
    EXPECT_EQ(run_fathom("bench report '" + p + "'").exit_code, 2);  // no -o
    const auto missing = run_fathom("bench report '" + out + ".nrrd' -o '" + out + "'");
    EXPECT_EQ(missing.exit_code, 3) << missing.out;
    EXPECT_FALSE(fs::exists(out));
}

TEST(Cli, BenchReportFromAPlainVolume) {
    const std::string out = scratch_dir("rep") + "/report";
    const auto r = run_fathom("bench report '" + small_phantom() + "' -o '" + out +
                              "' --sizes 24 --ratios 1,30 --interps max --tfs bone --repeats 1");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    for (const char* f : {"results.csv", "summary.md", "delta_e_vs_ratio.png", "ms_vs_delta_e.png",
                          "contact_sheet.png"})
        EXPECT_TRUE(fs::exists(out + "/" + f)) << f;
    const std::string csv = test::read_file(out + "/results.csv");
    // 8 reference views; per view tf/rece/uni at 2 ratios, plus the fixed-step baseline twice.
    EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 8 + 8 * (3 * 2 + 2));
    const std::string md = test::read_file(out + "/summary.md");
    EXPECT_NE(md.find("fathom bench report"), std::string::npos) << "summary names its command";
}

TEST(Cli, BadInputExitsThreeWithOneMessageAndNoOutput) {
    const std::string dir = scratch_dir("bad");
    write_file(dir + "/trunc.nrrd",
               "NRRD0004\ntype: short\ndimension: 3\nsizes: 32 32 32\nencoding: raw\n\n" +
                   std::string(100, '\0'));
    write_file(dir + "/tf.json", R"({"name": "x", "points": [], "colour": 1})");
    for (const std::string& cmd :
         {"info '" + dir + "/trunc.nrrd'", "info '" + dir + "/missing.nii.gz'",
          "render '" + dir + "/trunc.nrrd' -o '" + dir + "/out.png'",
          "render '" + small_phantom() + "' --tf '" + dir + "/tf.json' -o '" + dir + "/out.png'",
          "compare '" + dir + "/trunc.nrrd' '" + dir + "/trunc.nrrd'"}) {
        const auto r = run_fathom(cmd);
        EXPECT_EQ(r.exit_code, 3) << cmd << "\n" << r.out;
        EXPECT_NE(r.out.find("error"), std::string::npos) << r.out;
        EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << "one message: " << r.out;
    }
    EXPECT_FALSE(fs::exists(dir + "/out.png"));
    for (const auto& e : fs::directory_iterator(dir))
        EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
}

TEST(Cli, RenderWritesImageAndStats) {
    const std::string dir = scratch_dir("render");
    const auto r = run_fathom("render '" + small_phantom() + "' --tf bone --size 40x30 --threads 2 "
                              "--shade -o '" + dir + "/a.png' --stats '" + dir + "/s.json'");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    ASSERT_TRUE(fs::exists(dir + "/a.png"));
    const auto j = nlohmann::json::parse(test::read_file(dir + "/s.json"));
    for (const char* key : {"wall_ms", "samples", "rays", "width", "height", "threads"})
        EXPECT_TRUE(j.contains(key)) << key;
    EXPECT_EQ(j["width"], 40);
    EXPECT_EQ(j["height"], 30);
    EXPECT_EQ(j["threads"], 2);
    EXPECT_GT(j["samples"].get<double>(), 0);
    EXPECT_LE(j["rays"].get<double>(), 40 * 30);
}

// A plain volume is packed under TMPDIR to be rendered: a TMPDIR that is no folder must be
// one message naming the volume and TMPDIR, exit 3, and no image.
TEST(Cli, RenderNamesATmpdirItCannotPackInto) {
    const std::string dir = scratch_dir("tmpdir");
    for (const std::string& tmp : {dir + "/missing", small_phantom()}) {
        ::setenv("TMPDIR", tmp.c_str(), 1);
        const auto r =
            run_fathom("render '" + small_phantom() + "' --size 24x24 -o '" + dir + "/x.png'");
        ::unsetenv("TMPDIR");
        EXPECT_EQ(r.exit_code, 3) << r.out;
        EXPECT_NE(r.out.find(small_phantom()), std::string::npos) << r.out;
        EXPECT_NE(r.out.find("TMPDIR '" + tmp + "'"), std::string::npos) << r.out;
        EXPECT_EQ(r.out.find("filesystem error"), std::string::npos) << r.out;
        EXPECT_FALSE(fs::exists(dir + "/x.png"));
    }
}

TEST(Cli, FastRendererIsTheDefaultAndAgreesWithTheReference) {
    const std::string dir = scratch_dir("fast");
    // A plain volume is packed into a temporary .fvb under TMPDIR, removed afterwards.
    ::setenv("TMPDIR", dir.c_str(), 1);
    const auto r = run_fathom("render '" + small_phantom() + "' --tf skin --size 40x60 --shade -o '" + dir +
                              "/fast.png' --stats '" + dir + "/fast.json'");
    ::unsetenv("TMPDIR");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    for (const auto& e : fs::directory_iterator(dir)) EXPECT_NE(e.path().extension(), ".fvb") << e.path();
    const auto j = nlohmann::json::parse(test::read_file(dir + "/fast.json"));
    EXPECT_EQ(j["renderer"], "fast");
    EXPECT_EQ(j["interp"], "max");
    for (const char* key : {"samples_per_second_per_core", "lane_utilization", "blocks_visited", "skip_ms",
                            "sample_ms", "shade_ms", "isa", "packet_width", "skip"})
        EXPECT_TRUE(j.contains(key)) << key;
    EXPECT_GT(j["lane_utilization"].get<double>(), 0);
    EXPECT_LE(j["lane_utilization"].get<double>(), 1);
    ASSERT_EQ(run_fathom("render '" + small_phantom() + "' --tf skin --size 40x60 --shade --reference -o '" + dir +
                         "/ref.png' --stats '" + dir + "/ref.json'")
                  .exit_code,
              0);
    EXPECT_EQ(nlohmann::json::parse(test::read_file(dir + "/ref.json"))["renderer"], "reference");
    const auto c = nlohmann::json::parse(
        run_fathom("compare '" + dir + "/fast.png' '" + dir + "/ref.png' --json").out);
    EXPECT_LT(c["delta_e_rms"].get<double>(), 0.5);
    // The Embree skipping gives the same image.
    ASSERT_EQ(run_fathom("render '" + small_phantom() + "' --tf skin --size 40x60 --shade --skip embree -o '" + dir +
                         "/embree.png'")
                  .exit_code,
              0);
    const auto e = nlohmann::json::parse(
        run_fathom("compare '" + dir + "/fast.png' '" + dir + "/embree.png' --json").out);
    EXPECT_LT(e["delta_e_max"].get<double>(), 0.5);
    // Bad choices are usage errors.
    const std::string base = "render '" + small_phantom() + "' -o '" + dir + "/x.png' ";
    EXPECT_EQ(run_fathom(base + "--skip octree").exit_code, 2);
    EXPECT_EQ(run_fathom(base + "--interp cubic").exit_code, 2);
    ::setenv("FATHOM_ISA", "neon", 1);
    const auto bad_isa = run_fathom(base);
    ::unsetenv("FATHOM_ISA");
    EXPECT_EQ(bad_isa.exit_code, 2);
    EXPECT_NE(bad_isa.out.find("FATHOM_ISA"), std::string::npos) << bad_isa.out;
    ::setenv("FATHOM_PACKET_WIDTH", "4", 1);
    const auto bad_width = run_fathom(base);
    ::unsetenv("FATHOM_PACKET_WIDTH");
    EXPECT_EQ(bad_width.exit_code, 2);
    EXPECT_NE(bad_width.out.find("FATHOM_PACKET_WIDTH"), std::string::npos) << bad_width.out;
    EXPECT_FALSE(fs::exists(dir + "/x.png"));
}

TEST(Cli, CompareReportsZeroForIdenticalImagesAndJsonKeys) {
    const std::string dir = scratch_dir("cmp");
    ASSERT_EQ(run_fathom("render '" + small_phantom() + "' --tf skin --size 32x32 -o '" + dir +
                         "/a.png'").exit_code, 0);
    ASSERT_EQ(run_fathom("render '" + small_phantom() + "' --tf bone --size 32x32 -o '" + dir +
                         "/b.png'").exit_code, 0);
    auto same = run_fathom("compare '" + dir + "/a.png' '" + dir + "/a.png' --json");
    ASSERT_EQ(same.exit_code, 0) << same.out;
    auto j = nlohmann::json::parse(same.out);
    EXPECT_EQ(j["delta_e_rms"], 0.0);
    EXPECT_EQ(j["delta_e6"], 0.0);
    EXPECT_EQ(j["delta_e_max"], 0.0);
    auto diff = run_fathom("compare '" + dir + "/a.png' '" + dir + "/b.png' --json --heatmap '" +
                           dir + "/h.png'");
    ASSERT_EQ(diff.exit_code, 0) << diff.out;
    j = nlohmann::json::parse(diff.out);
    EXPECT_GT(j["delta_e_rms"].get<double>(), 0.5);
    EXPECT_TRUE(fs::exists(dir + "/h.png"));
}

TEST(Cli, InfoDescribesTheVolume) {
    const auto r = run_fathom("info '" + small_phantom() + "' --json");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["dims"], nlohmann::json({48, 40, 96}));
    EXPECT_EQ(j["units"], "HU");
    EXPECT_EQ(j["orientation"], "LPS");
    EXPECT_LT(j["physical_range"][0].get<double>(), -900);
    EXPECT_GT(j["physical_range"][1].get<double>(), 3000);  // the metal fragment
}

TEST(Cli, RawInputNeedsTheRightSize) {
    const std::string dir = scratch_dir("raw");
    write_file(dir + "/v.raw", std::string(2 * 4 * 4 * 4, '\0'));
    EXPECT_EQ(run_fathom("info '" + dir + "/v.raw' --raw 4,4,4:int16:1,1,1").exit_code, 0);
    EXPECT_EQ(run_fathom("info '" + dir + "/v.raw' --raw 4,4,5:int16:1,1,1").exit_code, 3);
    EXPECT_EQ(run_fathom("info '" + dir + "/v.raw' --raw 4,4:int16").exit_code, 2);
}

TEST(Cli, HounsfieldPresetsOnValuesThatAreNotHuWarn) {
    const std::string dir = scratch_dir("units");
    // 16³ voxels: a bright cube in a dark field, as MR shows tissue; no value is air in HU.
    std::string mr(16 * 16 * 16, char(10));
    for (int z = 4; z < 12; ++z)
        for (int y = 4; y < 12; ++y)
            for (int x = 4; x < 12; ++x) mr[size_t((z * 16 + y) * 16 + x)] = char(200);
    const std::string header =
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 16 16 16\n"
        "spacings: 1 1 1\nencoding: raw\n";
    write_file(dir + "/mr.nrrd", header + "fathom_modality:=MR\n\n" + mr);
    write_file(dir + "/plain.nrrd", header + "\n" + mr);
    // The same shape in HU-like values without a units tag: air at -1000 is there.
    std::string ct;
    for (char c : mr) {
        const int16_t v = c == char(200) ? int16_t(400) : int16_t(-1000);
        ct.append(reinterpret_cast<const char*>(&v), 2);
    }
    write_file(dir + "/ct.nrrd",
               "NRRD0004\ntype: short\ndimension: 3\nsizes: 16 16 16\n"
               "spacings: 1 1 1\nencoding: raw\nendian: little\n\n" +
                   ct);
    write_file(dir + "/tf.json",
               R"({"name": "mr", "points": [{"value": 100, "color": [1, 1, 1], "alpha": 0},)"
               R"({"value": 200, "color": [1, 1, 1], "alpha": 1}]})");
    struct Case {
        std::string args;
        std::string warning;  ///< what the one warning names; empty: no warning
    };
    const std::vector<Case> cases = {
        {"render '" + dir + "/mr.nrrd' --tf skin", "this volume is MR"},
        {"render '" + dir + "/mr.nrrd' --tf bone --reference", "this volume is MR"},
        {"render '" + dir + "/plain.nrrd' --tf bone", "values reach no air (values 10..200"},
        {"bench report '" + dir +
             "/plain.nrrd' --tfs skin,bone --ratios 1 --strategies tf "
             "--interps max --sizes 16 --views 1 --repeats 1 --no-fixed-step-baseline",
         "TFs 'skin', 'bone' are in Hounsfield units"},
        {"render '" + dir + "/mr.nrrd' --tf '" + dir + "/tf.json'", ""},
        {"render '" + dir + "/ct.nrrd' --tf bone", ""},
        {"render '" + small_phantom() + "' --tf skin", ""},
    };
    for (const Case& c : cases) {
        const bool report = c.args.rfind("bench", 0) == 0;
        const std::string out = dir + (report ? "/report" : "/a.png");
        const auto r = run_fathom(c.args + (report ? "" : " --size 16x16") + " -o '" + out + "'");
        EXPECT_EQ(r.exit_code, 0) << c.args << "\n" << r.out;
        EXPECT_TRUE(fs::exists(out)) << c.args;
        size_t warnings = 0;
        for (size_t at = r.out.find("warning"); at != std::string::npos;
             at = r.out.find("warning", at + 1))
            ++warnings;
        if (c.warning.empty()) {
            EXPECT_EQ(warnings, 0u) << c.args << "\n" << r.out;
        } else {
            EXPECT_EQ(warnings, 1u) << c.args << "\n" << r.out;
            EXPECT_NE(r.out.find(c.warning), std::string::npos) << c.args << "\n" << r.out;
            EXPECT_NE(r.out.find("Hounsfield"), std::string::npos) << r.out;
        }
        fs::remove_all(out);
    }
}

}  // namespace fathom

namespace fathom {

TEST(Cli, PackInfoUnpackRenderFvb) {
    const std::string dir = scratch_dir("fvb");
    const std::string fvb = dir + "/body.fvb";
    auto r = run_fathom("pack '" + small_phantom() + "' -o '" + fvb + "'");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    r = run_fathom("info '" + fvb + "' --json");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_TRUE(j["lossless"].get<bool>());
    EXPECT_GT(j["ratio"].get<double>(), 1.0);
    ASSERT_EQ(j["levels"].size(), 5u);
    EXPECT_LT(j["levels"][0]["bytes"].get<double>(), j["levels"][4]["bytes"].get<double>());
    // The block index is reported, and compressed: below the 136 bytes per block of its records.
    EXPECT_GT(j["index_bytes"].get<double>(), 0.0);
    EXPECT_LT(j["index_bytes"].get<double>(), 136.0 * j["blocks"].get<double>());
    EXPECT_EQ(j["format_version"].get<int>(), FvbReader::format_version_written());
    // Unpacking at full resolution gives back the input's voxels.
    r = run_fathom("unpack '" + fvb + "' --level 16 -o '" + dir + "/back.nrrd'");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    const auto a = nlohmann::json::parse(run_fathom("info '" + small_phantom() + "' --json").out);
    // The .fvb keeps where the volume lies (scripts place cameras with it).
    for (const char* key : {"dims", "origin_mm", "direction"}) {
        ASSERT_TRUE(j.contains(key)) << key;
        EXPECT_EQ(j[key], a[key]) << key;
    }
    const auto b = nlohmann::json::parse(run_fathom("info '" + dir + "/back.nrrd' --json").out);
    EXPECT_EQ(a["dims"], b["dims"]);
    EXPECT_EQ(a["physical_range"], b["physical_range"]);
    EXPECT_EQ(a["mean"], b["mean"]);
    r = run_fathom("unpack '" + fvb + "' --level 4 -o '" + dir + "/quarter.nrrd'");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    const auto q = nlohmann::json::parse(run_fathom("info '" + dir + "/quarter.nrrd' --json").out);
    EXPECT_EQ(q["dims"], nlohmann::json({12, 10, 24}));
    EXPECT_EQ(run_fathom("unpack '" + fvb + "' --level 3 -o '" + dir + "/x.nrrd'").exit_code, 2);
    // render reads .fvb too, and the image matches rendering the NRRD.
    ASSERT_EQ(run_fathom("render '" + fvb + "' --size 24x24 -o '" + dir + "/f.png'").exit_code, 0);
    ASSERT_EQ(run_fathom("render '" + small_phantom() + "' --size 24x24 -o '" + dir + "/n.png'").exit_code, 0);
    const auto c = nlohmann::json::parse(
        run_fathom("compare '" + dir + "/f.png' '" + dir + "/n.png' --json").out);
    EXPECT_EQ(c["delta_e_max"], 0.0);
}

TEST(Cli, ViewLodSelectsEveryFrameOfAnOrbitWithinTheBudget) {
    const std::string dir = scratch_dir("view_lod");
    const std::string fvb = dir + "/body.fvb";
    ASSERT_EQ(run_fathom("pack '" + small_phantom() + "' -o '" + fvb + "'").exit_code, 0);
    const auto r = run_fathom("render '" + fvb + "' --tf skin --budget 120KiB --view-lod --frames orbit:3 "
                              "--size 64x64 -o '" + dir + "/f.png' --stats '" + dir + "/s.json'");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    const auto j = nlohmann::json::parse(test::read_file(dir + "/s.json"));
    ASSERT_EQ(j["frames"].size(), 3u);
    size_t later_decodes = 0;  // the view moved, so the levels did
    for (size_t f = 0; f < 3; ++f) {
        const auto& frame = j["frames"][f];
        EXPECT_LE(frame["resident_bytes"].get<double>(), 120.0 * 1024) << "frame " << f;
        if (f > 0) later_decodes += frame["blocks_decoded"].get<size_t>();
        EXPECT_TRUE(fs::exists(dir + "/f_00" + std::to_string(f) + ".png"));
    }
    EXPECT_GT(later_decodes, 0u);
}

// An orbit writes each frame while the next one renders: each file must still be the frame
// that a render of its azimuth alone gives, and a frame that cannot be written must end the
// orbit there, with no frame after it and no temporary file.
TEST(Cli, OrbitFramesAreTheSingleRendersAndAFailedWriteEndsTheOrbit) {
    const std::string dir = scratch_dir("orbit_writes");
    const std::string fvb = dir + "/body.fvb";
    ASSERT_EQ(run_fathom("pack '" + small_phantom() + "' -o '" + fvb + "'").exit_code, 0);
    const std::string common = "render '" + fvb + "' --tf skin --budget 60KiB --size 48x40 ";
    const auto r = run_fathom(common + "--frames orbit:4 -o '" + dir + "/f.png'");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    size_t at = 0;
    for (int f = 0; f < 4; ++f) {
        const std::string name = dir + "/f_00" + std::to_string(f) + ".png";
        // Each frame's line, in order, once its file is in place.
        const size_t line = r.out.find(name + ": 48x40", at);
        ASSERT_NE(line, std::string::npos) << "frame " << f << ":\n" << r.out;
        at = line + 1;
        const std::string single = dir + "/single.png";
        ASSERT_EQ(
            run_fathom(common + "--azimuth " + std::to_string(90 * f) + " -o '" + single + "'")
                .exit_code,
            0);
        const auto c =
            nlohmann::json::parse(run_fathom("compare '" + name + "' '" + single + "' --json").out);
        EXPECT_EQ(c["delta_e_max"], 0.0) << "frame " << f;
    }

    // Frame 1's name is taken by a folder, so its file cannot be renamed into place.
    const std::string stuck = dir + "/stuck";
    fs::create_directories(stuck + "/g_001.png");
    const auto bad = run_fathom(common + "--frames orbit:4 -o '" + stuck + "/g.png'");
    EXPECT_EQ(bad.exit_code, 3) << bad.out;
    EXPECT_NE(bad.out.find("g_001.png"), std::string::npos) << bad.out;
    EXPECT_TRUE(fs::exists(stuck + "/g_000.png"));
    size_t entries = 0;
    for (const auto& e : fs::directory_iterator(stuck)) {
        (void)e;
        ++entries;
    }
    EXPECT_EQ(entries, 2u) << "g_000.png and the folder only: no later frame, no temporary file";
}

// --tf with several TFs renders them one after another from one pool (one read, one pack),
// each into its own images, which must be the single renders of that TF; lists that would
// name two TFs' images alike, or that hold an empty or unknown entry, are refused before any
// work.
TEST(Cli, SeveralTfsRenderFromOnePoolIntoTheirOwnImages) {
    const std::string dir = scratch_dir("several_tfs");
    const std::string json = dir + "/my tf.json";
    write_file(json, R"({"components": [{"type": "ramp", "from": 0, "to": 400, "alpha": 0.5,
                         "color": "#40a0ff"}]})");
    // A plain volume: packed once for all three.
    const std::string common = "render '" + small_phantom() + "' --budget 60KiB --size 48x40 ";
    const auto r = run_fathom(common + "--tf 'bodybag,bone," + json + "' -o '" + dir +
                              "/m.png' --stats '" + dir + "/m.json'");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    const std::vector<std::pair<std::string, std::string>> each = {
        {"bodybag", "bodybag"}, {"bone", "bone"}, {"my tf", json}};
    size_t at = 0;
    for (const auto& [name, spec] : each) {
        const std::string image = dir + "/m_" + name + ".png";
        const size_t line = r.out.find(image + ": 48x40", at);  // in --tf's order
        ASSERT_NE(line, std::string::npos) << name << ":\n" << r.out;
        at = line + 1;
        const std::string single = dir + "/single.png";
        ASSERT_EQ(run_fathom(common + "--tf '" + spec + "' -o '" + single + "'").exit_code, 0);
        const auto c = nlohmann::json::parse(
            run_fathom("compare '" + image + "' '" + single + "' --json").out);
        EXPECT_EQ(c["delta_e_max"], 0.0) << name;
    }
    EXPECT_FALSE(fs::exists(dir + "/m.png"));
    const auto j = nlohmann::json::parse(test::read_file(dir + "/m.json"));
    ASSERT_TRUE(j.contains("tfs")) << j.dump();
    ASSERT_EQ(j["tfs"].size(), 3u);
    EXPECT_EQ(j["tfs"][0]["tf"], "bodybag");
    EXPECT_EQ(j["tfs"][1]["tf"], "bone");
    EXPECT_GT(j["tfs"][2]["samples"].get<double>(), 0);

    // An orbit per TF: OUT_TF_NNN.
    ASSERT_EQ(
        run_fathom(common + "--tf skin,bone --frames orbit:2 -o '" + dir + "/o.png'").exit_code, 0);
    for (const char* f : {"o_skin_000.png", "o_skin_001.png", "o_bone_000.png", "o_bone_001.png"})
        EXPECT_TRUE(fs::exists(dir + "/" + f)) << f;

    // A JSON file whose name holds a comma is one TF, named as always.
    const std::string comma = dir + "/a,b.json";
    fs::copy_file(json, comma);
    ASSERT_EQ(run_fathom(common + "--tf '" + comma + "' -o '" + dir + "/c.png'").exit_code, 0);
    EXPECT_TRUE(fs::exists(dir + "/c.png"));

    // Refused before any work, naming what is wrong.
    fs::create_directories(dir + "/x");
    fs::copy_file(json, dir + "/x/my tf.json");
    const std::string out = " -o '" + dir + "/bad.png'";
    expect_refused(common + "--tf bone,bone" + out, 2, "give each TF once");
    expect_refused(common + "--tf 'bone," + json + "," + dir + "/x/my tf.json'" + out, 2,
                   "*_my tf");
    expect_refused(common + "--tf bone,,skin" + out, 2, "an empty entry");
    expect_refused(common + "--tf bone,skni" + out, 2, "skni");
    for (const auto& e : fs::directory_iterator(dir))
        EXPECT_EQ(e.path().filename().string().rfind("bad", 0), std::string::npos)
            << e.path() << " written by a refused command";
}

TEST(Cli, DamagedFvbExitsThree) {
    const std::string dir = scratch_dir("fvb");
    const std::string fvb = dir + "/body.fvb";
    ASSERT_EQ(run_fathom("pack '" + small_phantom() + "' -o '" + fvb + "'").exit_code, 0);
    const std::string good = test::read_file(fvb);
    write_file(dir + "/cut.fvb", good.substr(0, good.size() / 2));
    for (const char* cmd : {"info", "unpack", "render"}) {
        const std::string out = std::string(cmd) == "render" ? "/o.png" : "/o.nrrd";
        const auto r =
            run_fathom(std::string(cmd) + " '" + dir + "/cut.fvb' -o '" + dir + out + "'");
        if (std::string(cmd) == "info") continue;  // info takes no -o: usage error checked below
        EXPECT_EQ(r.exit_code, 3) << cmd << r.out;
        EXPECT_NE(r.out.find("cut.fvb"), std::string::npos) << r.out;
    }
    EXPECT_EQ(run_fathom("info '" + dir + "/cut.fvb'").exit_code, 3);
    EXPECT_FALSE(fs::exists(dir + "/o.nrrd"));
    EXPECT_FALSE(fs::exists(dir + "/o.png"));
    EXPECT_EQ(run_fathom("pack '" + small_phantom() + "' -o '" + dir + "/x.fvb' --max-error 5").exit_code, 2);
    EXPECT_EQ(run_fathom("pack '" + small_phantom() + "' -o '" + dir + "/x.fvb' --lossy").exit_code, 2);
}

}  // namespace fathom
