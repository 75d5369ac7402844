#include "rod/scene/radiance_binary.h"

#include <cmath>
#include <cstdint>
#include <unordered_map>

#include <fmt/format.h>

#include "rod/scene/object_types.h"

namespace rod {
namespace {

// Written by hand: no library reads Radiance's binary formats (pyradiance wraps the
// programs, not a reader), and the layout is small and fixed by src/common/portio.c,
// sceneio.c, readoct.c and readmesh.c.
constexpr int kMaxObjectSize = 8;                   // octree.h's MAXOBJSIZ
constexpr int kOctreeMagic = 4 * kMaxObjectSize + 251;  // OCTMAGIC
constexpr int kMeshMagic = 1 * kMaxObjectSize + 311;    // MESHMAGIC
constexpr std::size_t kMaxString = 1 << 16;         // longer than any word Radiance writes
constexpr std::size_t kMaxHeader = 1 << 20;

class Reader {
 public:
  Reader(std::string_view bytes, const std::string& shown, const char* kind)
      : m_bytes(bytes), m_shown(shown), m_kind(kind) {}

  tl::unexpected<Error> bad(const std::string& what, std::size_t at) const {
    return fail(ErrorCode::invalid_input, fmt::format("{}: byte {}: {}", m_shown, at, what));
  }
  tl::unexpected<Error> bad(const std::string& what) const { return bad(what, m_pos); }
  tl::unexpected<Error> truncated() const {
    return bad(fmt::format("truncated {} file ({} bytes)", m_kind, m_bytes.size()));
  }
  std::size_t position() const { return m_pos; }
  std::size_t left() const { return m_bytes.size() - m_pos; }

  /// checkheader(): text lines up to an empty one; a FORMAT= line must name `format`.
  Expected<void> header(std::string_view format) {
    for (;;) {
      const std::size_t end = m_bytes.find('\n', m_pos);
      if (end == std::string_view::npos || end > kMaxHeader)
        return bad(fmt::format("not a Radiance {} file (no end of its header)", m_kind), 0);
      const std::string_view line = m_bytes.substr(m_pos, end - m_pos);
      m_pos = end + 1;
      if (line.empty()) return {};
      if (line.rfind("FORMAT=", 0) == 0) {
        std::string_view value = line.substr(7);
        while (!value.empty() && (value.back() == ' ' || value.back() == '\t' || value.back() == '\r'))
          value.remove_suffix(1);
        if (value != format)
          return bad(fmt::format("format \"{}\", expected \"{}\"", value, format), 0);
      }
    }
  }

  /// portio.c's getint(): `size` bytes, big-endian, sign-extended.
  Expected<std::int64_t> integer(int size) {
    if (left() < std::size_t(size)) return truncated();
    std::uint64_t r = static_cast<unsigned char>(m_bytes[m_pos]);
    if (r & 0x80) r |= ~std::uint64_t(0xff);
    for (int i = 1; i < size; ++i) r = (r << 8) | static_cast<unsigned char>(m_bytes[m_pos + std::size_t(i)]);
    m_pos += std::size_t(size);
    return static_cast<std::int64_t>(r);
  }

  Expected<std::string> string() {
    const std::size_t end = m_bytes.find('\0', m_pos);
    if (end == std::string_view::npos) return truncated();
    if (end - m_pos > kMaxString) return bad(fmt::format("a string of over {} bytes", kMaxString));
    std::string s(m_bytes.substr(m_pos, end - m_pos));
    m_pos = end + 1;
    return s;
  }

  /// getflt(): a 4-byte mantissa over 0x7fffffff and a 1-byte exponent.
  Expected<double> real() {
    auto l = integer(4);
    if (!l) return unexpected(l.error());
    auto e = integer(1);
    if (!e) return unexpected(e.error());
    if (*l == 0) return 0.0;
    const double d = (double(*l) + 0.5 - (*l < 0 ? 1 : 0)) * (1.0 / 0x7fffffff);
    return std::ldexp(d, int(*e));
  }

  Expected<void> skip(std::uint64_t n) {
    if (n > left()) return truncated();
    m_pos += std::size_t(n);
    return {};
  }

  /// skiptree(): a pre-order octree; walked with a count of nodes still to read, not by
  /// recursion, so that a damaged file cannot exhaust the stack.
  Expected<void> skip_octree(int objsize) {
    for (std::uint64_t pending = 1; pending > 0; --pending) {
      if (left() == 0) return truncated();
      const int node = static_cast<unsigned char>(m_bytes[m_pos++]);
      if (node == 0) continue;  // OT_EMPTY
      if (node == 1) {          // OT_FULL: a set of object numbers
        auto n = integer(objsize);
        if (!n) return unexpected(n.error());
        if (*n < 0) return bad(fmt::format("an octree leaf of {} objects", *n), m_pos - std::size_t(objsize));
        if (std::uint64_t(*n) > left() / std::uint64_t(objsize)) return truncated();
        if (auto ok = skip(std::uint64_t(*n) * std::uint64_t(objsize)); !ok) return ok;
      } else if (node == 2) {   // OT_TREE: eight children follow
        pending += 8;
        if (pending > left() + 1) return truncated();
      } else {
        return bad(fmt::format("damaged octree (node type {})", node), m_pos - 1);
      }
    }
    return {};
  }

 private:
  std::string_view m_bytes;
  const std::string& m_shown;
  const char* m_kind;
  std::size_t m_pos = 0;
};

Expected<int> object_size(Reader& in, int magic, const char* kind) {
  const std::size_t at = in.position();
  auto m = in.integer(2);
  if (!m) return unexpected(m.error());
  const std::int64_t size = *m - magic;
  if (size <= 0 || size > kMaxObjectSize)
    return in.bad(fmt::format("incompatible {} format (magic number {})", kind, *m), at);
  return int(size);
}

/// readscene(): the type map, then objects up to the terminator. Modifiers must be earlier
/// objects; aliases become copies of what they name, as the text loader makes them
/// (readobj.c stores `mod alias new old` with no string when mod is old's own modifier or
/// `inherit`, and with old's name otherwise).
Expected<std::vector<RadObject>> read_scene(Reader& in, int objsize, const std::string& shown) {
  std::vector<const ObjectType*> types;
  std::vector<std::string> type_names;
  for (;;) {
    auto name = in.string();
    if (!name) return unexpected(name.error());
    if (name->empty()) break;
    if (types.size() >= 256) return in.bad("a type map of over 256 types");
    types.push_back(find_object_type(*name));
    type_names.push_back(std::move(*name));
  }
  std::vector<RadObject> objects;
  std::unordered_map<std::string, std::vector<std::int32_t>> by_name;
  for (;;) {
    const std::size_t at = in.position();
    auto t = in.integer(1);
    if (!t) return unexpected(t.error());
    if (*t == -1) break;
    if (*t < 0 || std::size_t(*t) >= types.size())
      return in.bad(fmt::format("object {} has type {}, beyond the {} of the type map", objects.size(), *t,
                                types.size()), at);
    const ObjectType* info = types[std::size_t(*t)];
    if (info == nullptr)
      return in.bad(fmt::format("object {} has type \"{}\", which Radiance does not know", objects.size(),
                                type_names[std::size_t(*t)]), at);
    RadObject o;
    o.type = std::string(info->name);
    auto mod = in.integer(objsize);
    if (!mod) return unexpected(mod.error());
    if (*mod < -1 || *mod >= std::int64_t(objects.size()))
      return in.bad(fmt::format("object {} has modifier {}, not an earlier object", objects.size(), *mod), at);
    o.modifier = std::int32_t(*mod);
    o.modifier_name = o.modifier < 0 ? "void" : objects[std::size_t(o.modifier)].name;
    auto name = in.string();
    if (!name) return unexpected(name.error());
    o.name = std::move(*name);
    o.where.file = shown;
    o.where.via = fmt::format("object {} of the file", objects.size());
    const std::size_t ns_at = in.position();
    auto ns = in.integer(2);
    if (!ns) return unexpected(ns.error());
    if (*ns < 0) return in.bad(fmt::format("{} string arguments", *ns), ns_at);
    for (std::int64_t i = 0; i < *ns; ++i) {
      auto s = in.string();
      if (!s) return unexpected(s.error());
      o.strings.push_back(std::move(*s));
    }
    const std::size_t nf_at = in.position();
    auto nf = in.integer(2);
    if (!nf) return unexpected(nf.error());
    if (*nf < 0 || std::uint64_t(*nf) * 5 > in.left()) {
      if (*nf < 0) return in.bad(fmt::format("{} real arguments", *nf), nf_at);
      return in.truncated();
    }
    for (std::int64_t i = 0; i < *nf; ++i) {
      const std::size_t r_at = in.position();
      auto r = in.real();
      if (!r) return unexpected(r.error());
      if (!std::isfinite(*r))
        return in.bad(fmt::format("object \"{}\": real argument {} is not finite", o.name, i + 1), r_at);
      o.reals.push_back(*r);
    }
    if (info->cls == ObjectClass::alias) {
      if (o.strings.size() > 1)
        return in.bad(fmt::format("alias \"{}\" with {} string arguments, expected 0 or 1", o.name, o.strings.size()),
                      at);
      std::int32_t target = -1;
      if (o.strings.empty()) {
        target = o.modifier;
        if (target < 0) return in.bad(fmt::format("alias \"{}\" of nothing", o.name), at);
        o.modifier = objects[std::size_t(target)].modifier;
        o.modifier_name = objects[std::size_t(target)].modifier_name;
      } else {
        const auto it = by_name.find(o.strings[0]);
        if (it != by_name.end()) target = it->second.back();
        if (target < 0)
          return in.bad(fmt::format("alias \"{}\" of unknown modifier \"{}\"", o.name, o.strings[0]), at);
      }
      const RadObject& old = objects[std::size_t(target)];
      o.type = old.type;
      o.strings = old.strings;
      o.integers = old.integers;
      o.reals = old.reals;
      o.alias_of = target;
    }
    // lastmod(): an alias names a modifier, never a surface.
    if (is_modifier(info->cls)) by_name[o.name].push_back(std::int32_t(objects.size()));
    objects.push_back(std::move(o));
  }
  return objects;
}

}  // namespace

Expected<std::vector<RadObject>> read_octree_objects(std::string_view bytes, const std::string& shown) {
  Reader in(bytes, shown, "octree");
  if (auto ok = in.header("Radiance_octree"); !ok) return unexpected(ok.error());
  auto objsize = object_size(in, kOctreeMagic, "octree");
  if (!objsize) return unexpected(objsize.error());
  for (int i = 0; i < 4; ++i)  // the cube's origin and size, as text
    if (auto s = in.string(); !s) return unexpected(s.error());
  const std::size_t files_at = in.position();
  auto first = in.string();
  if (!first) return unexpected(first.error());
  if (!first->empty())
    return fail(ErrorCode::unsupported,
                fmt::format("{}: byte {}: an octree that names its scene files (\"{}\") instead of holding them; "
                            "RoD instances frozen octrees only: make it with oconv -f",
                            shown, files_at, *first));
  if (auto n = in.integer(*objsize); !n) return unexpected(n.error());
  if (auto ok = in.skip_octree(*objsize); !ok) return unexpected(ok.error());
  return read_scene(in, *objsize, shown);
}

std::array<float, 3> decode_direction(std::int32_t code) {
  // dircode.c: two components of 13 bits (5 and 18 bits up), which of x, y, z they are
  // (F1X, F2Z), the signs in the low 3 bits; the third component is the one that makes
  // the vector unit.
  if (code == 0) return {0, 0, 0};
  constexpr double kScale = 11584.5;
  const auto c = static_cast<std::uint32_t>(code);
  const double d1 = double(c >> 5 & 0x1fff) / kScale, d2 = double(c >> 18 & 0x1fff) / kScale;
  const double derived = std::sqrt(std::max(0.0, 1 - d1 * d1 - d2 * d2));
  double v[3];
  if (c & 010) {
    v[0] = d1;
    if (c & 020) { v[1] = derived; v[2] = d2; } else { v[1] = d2; v[2] = derived; }
  } else {
    v[1] = d1;
    if (c & 020) { v[0] = derived; v[2] = d2; } else { v[0] = d2; v[2] = derived; }
  }
  for (int i = 0; i < 3; ++i)
    if (c & (1u << i)) v[i] = -v[i];
  return {float(v[0]), float(v[1]), float(v[2])};
}

Expected<MeshFile> read_mesh_file(std::string_view bytes, const std::string& shown) {
  Reader in(bytes, shown, "mesh");
  if (auto ok = in.header("Radiance_tmesh"); !ok) return unexpected(ok.error());
  auto objsize = object_size(in, kMeshMagic, "mesh");
  if (!objsize) return unexpected(objsize.error());
  double cube[4];
  for (double& v : cube) {
    const std::size_t at = in.position();
    auto s = in.string();
    if (!s) return unexpected(s.error());
    char* end = nullptr;
    v = std::strtod(s->c_str(), &end);
    if (s->empty() || *end != '\0' || !std::isfinite(v))
      return in.bad(fmt::format("cube bound \"{}\" is not a number", *s), at);
  }
  if (!(cube[3] > 0)) return in.bad(fmt::format("cube size {}", cube[3]), 0);
  for (int i = 0; i < 4; ++i)  // (u, v) limits: RoD does not give patterns Lu, Lv
    if (auto r = in.real(); !r) return unexpected(r.error());
  if (auto ok = in.skip_octree(*objsize); !ok) return unexpected(ok.error());
  MeshFile mesh;
  auto materials = read_scene(in, *objsize, shown);
  if (!materials) return unexpected(materials.error());
  mesh.objects = std::move(*materials);
  const auto nmats = std::int64_t(mesh.objects.size());
  const std::size_t npatches_at = in.position();
  auto npatches = in.integer(4);
  if (!npatches) return unexpected(npatches.error());
  // A patch takes at least 14 bytes: a bound against absurd counts before allocating.
  if (*npatches < 0 || std::uint64_t(*npatches) > in.left() / 14 + 1)
    return in.bad(fmt::format("{} patches", *npatches), npatches_at);
  MeshGeometry& g = mesh.geometry;
  struct Joiner {
    std::int64_t patch;
    std::int64_t a, b, c;  // vertex ids: patch << 8 | local, or local indices of `patch`
    std::int32_t material;
    int global;            // how many of a, b are ids from other patches
    std::size_t at;        // where in the file
  };
  std::vector<std::uint32_t> first_vertex;
  std::vector<std::uint32_t> vertex_count;
  std::vector<Joiner> tris;
  bool any_normal = false;
  const double step = cube[3] / 4294967296.0;
  auto material = [&](std::int64_t m, std::size_t at) -> Expected<std::int32_t> {
    if (m < -1 || m >= nmats) return in.bad(fmt::format("material {} of {}", m, nmats), at);
    return std::int32_t(m);
  };
  for (std::int64_t p = 0; p < *npatches; ++p) {
    const std::size_t at = in.position();
    auto flags = in.integer(1);
    if (!flags) return unexpected(flags.error());
    if (!(*flags & 1) || (*flags & ~std::int64_t(7))) return in.bad(fmt::format("bad patch flags {}", *flags), at);
    const std::size_t nverts_at = in.position();
    auto nverts = in.integer(2);
    if (!nverts) return unexpected(nverts.error());
    if (*nverts <= 0 || *nverts > 256) return in.bad(fmt::format("{} vertices in patch {}", *nverts, p), nverts_at);
    first_vertex.push_back(std::uint32_t(g.vertices.size()));
    vertex_count.push_back(std::uint32_t(*nverts));
    for (std::int64_t i = 0; i < *nverts; ++i) {
      std::array<double, 3> v;
      for (int k = 0; k < 3; ++k) {
        auto x = in.integer(4);
        if (!x) return unexpected(x.error());
        v[std::size_t(k)] = cube[k] + (double(std::uint32_t(*x)) + 0.5) * step;
      }
      g.vertices.push_back(v);
    }
    if (*flags & 2) {
      if (!any_normal) g.normals.assign(first_vertex.back(), {0, 0, 0});
      any_normal = true;
      for (std::int64_t i = 0; i < *nverts; ++i) {
        auto code = in.integer(4);
        if (!code) return unexpected(code.error());
        g.normals.push_back(decode_direction(std::int32_t(*code)));
      }
    } else if (any_normal) {
      g.normals.resize(g.vertices.size(), {0, 0, 0});
    }
    if (*flags & 4)
      if (auto ok = in.skip(std::uint64_t(*nverts) * 8); !ok) return unexpected(ok.error());
    const std::size_t ntris_at = in.position();
    auto ntris = in.integer(2);
    if (!ntris) return unexpected(ntris.error());
    if (*ntris < 0 || *ntris > 512)
      return in.bad(fmt::format("{} local triangles in patch {}", *ntris, p), ntris_at);
    const std::size_t local_first = tris.size();
    for (std::int64_t i = 0; i < *ntris; ++i) {
      Joiner t{p, 0, 0, 0, -1, 0, in.position()};
      for (std::int64_t* v : {&t.a, &t.b, &t.c}) {
        auto x = in.integer(1);
        if (!x) return unexpected(x.error());
        *v = *x & 0xff;
      }
      tris.push_back(t);
    }
    const std::size_t mat_at = in.position();
    auto nmat = in.integer(2);
    if (!nmat) return unexpected(nmat.error());
    if (*nmat > 1) {
      if (*nmat != *ntris) return in.bad(fmt::format("{} triangle materials for {} triangles", *nmat, *ntris), mat_at);
      for (std::int64_t i = 0; i < *ntris; ++i) {
        const std::size_t m_at = in.position();
        auto m = in.integer(2);
        if (!m) return unexpected(m.error());
        auto mm = material(*m, m_at);
        if (!mm) return unexpected(mm.error());
        tris[local_first + std::size_t(i)].material = *mm;
      }
    } else {
      const std::size_t m_at = in.position();
      auto m = in.integer(2);
      if (!m) return unexpected(m.error());
      auto mm = material(*m, m_at);
      if (!mm) return unexpected(mm.error());
      for (std::size_t i = local_first; i < tris.size(); ++i) tris[i].material = *mm;
    }
    for (int joined = 1; joined <= 2; ++joined) {
      const std::size_t n_at = in.position();
      auto n = in.integer(2);
      if (!n) return unexpected(n.error());
      if (*n < 0 || *n > 256) return in.bad(fmt::format("{} joiner triangles in patch {}", *n, p), n_at);
      for (std::int64_t i = 0; i < *n; ++i) {
        Joiner t{p, 0, 0, 0, -1, joined, in.position()};
        auto a = in.integer(4);
        if (!a) return unexpected(a.error());
        t.a = *a;
        if (joined == 2) {
          auto b = in.integer(4);
          if (!b) return unexpected(b.error());
          t.b = *b;
        } else {
          auto b = in.integer(1);
          if (!b) return unexpected(b.error());
          t.b = *b & 0xff;
        }
        auto c = in.integer(1);
        if (!c) return unexpected(c.error());
        t.c = *c & 0xff;
        const std::size_t m_at = in.position();
        auto m = in.integer(2);
        if (!m) return unexpected(m.error());
        auto mm = material(*m, m_at);
        if (!mm) return unexpected(mm.error());
        t.material = *mm;
        tris.push_back(t);
      }
    }
  }
  // Vertex ids resolve once every patch is known (a joiner may name a later patch).
  auto local = [&](std::int64_t patch, std::int64_t k) -> std::int64_t {
    if (k >= std::int64_t(vertex_count[std::size_t(patch)])) return -1;
    return std::int64_t(first_vertex[std::size_t(patch)]) + k;
  };
  auto global = [&](std::int64_t id) -> std::int64_t {
    if (id < 0) return -1;
    const std::int64_t patch = id >> 8;
    if (patch >= std::int64_t(first_vertex.size())) return -1;
    return local(patch, id & 0xff);
  };
  g.triangles.reserve(tris.size());
  g.materials.reserve(tris.size());
  for (std::size_t i = 0; i < tris.size(); ++i) {
    const Joiner& t = tris[i];
    const std::int64_t a = t.global >= 1 ? global(t.a) : local(t.patch, t.a);
    const std::int64_t b = t.global >= 2 ? global(t.b) : local(t.patch, t.b);
    const std::int64_t c = local(t.patch, t.c);
    if (a < 0 || b < 0 || c < 0)
      return in.bad(fmt::format("a triangle of patch {} names a vertex that no patch has", t.patch), t.at);
    g.triangles.push_back({std::uint32_t(a), std::uint32_t(b), std::uint32_t(c)});
    g.materials.push_back(t.material);
  }
  return mesh;
}

}  // namespace rod
