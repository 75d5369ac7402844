// `rod render` on bad input: a one-line error naming file:line, exit status 2, and no
// output file; on good input: the outputs and the stats JSON.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

using test::CliRun;

CliRun run_rod(const std::string& args, const fs::path& dir) { return test::run_cli(args, dir); }

void write(const fs::path& file, const std::string& text) { test::write_text(file, text); }

const char* kView = "-vp 0 -3 1 -vd 0 1 0 -vh 40 -vv 40 -x 8 -y 8 --spp 1";

struct BadCase {
  const char* name;
  std::string scene;
  std::string expect;  // substring of the error line
};

class CliBadInput : public testing::TestWithParam<BadCase> {};

TEST_P(CliBadInput, OneLineErrorExitTwoNoOutput) {
  const BadCase& c = GetParam();
  const fs::path dir = test::temp_dir(c.name);
  write(dir / "bad.rad", c.scene);
  write(dir / "cycle_a.rad", "!xform cycle_b.rad\n");
  write(dir / "cycle_b.rad", "!xform cycle_a.rad\n");
  const CliRun r = run_rod(std::string("render bad.rad ") + kView + " -o out.exr -o out.png", dir);
  EXPECT_EQ(r.status, 2) << r.err;
  ASSERT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "one line: " << r.err;
  EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out.exr"));
  EXPECT_FALSE(fs::exists(dir / "out.png"));
  for (const auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << "temporary left: " << e.path();
}

const std::string kMat = "void plastic grey 0 0 5 .5 .5 .5 0 0\n";

INSTANTIATE_TEST_SUITE_P(
    Cases, CliBadInput,
    testing::Values(
        BadCase{"wrong_count", kMat + "grey polygon p 0 0 7 0 0 0 1 0 0 1\n", "bad.rad:2"},
        BadCase{"unknown_modifier", "nothing polygon p 0 0 9 0 0 0 1 0 0 1 1 0\n", "bad.rad:1"},
        BadCase{"unknown_type", kMat + "grey blob b 0 0 1 1\n", "bad.rad:2"},
        BadCase{"nan", kMat + "grey sphere s 0 0 4 0 0 nan 1\n", "bad.rad:2"},
        BadCase{"inf", kMat + "grey sphere s 0 0 4 0 0 1e999 1\n", "bad.rad:2"},
        // Finite as a double, infinite as RoD's float geometry (the fuzzer's find).
        BadCase{"float_overflow", kMat + "grey cup c 0 0 8 0 0 4e59 0 0 1 .2 .3\n", "bad.rad:2: cup \"c\": number 4e+59 out of range"},
        // Finite as a float, beyond the origins Embree takes (1.8e18; the fuzzer's second find).
        BadCase{"embree_range", kMat + "grey tube t 0 0 7 0 2.6e25 0 0 0 1 .5\n", "bad.rad:2: tube \"t\": number 2.6e+25 out of range"},
        BadCase{"mist_negative", "void mist fog 0 0 3 .1 -1 .1\nfog sphere s 0 0 4 0 0 0 1\n",
                "bad.rad:1: mist \"fog\": extinction and albedo must be >= 0"},
        BadCase{"mist_eccentricity", "void mist fog 0 0 7 .1 .1 .1 .5 .5 .5 2\nfog sphere s 0 0 4 0 0 0 1\n",
                "bad.rad:1: mist \"fog\": eccentricity must lie in [-1, 1]"},
        BadCase{"mist_eight_reals", "void mist fog 0 0 8 .1 .1 .1 .5 .5 .5 .2 1\nfog sphere s 0 0 4 0 0 0 1\n",
                "bad.rad:1: mist \"fog\": 8 real arguments, expected 0 to 7"},
        BadCase{"mist_too_many_sources",
                "void mist fog 33 l0 l1 l2 l3 l4 l5 l6 l7 l8 l9 l10 l11 l12 l13 l14 l15 l16 "
                "l17 l18 l19 l20 l21 l22 l23 l24 l25 l26 l27 l28 l29 l30 l31 l32 0 3 .1 .1 .1\nfog sphere s 0 0 4 0 0 0 1\n",
                "bad.rad:1: mist \"fog\": too many sources in list: at most 32"},
        BadCase{"truncated", kMat + "grey polygon p 0 0 9 0 0 0 1 0", "bad.rad:2"},
        BadCase{"garbage", std::string("\x7f" "ELF\x01\x02\x00\xff\xfe garbage", 18), "bad.rad:1"},
        BadCase{"huge_count", kMat + "grey polygon p 0 0 99999999999 0 0 0\n", "bad.rad:2"},
        BadCase{"missing_include", "!xform no_such_file.rad\n", "bad.rad:1"},
        BadCase{"include_cycle", "!xform cycle_a.rad\n", "cycle"},
        BadCase{"command_refused", "!gensky 3 21 12\n", "--allow-commands"}),
    [](const testing::TestParamInfo<BadCase>& info) { return std::string(info.param.name); });

TEST(Cli, MissingSceneFileExitTwo) {
  const fs::path dir = test::temp_dir("missing_scene");
  const CliRun r = run_rod(std::string("render nowhere.rad ") + kView + " -o out.exr", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("nowhere.rad"), std::string::npos) << r.err;
}

TEST(Cli, BadOptionValuesExitTwo) {
  const fs::path dir = test::temp_dir("bad_options");
  write(dir / "ok.rad", kMat + "grey sphere s 0 0 4 0 0 1 0.5\n");
  for (const std::string args : {"-vp 0 x 1", "--spp 0", "-x -5", "-vh 0", "-o out.tiff", "--filter lanczos",
                                 "--method ic -dr 9", "--method ic -dr -1", "--method ic -dr x",
                                 "--method ic -me 0.1 -1 0", "--method ic -me 0.1 0.1", "--method ic -ma 0.5 1.5 0",
                                 "--method ic -mg 2", "--method ic -ms -1", "--method ic -ms x"}) {
    const CliRun r = run_rod("render ok.rad -x 8 -y 8 " + args + " -o out.exr", dir);
    EXPECT_EQ(r.status, 2) << args << ": " << r.err;
    EXPECT_FALSE(r.err.empty()) << args;
    EXPECT_FALSE(fs::exists(dir / "out.exr")) << args;
  }
}

TEST(Cli, RendersAndWritesStats) {
  const fs::path dir = test::temp_dir("render_ok");
  write(dir / "ok.rad", kMat + "void light lamp 0 0 3 5 5 5\n" + "grey sphere s 0 0 4 0 0 1 0.5\n" +
                            "lamp polygon panel 0 0 12 -1 -1 3  -1 1 3  1 1 3  1 -1 3\n");
  const CliRun r = run_rod(std::string("render ok.rad ") + kView +
                            " -o sub/out.exr -o out.hdr -o out.png --stats stats.json -q", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "sub" / "out.exr"));
  EXPECT_TRUE(fs::exists(dir / "out.hdr"));
  EXPECT_TRUE(fs::exists(dir / "out.png"));
  std::ifstream in(dir / "stats.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["width"], 8);
  EXPECT_EQ(j["rays"]["camera"], 64);
  EXPECT_EQ(j["scene"]["quadrics"], 1);
  EXPECT_EQ(j["scene"]["triangles"], 2);
  EXPECT_EQ(j["scene"]["lights"], 1) << "the square panel is one parallelogram source";
  for (const char* key : {"seconds_total", "seconds_build", "seconds_render", "samples", "threads", "peak_rss_mb"})
    EXPECT_TRUE(j.contains(key)) << key;
}

// rpict's options files and variables (expandarg()): "@FILE" stands for the file's words,
// "$VAR" for the variable's, expanded again where they begin so; a missing file or
// variable, a file that names itself or one that is no regular file (/dev/zero would
// never end), is a one-line error with exit status 2.
TEST(Cli, OptionsFromFilesAndVariables) {
  const fs::path dir = test::temp_dir("options_files");
  write(dir / "ok.rad", kMat + "grey sphere s 0 0 4 0 0 1 0.5\n");
  write(dir / "view.opt", "-vp 0 -3 1 -vd 0 1 0\n  -vh 40 -vv 40 @size.opt\n");
  write(dir / "size.opt", "-x 6\t-y 4 $ROD_TEST_MORE");
  ASSERT_EQ(setenv("ROD_TEST_MORE", "--spp 2 -pa 0", 1), 0);
  const CliRun r = run_rod("render ok.rad @view.opt -q -o out.exr --stats s.json", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  std::ifstream in(dir / "s.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["width"], 6);
  EXPECT_EQ(j["height"], 4);
  EXPECT_EQ(j["spp"], 2);
  write(dir / "self.opt", "-x 8 @self.opt\n");
  for (const auto& [args, names] : std::vector<std::pair<std::string, std::string>>{
           {"@nowhere.opt", "nowhere.opt"}, {"@self.opt", "@self.opt"}, {"'$ROD_TEST_UNSET'", "$ROD_TEST_UNSET"},
           {"@/dev/zero", "/dev/zero"}}) {
    unsetenv("ROD_TEST_UNSET");
    const CliRun bad = run_rod("render ok.rad " + args + " -o bad.exr", dir);
    EXPECT_EQ(bad.status, 2) << args << ": " << bad.err;
    EXPECT_EQ(bad.err.find('\n'), bad.err.size() - 1) << "one line: " << bad.err;
    EXPECT_NE(bad.err.find(names), std::string::npos) << bad.err;
    EXPECT_FALSE(fs::exists(dir / "bad.exr")) << args;
  }
  // After "--" a word is a scene file as written.
  write(dir / "@odd.rad", kMat + "grey sphere s 0 0 4 0 0 1 0.5\n");
  const CliRun odd = run_rod(std::string("render ") + kView + " -q -o odd.exr -- @odd.rad", dir);
  EXPECT_EQ(odd.status, 0) << odd.err;
}

// rpict's order, options first and the scene last: `-o` and `--task` take one value each,
// and the files after them are scenes (a greedy -o once took the scene for an image).
TEST(Cli, ScenesAfterOutputAndTaskOptionsStayScenes) {
  const fs::path dir = test::temp_dir("scene_last");
  write(dir / "a.rad", kMat + "void light lamp 0 0 3 5 5 5\n");
  write(dir / "b.rad", "grey sphere s 0 0 4 0 0 1 0.5\nlamp polygon panel 0 0 12 -1 -1 3  -1 1 3  1 1 3  1 -1 3\n");
  CliRun r = run_rod(std::string("render ") + kView + " -q -o out.exr a.rad b.rad", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "out.exr"));
  r = run_rod("render -vp 0 -3 1 -vd 0 1 0 -vh 40 -vv 40 -x 8 -y 8 -q --importance task -o task.exr --task 's*' a.rad b.rad",
              dir);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "task.exr"));
}

}  // namespace
}  // namespace rod
