#include "rod/scene/genbox.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "rod/math/vec.h"
#include "rod/scene/radiance_parser.h"
#include "test_paths.h"

namespace rod {
namespace {

std::vector<std::string> words(std::initializer_list<const char*> w) {
  return std::vector<std::string>(w.begin(), w.end());
}

const RadObject* find(const std::vector<RadObject>& objects, const std::string& name) {
  for (const auto& o : objects)
    if (o.name == name) return &o;
  return nullptr;
}

// The box 1 x 2 x 3 of genbox(1), faces written out by hand: name and vertices in order.
struct Face {
  const char* name;
  std::vector<double> reals;
};

TEST(Genbox, PlainBoxIsSixOutwardQuadsWithGenboxNames) {
  auto box = run_genbox(words({"wood", "b", "1", "2", "3"}));
  ASSERT_TRUE(box) << box.error().message;
  const std::vector<Face> expected{
      {"b.1540", {1, 0, 0, 1, 0, 3, 0, 0, 3, 0, 0, 0}},
      {"b.4620", {0, 0, 3, 0, 2, 3, 0, 2, 0, 0, 0, 0}},
      {"b.2310", {0, 2, 0, 1, 2, 0, 1, 0, 0, 0, 0, 0}},
      {"b.3267", {1, 2, 0, 0, 2, 0, 0, 2, 3, 1, 2, 3}},
      {"b.5137", {1, 0, 3, 1, 0, 0, 1, 2, 0, 1, 2, 3}},
      {"b.6457", {0, 2, 3, 0, 0, 3, 1, 0, 3, 1, 2, 3}},
  };
  ASSERT_EQ(box->size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const RadObject& o = (*box)[i];
    EXPECT_EQ(o.name, expected[i].name);
    EXPECT_EQ(o.type, "polygon");
    EXPECT_EQ(o.modifier_name, "wood");
    EXPECT_TRUE(o.strings.empty());
    EXPECT_EQ(o.reals, expected[i].reals) << o.name;
  }
  // Outward normals: the first face (y = 0) by the right-hand rule points along -y.
  const auto& r = (*box)[0].reals;
  const Vec3d e1{r[3] - r[0], r[4] - r[1], r[5] - r[2]}, e2{r[6] - r[3], r[7] - r[4], r[8] - r[5]};
  EXPECT_LT(cross(e1, e2).y, 0.0);
}

TEST(Genbox, InvertFlipsEveryCoordinateSoNormalsPointIn) {
  auto box = run_genbox(words({"m", "b", "1", "2", "3", "-i"}));
  ASSERT_TRUE(box) << box.error().message;
  ASSERT_EQ(box->size(), 6u);
  EXPECT_EQ((*box)[0].name, "b.1540");
  EXPECT_EQ((*box)[0].reals, (std::vector<double>{0, 2, 3, 0, 2, 0, 1, 2, 0, 1, 2, 3}));
}

TEST(Genbox, BevelMakesTwentySixPolygons) {
  auto box = run_genbox(words({"m", "b", "1", "2", "3", "-b", ".1"}));
  ASSERT_TRUE(box) << box.error().message;
  ASSERT_EQ(box->size(), 26u);
  for (const auto& o : *box) EXPECT_EQ(o.type, "polygon");
  // The inset y = 0 face: vertices 051 055 054 050 (octal: bits 3-5 inset x, y, z).
  const RadObject* face = find(*box, "b.dhgc");
  ASSERT_NE(face, nullptr);
  EXPECT_EQ(face->reals, (std::vector<double>{.9, 0, .1, .9, 0, 2.9, .1, 0, 2.9, .1, 0, .1}));
  // The corner triangle at the origin: 030 050 060.
  const RadObject* corner = find(*box, "b.Mck");
  ASSERT_NE(corner, nullptr);
  EXPECT_EQ(corner->reals, (std::vector<double>{.1, .1, 0, .1, 0, .1, 0, .1, .1}));
  EXPECT_EQ(box->back().name, "b.Trj");  // corner 037 067 057 is written last
}

TEST(Genbox, RoundedEdgesAreCylindersAndCornersSpheres) {
  auto box = run_genbox(words({"m", "b", "1.4", ".5", "1.1", "-r", ".05"}));
  ASSERT_TRUE(box) << box.error().message;
  ASSERT_EQ(box->size(), 26u);
  int polygons = 0, cylinders = 0, spheres = 0;
  for (const auto& o : *box) {
    polygons += o.type == "polygon";
    cylinders += o.type == "cylinder";
    spheres += o.type == "sphere";
  }
  EXPECT_EQ(polygons, 6);
  EXPECT_EQ(cylinders, 12);
  EXPECT_EQ(spheres, 8);
  const RadObject* edge = find(*box, "b.st");  // 070 to 071: along x at the inset origin
  ASSERT_NE(edge, nullptr);
  EXPECT_EQ(edge->type, "cylinder");
  EXPECT_EQ(edge->reals, (std::vector<double>{.05, .05, .05, 1.35, .05, .05, .05}));
  const RadObject* ball = find(*box, "b.z");  // 077: the far corner
  ASSERT_NE(ball, nullptr);
  EXPECT_EQ(ball->type, "sphere");
  EXPECT_EQ(ball->reals, (std::vector<double>{1.35, .45, 1.05, .05}));
}

TEST(Genbox, BadArgumentsAreErrors) {
  for (const auto& args :
       {words({"m", "b", "1", "2"}), words({"m", "b", "1", "0", "3"}),
        words({"m", "b", "1", "abc", "3"}), words({"m", "b", "1", "2", "3", "-r"}),
        words({"m", "b", "1", "2", "3", "-r", "0"}), words({"m", "b", "1", "2", "3", "-q"}),
        words({"m", "b", "1", "2", "3", "extra"}), words({"m", "b", "1", "2", "-3"}),
        words({"m", "b", "1", "2", "1e999"}), words({"m", "b", "1", "2", "3", "-b", "x"})}) {
    auto box = run_genbox(args);
    EXPECT_FALSE(box) << args.size();
    if (!box) {
      EXPECT_NE(box.error().message.find("expected: genbox material name"), std::string::npos);
    }
  }
  auto zero = run_genbox(words({"m", "b", "1", "0", "3"}));
  ASSERT_FALSE(zero);
  EXPECT_EQ(zero.error().message.substr(0, 32), "ysize \"0\" is not a number > 0, e");
}

TEST(Genbox, TessellatingOptionsAreLeftToTheRealProgram) {
  EXPECT_TRUE(genbox_is_native(words({"m", "b", "1", "2", "3"})));
  EXPECT_TRUE(genbox_is_native(words({"m", "b", "1", "2", "3", "-i", "-b", ".1"})));
  EXPECT_TRUE(genbox_is_native(words({"m", "b", "1", "2", "3", "-r", ".1", "-n", "2"})));
  EXPECT_TRUE(genbox_is_native(words({"m", "b", "1", "2", "3", "-i", "-r", ".1", "-n", "2"})));
  EXPECT_FALSE(genbox_is_native(words({"m", "b", "1", "2", "3", "-o"})));
  EXPECT_FALSE(genbox_is_native(words({"m", "b", "1", "2", "3", "-r", ".1", "-n", "3"})));
  EXPECT_FALSE(genbox_is_native(words({"m", "b", "1", "2", "3", "-i", "-r", ".1"})));
  auto mesh = run_genbox(words({"m", "b", "1", "2", "3", "-o"}));
  ASSERT_FALSE(mesh);
  EXPECT_EQ(mesh.error().code, ErrorCode::unsupported);
}

// ---- peer: Radiance's own genbox, when pyradiance's binaries can be found ----

TEST(GenboxPeer, SameObjectsAsRadiancesGenbox) {
  const std::string bin = test::radiance_bin_dir("genbox").string();
  if (bin.empty()) GTEST_SKIP() << "Radiance's genbox not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  for (const auto& args :
       {words({"m", "b", "1", "2", "3"}), words({"m", "box", ".75", "26", "1.5", "-i"}),
        words({"m", "b", "1.4", ".5", "1.1", "-r", ".05"}),
        words({"m", "b", "23.25", "3", "10", "-r", "1"}), words({"m", "b", "1", "2", "3", "-b", ".1"}),
        words({"m", "b", "3", "1", "7", "-i", "-b", ".3"})}) {
    std::string cmd = bin + "/genbox";
    for (const auto& a : args) cmd += " " + a;
    const std::string text = "void plastic m 0 0 5 .5 .5 .5 0 0\n" + test::command_output(cmd + " 2>/dev/null");
    auto theirs = parse_radiance_text(text, "genbox-output", {});
    ASSERT_TRUE(theirs) << theirs.error().message;
    auto ours = run_genbox(args);
    ASSERT_TRUE(ours) << ours.error().message;
    ASSERT_EQ(theirs->objects.size(), ours->size() + 1) << cmd;
    for (std::size_t i = 0; i < ours->size(); ++i) {
      const RadObject& a = (*ours)[i];
      const RadObject& b = theirs->objects[i + 1];
      EXPECT_EQ(a.name, b.name) << cmd;
      EXPECT_EQ(a.type, b.type) << cmd;
      EXPECT_EQ(a.reals, b.reals) << cmd << " " << a.name;  // both rounded to 12 digits
    }
  }
}

}  // namespace
}  // namespace rod
