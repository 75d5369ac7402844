#include "rod/scene/radiance_parser.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "rod/scene/object_types.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

Expected<SceneDescription> parse(const std::string& text, LoadOptions options = {}) {
  return parse_radiance_text(text, "t.rad", options);
}

std::string error_of(const std::string& text, LoadOptions options = {}) {
  auto s = parse(text, options);
  return s ? std::string("(loaded)") : s.error().message;
}

void write(const fs::path& file, const std::string& text) {
  fs::create_directories(file.parent_path());
  std::ofstream(file, std::ios::binary) << text;
}

std::map<std::string, int> type_counts(const SceneDescription& s) {
  std::map<std::string, int> counts;
  for (const auto& o : s.objects) counts[o.alias_of >= 0 ? "alias" : o.type]++;
  return counts;
}

int surface_count(const SceneDescription& s) {
  int n = 0;
  for (const auto& o : s.objects) n += !is_modifier(*classify_object_type(o.type));
  return n;
}

// ---- the text format ----

TEST(RadianceParser, CommentsQuotesAndWordsSplitOverLines) {
  auto s = parse(
      "# a comment\n"
      "void plastic red\n0\n0\n5 .5 .1 .1 0 0  # after an object\n"
      "\n  # indented comment\n"
      "void brightfunc \"my pattern\" 4 'a b' x\"y z\"w #hash\n"
      "  -s\n0\n0\n"
      "red\n   polygon\n floor 0 0 12\n 0 0 0  1 0 0\n 1 1 0\n 0 1\n 0\n");
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->objects.size(), 3u);
  const RadObject& pattern = s->objects[1];
  EXPECT_EQ(pattern.name, "my pattern");
  EXPECT_EQ(pattern.strings, (std::vector<std::string>{"a b", "xy zw", "#hash", "-s"}));
  const RadObject& floor = s->objects[2];
  EXPECT_EQ(floor.type, "polygon");
  EXPECT_EQ(floor.reals, (std::vector<double>{0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0}));
  EXPECT_EQ(floor.where.file, "t.rad");
  EXPECT_EQ(floor.where.line, 12);
  EXPECT_EQ(floor.modifier, 0);
  EXPECT_EQ(s->objects[0].where.line, 2);
}

TEST(RadianceParser, NumbersAsRadianceReadsThem) {
  auto s = parse("void plastic p 0 0 5 1e-3 .5 -.5 5. +2\n");
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->objects[0].reals, (std::vector<double>{1e-3, .5, -.5, 5, 2}));
  EXPECT_EQ(error_of("void plastic p 0 0 5 1 nan 0 0 0\n"),
            "t.rad:1: plastic \"p\": real argument 2 is \"nan\", expected a number");
  EXPECT_EQ(error_of("void plastic p 0 0 5 1 1 inf 0 0\n"),
            "t.rad:1: plastic \"p\": real argument 3 is \"inf\", expected a number");
  EXPECT_EQ(error_of("void sphere s 0 0 4 0 0 0 1e999\n"),
            "t.rad:1: sphere \"s\": real argument 4 is \"1e999\", expected a finite number");
  EXPECT_EQ(error_of("void plastic p 0 0 5 1 1 1 0 0x1\n"),
            "t.rad:1: plastic \"p\": real argument 5 is \"0x1\", expected a number");
  EXPECT_EQ(error_of("void plastic p 0 0 five 1 1 1 0 0\n"),
            "t.rad:1: plastic \"p\": real argument count \"five\", expected an integer");
}

TEST(RadianceParser, CrLfFilesAndCommandsContinuedByBackslash) {
  auto s = parse("void plastic red\r\n0\r\n0\r\n5 1 1 1 0 0\r\n!genbox red box 1 1 \\\r\n  1\r\n");
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->objects.size(), 7u);
  EXPECT_EQ(s->objects[1].where.line, 5);
}

// ---- modifiers and aliases ----

TEST(RadianceParser, ModifierRedefinitionPicksTheLatest) {
  auto s = parse(
      "void plastic red 0 0 5 1 0 0 0 0\n"
      "red sphere a 0 0 4 0 0 0 1\n"
      "void plastic red 0 0 5 .5 0 0 0 0\n"
      "red sphere b 0 0 4 0 0 0 1\n"
      "void brightfunc red 2 f f.cal 0 0\n"  // a pattern of the same name counts too
      "red plastic green 0 0 5 0 1 0 0 0\n"
      "green sphere c 0 0 4 0 0 0 1\n");
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->objects[1].modifier, 0);
  EXPECT_EQ(s->objects[3].modifier, 2);
  EXPECT_EQ(s->objects[5].modifier, 4);
  EXPECT_EQ(s->objects[6].modifier, 5);
  EXPECT_EQ(s->objects[0].modifier, -1);
}

TEST(RadianceParser, UnknownModifierNamesTheObject) {
  EXPECT_EQ(error_of("void plastic red 0 0 5 1 0 0 0 0\n\nwood polygon floor 0 0 9 0 0 0 1 0 0 0 1 0\n"),
            "t.rad:3: polygon \"floor\": unknown modifier \"wood\"");
  // Surfaces are not modifiers.
  EXPECT_EQ(error_of("void sphere s 0 0 4 0 0 0 1\ns sphere t 0 0 4 0 0 0 1\n"),
            "t.rad:2: sphere \"t\": unknown modifier \"s\"");
}

TEST(RadianceParser, AliasCopiesTheMaterialWithTheModifierWritten) {
  auto s = parse(
      "void plastic wood 0 0 5 .5 .3 .1 0 0\n"
      "void brightfunc grain 2 g w.cal 0 0\n"
      "grain plastic varnish 0 0 5 .6 .4 .2 .05 0\n"
      "void alias oak wood\n"               // 3: second name, modifier void
      "grain alias grained_oak wood\n"      // 4: copy of wood with pattern grain
      "void alias plain_varnish varnish\n"  // 5: copy without varnish's pattern
      "inherit alias same_varnish varnish\n"  // 6: keeps varnish's modifier
      "void alias oak2 oak\n"               // 7: alias of an alias
      "oak sphere ball 0 0 4 0 0 0 1\n");
  ASSERT_TRUE(s) << s.error().message;
  const auto& o = s->objects;
  ASSERT_EQ(o.size(), 9u);
  EXPECT_EQ(o[3].type, "plastic");
  EXPECT_EQ(o[3].reals, o[0].reals);
  EXPECT_EQ(o[3].modifier, -1);
  EXPECT_EQ(o[3].alias_of, 0);
  EXPECT_EQ(o[4].type, "plastic");
  EXPECT_EQ(o[4].modifier, 1);
  EXPECT_EQ(o[4].modifier_name, "grain");
  EXPECT_EQ(o[5].modifier, -1);
  EXPECT_EQ(o[5].reals, o[2].reals);
  EXPECT_EQ(o[6].modifier, 1);
  EXPECT_EQ(o[6].modifier_name, "grain");
  EXPECT_EQ(o[7].alias_of, 3);
  EXPECT_EQ(o[7].reals, o[0].reals);
  EXPECT_EQ(o[8].modifier, 3);
  EXPECT_EQ(error_of("void alias oak pine\n"), "t.rad:1: alias \"oak\": alias of unknown modifier \"pine\"");
  EXPECT_EQ(error_of("inherit plastic p 0 0 5 1 1 1 0 0\n"),
            "t.rad:1: plastic \"p\": modifier \"inherit\", which only an alias may have");
  EXPECT_EQ(error_of("void plastic void 0 0 5 1 1 1 0 0\n"),
            "t.rad:1: plastic \"void\": illegal modifier name, expected a name other than void and inherit");
}

// ---- argument checks ----

TEST(RadianceParser, WrongArgumentCountsSayWhatWasExpected) {
  EXPECT_EQ(error_of("void polygon p 0 0 7 0 0 0 1 0 0 0\n"),
            "t.rad:1: polygon \"p\": 7 real arguments, expected a multiple of 3, at least 9");
  EXPECT_EQ(error_of("void polygon p 0 0 6 0 0 0 1 0 0\n"),
            "t.rad:1: polygon \"p\": 6 real arguments, expected a multiple of 3, at least 9");
  EXPECT_EQ(error_of("void sphere s 0 0 3 0 0 0\n"),
            "t.rad:1: sphere \"s\": 3 real arguments, expected 4");
  EXPECT_EQ(error_of("void plastic p 0 0 4 1 1 1 0\n"),
            "t.rad:1: plastic \"p\": 4 real arguments, expected 5");
  EXPECT_EQ(error_of("void glass g 0 0 5 1 1 1 1.5 0\n"),
            "t.rad:1: glass \"g\": 5 real arguments, expected 3 or 4");
  EXPECT_EQ(error_of("void mirror m 2 a b 0 3 1 1 1\n"),
            "t.rad:1: mirror \"m\": 2 string arguments, expected 0 or 1");
  EXPECT_EQ(error_of("void plastic p 0 1 7 5 1 1 1 0 0\n"),
            "t.rad:1: plastic \"p\": 1 integer argument, expected 0");
  EXPECT_EQ(error_of("void cone c 0 0 7 0 0 0 0 0 1 1\n"),
            "t.rad:1: cone \"c\": 7 real arguments, expected 8");
  EXPECT_EQ(error_of("void light l 1 x 0 3 1 1 1\n"),
            "t.rad:1: light \"l\": 1 string argument, expected 0");
  EXPECT_EQ(error_of("void source sun 0 0 4 0 0 0 .5\n"),
            "t.rad:1: source \"sun\": direction 0 0 0, expected a non-zero vector");
  EXPECT_EQ(error_of("void source sun 0 0 4 0 0 1 0\n"),
            "t.rad:1: source \"sun\": angle 0 degrees, expected more than 0");
  // Valid counts of every implemented type, and of a type RoD does not render.
  EXPECT_TRUE(parse("void plastic p 0 0 5 1 1 1 0 0\nvoid metal m 0 0 5 1 1 1 0 0\n"
                    "void trans t 0 0 7 1 1 1 0 0 .5 .5\nvoid mirror mi 1 p 0 3 1 1 1\n"
                    "void glass g 0 0 4 1 1 1 1.5\nvoid dielectric d 0 0 5 1 1 1 1.5 0\n"
                    "void light l 0 0 3 1 1 1\nvoid glow gl 0 0 4 1 1 1 0\n"
                    "void illum il 1 p 0 3 1 1 1\np bubble b 0 0 4 0 0 0 1\n"
                    "p cup cu 0 0 8 0 0 0 0 0 1 1 0\np tube tu 0 0 7 0 0 0 0 0 1 1\n"
                    "p ring r 0 0 8 0 0 0 0 0 1 0 1\nl source s 0 0 4 0 0 1 .5\n"
                    "void plasfunc pf 2 f f.cal 0 4 1 1 1 0\nvoid BSDF b 0 0 0\n"));
}

TEST(RadianceParser, DegenerateQuadricsAreFlippedOrSkippedAsRadianceDoes) {
  auto s = parse(
      "void plastic p 0 0 5 1 1 1 0 0\n"
      "p sphere neg 0 0 4 0 0 0 -2\n"
      "p sphere zero 0 0 4 0 0 0 0\n"
      "p cylinder flat 0 0 7 0 0 0 0 0 0 1\n"
      "p cone c 0 0 8 0 0 0 0 0 1 -1 -.5\n"
      "p ring r 0 0 8 0 0 0 0 0 1 2 1\n"
      "p ring bad 0 0 8 0 0 0 0 0 1 1 1\n");
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->objects.size(), 4u);
  EXPECT_EQ(s->objects[1].type, "bubble");
  EXPECT_EQ(s->objects[1].reals[3], 2.0);
  EXPECT_EQ(s->objects[2].type, "cup");
  EXPECT_EQ(s->objects[2].reals[6], 1.0);
  EXPECT_EQ(s->objects[3].reals[6], 1.0);  // ring radii in increasing order
  EXPECT_EQ(s->objects[3].reals[7], 2.0);
}

TEST(RadianceParser, MalformedInputIsAnErrorNamingFileAndLine) {
  EXPECT_EQ(error_of("void plastic red 0 0 5 1 1 1 0 0\nred polygn floor 0 0 9 0 0 0 1 0 0 0 1 0\n"),
            "t.rad:2: \"polygn\" (after modifier \"red\") is not a Radiance object type, expected "
            "polygon, sphere, cone, ..., plastic, metal, ...");
  EXPECT_EQ(error_of("void plastic red 0 0 5 1 1 1 0 0\nred polygon p 0 0 12 0 0 0 1 0"),
            "t.rad:2: polygon \"p\": end of file in the real arguments (5 of 12 read)");
  EXPECT_EQ(error_of("void plastic red 0 0"),
            "t.rad:1: plastic \"red\": end of file before the real argument count");
  EXPECT_EQ(error_of("void"), "t.rad:1: end of file after modifier \"void\", expected an object type");
  EXPECT_EQ(error_of("void plastic \"red 0 0 5 1 1 1 0 0\n"),
            "t.rad:1: plastic \"\": unterminated quote before the identifier");
  EXPECT_EQ(error_of("void plastic \"a\tb\" 0 0 5 1 1 1 0 0\n"),
            "t.rad:1: plastic \"a\tb\": tab in the identifier");
  const auto huge = parse("void polygon p 9999999999 a 0 0\n");
  ASSERT_FALSE(huge);
  EXPECT_EQ(huge.error().code, ErrorCode::limit_exceeded);
  EXPECT_EQ(huge.error().message,
            "t.rad:1: polygon \"p\": 9999999999 string arguments, more than the limit of 1000000");
  EXPECT_EQ(error_of("void polygon p 0 0 -3 1 1 1\n"),
            "t.rad:1: polygon \"p\": -3 real arguments, expected 0 or more");
  EXPECT_EQ(error_of(std::string("void plastic p 0 0 5 1 1 \x01\x02 0 0\n")),
            "t.rad:1: plastic \"p\": binary data in the real arguments (2 of 5 read), expected Radiance scene text");
}

TEST(RadianceParser, BinaryGarbageNeverCrashes) {
  std::mt19937 rng(12345);
  for (int i = 0; i < 300; ++i) {
    std::string junk(std::size_t(rng() % 400), '\0');
    for (auto& c : junk) c = char(rng() % 256);
    if (i % 3 == 0) junk = "void plastic p 0 0 5 1 1 1 0 0\np polygon x 0 0 9 " + junk;
    LoadOptions o;
    o.max_arguments = 1000;
    auto s = parse(junk, o);  // any error is fine; nothing may crash or hang
    if (s) {
      EXPECT_LE(s->objects.size(), 1000u);
    }
  }
}

TEST(RadianceParser, InstanceAndMeshArgumentsAreChecked) {
  // A file name, then one transform (getinstance(): fullxf() must use every word).
  EXPECT_EQ(error_of("void instance tree 0 0 0\n"),
            "t.rad:1: instance \"tree\": 0 string arguments, expected at least 1");
  EXPECT_EQ(error_of("void instance tree 4 tree.oct -t 1 0 0 0\n"),
            "t.rad:1: instance \"tree\": bad transform at \"-t\"");
  EXPECT_EQ(error_of("void mesh w 2 woman.rtm -q 0 0\n"), "t.rad:1: mesh \"w\": bad transform at \"-q\"");
  EXPECT_EQ(error_of("void mesh w 1 woman.rtm 0 1 2\n"), "t.rad:1: mesh \"w\": 1 real argument, expected 0");
  // A well-formed one names its file, which this parse (no files) cannot find.
  auto inst = parse("void instance tree 3 tree.oct -rz 90 0 0\n");
  ASSERT_FALSE(inst);
  EXPECT_EQ(inst.error().code, ErrorCode::not_found);
}

TEST(RadianceParser, PatternsTexturesAndMixturesAreKept) {
  auto s = parse(
      "void brightfunc grain 2 g w.cal 0 0\n"
      "void texfunc bump 4 dx dy dz t.cal 0 0\n"
      "void mixfunc mix 4 a b m m.cal 0 0\n"
      "grain plastic wood 0 0 5 .5 .3 .1 0 0\n"
      "wood polygon p 0 0 9 0 0 0 1 0 0 0 1 0\n");
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->objects.size(), 5u);
  EXPECT_EQ(s->objects[3].modifier, 0);
}

// ---- inline commands ----

TEST(RadianceParser, GenboxAndXformRunWithoutAShell) {
  auto s = parse(
      "void plastic m 0 0 5 1 1 1 0 0\n"
      "!genbox m box 1 2 3\n"
      "!genbox m moved 1 1 1 | xform -n n -t 10 0 0 | xform -rz 90\n");
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->objects.size(), 13u);
  const RadObject& face = s->objects[1];
  EXPECT_EQ(face.name, "box.1540");
  EXPECT_EQ(face.modifier, 0);
  EXPECT_EQ(face.where.file, "t.rad");
  EXPECT_EQ(face.where.line, 2);
  EXPECT_EQ(face.where.via, "in the output of \"!genbox m box 1 2 3\"");
  const RadObject& moved = s->objects[7];
  EXPECT_EQ(moved.name, "n.moved.1540");
  // (1,0,0) + (10,0,0), then rotated 90 degrees about z: (0, 11, 0).
  EXPECT_NEAR(moved.reals[0], 0.0, 1e-9);
  EXPECT_NEAR(moved.reals[1], 11.0, 1e-9);
}

TEST(RadianceParser, XformFilesResolveFromTheDirectoryOfTheFileThatNamesThem) {
  const auto dir = test::temp_dir("parser_xform_files");
  write(dir / "main.rad", "void plastic m 0 0 5 1 1 1 0 0\n!xform -n a -t 1 0 0 sub/a.rad\n");
  write(dir / "sub/a.rad", "# in sub\n!xform -n b -t 0 1 0 b.rad\nm sphere s 0 0 4 0 0 0 1\n");
  write(dir / "sub/b.rad", "m sphere t 0 0 4 0 0 0 1\n");
  LoadOptions options;
  options.working_dir = dir;
  const std::vector<fs::path> files{"main.rad"};
  auto s = load_radiance(files, options);
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->objects.size(), 3u);
  EXPECT_EQ(s->objects[1].name, "a.b.t");
  EXPECT_EQ(s->objects[1].reals, (std::vector<double>{1, 1, 0, 1}));
  EXPECT_EQ(s->objects[1].where.file, "sub/b.rad");
  EXPECT_EQ(s->objects[1].where.line, 1);
  EXPECT_EQ(s->objects[2].name, "a.s");
  EXPECT_EQ(s->objects[2].where.file, "sub/a.rad");
  EXPECT_EQ(s->objects[2].where.line, 3);
  EXPECT_EQ(s->objects[2].where.via, "read by \"!xform -n a -t 1 0 0 sub/a.rad\" at main.rad:2");
  ASSERT_EQ(s->files_read.size(), 3u);
  EXPECT_EQ(s->files_read[0], (dir / "main.rad").lexically_normal().string());
  EXPECT_EQ(s->files_read[2], (dir / "sub/b.rad").lexically_normal().string());
}

TEST(RadianceParser, ArraysMakeCountedCopiesWithNumberedNames) {
  const auto dir = test::temp_dir("parser_arrays");
  write(dir / "leg.rad", "m cylinder leg 0 0 7 0 0 0 0 0 1 .1\n");
  LoadOptions options;
  options.working_dir = dir;
  auto s = parse("void plastic m 0 0 5 1 1 1 0 0\n"
                 "!xform -n table -a 4 -t 1 0 0 -i 0 leg.rad\n"
                 "!xform -a 3 -rz 120 leg.rad\n",
                 options);
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->objects.size(), 8u);
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(s->objects[std::size_t(1 + k)].name, "table." + std::to_string(k) + ".leg");
    EXPECT_EQ(s->objects[std::size_t(1 + k)].reals[0], double(k));
  }
  EXPECT_EQ(s->objects[5].name, "a0.leg");
  EXPECT_EQ(s->objects[7].name, "a2.leg");
}

TEST(RadianceParser, XformSearchPathAndArgumentFiles) {
  const auto dir = test::temp_dir("parser_search_path");
  write(dir / "lib/leg.rad", "m cylinder leg 0 0 7 0 0 0 0 0 1 .1\n");
  write(dir / "obj/places.txt", "-t 1 0 0\n-n far -t 5 0 0\n");
  LoadOptions options;
  options.working_dir = dir / "obj";
  const std::string text = "void plastic m 0 0 5 1 1 1 0 0\n!xform -f places.txt leg.rad\n";
  auto unfound = parse(text, options);
  ASSERT_FALSE(unfound);
  EXPECT_EQ(unfound.error().code, ErrorCode::not_found);
  options.xform_search_path = {".", "../lib"};  // RAYPATH=.:../lib
  auto s = parse(text, options);
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->objects.size(), 3u);
  EXPECT_EQ(s->objects[1].name, "i0.leg");
  EXPECT_EQ(s->objects[1].reals[0], 1.0);
  EXPECT_EQ(s->objects[2].name, "far.1.leg");
  EXPECT_EQ(s->objects[2].reals[0], 5.0);
  EXPECT_EQ(s->objects[2].where.file, (dir / "lib/leg.rad").lexically_normal().string());
  ASSERT_EQ(s->files_read.size(), 2u);
  EXPECT_EQ(s->files_read[0], (dir / "obj/places.txt").lexically_normal().string());
  // Names starting with '.' are not searched for.
  EXPECT_FALSE(parse("void plastic m 0 0 5 1 1 1 0 0\n!xform ./leg.rad\n", options));
}

TEST(RadianceParser, MissingFilesAndIncludeCyclesAreErrors) {
  const auto dir = test::temp_dir("parser_cycles");
  write(dir / "a.rad", "!xform b.rad\n");
  write(dir / "b.rad", "\n!xform -t 1 0 0 a.rad\n");
  write(dir / "self.rad", "!xform ./self.rad\n");
  LoadOptions options;
  options.working_dir = dir;
  const std::vector<fs::path> a{"a.rad"};
  auto cycle = load_radiance(a, options);
  ASSERT_FALSE(cycle);
  EXPECT_EQ(cycle.error().message,
            "b.rad:2: inline command \"xform -t 1 0 0 a.rad\": include cycle: a.rad -> b.rad -> a.rad");
  const std::vector<fs::path> self{"self.rad"};
  auto again = load_radiance(self, options);
  ASSERT_FALSE(again);
  EXPECT_NE(again.error().message.find("include cycle: self.rad -> self.rad"), std::string::npos);
  auto missing = parse("!xform -t 1 0 0 nothere.rad\n", options);
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::not_found);
  EXPECT_EQ(missing.error().message,
            "t.rad:1: inline command \"xform -t 1 0 0 nothere.rad\": xform cannot find file \"nothere.rad\"");
  const std::vector<fs::path> none{"missing.rad"};
  auto top = load_radiance(none, options);
  ASSERT_FALSE(top);
  EXPECT_EQ(top.error().code, ErrorCode::not_found);
  EXPECT_EQ(top.error().message.substr(0, 40), "cannot open scene file \"missing.rad\": No");
}

TEST(RadianceParser, NestingDeeperThanTheLimitIsAnError) {
  const auto dir = test::temp_dir("parser_depth");
  for (int i = 0; i < 6; ++i)
    write(dir / ("f" + std::to_string(i) + ".rad"), "!xform f" + std::to_string(i + 1) + ".rad\n");
  write(dir / "f6.rad", "void plastic p 0 0 5 1 1 1 0 0\n");
  LoadOptions options;
  options.working_dir = dir;
  const std::vector<fs::path> files{"f0.rad"};
  EXPECT_TRUE(load_radiance(files, options));
  options.max_include_depth = 4;
  auto deep = load_radiance(files, options);
  ASSERT_FALSE(deep);
  EXPECT_EQ(deep.error().code, ErrorCode::limit_exceeded);
}

TEST(RadianceParser, OtherCommandsNeedAllowCommands) {
  auto refused = parse("void plastic p 0 0 5 1 1 1 0 0\n!gensky 7 12 17 | xform -rx -90\n");
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::unsupported);
  EXPECT_EQ(refused.error().message,
            "t.rad:2: inline command \"gensky 7 12 17 | xform -rx -90\" not run: pass "
            "--allow-commands to run it through /bin/sh");
  EXPECT_FALSE(parse("!genbox m b 1 1 1 > /tmp/x\n"));  // redirection needs the shell
  EXPECT_FALSE(parse("!genbox m b 1 1 1 -o\n"));         // tessellated: the real genbox
}

TEST(RadianceParser, AllowedCommandsRunThroughTheShell) {
  LoadOptions options;
  options.allow_commands = true;
  options.working_dir = test::temp_dir("parser_commands");
  write(options.working_dir / "here.txt", "void plastic fromfile 0 0 5 1 1 1 0 0\n");
  auto s = parse("!echo void plastic red 0 0 5 1 1 1 0 0; cat here.txt\n"
                 "!echo 'red sphere b 0 0 4 0 0 0 1' | xform -t 1 0 0\n",
                 options);
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->objects.size(), 3u);
  EXPECT_EQ(s->objects[1].name, "fromfile");
  EXPECT_EQ(s->objects[0].where.line, 1);
  EXPECT_EQ(s->objects[0].where.via, "in the output of \"!echo void plastic red 0 0 5 1 1 1 0 0; cat here.txt\"");
  EXPECT_EQ(s->objects[2].reals, (std::vector<double>{1, 0, 0, 1}));
  EXPECT_EQ(error_of("\n!echo oops >&2; exit 3\n", options),
            "t.rad:2: inline command \"echo oops >&2; exit 3\": exited with status 3: oops");
  EXPECT_EQ(error_of("!kill -9 $$\n", options), "t.rad:1: inline command \"kill -9 $$\": killed by signal 9");
  EXPECT_EQ(error_of("!echo void polygon p 0 0 2 1 1\n", options),
            "t.rad:1: polygon \"p\": 2 real arguments, expected a multiple of 3, at least 9 (in the "
            "output of \"!echo void polygon p 0 0 2 1 1\", line 1)");
  LoadOptions quick = options;
  quick.command_timeout_s = 0.3;
  EXPECT_EQ(error_of("!sleep 20\n", quick), "t.rad:1: inline command \"sleep 20\": did not finish within 0.3 s; killed");
  LoadOptions small = options;
  small.max_file_bytes = 1000;
  EXPECT_EQ(error_of("!yes\n", small), "t.rad:1: inline command \"yes\": wrote more than 1000 bytes; killed");
}

TEST(RadianceParser, CommandLineEntriesStartingWithBangAreCommands) {
  LoadOptions options;
  options.working_dir = test::temp_dir("parser_command_line");
  const std::vector<fs::path> files{"!genbox void b 1 1 1"};
  auto s = load_radiance(files, options);
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->objects.size(), 6u);
  EXPECT_EQ(s->objects[0].where.file, "command line");
  const std::vector<fs::path> refused{"!gensky 7 12 17"};
  EXPECT_EQ(load_radiance(refused, options).error().message,
            "command line: inline command \"gensky 7 12 17\" not run: pass --allow-commands to run "
            "it through /bin/sh");
}

// ---- the shared scenes ----

fs::path shared_scene(const char* path) {
  const fs::path dir = test::shared_scenes_dir();
  return dir.empty() ? fs::path{} : dir / path;
}

TEST(RadianceParserScenes, CornellBoxHasItsObjects) {
  const fs::path dir = shared_scene("cornell");
  if (dir.empty() || !fs::exists(dir / "cornell.rad")) GTEST_SKIP() << "shared scenes not found";
  LoadOptions options;
  options.working_dir = dir;
  const std::vector<fs::path> files{"cornell.rad"};
  auto s = load_radiance(files, options);
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->objects.size(), 22u);
  const auto counts = type_counts(*s);
  EXPECT_EQ(counts.at("polygon"), 18);
  EXPECT_EQ(counts.at("plastic"), 3);
  EXPECT_EQ(counts.at("light"), 1);
  for (const auto& o : s->objects) {
    if (o.type != "polygon") continue;
    ASSERT_GE(o.modifier, 0);
    EXPECT_EQ(s->objects[std::size_t(o.modifier)].name, o.modifier_name);
    EXPECT_EQ(o.reals.size(), 12u);
  }
  ASSERT_EQ(s->files_read.size(), 1u);
}

/// pyradiance's bin folder ($ROD_RADIANCE_BIN, else from the bench venv or python3), put
/// first on PATH for the commands the office and cabin scenes run; empty when absent.
std::string radiance_on_path() {
  const std::string bin = test::radiance_bin_dir("gensky").string();
  if (bin.empty()) return bin;
  const char* path = std::getenv("PATH");
  const std::string now = path ? path : "";
  if (now.find(bin) == std::string::npos) ::setenv("PATH", (bin + ":" + now).c_str(), 1);
  return bin;
}

const std::vector<fs::path> kOfficeNight{"model.b90", "desk", "misc", "window",
                                         "blinds", "lights", "lamp", "picture"};

TEST(RadianceParserScenes, OfficeNightAndDayHaveTheObjectsOfTheTable) {
  const fs::path dir = shared_scene("office/obj/office");
  if (dir.empty() || !fs::exists(dir / "model.b90")) GTEST_SKIP() << "shared scenes not found";
  if (radiance_on_path().empty())
    GTEST_SKIP() << "Radiance's generators (genblinds, genprism, genrev, gensky) not found: "
                    "pip install pyradiance, or set ROD_RADIANCE_BIN";
  LoadOptions options;
  options.working_dir = dir;
  options.allow_commands = true;
  auto night = load_radiance(kOfficeNight, options);
  ASSERT_TRUE(night) << night.error().message;
  EXPECT_EQ(night->objects.size(), 597u);
  EXPECT_EQ(surface_count(*night), 541);
  const std::map<std::string, int> night_counts{
      {"polygon", 321}, {"cylinder", 113}, {"sphere", 77}, {"ring", 13}, {"cone", 12},
      {"cup", 4}, {"tube", 1}, {"plastic", 31}, {"metal", 2}, {"glass", 1}, {"light", 2},
      {"brightfunc", 10}, {"brighttext", 2}, {"colorpict", 1}, {"texfunc", 7}};
  EXPECT_EQ(type_counts(*night), night_counts);

  std::vector<fs::path> day{"!gensky 7 12 17 | xform -rx -90 -ry 90", "sky"};
  for (const auto& f : kOfficeNight)
    if (f != "lights") day.push_back(f);
  auto lit = load_radiance(day, options);
  ASSERT_TRUE(lit) << lit.error().message;
  EXPECT_EQ(lit->objects.size(), 599u);
  EXPECT_EQ(surface_count(*lit), 541);
  const auto counts = type_counts(*lit);
  EXPECT_EQ(counts.at("source"), 2);
  EXPECT_EQ(counts.at("glow"), 1);
  EXPECT_EQ(counts.at("brightfunc"), 11);
  EXPECT_EQ(counts.at("polygon"), 319);
  // The sun: gensky's direction rotated by -rx -90 -ry 90, with the light it points at.
  const RadObject& sun = lit->objects[1];
  EXPECT_EQ(sun.type, "source");
  EXPECT_EQ(sun.name, "sun");
  EXPECT_EQ(lit->objects[std::size_t(sun.modifier)].type, "light");
  EXPECT_EQ(sun.where.file, "command line");
  EXPECT_EQ(sun.reals[3], 0.5);
}

TEST(RadianceParserScenes, OfficeExpandsAsRadiancesXformExpandsIt) {
  const fs::path dir = shared_scene("office/obj/office");
  if (dir.empty() || !fs::exists(dir / "model.b90")) GTEST_SKIP() << "shared scenes not found";
  const std::string bin = radiance_on_path();
  if (bin.empty()) GTEST_SKIP() << "Radiance's xform not found: pip install pyradiance, or set ROD_RADIANCE_BIN";
  // Radiance's xform with no transform writes every file with its commands expanded.
  std::string cmd = "cd '" + dir.string() + "' && '" + bin + "/xform'";
  for (const auto& f : kOfficeNight) cmd += " " + f.string();
  auto theirs = parse_radiance_text(test::command_output(cmd + " 2>/dev/null"), "xform-output", {});
  ASSERT_TRUE(theirs) << theirs.error().message;
  LoadOptions options;
  options.working_dir = dir;
  options.allow_commands = true;
  auto ours = load_radiance(kOfficeNight, options);
  ASSERT_TRUE(ours) << ours.error().message;
  ASSERT_EQ(ours->objects.size(), theirs->objects.size());
  for (std::size_t i = 0; i < ours->objects.size(); ++i) {
    const RadObject& a = ours->objects[i];
    const RadObject& b = theirs->objects[i];
    ASSERT_EQ(a.name, b.name) << i;
    EXPECT_EQ(a.type, b.type) << a.name;
    EXPECT_EQ(a.modifier_name, b.modifier_name) << a.name;
    EXPECT_EQ(a.modifier, b.modifier) << a.name;
    EXPECT_EQ(a.strings, b.strings) << a.name;
    ASSERT_EQ(a.reals.size(), b.reals.size()) << a.name;
    for (std::size_t k = 0; k < a.reals.size(); ++k)
      EXPECT_NEAR(a.reals[k], b.reals[k], 1e-9 * (1 + std::fabs(b.reals[k]))) << a.name;
  }
}

// The counts are the shared scenes' README's, which oconv's object table confirmed.
TEST(RadianceParserScenes, WomenLoadsItsMeshOnce) {
  const fs::path dir = shared_scene("women/test/renders");
  if (dir.empty() || !fs::exists(dir / "woman.rad")) GTEST_SKIP() << "shared scenes not found";
  LoadOptions options;
  options.working_dir = dir;  // no shell needed: genbox and xform run natively
  const std::vector<fs::path> files{
      "basic.mat", "chrome.mat", "diorama_walls.rad", "closed_end.rad", "front_cap.rad",
      "!xform -n plainclothes -s 1.5 -rx 90 -rz -80 -t 1 0 0 -a 9 -rz 40 -i 1 -t -5 2.5 0 ./woman.rad",
      "!xform -m chrome -n shiny -s 1.5 -rx 90 -rz -105 -t 1 0 0 -rz 20 -a 9 -rz 40 -i 1 -t -5 2.5 0 ./woman.rad",
      "rect_fixture.rad"};
  auto s = load_radiance(files, options);
  ASSERT_TRUE(s) << s.error().message;
  int meshes = 0, chrome = 0;
  for (const RadObject& o : s->objects)
    if (o.type == "mesh") {
      ++meshes;
      EXPECT_EQ(o.prototype, 0);
      if (o.modifier_name == "chrome") ++chrome;
    }
  EXPECT_EQ(meshes, 18);
  EXPECT_EQ(chrome, 9);
  ASSERT_EQ(s->prototypes.size(), 1u);
  EXPECT_TRUE(s->prototypes[0].is_mesh);
  EXPECT_EQ(s->prototypes[0].mesh.triangles.size(), 49'667u);
  EXPECT_EQ(s->prototypes[0].objects.size(), 21u);  // its materials
  EXPECT_EQ(s->prototypes[0].mesh.normals.size(), s->prototypes[0].mesh.vertices.size());
}

TEST(RadianceParserScenes, CabinLoadsItsInstancedTrees) {
  const fs::path dir = shared_scene("cabin/obj/cabin");
  if (dir.empty() || !fs::exists(dir / "landscape")) GTEST_SKIP() << "shared scenes not found";
  if (radiance_on_path().empty())
    GTEST_SKIP() << "Radiance's generators not found: pip install pyradiance, or set ROD_RADIANCE_BIN";
  LoadOptions options;
  options.working_dir = dir;
  options.allow_commands = true;
  options.xform_search_path = {".", "../../lib"};
  const std::vector<fs::path> files{"pattmats", "cabin", "bathroom", "furniture", "winpanes.rad",
                                    "mirrors.rad", "summerday", "landscape", "lights.off",
                                    "daywindows"};
  auto s = load_radiance(files, options);
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->prototypes.size(), 2u);  // tree.oct and sapling.oct; n.150.oct inside them
  std::int64_t instances = 0, flattened = 0;
  for (const RadObject& o : s->objects) {
    if (o.type != "instance") continue;
    ++instances;
    for (const RadObject& p : s->prototypes[std::size_t(o.prototype)].objects)
      flattened += classify_object_type(p.type).value() == ObjectClass::surface;
  }
  EXPECT_EQ(instances, 82);
  EXPECT_EQ(flattened, 26'737'800);
}

}  // namespace
}  // namespace rod
