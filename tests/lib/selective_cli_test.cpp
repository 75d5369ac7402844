// `rod render --importance ...` end to end: the maps are written, the stats say what was
// planned and shot, and bad selective options are one-line errors with exit status 2 that
// write no picture.
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

// A grey room lit by a ceiling panel, with a small red task box and a blue sphere.
const char* kRoom = R"(void light lamp 0 0 3 20 20 20
void plastic grey 0 0 5 0.6 0.6 0.6 0 0
void plastic task_box_red 0 0 5 0.8 0.1 0.1 0 0
void plastic blue 0 0 5 0.1 0.1 0.8 0 0
!genbox grey room 4 4 3 -i
!genbox task_box_red alarm 0.3 0.1 0.3 | xform -t 1.0 3.8 1.4
blue sphere ball 0 0 4 2.8 3 0.5 0.4
lamp polygon panel 0 0 12 1.5 1.5 2.99 1.5 2.5 2.99 2.5 2.5 2.99 2.5 1.5 2.99
)";

const char* kView = "-x 48 -y 48 -vp 2 0.3 1.5 -vd 0 1 0 -vh 60 -vv 60 --threads 2";

nlohmann::json read_json(const fs::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

TEST(SelectiveCli, CombinedWritesMapsAndStats) {
  const fs::path dir = test::temp_dir("SelectiveCliCombined");
  test::write_text(dir / "room.rad", kRoom);
  auto run = test::run_cli(std::string("render room.rad ") + kView +
                               " --importance combined --task 'task_*' --tiles 8 --maps maps -o out.exr"
                               " --stats s.json -q",
                           dir);
  ASSERT_EQ(run.status, 0) << run.err;
  for (const char* f : {"estimate.exr", "estimate.png", "saliency.exr", "saliency.png", "task.exr", "task.png",
                        "importance.exr", "importance.png", "rpp.exr", "rpp.png", "tiles.png", "tiles.exr"})
    EXPECT_TRUE(fs::exists(dir / "maps" / f)) << f;
  const auto s = read_json(dir / "s.json");
  const auto& g = s["guidance"];
  EXPECT_EQ(g["importance"], "combined");
  EXPECT_GT(int(g["task_pixels"]), 0);
  EXPECT_EQ(g["samples"], g["rays_planned"]);
  EXPECT_EQ(s["samples"], g["samples"]);
  const std::int64_t samples = g["samples"];
  EXPECT_GE(samples, 48 * 48);      // at least --min-rpp 1
  EXPECT_LT(samples, 5 * 48 * 48);  // less than uniform --max-rpp 5
  EXPECT_EQ(g["tiles"]["count"], 8);
  EXPECT_LT(double(g["tiles"]["predicted_max_over_mean"]), 1.5);
}

TEST(SelectiveCli, BadOptionsAreOneLineErrorsAndWriteNothing) {
  const fs::path dir = test::temp_dir("SelectiveCliBad");
  test::write_text(dir / "room.rad", kRoom);
  const std::string base = std::string("render room.rad ") + kView + " -o out.exr ";
  struct Case {
    const char* options;
    const char* says;
  };
  for (const Case& c : {Case{"--importance salient", "--importance"},
                        Case{"--importance task", "--task"},
                        Case{"--importance saliency --spp 4", "--spp"},
                        Case{"--importance combined --tiling diagonal", "diagonal"},
                        Case{"--importance combined --tiles 100 --tiling strips", "rows"},
                        Case{"--importance combined --min-rpp 6 --max-rpp 5", "--min-rpp"},
                        Case{"--importance task --task 'task_*' --fovea-deg -1", "--fovea-deg"},
                        Case{"--importance task --task 'task_*' -vtl", "--ppd"},
                        Case{"--importance adaptive --adaptive-first 0", "--adaptive-first"},
                        Case{"--importance adaptive --adaptive-floor 1.5", "--adaptive-floor"},
                        Case{"--importance saliency --selective-aa yes", "--selective-aa"}}) {
    auto run = test::run_cli(base + c.options, dir);
    EXPECT_EQ(run.status, 2) << c.options << ": " << run.err;
    EXPECT_NE(run.err.find(c.says), std::string::npos) << c.options << ": " << run.err;
    EXPECT_FALSE(fs::exists(dir / "out.exr")) << c.options;
  }
}

// --selective-aa where it cannot apply (path, no importance, on with adaptive): a warning
// when it was given, silence when it was not, and the stats say what was rendered (off);
// where it applies the stats say the mode used, fallback by default.
TEST(SelectiveCli, SelectiveAaWarnsOnlyWhenGivenWhereItHasNoEffect) {
  const fs::path dir = test::temp_dir("SelectiveCliAa");
  test::write_text(dir / "room.rad", kRoom);
  const std::string base = std::string("render room.rad ") + kView + " -o out.exr --stats s.json ";
  struct Case {
    const char* options;
    bool warns;
    const char* used;
  };
  for (const Case& c : {Case{"--importance task --task 'task_*'", false, "off"},
                        Case{"--importance task --task 'task_*' --selective-aa on", true, "off"},
                        Case{"--method ic -ab 1 -ad 32 --importance adaptive --selective-aa on", true, "off"},
                        Case{"--method ic -ab 1 -ad 32 --importance adaptive", false, "fallback"},
                        Case{"--method ic -ab 1 -ad 32 --importance saliency", false, "fallback"},
                        Case{"--method ic -ab 1 -ad 32 --importance saliency --selective-aa on", false, "on"}}) {
    auto run = test::run_cli(base + c.options, dir);
    ASSERT_EQ(run.status, 0) << c.options << ": " << run.err;
    EXPECT_EQ(run.err.find("--selective-aa") != std::string::npos, c.warns) << c.options << ": " << run.err;
    EXPECT_EQ(read_json(dir / "s.json")["guidance"]["selective_aa"], c.used) << c.options;
  }
}

}  // namespace
}  // namespace rod
