// OBJ/MTL loading: geometry, material mapping and bad input.
#include "rod/scene/obj_loader.h"

#include <cmath>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "rod/math/vec.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

void write_file(const fs::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary);
  out << text;
}

std::vector<const RadObject*> of_type(const SceneDescription& scene, const std::string& type) {
  std::vector<const RadObject*> out;
  for (const auto& o : scene.objects)
    if (o.type == type) out.push_back(&o);
  return out;
}

const RadObject* named(const SceneDescription& scene, const std::string& name) {
  for (const auto& o : scene.objects)
    if (o.name == name) return &o;
  return nullptr;
}

Vec3d vertex(const RadObject& poly, int k) {
  return {poly.reals[static_cast<std::size_t>(3 * k)],
          poly.reals[static_cast<std::size_t>(3 * k + 1)],
          poly.reals[static_cast<std::size_t>(3 * k + 2)]};
}

Vec3d normal_times_2area(const RadObject& poly) {
  return cross(vertex(poly, 1) - vertex(poly, 0), vertex(poly, 2) - vertex(poly, 0));
}

std::string error_of(std::string_view obj) {
  auto scene = load_obj_text(obj, {}, "t.obj");
  return scene ? std::string("ok") : scene.error().message;
}

TEST(ObjLoader, QuadBecomesTwoTrianglesCoveringIt) {
  // A 2 x 3 rectangle in the plane z = 1, wound counter-clockwise seen from +z.
  auto scene = load_obj_text("v 0 0 1\nv 2 0 1\nv 2 3 1\nv 0 3 1\nf 1 2 3 4\n", {}, "quad.obj");
  ASSERT_TRUE(scene) << scene.error().message;
  const auto polys = of_type(*scene, "polygon");
  ASSERT_EQ(polys.size(), 2u);
  double area = 0;
  for (const RadObject* p : polys) {
    ASSERT_EQ(p->reals.size(), 9u);
    for (int k = 0; k < 3; ++k) {
      const Vec3d v = vertex(*p, k);
      EXPECT_EQ(v.z, 1.0);
      EXPECT_TRUE((v.x == 0 || v.x == 2) && (v.y == 0 || v.y == 3)) << v.x << " " << v.y;
    }
    const Vec3d n = normal_times_2area(*p);
    EXPECT_GT(n.z, 0) << "winding kept";
    area += 0.5 * length(n);
    EXPECT_EQ(p->where.file, "quad.obj");
    EXPECT_EQ(p->where.line, 0);
    ASSERT_GE(p->modifier, 0);
    EXPECT_EQ(scene->objects[static_cast<std::size_t>(p->modifier)].name, p->modifier_name);
  }
  EXPECT_DOUBLE_EQ(area, 6.0);
  // No material: the default grey plastic, defined before the polygons.
  ASSERT_EQ(scene->objects.front().name, "rod_obj_default");
  EXPECT_EQ(scene->objects.front().type, "plastic");
  EXPECT_EQ(scene->objects.front().reals, (std::vector<double>{0.5, 0.5, 0.5, 0, 0}));
  EXPECT_EQ(polys[0]->modifier, 0);
}

TEST(ObjLoader, PolygonsFanIntoTrianglesOfTheSameArea) {
  // A regular pentagon of circumradius 1: area (5/2) sin(72 deg).
  std::string obj;
  for (int k = 0; k < 5; ++k) {
    const double a = 2 * kPiD * k / 5;
    obj += "v " + std::to_string(std::cos(a)) + " " + std::to_string(std::sin(a)) + " 0\n";
  }
  obj += "f 1 2 3 4 5\nf -5 -4 -3\n";  // relative indices: the first three again
  auto scene = load_obj_text(obj, {}, "pentagon.obj");
  ASSERT_TRUE(scene) << scene.error().message;
  const auto polys = of_type(*scene, "polygon");
  ASSERT_EQ(polys.size(), 4u);
  double area = 0;
  for (std::size_t i = 0; i < 3; ++i) area += 0.5 * length(normal_times_2area(*polys[i]));
  EXPECT_NEAR(area, 2.5 * std::sin(72 * kPiD / 180), 1e-5);
  EXPECT_EQ(vertex(*polys[3], 0).x, vertex(*polys[0], 0).x);
}

TEST(ObjLoader, MtlMaterialsMapToRadiance) {
  const auto dir = test::temp_dir("obj_materials");
  write_file(dir / "m.mtl",
             "newmtl red\nKd 0.8 0.1 0.1\nKs 0.2 0.4 0.6\nNs 98\n"
             "newmtl lamp\nKd 1 1 1\nKe 10 9 8\n"
             "newmtl chrome\nillum 3\nKd 0 0 0\nKs 0.9 0.9 0.9\n"
             "newmtl brass\nillum 5\nKd 0.2 0.2 0.1\nKs 0.6 0.5 0.3\n"
             "newmtl water\nd 0.5\nNi 1.33\nTf 0.9 0.8 0.7\n"
             "newmtl window\nillum 4\nKd 0 0 0\n"
             "newmtl matte\nKd 2 0.5 -1\nNs 10\n");
  write_file(dir / "a.obj",
             "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
             "usemtl red\nf 1 2 3\nusemtl lamp\nf 1 2 3\nusemtl chrome\nf 1 2 3\n"
             "usemtl brass\nf 1 2 3\nusemtl water\nf 1 2 3\nusemtl window\nf 1 2 3\n"
             "usemtl matte\nf 1 2 3\n");
  auto scene = load_obj(dir / "a.obj");
  ASSERT_TRUE(scene) << scene.error().message;

  const RadObject* red = named(*scene, "red");
  ASSERT_TRUE(red);
  EXPECT_EQ(red->type, "plastic");
  ASSERT_EQ(red->reals.size(), 5u);
  EXPECT_NEAR(red->reals[0], 0.8, 1e-6);
  EXPECT_NEAR(red->reals[3], 0.4, 1e-6);                    // mean(Ks)
  EXPECT_NEAR(red->reals[4], std::sqrt(2.0 / 100), 1e-6);  // sqrt(2 / (Ns + 2))

  const RadObject* lamp = named(*scene, "lamp");
  ASSERT_TRUE(lamp);
  EXPECT_EQ(lamp->type, "light");
  EXPECT_EQ(lamp->reals, (std::vector<double>{10, 9, 8}));

  const RadObject* chrome = named(*scene, "chrome");
  ASSERT_TRUE(chrome);
  EXPECT_EQ(chrome->type, "mirror");
  ASSERT_EQ(chrome->reals.size(), 3u);
  EXPECT_NEAR(chrome->reals[1], 0.9, 1e-6);

  // metal: colour Kd + Ks, specularity mean(Ks) / mean(Kd + Ks), so that the mean diffuse
  // part (1 - spec) colour equals mean(Kd) and the specular part mean(Ks).
  const RadObject* brass = named(*scene, "brass");
  ASSERT_TRUE(brass);
  EXPECT_EQ(brass->type, "metal");
  ASSERT_EQ(brass->reals.size(), 5u);
  EXPECT_NEAR(brass->reals[0], 0.8, 1e-6);
  EXPECT_NEAR(brass->reals[2], 0.4, 1e-6);
  const double mean_c = (0.8 + 0.7 + 0.4) / 3;
  EXPECT_NEAR(brass->reals[3], ((0.6 + 0.5 + 0.3) / 3) / mean_c, 1e-6);
  EXPECT_NEAR(mean_c * (1 - brass->reals[3]), (0.2 + 0.2 + 0.1) / 3, 1e-6);
  EXPECT_EQ(brass->reals[4], 0);

  const RadObject* water = named(*scene, "water");
  ASSERT_TRUE(water);
  EXPECT_EQ(water->type, "dielectric");
  ASSERT_EQ(water->reals.size(), 5u);
  EXPECT_NEAR(water->reals[0], 0.9, 1e-6);
  EXPECT_NEAR(water->reals[3], 1.33, 1e-6);
  EXPECT_EQ(water->reals[4], 0);

  const RadObject* window = named(*scene, "window");
  ASSERT_TRUE(window);
  EXPECT_EQ(window->type, "glass");
  EXPECT_EQ(window->reals, (std::vector<double>{1, 1, 1}));

  const RadObject* matte = named(*scene, "matte");
  ASSERT_TRUE(matte);
  EXPECT_EQ(matte->reals, (std::vector<double>{1, 0.5, 0, 0, 0}));  // clamped, no specular

  // Materials before polygons; each polygon names the material of its usemtl.
  const auto polys = of_type(*scene, "polygon");
  ASSERT_EQ(polys.size(), 7u);
  const char* expected[] = {"red", "lamp", "chrome", "brass", "water", "window", "matte"};
  for (std::size_t i = 0; i < polys.size(); ++i) {
    EXPECT_EQ(polys[i]->modifier_name, expected[i]);
    ASSERT_GE(polys[i]->modifier, 0);
    EXPECT_LT(static_cast<std::size_t>(polys[i]->modifier),
              static_cast<std::size_t>(polys[i] - scene->objects.data()));
    EXPECT_EQ(scene->objects[static_cast<std::size_t>(polys[i]->modifier)].name, expected[i]);
  }
  EXPECT_EQ(named(*scene, "rod_obj_default"), nullptr);
  EXPECT_EQ(scene->files_read.size(), 2u);
}

TEST(ObjLoader, MissingMtlFallsBackToTheDefaultMaterial) {
  const auto dir = test::temp_dir("obj_missing_mtl");
  write_file(dir / "a.obj", "mtllib nowhere.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n");
  auto scene = load_obj(dir / "a.obj");
  ASSERT_TRUE(scene) << scene.error().message;
  const auto polys = of_type(*scene, "polygon");
  ASSERT_EQ(polys.size(), 1u);
  EXPECT_EQ(polys[0]->modifier_name, "rod_obj_default");
}

TEST(ObjLoader, MtllibMayNotLeaveTheFolder) {
  const auto dir = test::temp_dir("obj_escape");
  fs::create_directories(dir / "sub");
  write_file(dir / "x.mtl", "newmtl a\nKd 1 0 0\n");
  write_file(dir / "sub/a.obj", "mtllib ../x.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  auto scene = load_obj(dir / "sub/a.obj");
  ASSERT_FALSE(scene);
  EXPECT_NE(scene.error().message.find("../x.mtl"), std::string::npos) << scene.error().message;
  write_file(dir / "sub/b.obj", "mtllib /etc/passwd\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_FALSE(load_obj(dir / "sub/b.obj"));
}

TEST(ObjLoader, MalformedLinesAreErrorsWithLineNumbers) {
  EXPECT_EQ(error_of("v 0 0 0\nv 1 0\n"), "t.obj:2: v: expected 3 numbers, found 2");
  EXPECT_EQ(error_of("v 0 0 0\n\nv 1 nan 0\n"),
            "t.obj:3: v: expected 3 numbers, found \"nan\"");
  EXPECT_EQ(error_of("v 0 0 1e999\n"), "t.obj:1: v: expected 3 numbers, found \"1e999\"");
  EXPECT_EQ(error_of("vn 0 0\n"), "t.obj:1: vn: expected 3 numbers, found 2");
  EXPECT_EQ(error_of("v 0 0 0\nv 1 0 0\nf 1 2\n"), "t.obj:3: f: 2 vertices, expected at least 3");
  EXPECT_EQ(error_of("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 x 3\n"),
            "t.obj:4: f: bad vertex index \"x\"");
  EXPECT_EQ(error_of("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/1 3/1\n"),
            "t.obj:4: f: texture coordinate index 1 out of range (0 defined so far)");
  EXPECT_NE(error_of(std::string_view("v 0 0 0\n\0v 1 1 1\n", 18)).find("NUL"),
            std::string::npos);
  // Comments, blank lines, unknown statements and CRLF or CR endings are fine.
  EXPECT_EQ(error_of("# hi\r\nv 0 0 0 # a corner\r\nv 1 0 0\rv 0 1 0\r\ng x\ns 1\nf 1 2 3\n"),
            "ok");
  EXPECT_EQ(error_of("v 0 0 0\r\nv 1 0 0\r\nv 0 0\r\n"), "t.obj:3: v: expected 3 numbers, found 2");
}

TEST(ObjLoader, OutOfRangeIndicesAreErrors) {
  const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  EXPECT_EQ(error_of(tri + "f 1 2 9\n"),
            "t.obj:4: f: vertex index 9 out of range (3 defined so far)");
  EXPECT_EQ(error_of(tri + "f -1 -2 -4\n"),
            "t.obj:4: f: vertex index -4 out of range (3 defined so far)");
  EXPECT_EQ(error_of(tri + "f 0 1 2\n"), "t.obj:4: f: bad vertex index \"0\"");
  // Forward references count as out of range: a vertex must come before its use.
  EXPECT_EQ(error_of("v 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\n"),
            "t.obj:3: f: vertex index 3 out of range (2 defined so far)");
  EXPECT_EQ(error_of(tri + "f -3 -2 -1\n"), "ok");
  EXPECT_EQ(error_of(tri + "vn 0 0 1\nf 1//1 2//1 3//2\n"),
            "t.obj:5: f: normal index 2 out of range (1 defined so far)");
  EXPECT_EQ(error_of(tri + "l 1 4\n"), "t.obj:4: l: vertex index 4 out of range (3 defined so far)");
}

TEST(ObjLoader, HugeFacesAreRefused) {
  std::string obj;
  for (int k = 0; k < 300; ++k) obj += "v " + std::to_string(k) + " 0 0\n";
  obj += "f";
  for (int k = 1; k <= 300; ++k) obj += " " + std::to_string(k);
  auto scene = load_obj_text(obj + "\n", {}, "big.obj");
  ASSERT_FALSE(scene);
  EXPECT_EQ(scene.error().code, ErrorCode::limit_exceeded);
  EXPECT_NE(scene.error().message.find("big.obj:301"), std::string::npos)
      << scene.error().message;
}

TEST(ObjLoader, NamesBecomeRadianceIdentifiers) {
  const auto dir = test::temp_dir("obj_names");
  write_file(dir / "m.mtl", "newmtl void\nKd 0.3 0.3 0.3\n");
  write_file(dir / "a.obj",
             "mtllib m.mtl\no my thing\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\nusemtl void\n"
             "f 1 2 3\nf 2 3 2\n");  // the second triangle has zero area and is skipped
  auto scene = load_obj(dir / "a.obj");
  ASSERT_TRUE(scene) << scene.error().message;
  const auto polys = of_type(*scene, "polygon");
  ASSERT_EQ(polys.size(), 1u);
  EXPECT_EQ(polys[0]->modifier_name, "void_");  // "void" would mean no material
  EXPECT_EQ(polys[0]->name.find(' '), std::string::npos);
  EXPECT_EQ(polys[0]->name.rfind("my_thing", 0), 0u) << polys[0]->name;
}

TEST(ObjLoader, MissingFileIsNotFound) {
  auto scene = load_obj("/nonexistent/model.obj");
  ASSERT_FALSE(scene);
  EXPECT_EQ(scene.error().code, ErrorCode::not_found);
  EXPECT_NE(scene.error().message.find("/nonexistent/model.obj"), std::string::npos);
}

}  // namespace
}  // namespace rod
