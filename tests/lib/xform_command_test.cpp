#include "rod/scene/xform_command.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "rod/scene/radiance_parser.h"
#include "test_paths.h"

namespace rod {
namespace {

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::string w;
  for (char c : s) {
    if (c == ' ') {
      if (!w.empty()) out.push_back(w);
      w.clear();
    } else {
      w += c;
    }
  }
  if (!w.empty()) out.push_back(w);
  return out;
}

XfTransform xf(const std::string& words, std::size_t expect_used) {
  XfTransform t;
  const auto w = split(words);
  auto used = parse_xf(w, t);
  EXPECT_TRUE(used) << words;
  if (used) {
    EXPECT_EQ(*used, expect_used) << words;
  }
  return t;
}

void expect_near(const Vec3d& a, const Vec3d& b, const std::string& what) {
  EXPECT_NEAR(a.x, b.x, 1e-12) << what;
  EXPECT_NEAR(a.y, b.y, 1e-12) << what;
  EXPECT_NEAR(a.z, b.z, 1e-12) << what;
}

RadObject object(std::string mod, std::string type, std::string name,
                 std::vector<std::string> strings, std::vector<double> reals) {
  RadObject o;
  o.modifier_name = std::move(mod);
  o.type = std::move(type);
  o.name = std::move(name);
  o.strings = std::move(strings);
  o.reals = std::move(reals);
  return o;
}

XformRun one_run(const std::string& args) {
  auto runs = plan_xform(split(args), {}, nullptr);
  EXPECT_TRUE(runs) << args << ": " << (runs ? "" : runs.error().message);
  if (!runs || runs->size() != 1) return {};
  return runs->front();
}

std::vector<RadObject> transformed(const std::string& args, std::vector<RadObject> objects) {
  auto r = apply_xform(one_run(args), objects);
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  return objects;
}

// ---- xf(): the transform words ----

TEST(XfTransform, TranslationsAndRotationsApplyInTheWrittenOrder) {
  expect_near(xf("-t 1 2 3", 4).xfm.point({1, 1, 1}), {2, 3, 4}, "-t");
  expect_near(xf("-rz 90", 2).xfm.point({1, 0, 0}), {0, 1, 0}, "-rz");
  expect_near(xf("-rx 90", 2).xfm.point({0, 1, 0}), {0, 0, 1}, "-rx");
  expect_near(xf("-ry 90", 2).xfm.point({0, 0, 1}), {1, 0, 0}, "-ry");
  expect_near(xf("-t 1 0 0 -rz 90", 6).xfm.point({0, 0, 0}), {0, 1, 0}, "t then rz");
  expect_near(xf("-rz 90 -t 1 0 0", 6).xfm.point({0, 0, 0}), {1, 0, 0}, "rz then t");
  const XfTransform s = xf("-s 2 -t 1 0 0", 6);
  expect_near(s.xfm.point({1, 1, 1}), {3, 2, 2}, "-s then -t");
  EXPECT_DOUBLE_EQ(s.scale, 2.0);
  EXPECT_FALSE(s.mirrored);
}

TEST(XfTransform, MirrorsAndNegativeScalesFlipHandedness) {
  const XfTransform m = xf("-mx", 1);
  expect_near(m.xfm.point({1, 2, 3}), {-1, 2, 3}, "-mx");
  EXPECT_TRUE(m.mirrored);
  EXPECT_DOUBLE_EQ(m.scale, 1.0);
  EXPECT_FALSE(xf("-mx -my", 2).mirrored);
  EXPECT_TRUE(xf("-mz -my -mx", 3).mirrored);
  const XfTransform n = xf("-s -2", 2);
  EXPECT_TRUE(n.mirrored);
  EXPECT_DOUBLE_EQ(n.scale, 2.0);
  expect_near(n.xfm.point({1, 2, 3}), {-2, -4, -6}, "-s -2");
}

TEST(XfTransform, RepeatCountsApplyTheFollowingGroup) {
  expect_near(xf("-i 3 -t 1 0 0", 6).xfm.point({0, 0, 0}), {3, 0, 0}, "-i 3");
  expect_near(xf("-t 1 0 0 -i 0 -t 5 0 0", 10).xfm.point({0, 0, 0}), {1, 0, 0}, "-i 0");
  // Group [rz 90, t 1 0 0] twice: (0,0,0) -> (1,0,0) -> (0,1,0)+(1,0,0).
  expect_near(xf("-i 2 -rz 90 -t 1 0 0", 8).xfm.point({0, 0, 0}), {1, 1, 0}, "-i 2 group");
  const XfTransform big = xf("-i 1000 -rz 0.36", 4);  // 1000 x 0.36 deg = 360 deg
  expect_near(big.xfm.point({1, 0, 0}), {1, 0, 0}, "-i 1000");
  XfTransform t;
  auto huge = parse_xf(split("-i 2000000 -t 1 0 0"), t, 1'000'000);
  ASSERT_FALSE(huge);
  EXPECT_EQ(huge.error().code, ErrorCode::limit_exceeded);
}

TEST(XfTransform, StopsAtTheFirstWordThatIsNotACompleteTransform) {
  xf("-t 1 2", 0);
  xf("-t 1 2 x", 0);
  xf("-s 0", 0);
  xf("-rw 3", 0);
  xf("-tx 1 2 3", 0);
  xf("-t 1 2 3 scene.rad", 4);
  xf("-t 1 0 0 -n name", 4);
  xf("-t 1e-3 .5 -.5 -s 5.", 6);
  xf("scene.rad", 0);
}

// ---- the argument list (xform.c main, doarray, doargf) ----

TEST(XformPlan, OptionsTransformsAndFiles) {
  const XformRun run = one_run("-e -n chair -s .5 -ry 90 -t 1 0 0 chair.norm other.rad");
  EXPECT_EQ(run.id_prefix, "chair");
  EXPECT_FALSE(run.new_modifier);
  EXPECT_EQ(run.transform_words, split("-s .5 -ry 90 -t 1 0 0"));
  EXPECT_EQ(run.files, split("chair.norm other.rad"));
  EXPECT_EQ(one_run("-n a -n b").id_prefix, "a.b");
  EXPECT_EQ(one_run("-m x -m y -c").new_modifier, "x");
  EXPECT_TRUE(one_run("-I").invert);
  EXPECT_FALSE(one_run("-I -I").invert);
  EXPECT_TRUE(one_run("-t 1 0 0").files.empty());
}

TEST(XformPlan, ArrayRepeatsTheTransformsAfterIt) {
  auto runs = plan_xform(split("-t 1 0 0 -a 3 -rz 90 f.rad"), {}, nullptr);
  ASSERT_TRUE(runs) << runs.error().message;
  ASSERT_EQ(runs->size(), 3u);
  for (int k = 0; k < 3; ++k) {
    const XformRun& r = (*runs)[std::size_t(k)];
    EXPECT_EQ(r.id_prefix, "a" + std::to_string(k));
    EXPECT_EQ(r.transform_words, split("-t 1 0 0 -i " + std::to_string(k) + " -rz 90"));
    EXPECT_EQ(r.files, split("f.rad"));
  }
  // Copy 2: (0,0,0) -> t (1,0,0) -> rz 90 twice -> (-1,0,0).
  expect_near((*runs)[2].transform.xfm.point({0, 0, 0}), {-1, 0, 0}, "copy 2");
  auto named = plan_xform(split("-n w -s 2 -a 2 -i 1 -t 1 0 0"), {}, nullptr);
  ASSERT_TRUE(named);
  ASSERT_EQ(named->size(), 2u);
  EXPECT_EQ((*named)[0].id_prefix, "w.0");
  EXPECT_EQ((*named)[1].id_prefix, "w.1");
  EXPECT_EQ((*named)[1].transform_words, split("-s 2 -i 1 -i 1 -t 1 0 0"));
  // Nested arrays multiply: 2 x 3 runs, names a<i>.a<j>... as xform writes them.
  auto nested = plan_xform(split("-a 2 -t 1 0 0 -a 3 -t 0 1 0"), {}, nullptr);
  ASSERT_TRUE(nested);
  EXPECT_EQ(nested->size(), 6u);
}

TEST(XformPlan, ArgumentFileRunsOncePerLine) {
  std::string asked;
  ArgumentFileReader reader = [&](const std::string& name) -> Expected<std::string> {
    asked = name;
    return std::string("-t 1 0 0\n# a comment\n\n!xform -n named -t 2 0 0\n-t 3 \\\n 0 0\n");
  };
  auto runs = plan_xform(split("-f places.txt scene.rad"), {}, reader);
  ASSERT_TRUE(runs) << runs.error().message;
  EXPECT_EQ(asked, "places.txt");
  ASSERT_EQ(runs->size(), 3u);
  EXPECT_EQ((*runs)[0].id_prefix, "i0");
  EXPECT_EQ((*runs)[1].id_prefix, "named.1");
  EXPECT_EQ((*runs)[2].id_prefix, "i2");
  expect_near((*runs)[2].transform.xfm.point({0, 0, 0}), {3, 0, 0}, "continued line");
  for (const auto& r : *runs) EXPECT_EQ(r.files, split("scene.rad"));
}

TEST(XformPlan, BadArgumentListsAreErrors) {
  auto message = [](const std::string& args, XformLimits limits = {}) {
    ArgumentFileReader empty = [](const std::string&) -> Expected<std::string> {
      return std::string("# nothing\n");
    };
    auto r = plan_xform(split(args), limits, empty);
    return r ? std::string("ok") : r.error().message;
  };
  EXPECT_EQ(message("-q f.rad"), "command line error at '-q'");
  EXPECT_EQ(message("-t 1 0 0 -n x f.rad"), "command line error at '-n'");
  EXPECT_EQ(message("-t 1 0 f.rad"), "command line error at '-t'");
  EXPECT_EQ(message("-a 0 f.rad"), "missing count for -a option");
  EXPECT_EQ(message("-t 1 0 0 -a"), "missing count for -a option");
  EXPECT_EQ(message("-f"), "missing file for -f option");
  EXPECT_EQ(message("-f args.txt"), "empty argument file \"args.txt\"");
  EXPECT_EQ(message("-a 2000000 f.rad"), "-a 2000000: more than 1000000 copies");
  EXPECT_EQ(message("-a 100 -a 100 f.rad", {1000, 32}), "more than 1000 copies in one xform");
  auto stdin_args = plan_xform(split("-f - f.rad"), {}, nullptr);
  ASSERT_FALSE(stdin_args);
  EXPECT_EQ(stdin_args.error().code, ErrorCode::unsupported);
}

// ---- rewriting objects (xform.c's o_* and m_* functions) ----

TEST(XformApply, PolygonVerticesMoveAndMirrorsReverseTheirOrder) {
  const auto tri = object("red", "polygon", "p", {}, {0, 0, 0, 1, 0, 0, 0, 1, 0});
  EXPECT_EQ(transformed("-t 1 2 3", {tri})[0].reals,
            (std::vector<double>{1, 2, 3, 2, 2, 3, 1, 3, 3}));
  // Mirrored and reversed: the normal (+z) stays the mirror image of the original.
  EXPECT_EQ(transformed("-mx", {tri})[0].reals, (std::vector<double>{0, 1, 0, -1, 0, 0, 0, 0, 0}));
  // -I reverses without mirroring; -mx -I mirrors without reversing.
  EXPECT_EQ(transformed("-I", {tri})[0].reals, (std::vector<double>{0, 1, 0, 1, 0, 0, 0, 0, 0}));
  EXPECT_EQ(transformed("-I -mx", {tri})[0].reals,
            (std::vector<double>{0, 0, 0, -1, 0, 0, 0, 1, 0}));
}

TEST(XformApply, QuadricsScaleTheirRadiiAndOnlyInvertSwapsTheirTypes) {
  const std::vector<RadObject> q{
      object("red", "sphere", "s", {}, {1, 2, 3, .5}),
      object("red", "cone", "c", {}, {0, 0, 0, 0, 0, 1, 1, .5}),
      object("red", "cylinder", "y", {}, {0, 0, 0, 1, 0, 0, .2}),
      object("red", "ring", "r", {}, {0, 0, 1, 0, 0, 1, .5, 1}),
  };
  const auto s = transformed("-s 2 -t 1 0 0", q);
  EXPECT_EQ(s[0].reals, (std::vector<double>{3, 4, 6, 1}));
  EXPECT_EQ(s[1].reals, (std::vector<double>{1, 0, 0, 1, 0, 2, 2, 1}));
  EXPECT_EQ(s[2].reals, (std::vector<double>{1, 0, 0, 3, 0, 0, .4}));
  // Ring normal: transformed as a vector (scaled, not normalised).
  EXPECT_EQ(s[3].reals, (std::vector<double>{1, 0, 2, 0, 0, 2, 1, 2}));
  const auto m = transformed("-mx", q);
  EXPECT_EQ(m[0].type, "sphere");
  EXPECT_EQ(m[1].type, "cone");
  EXPECT_EQ(m[3].reals, (std::vector<double>{0, 0, 1, 0, 0, 1, .5, 1}));
  const auto inv = transformed("-I", q);
  EXPECT_EQ(inv[0].type, "bubble");
  EXPECT_EQ(inv[1].type, "cup");
  EXPECT_EQ(inv[2].type, "tube");
  EXPECT_EQ(inv[3].type, "ring");
  EXPECT_EQ(inv[3].reals, (std::vector<double>{0, 0, 1, -0.0, -0.0, -1, .5, 1}));
  const auto rotated = transformed("-s 2 -rx 90", {q[3]});
  EXPECT_NEAR(rotated[0].reals[1], -2, 1e-12);  // centre (0,0,2) -> (0,-2,0)
  EXPECT_NEAR(rotated[0].reals[4], -2, 1e-12);  // normal (0,0,2) -> (0,-2,0)
  EXPECT_NEAR(rotated[0].reals[5], 0, 1e-12);
}

TEST(XformApply, SourceGlowSpotlightDielectricMistAndText) {
  const auto out = transformed(
      "-n p -s 2 -rx 90",
      {object("void", "glow", "g", {}, {1, 1, 1, 2.5}),
       object("void", "spotlight", "sp", {}, {10, 10, 10, 30, 0, 0, -1}),
       object("void", "dielectric", "d", {}, {.9, .95, .98, 1.33, 0}),
       object("void", "mist", "fog", {"lamp>bulb"}, {.1, .2, .3}),
       object("void", "brighttext", "t", {"helvet.fnt", "page.txt"}, {0, 0, 1, 1, 0, 0, 0, 0, -1}),
       object("g", "source", "sun", {}, {0, 0, 1, .5})});
  EXPECT_EQ(out[0].reals[3], 5.0);
  EXPECT_NEAR(out[1].reals[5], 2.0, 1e-12);  // direction (0,0,-1), scaled 2, rx 90 -> (0,2,0)
  EXPECT_NEAR(out[1].reals[6], 0.0, 1e-12);
  EXPECT_EQ(out[2].reals[0], 0.948683);       // .9^(1/2), printed with 6 digits
  EXPECT_EQ(out[2].reals[3], 1.33);
  EXPECT_EQ(out[3].strings, std::vector<std::string>{"p.lamp>p.bulb"});
  EXPECT_EQ(out[3].reals, (std::vector<double>{.05, .1, .15}));
  EXPECT_NEAR(out[4].reals[1], -2.0, 1e-12);  // anchor (0,0,1) -> (0,-2,0)
  EXPECT_EQ(out[4].reals[3], 2.0);            // right vector scaled
  EXPECT_NEAR(out[4].reals[7], 2.0, 1e-12);   // down vector (0,0,-1) -> (0,2,0)
  EXPECT_NEAR(out[5].reals[1], -2.0, 1e-12);  // sun direction rotated and scaled
  EXPECT_EQ(out[5].reals[3], .5);             // angle unchanged
  EXPECT_EQ(out[5].name, "p.sun");
  EXPECT_EQ(out[0].name, "g");  // modifiers keep their names
}

TEST(XformApply, FunctionTypesAndInstancesCarryTheTransformWords) {
  const std::vector<RadObject> in{object("void", "brightfunc", "grain", {"f", "w.cal"}, {}),
                                  object("grain", "instance", "tree", {"tree.oct"}, {})};
  const auto out = transformed("-t 1 0 0 -rz 10", in);
  EXPECT_EQ(out[0].strings, split("f w.cal -i 1 -t 1 0 0 -rz 10"));
  EXPECT_EQ(out[1].strings, split("tree.oct -i 1 -t 1 0 0 -rz 10"));
  auto runs = plan_xform(split("-a 2 -s 1.5"), {}, nullptr);
  ASSERT_TRUE(runs);
  auto copy = in;
  ASSERT_TRUE(apply_xform((*runs)[1], copy));
  EXPECT_EQ(copy[1].strings, split("tree.oct -i 1 -s 1.5"));  // starts with -i: no reset
  EXPECT_EQ(copy[1].name, "a1.tree");
  auto plain = in;
  ASSERT_TRUE(apply_xform(one_run("-n x"), plain));
  EXPECT_EQ(plain[0].strings, split("f w.cal"));  // no transform words, nothing added
}

TEST(XformApply, PrefixAndNewModifierTouchOnlySurfaces) {
  const auto out = transformed("-n chair -m chrome",
                               {object("void", "plastic", "red", {}, {.5, .1, .1, 0, 0}),
                                object("red", "alias", "red2", {"red"}, {}),
                                object("red", "polygon", "seat", {}, {0, 0, 0, 1, 0, 0, 0, 1, 0})});
  EXPECT_EQ(out[0].name, "red");
  EXPECT_EQ(out[0].modifier_name, "void");
  EXPECT_EQ(out[1].name, "red2");
  EXPECT_EQ(out[1].modifier_name, "red");
  EXPECT_EQ(out[1].strings, std::vector<std::string>{"red"});
  EXPECT_EQ(out[2].name, "chair.seat");
  EXPECT_EQ(out[2].modifier_name, "chrome");
}

TEST(XformApply, RealsAreRoundedAsXformPrintsThemAndOverflowIsAnError) {
  EXPECT_EQ(print_round(0.1 + 0.2), 0.3);
  EXPECT_EQ(print_round(1.0 / 3.0), 0.333333333333);
  EXPECT_EQ(print_round(1.0 / 3.0, 6), 0.333333);
  const auto out = transformed("-rz 90", {object("r", "sphere", "s", {}, {1, 0, 0, 1})});
  EXPECT_EQ(out[0].reals[0], print_round(std::cos(kPiD / 2)));  // 6.12323399574e-17, as xform writes
  std::vector<RadObject> huge{object("r", "sphere", "s", {}, {1e300, 0, 0, 1})};
  auto r = apply_xform(one_run("-s 1e300"), huge);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, ": sphere \"s\": the transform makes a real argument non-finite");
}

TEST(RadianceNumbers, WordsAsRadianceReadsThem) {
  for (const char* w : {"1", "-1", "+2", "1e-3", "1E+3", ".5", "-.5", "5.", "0.25e2"})
    EXPECT_TRUE(is_real_word(w)) << w;
  for (const char* w : {"", "e5", "1e", "1e+", ".", "-", "nan", "inf", "0x10", "1.2.3", "1,5", "1 "})
    EXPECT_FALSE(is_real_word(w)) << w;
  EXPECT_EQ(real_word_value(".5"), .5);
  EXPECT_EQ(real_word_value("-.5"), -.5);
  EXPECT_EQ(real_word_value("+2"), 2.0);
  EXPECT_EQ(real_word_value("5."), 5.0);
  EXPECT_EQ(real_word_value("1e-3"), 1e-3);
  EXPECT_TRUE(std::isinf(real_word_value("1e999")));
  EXPECT_TRUE(std::isinf(real_word_value("-123456e99999")));
  EXPECT_EQ(real_word_value("1e-999"), 0.0);
  EXPECT_EQ(real_word_value("0.0000001e-400"), 0.0);
  EXPECT_TRUE(is_integer_word("-12"));
  EXPECT_FALSE(is_integer_word("1.0"));
  EXPECT_EQ(leading_integer("12abc"), 12);
  EXPECT_EQ(leading_integer("abc"), 0);
  EXPECT_EQ(leading_integer("99999999999999999999999"), std::int64_t(1) << 62);
}

// ---- peer: Radiance's own xform, when pyradiance's binaries can be found ----

constexpr const char* kEveryType = R"(void plastic red 0 0 5 .5 .1 .1 0 0
void plastic newmat 0 0 5 .5 .5 .5 0 0
void brightfunc grain 4 grain woodpat.cal -s .1 0 0
grain plastic wood 0 0 5 .5 .3 .1 0 0
void glow lamp 0 0 4 1 1 1 2.5
void dielectric water 0 0 5 .9 .95 .98 1.33 0
void spotlight spot 0 0 7 10 10 10 30 0 0 -1
void mist fog 1 lamp>bulb 0 3 .1 .2 .3
void brighttext words 2 helvet.fnt page.txt 0 10 0 0 1 1 0 0 0 -1 0 .25
red polygon floor 0 0 15 0 0 0 1 0 0 1 1 0 .5 1.5 0 0 1 0
red sphere ball 0 0 4 1 2 3 .5
red bubble inside 0 0 4 0 0 0 1
wood cone c 0 0 8 0 0 0 0 0 1 1 .5
red cup cu 0 0 8 0 0 0 0 0 1 .5 1
red cylinder cy 0 0 7 0 0 0 1 1 1 .2
red tube tu 0 0 7 0 0 0 1 0 0 .2
red ring disk 0 0 8 0 0 1 0 0 1 .5 1
lamp source sun 0 0 4 0 .3 1 .5
red alias red2 red
red2 polygon wall 0 0 9 0 0 0 0 1 0 0 0 1
)";

TEST(XformPeer, SameObjectsAsRadiancesXform) {
  const std::string bin = test::radiance_bin_dir("xform").string();
  if (bin.empty()) GTEST_SKIP() << "Radiance's xform not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const auto dir = test::temp_dir("xform_peer");
  std::ofstream(dir / "t.rad") << kEveryType;
  LoadOptions options;
  options.working_dir = dir;
  for (const char* args :
       {"-t 1 2 3", "-rx 30 -ry 45 -rz 60 -s 2", "-mx -t 1 0 0",
        "-n pre -m newmat -a 3 -rz 120 -i 2 -t 1 0 0", "-I -s .5", "-mz -my -mx -s 3",
        "-s -2 -rz 10", "-n a -n b -t 0 0 1 -a 2 -ry 90", "-i 3 -rz 7 -t .1 0 0 -i 0 -s 9"}) {
    const std::string text =
        test::command_output("cd " + dir.string() + " && " + bin + "/xform " + args + " t.rad 2>/dev/null");
    auto theirs = parse_radiance_text(text, "xform-output", options);
    ASSERT_TRUE(theirs) << args << ": " << theirs.error().message;
    auto ours = parse_radiance_text(std::string("!xform ") + args + " t.rad\n", "cmd.rad", options);
    ASSERT_TRUE(ours) << args << ": " << ours.error().message;
    ASSERT_EQ(ours->objects.size(), theirs->objects.size()) << args;
    for (std::size_t i = 0; i < ours->objects.size(); ++i) {
      const RadObject& a = ours->objects[i];
      const RadObject& b = theirs->objects[i];
      EXPECT_EQ(a.modifier_name, b.modifier_name) << args << " " << a.name;
      EXPECT_EQ(a.type, b.type) << args << " " << a.name;
      EXPECT_EQ(a.name, b.name) << args;
      EXPECT_EQ(a.strings, b.strings) << args << " " << a.name;
      ASSERT_EQ(a.reals.size(), b.reals.size()) << args << " " << a.name;
      for (std::size_t k = 0; k < a.reals.size(); ++k)
        EXPECT_NEAR(a.reals[k], b.reals[k], 1e-10 * (1 + std::fabs(b.reals[k])))
            << args << " " << a.name << " real " << k;
    }
  }
}

}  // namespace
}  // namespace rod
