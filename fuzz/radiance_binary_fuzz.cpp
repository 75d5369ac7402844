/// libFuzzer target: bytes through both binary scene readers, as a frozen octree and as a
/// compiled mesh. Properties beyond "no crash, no hang, no out-of-bounds read": an error
/// starts with the file name it was given; an accepted octree has every modifier and alias
/// target an earlier object and no type left "alias"; an accepted mesh has every triangle
/// vertex in range, a material per triangle (-1 or one of its objects) and a normal per
/// vertex or none at all.
///
/// Seeds: ROD_WRITE_BINARY_SEEDS=<dir> radiance_binary_fuzz writes octrees and meshes made
/// with tests/radiance_binary_writer.h and exits; fuzz/make_binary_seeds.sh does this and
/// adds the shared scenes' small octrees and what Radiance's oconv and obj2mesh make.
/// Run:
///   fuzz/make_binary_seeds.sh   (build/fuzz/corpus/radiance_binary)
///   build/fuzz/fuzz/radiance_binary_fuzz -max_total_time=600 build/fuzz/corpus/radiance_binary
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "../tests/radiance_binary_writer.h"
#include "rod/scene/object_types.h"
#include "rod/scene/radiance_binary.h"

namespace {

void require(bool ok) {
  if (!ok) __builtin_trap();
}

bool starts_with(const std::string& s, std::string_view prefix) { return s.rfind(prefix, 0) == 0; }

void check_objects(const std::vector<rod::RadObject>& objects) {
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const rod::RadObject& o = objects[i];
    require(o.modifier >= -1 && o.modifier < std::int32_t(i));
    require(o.alias_of >= -1 && o.alias_of < std::int32_t(i));
    const rod::ObjectType* type = rod::find_object_type(o.type);
    require(type != nullptr && type->cls != rod::ObjectClass::alias);
  }
}

void check_octree(std::string_view bytes) {
  auto objects = rod::read_octree_objects(bytes, "fuzz.oct");
  if (!objects) {
    require(starts_with(objects.error().message, "fuzz.oct: "));
    return;
  }
  check_objects(*objects);
}

void check_mesh(std::string_view bytes) {
  auto mesh = rod::read_mesh_file(bytes, "fuzz.rtm");
  if (!mesh) {
    require(starts_with(mesh.error().message, "fuzz.rtm: "));
    return;
  }
  check_objects(mesh->objects);
  const rod::MeshGeometry& g = mesh->geometry;
  require(g.materials.size() == g.triangles.size());
  require(g.normals.empty() || g.normals.size() == g.vertices.size());
  for (const auto& t : g.triangles)
    for (const std::uint32_t v : t) require(v < g.vertices.size());
  for (const std::int32_t m : g.materials) require(m >= -1 && m < std::int32_t(mesh->objects.size()));
}

rod::RadObject object(std::int32_t modifier, const char* type, const char* name, std::vector<std::string> strings,
                      std::vector<double> reals) {
  rod::RadObject o;
  o.modifier = modifier;
  o.type = type;
  o.name = name;
  o.strings = std::move(strings);
  o.reals = std::move(reals);
  return o;
}

void write_seed(const std::string& dir, const std::string& name, const std::string& bytes) {
  const std::string path = dir + "/" + name;
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f || std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) {
    std::fprintf(stderr, "radiance_binary_fuzz: cannot write %s\n", path.c_str());
    std::exit(1);
  }
  std::fclose(f);
}

void write_seeds(const std::string& dir) {
  using W = rod::test::RadianceBinaryWriter;
  const std::vector<rod::RadObject> objects{
      object(-1, "colorpict", "pic", {"red", "green", "blue", "p.hdr", "picture.cal", "pic_u", "pic_v"}, {}),
      object(0, "plastic", "red", {}, {0.5, 0.1, 0.1, 0.02, 0.05}),
      object(1, "alias", "red2", {}, {}),
      object(-1, "alias", "red3", {"red"}, {}),
      object(2, "polygon", "floor", {}, {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0}),
      object(3, "sphere", "ball", {}, {1, 2, 3, 0.5}),
      object(1, "cone", "funnel", {}, {0, 0, 0, 0, 0, 1.5, 1, 0.25}),
      object(-1, "instance", "tree", {"tree.oct", "-t", "1", "2", "3", "-rz", "45"}, {}),
  };
  write_seed(dir, "writer_objects.oct", W::octree_file(objects));
  write_seed(dir, "writer_empty.oct", W::octree_file({}));

  W::Patch p0;
  p0.vertices = {{0, 0, 0}, {0.5, 0.25, 0.125}, {0.75, 0.5, 0.999}, {0.0625, 0.9375, 0.375}};
  p0.normals = {rod::test::encode_direction({0, 0, 1}), rod::test::encode_direction({0.6, 0, 0.8}),
                rod::test::encode_direction({0, -1, 0}), 0};
  p0.triangles = {{0, 1, 2}, {0, 2, 3}};
  p0.materials = {0, 1};
  p0.join1 = {{(1 << 8) | 2, 1, 3, 1}};
  p0.join2 = {{(1 << 8) | 0, (1 << 8) | 1, 2, 0}};
  W::Patch p1;
  p1.vertices = {{0.25, 0.25, 0.25}, {0.5, 0.5, 0.5}, {0.125, 0.875, 0.625}};
  p1.triangles = {{0, 1, 2}};
  p1.materials = {1};
  p1.join1 = {{3, 0, 1, 0}};
  p1.join2 = {{0, 1, 2, 1}};
  const std::vector<rod::RadObject> materials{object(-1, "plastic", "red", {}, {0.5, 0.1, 0.1, 0, 0}),
                                              object(-1, "metal", "chrome", {}, {0.8, 0.8, 0.8, 0.9, 0.05})};
  write_seed(dir, "writer_two_patches.rtm", W::mesh_file(materials, {p0, p1}, {-1, 2, 0.5, 4}));
  W::Patch plain;
  plain.vertices = {{0, 0, 0}, {0.5, 0, 0}, {0, 0.5, 0}};
  plain.triangles = {{0, 1, 2}};
  write_seed(dir, "writer_plain.rtm", W::mesh_file({}, {plain}, {0, 0, 0, 1}));
  std::fprintf(stderr, "radiance_binary_fuzz: wrote 4 seeds to %s\n", dir.c_str());
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* dir = std::getenv("ROD_WRITE_BINARY_SEEDS")) {
    write_seeds(dir);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  check_octree(bytes);
  check_mesh(bytes);
  return 0;
}
