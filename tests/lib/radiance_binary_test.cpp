#include "rod/scene/radiance_binary.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "radiance_binary_writer.h"
#include "rod/scene/radiance_parser.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;
using test::RadianceBinaryWriter;
using Patch = RadianceBinaryWriter::Patch;
using Vec = std::array<double, 3>;

// portio.c's putflt keeps frexp's mantissa (in [1/2, 1)) as a 31-bit integer, truncated,
// and getflt adds half a unit back: off by at most half a unit, 2^(e-32), of a number of
// magnitude at least 2^(e-1). The small factor covers the rounding of the doubles.
const double kRealRelTol = std::ldexp(1.0, -31) * (1 + 1e-6);

// dircode.c's stated maximum error is 0.0058 degrees.
constexpr double kDirectionTolDeg = 0.006;
constexpr double kPi = 3.14159265358979323846;
constexpr double k2To32 = 4294967296.0;

RadObject object(std::int32_t modifier, std::string type, std::string name,
                 std::vector<std::string> strings = {}, std::vector<double> reals = {}) {
  RadObject o;
  o.modifier = modifier;
  o.type = std::move(type);
  o.name = std::move(name);
  o.strings = std::move(strings);
  o.reals = std::move(reals);
  return o;
}

std::string read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void expect_reals_near(const std::vector<double>& got, const std::vector<double>& want, const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (std::size_t i = 0; i < want.size(); ++i) {
    if (want[i] == 0) {
      EXPECT_EQ(got[i], 0.0) << what << " real " << i;
    } else {
      EXPECT_NEAR(got[i], want[i], std::abs(want[i]) * kRealRelTol) << what << " real " << i;
    }
  }
}

/// True when `message` names byte `at` ("byte 123" not followed by another digit).
bool names_byte(const std::string& message, std::size_t at) {
  const std::string key = "byte " + std::to_string(at);
  for (std::size_t p = message.find(key); p != std::string::npos; p = message.find(key, p + 1)) {
    const std::size_t end = p + key.size();
    if (end == message.size() || !std::isdigit(static_cast<unsigned char>(message[end]))) return true;
  }
  return false;
}

/// The reader refused `r` with `code`, its message starts with the file's name and names
/// byte `at` and contains `what`.
template <typename T>
void expect_error(const Expected<T>& r, ErrorCode code, const std::string& shown, std::size_t at,
                  const std::string& what = "") {
  ASSERT_FALSE(r) << shown << ": accepted";
  EXPECT_EQ(int(r.error().code), int(code)) << r.error().message;
  EXPECT_EQ(r.error().message.rfind(shown + ": ", 0), 0u) << r.error().message;
  EXPECT_TRUE(names_byte(r.error().message, at)) << "expected byte " << at << " in: " << r.error().message;
  if (!what.empty()) {
    EXPECT_NE(r.error().message.find(what), std::string::npos) << r.error().message;
  }
}

/// Where object `name`'s record starts in an octree or mesh file: its type byte, then its
/// modifier (4 bytes), then its name (sceneio.c putobj). The names given are unique and
/// end no other string of the file.
std::size_t object_offset(const std::string& bytes, const std::string& name) {
  const std::size_t p = bytes.rfind(name + '\0');
  EXPECT_NE(p, std::string::npos) << name;
  EXPECT_EQ(bytes.find(name + '\0'), p) << name << " is not unique";
  return p - 5;
}

double angle_deg(const std::array<float, 3>& a, const Vec& b) {
  const double ax = a[0], ay = a[1], az = a[2];
  const double cx = ay * b[2] - az * b[1], cy = az * b[0] - ax * b[2], cz = ax * b[1] - ay * b[0];
  const double dot = ax * b[0] + ay * b[1] + az * b[2];
  return std::atan2(std::sqrt(cx * cx + cy * cy + cz * cz), dot) * 180 / kPi;
}

Vec normalized(Vec v) {
  const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return {v[0] / n, v[1] / n, v[2] / n};
}

// ---- frozen octrees: objects ----

std::vector<RadObject> sample_objects() {
  return {
      object(-1, "colorpict", "pic", {"red", "green", "blue", "pic.hdr", "picture.cal", "pic_u", "pic_v", "-s", "1.5"}),
      object(0, "plastic", "red", {}, {0.5, 0.25, 0.125, 0.01, 0.2}),
      object(1, "polygon", "floor", {}, {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0}),
      object(1, "polygon", "odd_numbers", {},
             {-3.25, 1e-30, 7e12, 0.1, -0.3, 123456.789, -1e-7, 2.0 / 3.0, -1e20, 3.0e-5, 42, -0.999999999}),
      object(1, "sphere", "ball", {}, {1, 2, 3, 0.5}),
      object(-1, "metal", "chrome", {}, {0.8, 0.8, 0.8, 0.95, 0.05}),
      object(5, "cone", "funnel", {}, {0, 0, 0, 0, 0, 1.5, 1, 0.25}),
      object(-1, "instance", "tree", {"tree.oct", "-t", "1", "2", "3", "-rz", "45", "-s", "2"}),
  };
}

TEST(RadianceOctree, RoundTripKeepsTypesNamesStringsModifiersAndReals) {
  const std::vector<RadObject> in = sample_objects();
  auto out = read_octree_objects(RadianceBinaryWriter::octree_file(in), "scene.oct");
  ASSERT_TRUE(out) << out.error().message;
  ASSERT_EQ(out->size(), in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    const RadObject& a = (*out)[i];
    const RadObject& b = in[i];
    EXPECT_EQ(a.type, b.type) << b.name;
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.strings, b.strings) << b.name;
    EXPECT_TRUE(a.integers.empty()) << b.name;
    EXPECT_EQ(a.modifier, b.modifier) << b.name;
    EXPECT_EQ(a.modifier_name, b.modifier < 0 ? std::string("void") : in[std::size_t(b.modifier)].name) << b.name;
    EXPECT_EQ(a.alias_of, -1) << b.name;
    expect_reals_near(a.reals, b.reals, b.name);
  }
}

TEST(RadianceOctree, RealsKeepThirtyOneBitsOfMantissa) {
  std::mt19937 rng(20240611);
  std::uniform_real_distribution<double> mantissa(0.5, 1.0);
  std::uniform_int_distribution<int> exponent(-100, 100);
  std::vector<double> reals;
  for (int i = 0; i < 2000; ++i) reals.push_back((i % 2 ? -1 : 1) * std::ldexp(mantissa(rng), exponent(rng)));
  for (double exact : {1.0, -1.0, 0.5, 0.0, 1024.0, 0.1}) reals.push_back(exact);
  auto out = read_octree_objects(RadianceBinaryWriter::octree_file({object(-1, "polygon", "p", {}, reals)}), "r.oct");
  ASSERT_TRUE(out) << out.error().message;
  ASSERT_EQ(out->size(), 1u);
  expect_reals_near((*out)[0].reals, reals, "random reals");
  // The bound is tight, not a loose guess: many values are off by over a quarter of it.
  int coarse = 0;
  for (std::size_t i = 0; i < reals.size(); ++i)
    coarse += std::abs((*out)[0].reals[i] - reals[i]) > std::abs(reals[i]) * kRealRelTol / 4;
  EXPECT_GT(coarse, 100);
}

// readobj.c stores `mod alias new old` with no string when mod is old's own modifier (or
// `inherit`): the binary alias's modifier is then old itself, and old's modifier applies.
TEST(RadianceOctree, AliasWithoutStringCopiesItsModifierObjectAndThatModifier) {
  const std::vector<RadObject> in{
      object(-1, "colorpict", "pic", {"r", "g", "b", "p.hdr", "picture.cal", "u", "v"}),
      object(0, "plastic", "red", {}, {0.5, 0.1, 0.1, 0.02, 0.05}),
      object(1, "alias", "red_copy"),
      object(2, "sphere", "ball", {}, {0, 0, 0, 1}),
  };
  auto out = read_octree_objects(RadianceBinaryWriter::octree_file(in), "alias.oct");
  ASSERT_TRUE(out) << out.error().message;
  ASSERT_EQ(out->size(), 4u);
  const RadObject& a = (*out)[2];
  EXPECT_EQ(a.name, "red_copy");
  EXPECT_EQ(a.type, "plastic");
  EXPECT_TRUE(a.strings.empty());
  expect_reals_near(a.reals, in[1].reals, "red_copy");
  EXPECT_EQ(a.alias_of, 1);
  EXPECT_EQ(a.modifier, 0);  // red's own modifier, the pattern
  EXPECT_EQ(a.modifier_name, "pic");
  EXPECT_EQ((*out)[3].modifier, 2);
  EXPECT_EQ((*out)[3].modifier_name, "red_copy");
}

// `blue alias red3 red` is stored with the string "red" and keeps its modifier, blue.
TEST(RadianceOctree, AliasWithStringCopiesNamedObjectAndKeepsItsOwnModifier) {
  const std::vector<RadObject> in{
      object(-1, "plastic", "red", {}, {0.5, 0.1, 0.1, 0, 0}),
      object(-1, "brightfunc", "dirt", {"dirt", "dirt.cal"}, {0.3}),
      object(1, "alias", "dirty_red", {"red"}),
      object(-1, "alias", "dirty_red_again", {"dirty_red"}),
  };
  auto out = read_octree_objects(RadianceBinaryWriter::octree_file(in), "alias.oct");
  ASSERT_TRUE(out) << out.error().message;
  ASSERT_EQ(out->size(), 4u);
  const RadObject& a = (*out)[2];
  EXPECT_EQ(a.type, "plastic");
  EXPECT_TRUE(a.strings.empty());  // red's strings, not the alias's
  expect_reals_near(a.reals, in[0].reals, "dirty_red");
  EXPECT_EQ(a.alias_of, 0);
  EXPECT_EQ(a.modifier, 1);
  EXPECT_EQ(a.modifier_name, "dirt");
  // `void alias dirty_red_again dirty_red`: an alias of an alias gets what the first copied.
  const RadObject& b = (*out)[3];
  EXPECT_EQ(b.type, "plastic");
  EXPECT_EQ(b.alias_of, 2);
  EXPECT_EQ(b.modifier, -1);
  EXPECT_EQ(b.modifier_name, "void");
  expect_reals_near(b.reals, in[0].reals, "dirty_red_again");
}

// m_alias.c and findmaterial() resolve the string with lastmod(): the latest earlier
// *modifier* of that name. A surface of the same name (Radiance's text idiom
// `red polygon red`) is not a candidate, as the text loader's modifier table ignores it.
TEST(RadianceOctree, AliasStringNamesLatestEarlierModifierNotASurface) {
  const std::vector<RadObject> in{
      object(-1, "plastic", "red", {}, {0.5, 0.1, 0.1, 0, 0}),
      object(0, "polygon", "red", {}, {0, 0, 0, 1, 0, 0, 0, 1, 0}),
      object(-1, "plastic", "blue", {}, {0.1, 0.1, 0.5, 0, 0}),
      object(2, "alias", "red3", {"red"}),
  };
  auto out = read_octree_objects(RadianceBinaryWriter::octree_file(in), "alias.oct");
  ASSERT_TRUE(out) << out.error().message;
  ASSERT_EQ(out->size(), 4u);
  EXPECT_EQ((*out)[3].alias_of, 0);
  EXPECT_EQ((*out)[3].type, "plastic");
  EXPECT_EQ((*out)[3].modifier, 2);
}

TEST(RadianceOctree, AliasOfNothingIsAnError) {
  {
    const std::string bytes = RadianceBinaryWriter::octree_file({object(-1, "alias", "lost")});
    expect_error(read_octree_objects(bytes, "a.oct"), ErrorCode::invalid_input, "a.oct", object_offset(bytes, "lost"),
                 "lost");
  }
  {
    const std::string bytes = RadianceBinaryWriter::octree_file(
        {object(-1, "plastic", "red", {}, {1, 1, 1, 0, 0}), object(-1, "alias", "lost", {"green"})});
    expect_error(read_octree_objects(bytes, "a.oct"), ErrorCode::invalid_input, "a.oct", object_offset(bytes, "lost"),
                 "green");
  }
}

// ---- frozen octrees: Radiance's own oconv, when pyradiance's binaries can be found ----

// The same scene through `oconv -f` and the binary reader, and through the text loader:
// readobj.c decides how each alias is stored, both readers must give the same objects.
TEST(RadianceOctreePeer, OconvFrozenOctreeMatchesTextLoader) {
  const fs::path bin = test::radiance_bin_dir("oconv");
  if (bin.empty()) GTEST_SKIP() << "Radiance's oconv not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const std::string text = R"(
void plastic red 0 0 5 .5 .1 .1 .02 .05
red polygon red 0 0 9 0 0 0 1 0 0 0 1 0
void plastic blue 0 0 5 .1 .1 .5 .01 .02
void metal chrome 0 0 5 .8 .8 .8 .95 .05
void alias red2 red
blue alias red3 red
inherit alias red4 blue
chrome alias red5 red2
red3 sphere ball 0 0 4 1 2 3 .5
red4 cone funnel 0 0 8 0 0 0 0 0 1.5 1 .25
red5 ring disc 0 0 8 0 0 -1 0 0 1 0 2.5
void glow lamp 0 0 4 10 9 8 0
lamp source sun 0 0 4 .3 .2 .9 0.53
red2 polygon tilted 0 0 12 -3.25 1e-30 7e12 .1 -.3 123456.789 -1e-7 .6666666666667 -1e20 3e-5 42 -.999999999
)";
  const fs::path dir = test::temp_dir("OconvFrozenOctreeMatchesTextLoader");
  test::write_text(dir / "s.rad", text);
  const std::string cmd =
      "cd '" + dir.string() + "' && '" + (bin / "oconv").string() + "' -f s.rad > s.oct 2> oconv.err && echo ok";
  ASSERT_EQ(test::command_output(cmd), "ok\n") << read_bytes(dir / "oconv.err");
  auto binary = read_octree_objects(read_bytes(dir / "s.oct"), "s.oct");
  ASSERT_TRUE(binary) << binary.error().message;
  auto parsed = parse_radiance_text(text, "s.rad", {});
  ASSERT_TRUE(parsed) << parsed.error().message;
  ASSERT_EQ(binary->size(), parsed->objects.size());
  for (std::size_t i = 0; i < binary->size(); ++i) {
    const RadObject& a = (*binary)[i];
    const RadObject& b = parsed->objects[i];
    EXPECT_EQ(a.name, b.name) << i;
    EXPECT_EQ(a.type, b.type) << b.name;
    EXPECT_EQ(a.strings, b.strings) << b.name;
    EXPECT_EQ(a.modifier, b.modifier) << b.name;
    EXPECT_EQ(a.modifier_name, b.modifier_name) << b.name;
    EXPECT_EQ(a.alias_of, b.alias_of) << b.name;
    expect_reals_near(a.reals, b.reals, b.name);
  }
}

/// The object count oconv writes after the (empty) list of scene files: writeoct.c's
/// putint(nobjects, objsize), read here by hand.
std::int64_t octree_object_count(const std::string& bytes) {
  std::size_t p = bytes.find("\n\n") + 2;
  const int objsize = ((unsigned char)bytes[p] << 8 | (unsigned char)bytes[p + 1]) - (4 * 8 + 251);
  p += 2;
  for (int i = 0; i < 5; ++i) p = bytes.find('\0', p) + 1;  // the cube, then the empty file list
  std::int64_t n = 0;
  for (int i = 0; i < objsize; ++i) n = n << 8 | (unsigned char)bytes[p + std::size_t(i)];
  return n;
}

TEST(RadianceOctreePeer, SharedFrozenOctreesRead) {
  const fs::path lib = test::shared_scenes_dir() / "cabin" / "lib";
  if (!fs::exists(lib / "n.150.oct")) GTEST_SKIP() << "no " << (lib / "n.150.oct").string();
  for (const char* name : {"n.150.oct", "sapling.oct"}) {
    const std::string bytes = read_bytes(lib / name);
    auto out = read_octree_objects(bytes, name);
    ASSERT_TRUE(out) << out.error().message;
    EXPECT_EQ(std::int64_t(out->size()), octree_object_count(bytes)) << name;
    EXPECT_GT(out->size(), 0u) << name;
    for (std::size_t i = 0; i < out->size(); ++i) {
      EXPECT_GE((*out)[i].modifier, -1) << name << " " << i;
      EXPECT_LT((*out)[i].modifier, std::int32_t(i)) << name << " " << i;
    }
  }
}

// ---- frozen octrees: errors ----

TEST(RadianceOctree, OtherFormatIsNotAnOctree) {
  const std::string mesh = RadianceBinaryWriter::mesh_file({}, {}, {0, 0, 0, 1});
  expect_error(read_octree_objects(mesh, "m.oct"), ErrorCode::invalid_input, "m.oct", 0, "Radiance_tmesh");
  const std::string text = "void plastic red 0 0 5 1 1 1 0 0\n";
  expect_error(read_octree_objects(text, "t.oct"), ErrorCode::invalid_input, "t.oct", 0);
  expect_error(read_octree_objects("", "empty.oct"), ErrorCode::invalid_input, "empty.oct", 0);
  const std::string octree = RadianceBinaryWriter::octree_file({object(-1, "sphere", "s", {}, {0, 0, 0, 1})});
  expect_error(read_mesh_file(octree, "o.rtm"), ErrorCode::invalid_input, "o.rtm", 0, "Radiance_octree");
}

TEST(RadianceOctree, WrongMagicNumber) {
  const std::string good = RadianceBinaryWriter::octree_file({object(-1, "sphere", "s", {}, {0, 0, 0, 1})});
  const std::size_t at = good.find("\n\n") + 2;
  for (int magic : {4 * 8 + 251, 4 * 8 + 251 + 9, 1 * 8 + 311 + 4, 0}) {
    std::string bytes = good;
    bytes[at] = char(magic >> 8);
    bytes[at + 1] = char(magic & 0xff);
    expect_error(read_octree_objects(bytes, "magic.oct"), ErrorCode::invalid_input, "magic.oct", at,
                 std::to_string(magic));
  }
}

TEST(RadianceOctree, OctreeNamingSceneFilesIsUnsupported) {
  RadianceBinaryWriter w;
  w.header("Radiance_octree");
  w.integer(4 * 8 + 251 + 4, 2);
  for (const char* s : {"-10", "-10", "-10", "20"}) w.string(s);
  const std::size_t at = w.bytes.size();
  w.string("scene.rad");
  w.string("");
  w.integer(1, 4);
  w.octree(1);
  auto r = read_octree_objects(w.bytes, "unfrozen.oct");
  expect_error(r, ErrorCode::unsupported, "unfrozen.oct", at, "scene.rad");
}

TEST(RadianceOctree, ModifierMustBeAnEarlierObject) {
  const std::vector<RadObject> good{object(-1, "plastic", "red", {}, {1, 1, 1, 0, 0}),
                                    object(0, "sphere", "ball", {}, {0, 0, 0, 1})};
  for (std::int32_t mod : {1, 2, 1000, -2}) {
    std::vector<RadObject> in = good;
    in[1].modifier = mod;
    const std::string bytes = RadianceBinaryWriter::octree_file(in);
    expect_error(read_octree_objects(bytes, "mod.oct"), ErrorCode::invalid_input, "mod.oct",
                 object_offset(bytes, "ball"), std::to_string(mod));
  }
}

TEST(RadianceOctree, TypeIndexBeyondTypeMap) {
  const std::string good = RadianceBinaryWriter::octree_file(
      {object(-1, "plastic", "red", {}, {1, 1, 1, 0, 0}), object(0, "sphere", "ball", {}, {0, 0, 0, 1})});
  for (int type : {2, 3, 127, -2, -128}) {
    std::string bytes = good;
    const std::size_t at = object_offset(bytes, "ball");
    bytes[at] = char(type);
    expect_error(read_octree_objects(bytes, "type.oct"), ErrorCode::invalid_input, "type.oct", at);
  }
  // A type the map names but Radiance does not have (sceneio.c only warns; using it is an error).
  const std::string bogus = RadianceBinaryWriter::octree_file({object(-1, "hologram", "holo_obj", {}, {1})});
  expect_error(read_octree_objects(bogus, "bogus.oct"), ErrorCode::invalid_input, "bogus.oct",
               object_offset(bogus, "holo_obj"), "hologram");
}

TEST(RadianceOctree, DamagedOctreeNode) {
  const std::vector<RadObject> objects{object(-1, "plastic", "red", {}, {1, 1, 1, 0, 0}),
                                       object(0, "sphere", "ball", {}, {0, 0, 0, 1})};
  const std::string good = RadianceBinaryWriter::octree_file(objects);
  // The tree follows the cube ("20"), the empty file list and the 4-byte object count.
  const std::size_t tree = good.find(std::string("20\0\0", 4)) + 4 + 4;
  ASSERT_EQ(good[tree], 2);  // OT_TREE
  // Children: OT_FULL with 2 objects (1 + 4 + 2 * 4 bytes), then seven OT_EMPTY.
  for (std::size_t at : {tree, tree + 1, tree + 1 + 13, tree + 1 + 13 + 6}) {
    for (int node : {3, 0xff}) {
      std::string bytes = good;
      bytes[at] = char(node);
      expect_error(read_octree_objects(bytes, "tree.oct"), ErrorCode::invalid_input, "tree.oct", at,
                   std::to_string(node));
    }
  }
}

TEST(RadianceOctree, EveryStrictPrefixIsAnError) {
  const std::string bytes = RadianceBinaryWriter::octree_file(
      {object(-1, "plastic", "red", {}, {0.5, 0.5, 0.5, 0, 0}), object(0, "alias", "red2"),
       object(-1, "alias", "red3", {"red"}), object(1, "sphere", "ball", {}, {0, 0, 0, 1}),
       object(-1, "instance", "tree", {"tree.oct", "-s", "2"})});
  ASSERT_TRUE(read_octree_objects(bytes, "full.oct"));
  for (std::size_t n = 0; n < bytes.size(); ++n) {
    auto r = read_octree_objects(std::string_view(bytes).substr(0, n), "cut.oct");
    ASSERT_FALSE(r) << "prefix of " << n << " of " << bytes.size() << " bytes accepted";
    EXPECT_EQ(r.error().message.rfind("cut.oct: byte ", 0), 0u) << n << ": " << r.error().message;
  }
}

// ---- meshes ----

constexpr std::array<double, 4> kCube{-1.0, 2.0, 0.5, 4.0};  // origin, size: exact in %f

/// Fractions of the cube that are exact in 32 bits, so that the stored integer is
/// fraction * 2^32; the last is 2^32 - 1, which the reader must take as unsigned.
constexpr double kAlmostOne = 1 - 1.0 / k2To32;

/// mesh.c getmeshvert(): cuorg + (xyz + .5) * cusize / 2^32.
Vec vertex_position(const Vec& fraction) {
  Vec p;
  for (int k = 0; k < 3; ++k) {
    const auto xyz = std::uint32_t(fraction[std::size_t(k)] * k2To32);
    p[std::size_t(k)] = kCube[std::size_t(k)] + (double(xyz) + 0.5) * kCube[3] / k2To32;
  }
  return p;
}

std::vector<RadObject> mesh_materials() {
  return {object(-1, "plastic", "red", {}, {0.5, 0.1, 0.1, 0, 0}),
          object(-1, "metal", "chrome", {}, {0.8, 0.8, 0.8, 0.9, 0.05}),
          object(-1, "alias", "red_too", {"red"})};
}

const std::vector<Vec> kNormals0{normalized({0, 0, 1}), normalized({1, 2, 3}), normalized({-0.3, 0.4, -0.5})};

/// Patch 0: four vertices with normals (the last "none"), two local triangles with their
/// own materials, joiners into patch 1 (a later patch). Patch 1: three vertices without
/// normals, one triangle with the sole material, joiners back into patch 0.
std::vector<Patch> two_patches() {
  Patch p0;
  p0.vertices = {{0, 0, 0}, {0.5, 0.25, 0.125}, {0.75, 0.5, kAlmostOne}, {0.0625, 0.9375, 0.375}};
  for (const Vec& n : kNormals0) p0.normals.push_back(test::encode_direction(n));
  p0.normals.push_back(0);
  p0.triangles = {{0, 1, 2}, {0, 2, 3}};
  p0.materials = {0, 1};
  p0.join1 = {{(1 << 8) | 2, 1, 3, 1}};
  p0.join2 = {{(1 << 8) | 0, (1 << 8) | 1, 2, 2}};
  Patch p1;
  p1.vertices = {{0.25, 0.25, 0.25}, {0.5, 0.5, 0.5}, {0.125, 0.875, 0.625}};
  p1.triangles = {{0, 1, 2}};
  p1.materials = {2};
  p1.join1 = {{(0 << 8) | 3, 0, 1, 0}};
  p1.join2 = {{(0 << 8) | 0, (0 << 8) | 1, 2, 1}};
  return {p0, p1};
}

TEST(RadianceMesh, TwoPatchesGiveVerticesTrianglesMaterialsAndNormals) {
  const std::vector<Patch> patches = two_patches();
  auto mesh = read_mesh_file(RadianceBinaryWriter::mesh_file(mesh_materials(), patches, kCube), "two.rtm");
  ASSERT_TRUE(mesh) << mesh.error().message;
  ASSERT_EQ(mesh->objects.size(), 3u);
  EXPECT_EQ(mesh->objects[0].type, "plastic");
  EXPECT_EQ(mesh->objects[1].name, "chrome");
  EXPECT_EQ(mesh->objects[2].type, "plastic");
  EXPECT_EQ(mesh->objects[2].alias_of, 0);
  const MeshGeometry& g = mesh->geometry;
  ASSERT_EQ(g.vertices.size(), 7u);

  // Triangle corners as (patch, vertex), in readmesh.c's order per patch: local
  // triangles, then single joiners, then double joiners.
  struct Want {
    std::array<std::array<int, 2>, 3> corners;
    std::int32_t material;
  };
  const std::vector<Want> want{
      {{{{0, 0}, {0, 1}, {0, 2}}}, 0}, {{{{0, 0}, {0, 2}, {0, 3}}}, 1}, {{{{1, 2}, {0, 1}, {0, 3}}}, 1},
      {{{{1, 0}, {1, 1}, {0, 2}}}, 2}, {{{{1, 0}, {1, 1}, {1, 2}}}, 2}, {{{{0, 3}, {1, 0}, {1, 1}}}, 0},
      {{{{0, 0}, {0, 1}, {1, 2}}}, 1},
  };
  ASSERT_EQ(g.triangles.size(), want.size());
  ASSERT_EQ(g.materials.size(), want.size());
  for (std::size_t t = 0; t < want.size(); ++t) {
    EXPECT_EQ(g.materials[t], want[t].material) << "triangle " << t;
    for (std::size_t k = 0; k < 3; ++k) {
      const auto [patch, v] = want[t].corners[k];
      const Vec expected = vertex_position(patches[std::size_t(patch)].vertices[std::size_t(v)]);
      ASSERT_LT(g.triangles[t][k], g.vertices.size());
      const Vec& got = g.vertices[g.triangles[t][k]];
      for (std::size_t c = 0; c < 3; ++c)
        EXPECT_NEAR(got[c], expected[c], 1e-12) << "triangle " << t << " corner " << k << " axis " << c;
    }
  }
  // Every vertex of the file, and only those: the positions are all distinct.
  std::vector<Vec> all;
  for (const Patch& p : patches)
    for (const Vec& f : p.vertices) all.push_back(vertex_position(f));
  for (const Vec& e : all) {
    int found = 0;
    for (const Vec& v : g.vertices)
      found += std::abs(v[0] - e[0]) < 1e-12 && std::abs(v[1] - e[1]) < 1e-12 && std::abs(v[2] - e[2]) < 1e-12;
    EXPECT_EQ(found, 1) << e[0] << " " << e[1] << " " << e[2];
  }

  // Normals per vertex: patch 0's three codes, (0, 0, 0) for its code 0 and for patch 1.
  ASSERT_EQ(g.normals.size(), g.vertices.size());
  for (std::size_t t = 0; t < want.size(); ++t) {
    for (std::size_t k = 0; k < 3; ++k) {
      const auto [patch, v] = want[t].corners[k];
      const std::array<float, 3>& n = g.normals[g.triangles[t][k]];
      if (patch == 0 && v < 3) {
        EXPECT_LE(angle_deg(n, kNormals0[std::size_t(v)]), kDirectionTolDeg) << "patch 0 vertex " << v;
        EXPECT_NEAR(double(n[0]) * n[0] + double(n[1]) * n[1] + double(n[2]) * n[2], 1.0, 1e-6);
      } else {
        EXPECT_EQ(n, (std::array<float, 3>{0, 0, 0})) << "patch " << patch << " vertex " << v;
      }
    }
  }
}

TEST(RadianceMesh, NormalsInALaterPatchOnlyLeaveEarlierVerticesWithout) {
  std::vector<Patch> patches = two_patches();
  std::swap(patches[0].normals, patches[1].normals);
  patches[1].normals.resize(3);
  for (std::size_t i = 0; i < 3; ++i) patches[1].normals[i] = test::encode_direction(kNormals0[i]);
  auto mesh = read_mesh_file(RadianceBinaryWriter::mesh_file(mesh_materials(), patches, kCube), "late.rtm");
  ASSERT_TRUE(mesh) << mesh.error().message;
  const MeshGeometry& g = mesh->geometry;
  ASSERT_EQ(g.normals.size(), g.vertices.size());
  // Triangle 4 is patch 1's local triangle (vertices 0, 1, 2); triangle 0 is patch 0's.
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_LE(angle_deg(g.normals[g.triangles[4][k]], kNormals0[k]), kDirectionTolDeg) << k;
    EXPECT_EQ(g.normals[g.triangles[0][k]], (std::array<float, 3>{0, 0, 0})) << k;
  }
}

TEST(RadianceMesh, NoNormalsAnywhereGivesEmptyNormals) {
  Patch p;
  p.vertices = {{0, 0, 0}, {0.5, 0, 0}, {0, 0.5, 0}};
  p.triangles = {{0, 1, 2}, {2, 1, 0}};
  auto mesh = read_mesh_file(RadianceBinaryWriter::mesh_file({}, {p}, kCube), "plain.rtm");
  ASSERT_TRUE(mesh) << mesh.error().message;
  EXPECT_TRUE(mesh->objects.empty());
  EXPECT_TRUE(mesh->geometry.normals.empty());
  EXPECT_EQ(mesh->geometry.vertices.size(), 3u);
  ASSERT_EQ(mesh->geometry.triangles.size(), 2u);
  EXPECT_EQ(mesh->geometry.materials, (std::vector<std::int32_t>{-1, -1}));  // void: the mesh's modifier
  // Local indices are patch 0's vertices in order.
  for (std::size_t t = 0; t < 2; ++t)
    for (std::size_t k = 0; k < 3; ++k) {
      const Vec e = vertex_position(p.vertices[std::size_t(p.triangles[t][k])]);
      const Vec& v = mesh->geometry.vertices[mesh->geometry.triangles[t][k]];
      for (std::size_t c = 0; c < 3; ++c) EXPECT_NEAR(v[c], e[c], 1e-12);
    }
}

TEST(RadianceMesh, EveryStrictPrefixIsAnError) {
  const std::string bytes = RadianceBinaryWriter::mesh_file(mesh_materials(), two_patches(), kCube);
  ASSERT_TRUE(read_mesh_file(bytes, "full.rtm"));
  for (std::size_t n = 0; n < bytes.size(); ++n) {
    auto r = read_mesh_file(std::string_view(bytes).substr(0, n), "cut.rtm");
    ASSERT_FALSE(r) << "prefix of " << n << " of " << bytes.size() << " bytes accepted";
    EXPECT_EQ(r.error().message.rfind("cut.rtm: byte ", 0), 0u) << n << ": " << r.error().message;
  }
}

// ---- meshes: errors ----

/// Byte offsets of a patch's fields (readmesh.c getpatch), from the patch's start.
struct PatchLayout {
  std::size_t flags = 0, nverts = 1, ntris, tris, nmat, mats, nj1, j1, nj2, j2;
  explicit PatchLayout(const Patch& p) {
    const std::size_t n = p.vertices.size();
    ntris = 3 + 12 * n + (p.normals.empty() ? 0 : 4 * n);
    tris = ntris + 2;
    nmat = tris + 3 * p.triangles.size();
    mats = nmat + 2;
    nj1 = mats + 2 * (p.materials.size() > 1 ? p.materials.size() : 1);
    j1 = nj1 + 2;
    nj2 = j1 + 8 * p.join1.size();
    j2 = nj2 + 2;
  }
};

/// Where patch `k` starts: after the materials, the patch count and patches 0 .. k-1.
std::size_t patch_offset(const std::vector<RadObject>& materials, const std::vector<Patch>& patches, std::size_t k) {
  return RadianceBinaryWriter::mesh_file(materials, {patches.begin(), patches.begin() + std::ptrdiff_t(k)}, kCube)
      .size();
}

TEST(RadianceMesh, BadPatchFlags) {
  const std::vector<Patch> patches = two_patches();
  const std::string good = RadianceBinaryWriter::mesh_file(mesh_materials(), patches, kCube);
  const std::size_t at = patch_offset(mesh_materials(), patches, 1);
  ASSERT_EQ(good[at], 1);  // MT_V
  for (int flags : {0, 2, 6, 8, 9, 0x41, -1}) {
    std::string bytes = good;
    bytes[at] = char(flags);
    expect_error(read_mesh_file(bytes, "flags.rtm"), ErrorCode::invalid_input, "flags.rtm", at, "flags");
  }
}

TEST(RadianceMesh, VertexCountOutsideOneTo256) {
  std::vector<Patch> patches = two_patches();
  const std::size_t at = patch_offset(mesh_materials(), patches, 1) + PatchLayout(patches[1]).nverts;
  for (std::size_t n : {0, 257}) {
    std::vector<Patch> bad = patches;
    bad[1].vertices.assign(n, {0.5, 0.5, 0.5});
    const std::string bytes = RadianceBinaryWriter::mesh_file(mesh_materials(), bad, kCube);
    expect_error(read_mesh_file(bytes, "verts.rtm"), ErrorCode::invalid_input, "verts.rtm", at, std::to_string(n));
  }
  // 256 is the most a patch may have.
  std::vector<Patch> full = patches;
  full[1].vertices.assign(256, {0.5, 0.5, 0.5});
  full[1].triangles = {{255, 254, 0}};
  auto mesh = read_mesh_file(RadianceBinaryWriter::mesh_file(mesh_materials(), full, kCube), "full.rtm");
  ASSERT_TRUE(mesh) << mesh.error().message;
  EXPECT_EQ(mesh->geometry.vertices.size(), 4u + 256u);
}

TEST(RadianceMesh, JoinerNamingMissingPatchOrVertex) {
  const std::vector<Patch> patches = two_patches();
  const std::size_t p1 = patch_offset(mesh_materials(), patches, 1);
  const PatchLayout layout(patches[1]);
  struct Case {
    const char* what;
    std::int32_t j1a, j2a, j2b;
    int local;  // patch 1's single joiner's second vertex (local)
    std::size_t at;
  };
  const std::vector<Case> cases{
      {"single joiner, patch 2 of 2", (2 << 8) | 0, 0, 1, 0, p1 + layout.j1},
      {"single joiner, vertex 4 of patch 0's 4", (0 << 8) | 4, 0, 1, 0, p1 + layout.j1},
      {"single joiner, negative id", -1, 0, 1, 0, p1 + layout.j1},
      {"single joiner, local vertex 3 of 3", 3, 0, 1, 3, p1 + layout.j1},
      {"double joiner, patch 9 of 2", 3, (9 << 8) | 1, 1, 0, p1 + layout.j2},
      {"double joiner, second vertex in patch 5", 3, 0, (5 << 8) | 0, 0, p1 + layout.j2},
  };
  for (const Case& c : cases) {
    std::vector<Patch> bad = patches;
    bad[1].join1[0].a = c.j1a;
    bad[1].join1[0].b = c.local;
    bad[1].join2[0].a = c.j2a;
    bad[1].join2[0].b = c.j2b;
    SCOPED_TRACE(c.what);
    const std::string bytes = RadianceBinaryWriter::mesh_file(mesh_materials(), bad, kCube);
    expect_error(read_mesh_file(bytes, "join.rtm"), ErrorCode::invalid_input, "join.rtm", c.at);
  }
  // A local triangle's index beyond its patch.
  std::vector<Patch> bad = patches;
  bad[1].triangles[0] = {0, 1, 3};
  const std::string bytes = RadianceBinaryWriter::mesh_file(mesh_materials(), bad, kCube);
  expect_error(read_mesh_file(bytes, "local.rtm"), ErrorCode::invalid_input, "local.rtm", p1 + layout.tris);
}

TEST(RadianceMesh, MaterialBeyondTheMaterials) {
  const std::vector<Patch> patches = two_patches();
  const std::size_t p0 = patch_offset(mesh_materials(), patches, 0);
  const std::size_t p1 = patch_offset(mesh_materials(), patches, 1);
  const PatchLayout l0(patches[0]), l1(patches[1]);
  for (int m : {3, 100, -2}) {
    SCOPED_TRACE(m);
    {
      std::vector<Patch> bad = patches;
      bad[0].materials[1] = m;  // per-triangle list
      expect_error(read_mesh_file(RadianceBinaryWriter::mesh_file(mesh_materials(), bad, kCube), "mat.rtm"),
                   ErrorCode::invalid_input, "mat.rtm", p0 + l0.mats + 2, std::to_string(m));
    }
    {
      std::vector<Patch> bad = patches;
      bad[1].materials[0] = m;  // sole material
      expect_error(read_mesh_file(RadianceBinaryWriter::mesh_file(mesh_materials(), bad, kCube), "mat.rtm"),
                   ErrorCode::invalid_input, "mat.rtm", p1 + l1.mats, std::to_string(m));
    }
    {
      std::vector<Patch> bad = patches;
      bad[0].join2[0].material = m;
      expect_error(read_mesh_file(RadianceBinaryWriter::mesh_file(mesh_materials(), bad, kCube), "mat.rtm"),
                   ErrorCode::invalid_input, "mat.rtm", p0 + l0.j2 + 9, std::to_string(m));
    }
  }
  // A mesh without materials takes none but void.
  Patch p;
  p.vertices = {{0, 0, 0}, {0.5, 0, 0}, {0, 0.5, 0}};
  p.triangles = {{0, 1, 2}};
  p.materials = {0};
  expect_error(read_mesh_file(RadianceBinaryWriter::mesh_file({}, {p}, kCube), "none.rtm"), ErrorCode::invalid_input,
               "none.rtm", patch_offset({}, {p}, 0) + PatchLayout(p).mats);
}

// ---- meshes: Radiance's own obj2mesh, and the shared scenes' mesh ----

TEST(RadianceMeshPeer, Obj2meshOutputMatchesTheObj) {
  const fs::path bin = test::radiance_bin_dir("obj2mesh");
  if (bin.empty()) GTEST_SKIP() << "Radiance's obj2mesh not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const fs::path dir = test::temp_dir("Obj2meshOutputMatchesTheObj");
  test::write_text(dir / "t.obj",
                   "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0.5\nvn 0 0 1\nvn 0.6 0 0.8\n"
                   "usemtl red\nf 1//1 2//1 3//2\nusemtl blue\nf 1 3 4\n");
  test::write_text(dir / "m.rad", "void plastic red 0 0 5 .5 .1 .1 0 0\nvoid plastic blue 0 0 5 .1 .1 .5 0 0\n");
  const std::string cmd = "cd '" + dir.string() + "' && '" + (bin / "obj2mesh").string() +
                          "' -a m.rad t.obj t.rtm 2> obj2mesh.err && echo ok";
  ASSERT_EQ(test::command_output(cmd), "ok\n") << read_bytes(dir / "obj2mesh.err");
  auto mesh = read_mesh_file(read_bytes(dir / "t.rtm"), "t.rtm");
  ASSERT_TRUE(mesh) << mesh.error().message;
  ASSERT_EQ(mesh->objects.size(), 2u);
  EXPECT_EQ(mesh->objects[0].name, "red");
  EXPECT_EQ(mesh->objects[1].name, "blue");
  const MeshGeometry& g = mesh->geometry;
  ASSERT_EQ(g.triangles.size(), 2u);
  ASSERT_EQ(g.normals.size(), g.vertices.size());
  // obj2mesh writes the faces in its own order: each is found by its material.
  const std::vector<Vec> obj{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0.5}};
  const std::array<std::array<int, 3>, 2> faces{{{0, 1, 2}, {0, 2, 3}}};  // red, blue
  const std::array<Vec, 3> red_normals{Vec{0, 0, 1}, Vec{0, 0, 1}, Vec{0.6, 0, 0.8}};
  for (std::int32_t m = 0; m < 2; ++m) {
    SCOPED_TRACE(m == 0 ? "red face" : "blue face");
    const std::size_t t = g.materials[0] == m ? 0 : 1;
    ASSERT_EQ(g.materials[t], m);
    // Positions are quantized to the cube's size (about 1.5 here) / 2^32.
    for (std::size_t k = 0; k < 3; ++k) {
      const Vec& v = g.vertices[g.triangles[t][k]];
      for (std::size_t c = 0; c < 3; ++c)
        EXPECT_NEAR(v[c], obj[std::size_t(faces[std::size_t(m)][k])][c], 1e-8) << "corner " << k << " axis " << c;
      const std::array<float, 3>& n = g.normals[g.triangles[t][k]];
      if (m == 0) {
        EXPECT_LE(angle_deg(n, red_normals[k]), kDirectionTolDeg) << "corner " << k;
      } else {
        EXPECT_EQ(n, (std::array<float, 3>{0, 0, 0})) << "corner " << k;
      }
    }
  }
}

TEST(RadianceMeshPeer, SharedWomanMeshIsConsistent) {
  const fs::path file = test::shared_scenes_dir() / "women" / "test" / "renders" / "woman.rtm";
  if (!fs::exists(file)) GTEST_SKIP() << "no " << file.string();
  auto mesh = read_mesh_file(read_bytes(file), "woman.rtm");
  ASSERT_TRUE(mesh) << mesh.error().message;
  const MeshGeometry& g = mesh->geometry;
  EXPECT_GT(g.triangles.size(), 1000u);
  ASSERT_EQ(g.materials.size(), g.triangles.size());
  EXPECT_TRUE(g.normals.empty() || g.normals.size() == g.vertices.size());
  std::size_t unit = 0, zero = 0;
  for (const auto& n : g.normals) {
    const double len = std::sqrt(double(n[0]) * n[0] + double(n[1]) * n[1] + double(n[2]) * n[2]);
    unit += std::abs(len - 1) < 1e-5;
    zero += len == 0;
  }
  EXPECT_EQ(unit + zero, g.normals.size());
  for (std::size_t t = 0; t < g.triangles.size(); ++t) {
    for (std::uint32_t v : g.triangles[t]) ASSERT_LT(v, g.vertices.size()) << t;
    ASSERT_GE(g.materials[t], -1);
    ASSERT_LT(g.materials[t], std::int32_t(mesh->objects.size()));
  }
}

// ---- direction codes ----

TEST(RadianceDirection, DecodeOfEncodeWithinDircodesMaximumError) {
  std::mt19937 rng(7);
  std::normal_distribution<double> gauss;
  double worst = 0;
  for (int i = 0; i < 5000; ++i) {
    const Vec v = normalized({gauss(rng), gauss(rng), gauss(rng)});
    const std::int32_t code = test::encode_direction(v);
    ASSERT_NE(code, 0);
    const std::array<float, 3> d = decode_direction(code);
    const double a = angle_deg(d, v);
    worst = std::max(worst, a);
    ASSERT_LE(a, kDirectionTolDeg) << v[0] << " " << v[1] << " " << v[2];
  }
  EXPECT_GT(worst, 0.001);  // the codes are lossy: an exact reader would be suspicious
  // The axes and directions whose components tie. (Not (1, 1, 0) / sqrt 2: encodedir
  // rounds its two smaller components to 8192, one over their 13 bits, and the code
  // decodes to an axis in Radiance too.)
  for (const Vec& v : {Vec{1, 0, 0}, Vec{-1, 0, 0}, Vec{0, 1, 0}, Vec{0, -1, 0}, Vec{0, 0, 1}, Vec{0, 0, -1},
                       normalized({1, 1, 1}), normalized({-1, 1, -1}), normalized({1, -1, 0.01}),
                       normalized({0.5, 2, -2}), normalized({3, -0.2, 3})})
    EXPECT_LE(angle_deg(decode_direction(test::encode_direction(v)), v), kDirectionTolDeg)
        << v[0] << " " << v[1] << " " << v[2];
}

TEST(RadianceDirection, CodeZeroIsNoNormal) {
  EXPECT_EQ(decode_direction(0), (std::array<float, 3>{0, 0, 0}));
  EXPECT_EQ(test::encode_direction({0, 0, 0}), 0);
}

}  // namespace
}  // namespace rod
