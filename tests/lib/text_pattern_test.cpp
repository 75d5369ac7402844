// The text patterns brighttext, colortext and mixtext in a scene: what a surface shows
// inside and outside a character against positions worked out by hand, text moved by
// xform with its surface, malformed arguments and files refused with file:line; and the
// office's book page (Radiance's helvet.fnt) against rtrace, point by point.
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <filesystem>
#include <sstream>

#include "rod/scene/radiance_parser.h"
#include "rod/scene/scene.h"
#include "light_probes.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

// A: a box 64..192 of its 255 cell; B: 100..150. Uniform spacing (no spacing argument):
// one cell per character.
constexpr const char* kFont = "65 4  64 0  192 0  192 255  64 255\n66 4  100 0  150 0  150 255  100 255\n32 0\n";

/// What a ray straight down onto (x, y) finds on the plane z = 0: the material shaded
/// there (invisible when nothing is shown).
struct Seen {
  bool found = false;
  Material material;
};
Seen seen_at(const Scene& scene, double x, double y) {
  SurfaceHit hit;
  const Ray ray{{float(x), float(y), 1}, {0, 0, -1}};
  Seen out;
  if (!scene.intersect(ray, hit)) return out;
  Material scratch;
  out.material = scene.shade(scene.materials()[hit.material], hit, ray.dir, hit.t, scratch);
  out.found = out.material.kind != MaterialKind::invisible;
  return out;
}

/// `pattern` (a modifier named "words") on a grey plastic floor, in `dir` with kFont as
/// t.fnt and "A\nB\n" as t.txt.
std::unique_ptr<Scene> floor_with(const fs::path& dir, const std::string& pattern) {
  test::write_text(dir / "t.fnt", kFont);
  test::write_text(dir / "t.txt", "A\nB\n");
  test::write_text(dir / "scene.rad", pattern +
                                          "\nwords plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
                                          "grey polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
  return test::scene_in(dir);
}

// Anchored at the origin, a step of 1 along x, a line of 1 down -y: A fills x 0.25..0.75
// of the first line (y 0..-1), B 0.39..0.59 of the second.
TEST(TextPattern, BrighttextMultipliesByItsForegroundInsideACharacter) {
  const fs::path dir = test::temp_dir("Brighttext");
  const auto scene = floor_with(dir, "void brighttext words\n2 t.fnt t.txt\n0\n11 0 0 0 1 0 0 0 -1 0 3 .5");
  ASSERT_NE(scene, nullptr);
  EXPECT_FLOAT_EQ(seen_at(*scene, 0.5, -0.5).material.color.g, 0.5f * 3);    // in A
  EXPECT_FLOAT_EQ(seen_at(*scene, 0.1, -0.5).material.color.g, 0.5f * 0.5f);  // left of A
  EXPECT_FLOAT_EQ(seen_at(*scene, 0.5, -1.5).material.color.g, 0.5f * 3);    // in B
  EXPECT_FLOAT_EQ(seen_at(*scene, 0.3, -1.5).material.color.g, 0.5f * 0.5f);  // left of B
  EXPECT_FLOAT_EQ(seen_at(*scene, 0.5, 0.5).material.color.g, 0.5f * 0.5f);   // above the text
  EXPECT_FLOAT_EQ(seen_at(*scene, 0.5, -2.5).material.color.g, 0.5f * 0.5f);  // below its last line
}

// Words after ".": one line, joined by single spaces ("A B": B in the third cell).
TEST(TextPattern, ColortextWritesTheWordsItIsGivenInItsColours) {
  const fs::path dir = test::temp_dir("Colortext");
  const auto scene =
      floor_with(dir, "void colortext words\n4 t.fnt . A B\n0\n15 0 0 0 1 0 0 0 -1 0 1 0 0 0 0 1");
  ASSERT_NE(scene, nullptr);
  const Rgb in_b = seen_at(*scene, 2.5, -0.5).material.color;
  EXPECT_FLOAT_EQ(in_b.r, 0.5f);
  EXPECT_FLOAT_EQ(in_b.b, 0.0f);
  const Rgb between = seen_at(*scene, 1.5, -0.5).material.color;  // the space
  EXPECT_FLOAT_EQ(between.r, 0.0f);
  EXPECT_FLOAT_EQ(between.b, 0.5f);
}

// mixtext: the foreground material inside a character, the background outside; a void
// side is seen through.
TEST(TextPattern, MixtextShowsItsForegroundInsideACharacter) {
  for (const char* fore : {"red", "void"}) {
    SCOPED_TRACE(fore);
    const fs::path dir = test::temp_dir(fore[0] == 'r' ? "MixtextRed" : "MixtextVoid");
    test::write_text(dir / "t.fnt", kFont);
    test::write_text(dir / "scene.rad",
                     fmt::format("void plastic red\n0\n0\n5 .8 .1 .1 0 0\nvoid plastic green\n0\n0\n5 .1 .8 .1 0 0\n"
                                 "void mixtext mix\n5 {} green t.fnt . A\n0\n9 0 0 0 1 0 0 0 -1 0\n"
                                 "mix polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n",
                                 fore));
    const auto scene = test::scene_in(dir);
    ASSERT_NE(scene, nullptr);
    const Seen inside = seen_at(*scene, 0.5, -0.5), outside = seen_at(*scene, 0.1, -0.5);
    ASSERT_TRUE(outside.found);
    EXPECT_FLOAT_EQ(outside.material.color.g, 0.8f);
    if (fore[0] == 'r') {
      ASSERT_TRUE(inside.found);
      EXPECT_FLOAT_EQ(inside.material.color.r, 0.8f);
    } else {
      EXPECT_FALSE(inside.found);
    }
  }
}

// xform rewrites a text pattern's anchor and vectors with the surface it is on: turned by
// 90 degrees about z and moved by (5, 0, 0), A's middle (0.5, -0.5) lands at (5.5, 0.5).
TEST(TextPattern, TextMovesWithItsSurfaceUnderXform) {
  const fs::path dir = test::temp_dir("TextXform");
  test::write_text(dir / "t.fnt", kFont);
  test::write_text(dir / "t.txt", "A\n");
  test::write_text(dir / "page.rad",
                   "void brighttext words\n2 t.fnt t.txt\n0\n11 0 0 0 1 0 0 0 -1 0 3 .5\n"
                   "words plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
                   "grey polygon floor\n0\n0\n12 -2 -2 0 2 -2 0 2 2 0 -2 2 0\n");
  test::write_text(dir / "scene.rad", "!xform -rz 90 -t 5 0 0 page.rad\n");
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  EXPECT_FLOAT_EQ(seen_at(*scene, 5.5, 0.5).material.color.g, 0.5f * 3);
  EXPECT_FLOAT_EQ(seen_at(*scene, 5.5, 0.1).material.color.g, 0.5f * 0.5f);
  EXPECT_FLOAT_EQ(seen_at(*scene, 5.5, -0.5).material.color.g, 0.5f * 0.5f);  // where it was before the turn
}

TEST(TextPattern, BadArgumentsAndFilesAreRefusedWithFileAndLine) {
  const struct {
    const char* pattern;
    const char* message;
  } cases[] = {
      {"void brighttext words\n2 none.fnt t.txt\n0\n11 0 0 0 1 0 0 0 -1 0 3 .5",
       "scene.rad:1: brighttext \"words\": font file \"none.fnt\" not found on the search path (RAYPATH)"},
      {"void brighttext words\n2 t.fnt none.txt\n0\n11 0 0 0 1 0 0 0 -1 0 3 .5",
       "scene.rad:1: brighttext \"words\": text file \"none.txt\" not found on the search path (RAYPATH)"},
      {"void brighttext words\n2 t.fnt t.txt\n0\n10 0 0 0 1 0 0 0 -1 0 3",
       "scene.rad:1: brighttext \"words\": 10 real arguments, expected at least 11"},
      {"void colortext words\n2 t.fnt t.txt\n0\n11 0 0 0 1 0 0 0 -1 0 3 .5",
       "scene.rad:1: colortext \"words\": 11 real arguments, expected at least 15"},
      {"void brighttext words\n2 t.fnt t.txt\n0\n11 0 0 0 1 0 0 2 0 0 3 .5",
       "scene.rad:1: brighttext \"words\": the right and down vectors are parallel or zero"},
      {"void brighttext words\n1 t.fnt\n0\n11 0 0 0 1 0 0 0 -1 0 3 .5",
       "scene.rad:1: brighttext \"words\": 1 string arguments, expected at least 2"},
      {"void brighttext words\n2 bad.fnt t.txt\n0\n11 0 0 0 1 0 0 0 -1 0 3 .5", "bad.fnt:2: duplicate character 65"},
      {"void brighttext words\n2 t.fnt t.txt\n0\n11 0 0 0 1 0 0 0 -1 0 3e40 .5",
       "scene.rad:1: brighttext \"words\": real argument 10 (3e+40) is not a finite number"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.pattern);
    const fs::path dir = test::temp_dir("TextBad");
    test::write_text(dir / "bad.fnt", "65 0\n65 0\n");
    test::write_text(dir / "t.fnt", kFont);
    test::write_text(dir / "t.txt", "A\n");
    test::write_text(dir / "scene.rad", std::string(c.pattern) +
                                            "\nwords plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
                                            "grey polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
    auto desc = test::description_in(dir);
    ASSERT_TRUE(desc) << desc.error().message;
    auto scene = Scene::build(*desc);
    ASSERT_FALSE(scene);
    EXPECT_NE(scene.error().message.find(c.message), std::string::npos) << scene.error().message;
  }
}

// The office's first book page in Radiance's helvet.fnt, as a glow of 1 inside the letters
// and 0.25 outside, sampled by rtrace and by RoD at the same points on a grid over its
// lines 9 to 33 (the first 9 are blank): each spacing rule (none, 0, the office's
// proportional 0.2, squeezed -0.2) and a slanted down vector. Only float rounding of the
// hit point may differ (RoD's hit is a float, rtrace's a double): at most 1 point in 1000.
// (Runs of two spaces taken for columns, one rule changed, make 9,553 of 150,000 differ.)
TEST(TextPatternPeer, TheOfficeBookPageMatchesRtrace) {
  const fs::path lib = test::shared_scenes_dir() / "office" / "lib";
  if (!fs::exists(lib / "helvet.fnt") || !fs::exists(lib / "page1.txt"))
    GTEST_SKIP() << "no helvet.fnt and page1.txt in " << lib.string();
  const std::string bin = test::radiance_bin_dir("rtrace").string();
  if (bin.empty()) GTEST_SKIP() << "Radiance's rtrace not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const struct {
    const char* name;
    const char* down;
    const char* spacing;
  } variants[] = {{"uniform", "0 -.125 0", ""},
                  {"spacing 0", "0 -.125 0", " 0"},
                  {"proportional .2", "0 -.125 0", " .2"},
                  {"squeezed -.2", "0 -.125 0", " -.2"},
                  {"slanted, proportional", ".03 -.125 0", " .2"}};
  for (const auto& v : variants) {
    SCOPED_TRACE(v.name);
    const fs::path dir = test::temp_dir("TextPeer");
    fs::copy_file(lib / "helvet.fnt", dir / "helvet.fnt", fs::copy_options::overwrite_existing);
    fs::copy_file(lib / "page1.txt", dir / "page1.txt", fs::copy_options::overwrite_existing);
    const int reals = v.spacing[0] ? 12 : 11;
    test::write_text(dir / "scene.rad",
                     fmt::format("void brighttext page\n2 helvet.fnt page1.txt\n0\n{} 0 0 0 .075 0 0 {} 1 .25{}\n"
                                 "page glow paper\n0\n0\n4 1 1 1 0\n"
                                 "paper polygon sheet\n0\n0\n12 -1 -5 0 6 -5 0 6 1 0 -1 1 0\n",
                                 reals, v.down, v.spacing));
    // 600 x 250 points over 4.8 x 3 units: about 8 across a character, 10 down a line.
    std::vector<std::pair<double, double>> points;
    std::string rays;
    for (int j = 0; j < 250; ++j)
      for (int i = 0; i < 600; ++i) {
        const double x = -0.1 + (i + 0.37) * 0.008, y = -1.1 - (j + 0.61) * 0.012;
        points.emplace_back(x, y);
        rays += fmt::format("{:.9g} {:.9g} 1 0 0 -1\n", x, y);
      }
    test::write_text(dir / "rays.txt", rays);
    const std::string out = test::command_output("cd " + dir.string() + " && export RAYPATH=.:" + bin + "/../lib && " +
                                                 bin + "/oconv scene.rad > scene.oct && " + bin +
                                                 "/rtrace -w -h -ov -ab 0 scene.oct < rays.txt");
    const auto scene = test::scene_in(dir);
    ASSERT_NE(scene, nullptr);
    std::istringstream in(out);
    int letters = 0, differ = 0;
    for (const auto& [x, y] : points) {
      double r = 0, g = 0, b = 0;
      ASSERT_TRUE(in >> r >> g >> b) << "rtrace gave " << out.size() << " bytes";
      const bool theirs = g > 0.6;
      const bool ours = seen_at(*scene, x, y).material.color.g > 0.6f;
      letters += theirs;
      differ += theirs != ours;
    }
    EXPECT_GT(letters, int(points.size()) / 100);  // the page has text on it
    EXPECT_LT(letters, int(points.size()) / 2);
    EXPECT_LE(differ, int(points.size()) / 1000) << differ << " of " << points.size() << " points differ; "
                                                 << letters << " in letters by rtrace";
  }
}

}  // namespace
}  // namespace rod
