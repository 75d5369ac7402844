#pragma once
/// Writes Radiance's binary scene formats as oconv -f and obj2mesh write them
/// (src/common/portio.c putint/putflt, sceneio.c writescene, writeoct.c, writemesh.c), so
/// that tests can make octree and mesh files without Radiance's programs.
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "rod/scene/scene_description.h"

namespace rod::test {

class RadianceBinaryWriter {
 public:
  void integer(std::int64_t v, int size) {
    for (int i = size - 1; i >= 0; --i) bytes.push_back(char((std::uint64_t(v) >> (8 * i)) & 0xff));
  }
  void string(const std::string& s) {
    bytes += s;
    bytes.push_back('\0');
  }
  /// putflt(): frexp's mantissa times 0x7fffffff in 4 bytes, the exponent in 1.
  void real(double f) {
    int e = 0;
    auto m = std::int64_t(std::frexp(f, &e) * 0x7fffffff);
    if (e > 127) {
      m = m > 0 ? 0x7fffffff : -0x7fffffff;
      e = 127;
    } else if (e < -128) {
      m = 0;
      e = 0;
    }
    integer(m, 4);
    integer(e, 1);
  }
  void header(const std::string& format) { bytes += "#?RADIANCE\ntest writer\nFORMAT=" + format + "\n\n"; }
  /// An octree of one level: eight leaves, the first holding `objects` object numbers.
  void octree(int objects) {
    bytes.push_back(2);  // OT_TREE
    bytes.push_back(1);  // OT_FULL
    integer(objects, 4);
    for (int i = 0; i < objects; ++i) integer(i, 4);
    for (int i = 1; i < 8; ++i) bytes.push_back(0);  // OT_EMPTY
  }
  /// writescene(): the type names, then each object (modifier as an object number), then -1.
  /// Objects whose type is "alias" are written with their strings as given.
  void scene(const std::vector<RadObject>& objects) {
    std::vector<std::string> types;
    for (const RadObject& o : objects) {
      bool known = false;
      for (const auto& t : types) known = known || t == o.type;
      if (!known) types.push_back(o.type);
    }
    for (const auto& t : types) string(t);
    string("");
    for (const RadObject& o : objects) {
      int t = 0;
      while (types[std::size_t(t)] != o.type) ++t;
      integer(t, 1);
      integer(o.modifier, 4);
      string(o.name);
      integer(std::int64_t(o.strings.size()), 2);
      for (const auto& s : o.strings) string(s);
      integer(std::int64_t(o.reals.size()), 2);
      for (double r : o.reals) real(r);
    }
    integer(-1, 1);
  }
  /// A frozen octree (oconv -f) of `objects`; the cube is not checked by readers.
  static std::string octree_file(const std::vector<RadObject>& objects) {
    RadianceBinaryWriter w;
    w.header("Radiance_octree");
    w.integer(4 * 8 + 251 + 4, 2);  // OCTMAGIC + sizeof(OBJECT)
    for (const char* s : {"-10", "-10", "-10", "20"}) w.string(s);
    w.string("");  // no scene files: the objects follow
    w.integer(std::int64_t(objects.size()), 4);
    w.octree(int(objects.size()));
    w.scene(objects);
    return w.bytes;
  }

  /// One mesh patch: up to 256 vertices (cube-relative, in [0, 1)), optional normal codes,
  /// local triangles with their materials, and joiners (vertex ids patch << 8 | k).
  struct Patch {
    std::vector<std::array<double, 3>> vertices;  ///< fractions of the cube, each in [0, 1)
    std::vector<std::int32_t> normals;            ///< dircode.c codes, empty for none
    std::vector<std::array<int, 3>> triangles;    ///< local vertex indices
    std::vector<int> materials;                   ///< per triangle, or one for all
    struct Join1 {
      std::int32_t a;
      int b, c, material;
    };
    struct Join2 {
      std::int32_t a, b;
      int c, material;
    };
    std::vector<Join1> join1;
    std::vector<Join2> join2;
  };
  static std::string mesh_file(const std::vector<RadObject>& materials, const std::vector<Patch>& patches,
                               const std::array<double, 4>& cube) {
    RadianceBinaryWriter w;
    w.header("Radiance_tmesh");
    w.integer(1 * 8 + 311 + 4, 2);  // MESHMAGIC + sizeof(OBJECT)
    for (double c : cube) w.string(std::to_string(c));
    for (double uv : {0.0, 1.0, 0.0, 1.0}) w.real(uv);
    w.octree(0);
    w.scene(materials);
    w.integer(std::int64_t(patches.size()), 4);
    for (const Patch& p : patches) {
      w.integer(1 | (p.normals.empty() ? 0 : 2), 1);
      w.integer(std::int64_t(p.vertices.size()), 2);
      for (const auto& v : p.vertices)
        for (double x : v) w.integer(std::int64_t(x * 4294967296.0), 4);
      for (std::int32_t n : p.normals) w.integer(n, 4);
      w.integer(std::int64_t(p.triangles.size()), 2);
      for (const auto& t : p.triangles)
        for (int k : t) w.integer(k, 1);
      if (p.materials.size() > 1) {
        w.integer(std::int64_t(p.materials.size()), 2);
        for (int m : p.materials) w.integer(m, 2);
      } else {
        w.integer(1, 2);
        w.integer(p.materials.empty() ? -1 : p.materials[0], 2);
      }
      w.integer(std::int64_t(p.join1.size()), 2);
      for (const auto& j : p.join1) {
        w.integer(j.a, 4);
        w.integer(j.b, 1);
        w.integer(j.c, 1);
        w.integer(j.material, 2);
      }
      w.integer(std::int64_t(p.join2.size()), 2);
      for (const auto& j : p.join2) {
        w.integer(j.a, 4);
        w.integer(j.b, 4);
        w.integer(j.c, 1);
        w.integer(j.material, 2);
      }
    }
    return w.bytes;
  }

  std::string bytes;
};

/// dircode.c's encodedir(), for writing normals.
inline std::int32_t encode_direction(const std::array<double, 3>& dv) {
  constexpr double kScale = 11584.5;
  std::int32_t dc = 0;
  int cd[3];
  for (int i = 0; i < 3; ++i) {
    if (dv[std::size_t(i)] < 0) {
      cd[i] = int(dv[std::size_t(i)] * -kScale + .5);
      dc |= 1 << i;
    } else {
      cd[i] = int(dv[std::size_t(i)] * kScale + .5);
    }
  }
  if (!(cd[0] | cd[1] | cd[2])) return 0;
  int cm;
  if (cd[0] <= cd[1]) {
    dc |= 010 | cd[0] << 5;
    cm = cd[1];
  } else {
    dc |= cd[1] << 5;
    cm = cd[0];
  }
  if (cd[2] <= cm) dc |= 020 | cd[2] << 18;
  else dc |= cm << 18;
  if (!dc) dc = 010;
  return dc;
}

}  // namespace rod::test
