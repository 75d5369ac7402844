// Radiance's `instance` (a frozen octree placed by a transform) and `mesh` (a compiled
// triangle mesh): what rays hit, against the same objects moved by `!xform` in scene text
// (RoD's xform is checked against Radiance's own elsewhere); materials as o_instance() and
// o_mesh() choose them; patterns in the instance's own coordinates; mesh normals
// interpolated; bad references named with file:line; and, when Radiance's programs are
// at hand, octrees and meshes that oconv and obj2mesh made.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <fmt/format.h>

#include "rod/render/ic_integrator.h"
#include "rod/scene/radiance_parser.h"
#include "rod/scene/scene.h"
#include "radiance_binary_writer.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;
using test::RadianceBinaryWriter;

Expected<SceneDescription> load_in(const fs::path& dir, const std::string& scene_text) {
  test::write_text(dir / "scene.rad", scene_text);
  LoadOptions options;
  options.working_dir = dir;
  const std::vector<fs::path> files{"scene.rad"};
  return load_radiance(files, options);
}

std::unique_ptr<Scene> build_in(const fs::path& dir, const std::string& scene_text) {
  auto desc = load_in(dir, scene_text);
  EXPECT_TRUE(desc) << desc.error().message;
  if (!desc) return nullptr;
  auto scene = Scene::build(*desc);
  EXPECT_TRUE(scene) << scene.error().message;
  return scene ? std::move(*scene) : nullptr;
}

RadObject object(int modifier, const std::vector<RadObject>& before, std::string type, std::string name,
                 std::vector<double> reals, std::vector<std::string> strings = {}) {
  RadObject o;
  o.modifier = modifier;
  o.modifier_name = modifier < 0 ? "void" : before[std::size_t(modifier)].name;
  o.type = std::move(type);
  o.name = std::move(name);
  o.reals = std::move(reals);
  o.strings = std::move(strings);
  return o;
}

/// The objects of `thing`: two materials, a sphere, a cone, a ring and a non-convex
/// polygon, as scene text and as a frozen octree of the same objects.
std::vector<RadObject> thing_objects() {
  std::vector<RadObject> v;
  v.push_back(object(-1, v, "plastic", "blue", {0.1, 0.2, 0.7, 0, 0}));
  v.push_back(object(-1, v, "metal", "gold", {0.8, 0.6, 0.1, 0.9, 0.05}));
  v.push_back(object(0, v, "sphere", "ball", {0.5, 0.2, 0.4, 0.4}));
  v.push_back(object(1, v, "cone", "horn", {-0.6, 0, 0, -0.6, 0, 1, 0.3, 0.1}));
  v.push_back(object(1, v, "ring", "disc", {0, -0.8, 0.2, 0, -1, 0.3, 0.1, 0.5}));
  v.push_back(object(0, v, "polygon", "ell", {-1, -1, -0.3, 1, -1, -0.3, 1, -0.2, -0.3, 0, -0.2, -0.3, 0, 1, -0.3,
                                              -1, 1, -0.3}));
  return v;
}

std::string as_text(const std::vector<RadObject>& objects) {
  std::string text;
  for (const RadObject& o : objects) {
    text += o.modifier_name + " " + o.type + " " + o.name + "\n" + std::to_string(o.strings.size());
    for (const auto& s : o.strings) text += " " + s;
    text += "\n0\n" + std::to_string(o.reals.size());
    for (double r : o.reals) text += " " + fmt::format("{:.17g}", r);
    text += "\n";
  }
  return text;
}

void write_binary(const fs::path& file, const std::string& bytes) {
  std::ofstream out(file, std::ios::binary);
  out << bytes;
}

/// Rays from points around `centre` towards points near it: the same for both scenes.
std::vector<Ray> probe_rays(const Vec3f& centre, float reach, int count) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<Ray> rays;
  for (int i = 0; i < count; ++i) {
    Vec3f from{u(rng), u(rng), u(rng)};
    from = centre + normalize(from) * (4 * reach);
    const Vec3f to = centre + Vec3f{u(rng), u(rng), u(rng)} * reach;
    rays.push_back(Ray{from, normalize(to - from)});
  }
  return rays;
}

/// Every ray hits the same surface at the same point with the same normal and material
/// colour in both scenes; returns how many rays hit.
int expect_same_hits(const Scene& a, const Scene& b, const std::vector<Ray>& rays, float tolerance) {
  int hits = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    SurfaceHit ha, hb;
    const bool fa = a.intersect(rays[i], ha), fb = b.intersect(rays[i], hb);
    EXPECT_EQ(fa, fb) << "ray " << i;
    if (!fa || !fb) continue;
    ++hits;
    EXPECT_NEAR(ha.t, hb.t, tolerance) << "ray " << i;
    EXPECT_LT(length(ha.position - hb.position), tolerance) << "ray " << i;
    EXPECT_GT(dot(ha.normal, hb.normal), 1 - 1e-4f) << "ray " << i;
    const Material& ma = a.materials()[ha.material];
    const Material& mb = b.materials()[hb.material];
    EXPECT_EQ(ma.kind, mb.kind) << "ray " << i;
    EXPECT_EQ(ma.color.r, mb.color.r) << "ray " << i;
    EXPECT_EQ(ma.color.b, mb.color.b) << "ray " << i;
  }
  return hits;
}

TEST(Instance, AnOctreeIsHitWhereXformWouldPutItsObjects) {
  const fs::path dir = test::temp_dir("InstanceXform");
  write_binary(dir / "thing.oct", RadianceBinaryWriter::octree_file(thing_objects()));
  test::write_text(dir / "thing.rad", as_text(thing_objects()));
  // A mirror among the transforms flips polygons and keeps quadrics' outsides out.
  for (const std::string xf : {"-s 2 -rz 30 -rx -20 -t 1 2 3", "-mx -s 0.5 -ry 75 -t -4 0 1"}) {
    auto words = std::count(xf.begin(), xf.end(), ' ') + 1;
    auto placed = build_in(dir, fmt::format("void instance it\n{} thing.oct {}\n0\n0\n", words + 1, xf));
    auto moved = build_in(dir, fmt::format("!xform {} thing.rad\n", xf));
    ASSERT_NE(placed, nullptr);
    ASSERT_NE(moved, nullptr);
    EXPECT_EQ(placed->stats().instances, 1);
    EXPECT_EQ(placed->stats().prototype_primitives, moved->stats().triangles + moved->stats().quadrics);
    const Vec3f centre = 0.5f * (moved->bounds_min() + moved->bounds_max());
    const float reach = 0.5f * length(moved->bounds_max() - moved->bounds_min());
    const int hits = expect_same_hits(*placed, *moved, probe_rays(centre, reach, 2000), 2e-4f * reach);
    EXPECT_GT(hits, 250) << xf;
    // The scene's bounds hold the placed objects.
    for (int k = 0; k < 3; ++k) {
      EXPECT_LE(placed->bounds_min()[k], moved->bounds_min()[k] + 1e-4f);
      EXPECT_GE(placed->bounds_max()[k], moved->bounds_max()[k] - 1e-4f);
    }
  }
}

TEST(Instance, AModifierOtherThanVoidReplacesEveryMaterialOfTheOctree) {
  const fs::path dir = test::temp_dir("InstanceModifier");
  write_binary(dir / "thing.oct", RadianceBinaryWriter::octree_file(thing_objects()));
  auto scene = build_in(dir, "void plastic red\n0\n0\n5 .9 .1 .1 0 0\n"
                             "red instance it\n1 thing.oct\n0\n0\n"
                             "void instance own\n5 thing.oct -t 10 0 0\n0\n0\n");
  ASSERT_NE(scene, nullptr);
  EXPECT_EQ(scene->stats().instances, 2);
  EXPECT_EQ(scene->stats().prototypes, 1);  // one octree, placed twice
  int red = 0, own = 0;
  for (const Ray& r : probe_rays({0, 0, 0}, 1, 300)) {
    SurfaceHit h;
    if (!scene->intersect(r, h)) continue;
    ++red;
    EXPECT_FLOAT_EQ(scene->materials()[h.material].color.r, 0.9f);
    EXPECT_EQ(h.object, 1u);  // the instance object
  }
  for (const Ray& r : probe_rays({10, 0, 0}, 1, 300)) {
    SurfaceHit h;
    if (!scene->intersect(r, h)) continue;
    ++own;
    const float c = scene->materials()[h.material].color.r;
    EXPECT_TRUE(c == 0.1f || c == 0.8f) << c;
    EXPECT_EQ(h.object, 2u);
  }
  EXPECT_GT(red, 50);
  EXPECT_GT(own, 50);
}

TEST(Instance, InstancesInsideAnOctreeArePlacedByBothTransforms) {
  const fs::path dir = test::temp_dir("InstanceNested");
  write_binary(dir / "thing.oct", RadianceBinaryWriter::octree_file(thing_objects()));
  test::write_text(dir / "thing.rad", as_text(thing_objects()));
  // outer.oct: its own material, the thing twice (once with that material), a floor.
  std::vector<RadObject> outer;
  outer.push_back(object(-1, outer, "plastic", "grey", {0.5, 0.5, 0.5, 0, 0}));
  outer.push_back(object(-1, outer, "instance", "a", {}, {"thing.oct", "-rz", "90", "-t", "3", "0", "0"}));
  outer.push_back(object(0, outer, "instance", "b", {}, {"thing.oct", "-s", "1.5", "-t", "-3", "0", "0"}));
  outer.push_back(object(0, outer, "polygon", "floor", {-6, -6, -2, 6, -6, -2, 6, 6, -2, -6, 6, -2}));
  write_binary(dir / "outer.oct", RadianceBinaryWriter::octree_file(outer));
  auto placed = build_in(dir, "void instance o\n7 outer.oct -ry 10 -t 0 0 1\n0\n0\n");
  test::write_text(dir / "floor.rad", "grey polygon floor\n0\n0\n12 -6 -6 -2 6 -6 -2 6 6 -2 -6 6 -2\n");
  auto moved = build_in(dir, "void plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
                             "!xform -rz 90 -t 3 0 0 -ry 10 -t 0 0 1 thing.rad\n"
                             "!xform -m grey -s 1.5 -t -3 0 0 -ry 10 -t 0 0 1 thing.rad\n"
                             "!xform -ry 10 -t 0 0 1 floor.rad\n");
  ASSERT_NE(placed, nullptr);
  ASSERT_NE(moved, nullptr);
  const int hits = expect_same_hits(*placed, *moved, probe_rays({0, 0, 1}, 5, 3000), 2e-3f);
  EXPECT_GT(hits, 1000);
  // One prototype, outer.oct, with thing.oct's objects copied into it twice: as many
  // triangles and quadrics as the xformed text makes in the scene itself.
  EXPECT_EQ(placed->stats().instances, 1);
  EXPECT_EQ(placed->stats().prototypes, 1);
  EXPECT_EQ(placed->stats().prototype_primitives, moved->stats().triangles + moved->stats().quadrics);
}

/// A glow floor over [0, 1]^2 in z = 0 modified by a brightfunc of `strings`.
std::vector<RadObject> glow_floor(std::vector<std::string> strings) {
  std::vector<RadObject> v;
  v.push_back(object(-1, v, "brightfunc", "b", {}, std::move(strings)));
  v.push_back(object(0, v, "glow", "g", {2, 2, 2, 0}));
  v.push_back(object(1, v, "polygon", "floor", {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0}));
  return v;
}

TEST(Instance, PatternsOfTheOctreesOwnMaterialsMoveWithIt) {
  const fs::path dir = test::temp_dir("InstancePattern");
  // A glow floor over [0, 1]^2 whose brightness depends on Px: 3 where x > 0.5, else 0.5.
  const auto v = glow_floor({"if(Px-.5,3,.5)", "."});
  write_binary(dir / "floor.oct", RadianceBinaryWriter::octree_file(v));
  auto scene = build_in(dir, "void instance f\n7 floor.oct -s 2 -t 5 0 0\n0\n0\n");
  ASSERT_NE(scene, nullptr);
  IcSettings s;
  s.ambient_bounces = 0;
  IrradianceCache cache(scene->bounds_min(), scene->bounds_max(), cache_settings_for(*scene, s));
  RayCounters rays;
  IcCounters counters;
  Sampler sampler(1, 0, 0, 0);
  auto seen = [&](float x) {
    return trace_ic(IcContext{*scene, s, cache, nullptr}, Ray{{x, 1, 5}, {0, 0, -1}}, sampler, rays, counters).g;
  };
  // World x 5.5 is local x 0.25, world 6.5 local 0.75: the pattern's own frame.
  EXPECT_FLOAT_EQ(seen(5.5f), 2 * 0.5f);
  EXPECT_FLOAT_EQ(seen(6.5f), 2 * 3.0f);
}

/// A unit quad in z = 0 made of two triangles whose vertex normals lean towards +x by
/// `lean` at x = 1 and not at x = 0.
std::string quad_mesh(double lean, int material) {
  const double c = 1 / std::sqrt(1 + lean * lean);
  const std::int32_t up = test::encode_direction({0, 0, 1});
  const std::int32_t leaning = test::encode_direction({lean * c, 0, c});
  RadianceBinaryWriter::Patch p;
  // Vertices as fractions of the cube (origin -1, size 4): (0,0), (1,0), (1,1), (0,1).
  p.vertices = {{0.25, 0.25, 0.25}, {0.5, 0.25, 0.25}, {0.5, 0.5, 0.25}, {0.25, 0.5, 0.25}};
  p.normals = {up, leaning, leaning, up};
  p.triangles = {{0, 1, 2}, {0, 2, 3}};
  p.materials = {material};
  std::vector<RadObject> materials;
  materials.push_back(object(-1, materials, "plastic", "green", {0.1, 0.8, 0.1, 0, 0}));
  return RadianceBinaryWriter::mesh_file(materials, {p}, {-1, -1, -1, 4});
}

TEST(Mesh, ItsTrianglesAreHitWithTheirMaterialAndInterpolatedNormals) {
  const fs::path dir = test::temp_dir("MeshNormals");
  const double lean = 0.5;
  write_binary(dir / "quad.rtm", quad_mesh(lean, 0));
  auto scene = build_in(dir, "void mesh m\n7 quad.rtm -rz 90 -t 0 0 2\n0\n0\n");
  ASSERT_NE(scene, nullptr);
  // Mesh x runs along world y after -rz 90; the quad spans world x in [-1, 0], y in [0, 1].
  for (const float mx : {0.1f, 0.5f, 0.9f}) {
    SurfaceHit h;
    const Ray down{{-0.3f, mx, 5}, {0, 0, -1}};
    ASSERT_TRUE(scene->intersect(down, h));
    EXPECT_NEAR(h.position.z, 2, 1e-5);
    EXPECT_NEAR(h.normal.z, 1, 1e-6);  // the geometric normal
    EXPECT_FLOAT_EQ(scene->materials()[h.material].color.g, 0.8f);
    Material scratch;
    scene->shade(scene->materials()[h.material], h, down.dir, h.t, scratch);
    // Barycentric interpolation of the vertex normals at local x = mx, rotated by -rz 90.
    const double c = 1 / std::sqrt(1 + lean * lean);
    const Vec3d n = normalize(Vec3d{0, 0, 1} * (1 - mx) + Vec3d{lean * c, 0, c} * mx);
    EXPECT_NEAR(h.normal.x, 0, 2e-4);
    EXPECT_NEAR(h.normal.y, n.x, 2e-4) << mx;
    EXPECT_NEAR(h.normal.z, n.z, 2e-4) << mx;
  }
}

TEST(Mesh, TheMeshObjectsModifierServesVoidTrianglesOrReplacesAll) {
  const fs::path dir = test::temp_dir("MeshModifier");
  write_binary(dir / "own.rtm", quad_mesh(0, 0));
  write_binary(dir / "void.rtm", quad_mesh(0, -1));
  auto scene = build_in(dir, "void plastic red\n0\n0\n5 .9 .1 .1 0 0\n"
                             "red mesh replaced\n1 own.rtm\n0\n0\n"
                             "red mesh filled\n5 void.rtm -t 5 0 0\n0\n0\n"
                             "void mesh own\n5 own.rtm -t 10 0 0\n0\n0\n"
                             "void mesh none\n5 void.rtm -t 15 0 0\n0\n0\n");
  ASSERT_NE(scene, nullptr);
  auto colour_at = [&](float x) {
    SurfaceHit h;
    EXPECT_TRUE(scene->intersect(Ray{{x, 0.5f, 5}, {0, 0, -1}}, h)) << x;
    return scene->materials()[h.material];
  };
  EXPECT_FLOAT_EQ(colour_at(0.5f).color.r, 0.9f);
  EXPECT_FLOAT_EQ(colour_at(5.5f).color.r, 0.9f);
  EXPECT_FLOAT_EQ(colour_at(10.5f).color.g, 0.8f);
  EXPECT_EQ(colour_at(15.5f).kind, MaterialKind::invisible);  // void all the way: nothing to show
}

TEST(Instance, BadReferencesAreNamedWithFileAndLine) {
  const fs::path dir = test::temp_dir("InstanceErrors");
  auto error = [&](const std::string& text) {
    auto desc = load_in(dir, text);
    return desc ? std::string("loaded") : desc.error().message;
  };
  auto code = [&](const std::string& text) {
    auto desc = load_in(dir, text);
    return desc ? ErrorCode::internal : desc.error().code;
  };
  const std::string missing = "void instance it\n1 nowhere.oct\n0\n0\n";
  EXPECT_EQ(code(missing), ErrorCode::not_found);
  EXPECT_EQ(error(missing).rfind("scene.rad:1: instance \"it\": cannot find octree file \"nowhere.oct\"", 0), 0u)
      << error(missing);
  write_binary(dir / "thing.oct", RadianceBinaryWriter::octree_file(thing_objects()));
  EXPECT_EQ(error("\n\nvoid instance it\n4 thing.oct -t 1 2\n0\n0\n").rfind("scene.rad:3: instance \"it\": ", 0), 0u);
  EXPECT_EQ(error("void mesh m\n1 thing.oct\n0\n0\n").rfind(
                "scene.rad:1: mesh \"m\": thing.oct: byte 0: format \"Radiance_octree\", expected \"Radiance_tmesh\"", 0),
            0u)
      << error("void mesh m\n1 thing.oct\n0\n0\n");
  // An octree that instances itself.
  std::vector<RadObject> self;
  self.push_back(object(-1, self, "instance", "me", {}, {"self.oct"}));
  write_binary(dir / "self.oct", RadianceBinaryWriter::octree_file(self));
  EXPECT_NE(error("void instance it\n1 self.oct\n0\n0\n").find("instances itself"), std::string::npos);
  // An octree of scene files (oconv without -f).
  RadianceBinaryWriter w;
  w.header("Radiance_octree");
  w.integer(4 * 8 + 251 + 4, 2);
  for (const char* s : {"0", "0", "0", "1", "room.rad", ""}) w.string(s);
  w.integer(0, 4);
  w.bytes.push_back(0);
  write_binary(dir / "files.oct", w.bytes);
  EXPECT_EQ(code("void instance it\n1 files.oct\n0\n0\n"), ErrorCode::unsupported);
  EXPECT_NE(error("void instance it\n1 files.oct\n0\n0\n").find("oconv -f"), std::string::npos);
  // A file over the size limit is named as what it should have been.
  test::write_text(dir / "small.rad", "void instance it\n1 thing.oct\n0\n0\n");
  LoadOptions tight;
  tight.working_dir = dir;
  tight.max_file_bytes = 64;  // the scene's 33 bytes pass, the octree's do not
  const std::vector<fs::path> small{"small.rad"};
  auto limited = load_radiance(small, tight);
  ASSERT_FALSE(limited);
  EXPECT_EQ(limited.error().code, ErrorCode::limit_exceeded);
  EXPECT_EQ(limited.error().message.rfind("small.rad:1: instance \"it\": octree \"thing.oct\" has ", 0), 0u)
      << limited.error().message;
}

TEST(Instance, ItsFilesAreReadOnceWithThePatternFilesTheyNameAndStayInsideABundle) {
  const fs::path dir = test::temp_dir("InstanceFiles");
  const auto v = glow_floor({"v", "my.cal"});
  write_binary(dir / "floor.oct", RadianceBinaryWriter::octree_file(v));
  test::write_text(dir / "my.cal", "v = 1.5;\n");
  auto desc = load_in(dir, "void instance a\n1 floor.oct\n0\n0\nvoid instance b\n5 floor.oct -t 5 0 0\n0\n0\n");
  ASSERT_TRUE(desc) << desc.error().message;
  ASSERT_EQ(desc->prototypes.size(), 1u);
  EXPECT_EQ(std::count(desc->files_read.begin(), desc->files_read.end(), (dir / "floor.oct").lexically_normal().string()),
            1);
  // The pattern inside the octree found its function file: a farm bundle carries both.
  ASSERT_EQ(desc->pattern_files.count("my.cal"), 1u);
  auto scene = Scene::build(*desc);
  ASSERT_TRUE(scene) << scene.error().message;
  // A farm job's scene may not reach an octree outside its files.
  write_binary(dir.parent_path() / "outside.oct", RadianceBinaryWriter::octree_file(v));
  test::write_text(dir / "escape.rad", "void instance out\n1 ../outside.oct\n0\n0\n");
  LoadOptions options;
  options.working_dir = dir;
  options.confine_to_working_dir = true;
  const std::vector<fs::path> escape{"escape.rad"};
  auto refused = load_radiance(escape, options);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().message,
            "escape.rad:1: instance \"out\": file \"../outside.oct\" lies outside the job's files");
  fs::remove(dir.parent_path() / "outside.oct");
}

// ---- peers: octrees and meshes that Radiance's programs made ----

TEST(InstancePeer, AnOctreeFromOconvIsHitWhereItsSceneTextIs) {
  const fs::path bin = test::radiance_bin_dir("oconv");
  if (bin.empty()) GTEST_SKIP() << "Radiance's oconv not found (bench/.venv with pyradiance, or $ROD_RADIANCE_BIN)";
  const fs::path dir = test::temp_dir("InstancePeerOconv");
  test::write_text(dir / "thing.rad", as_text(thing_objects()));
  const std::string cmd = fmt::format("cd '{}' && '{}' -f thing.rad > thing.oct && echo ok", dir.string(),
                                      (bin / "oconv").string());
  ASSERT_EQ(test::command_output(cmd), "ok\n");
  auto placed = build_in(dir, "void instance it\n9 thing.oct -rx 40 -s 3 -t 0 1 0\n0\n0\n");
  auto moved = build_in(dir, "!xform -rx 40 -s 3 -t 0 1 0 thing.rad\n");
  ASSERT_NE(placed, nullptr);
  ASSERT_NE(moved, nullptr);
  EXPECT_GT(expect_same_hits(*placed, *moved, probe_rays({0, 1, 0}, 3, 2000), 1e-3f), 500);
}

TEST(InstancePeer, AMeshFromObj2meshIsHitWhereItsTrianglesAre) {
  const fs::path bin = test::radiance_bin_dir("obj2mesh");
  if (bin.empty()) GTEST_SKIP() << "Radiance's obj2mesh not found (bench/.venv with pyradiance, or $ROD_RADIANCE_BIN)";
  const fs::path dir = test::temp_dir("InstancePeerObj2mesh");
  // A bumpy 12 x 12 grid of quads, split into triangles, with normals; enough vertices
  // for obj2mesh to make several patches and joiner triangles.
  std::string obj = "usemtl green\n", text = "void plastic green\n0\n0\n5 .1 .8 .1 0 0\n";
  auto height = [](int i, int j) { return 0.2 * std::sin(0.7 * i) * std::cos(0.5 * j); };
  const int n = 24;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) obj += fmt::format("v {} {} {}\nvn 0 0 1\n", i * 0.1, j * 0.1, height(i, j));
  int tri = 0;
  auto vertex = [&](int i, int j) { return j * (n + 1) + i + 1; };
  auto corner = [&](int i, int j) { return fmt::format(" {} {} {}", i * 0.1, j * 0.1, height(i, j)); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      obj += fmt::format("f {0}//{0} {1}//{1} {2}//{2}\nf {0}//{0} {2}//{2} {3}//{3}\n", vertex(i, j),
                         vertex(i + 1, j), vertex(i + 1, j + 1), vertex(i, j + 1));
      text += fmt::format("green polygon t{}\n0\n0\n9{}{}{}\n", tri++, corner(i, j), corner(i + 1, j),
                          corner(i + 1, j + 1));
      text += fmt::format("green polygon t{}\n0\n0\n9{}{}{}\n", tri++, corner(i, j), corner(i + 1, j + 1),
                          corner(i, j + 1));
    }
  test::write_text(dir / "grid.obj", obj);
  test::write_text(dir / "grid.mat", "void plastic green\n0\n0\n5 .1 .8 .1 0 0\n");
  test::write_text(dir / "grid.rad", text);
  const std::string cmd = fmt::format("cd '{}' && '{}' -a grid.mat grid.obj grid.rtm && echo ok", dir.string(),
                                      (bin / "obj2mesh").string());
  ASSERT_EQ(test::command_output(cmd), "ok\n");
  auto placed = build_in(dir, "void mesh m\n7 grid.rtm -rz 20 -t 1 0 0\n0\n0\n");
  auto moved = build_in(dir, "!xform -rz 20 -t 1 0 0 grid.rad\n");
  ASSERT_NE(placed, nullptr);
  ASSERT_NE(moved, nullptr);
  // obj2mesh quantises vertices to the cube / 2^32: far below the tolerance.
  std::vector<Ray> down;
  // Random points: a ray down a shared edge may meet either triangle.
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.02f, 2.38f);
  for (int k = 0; k < 400; ++k) {
    const float x = u(rng), y = u(rng);
    const Vec3f local{x, y, 5};
    const float c = std::cos(20 * kPi / 180), s = std::sin(20 * kPi / 180);
    down.push_back(Ray{{c * local.x - s * local.y + 1, s * local.x + c * local.y, 5}, {0, 0, -1}});
  }
  EXPECT_EQ(expect_same_hits(*placed, *moved, down, 1e-4f), 400);
}

}  // namespace
}  // namespace rod
