#include "rod/scene/obj_loader.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <tiny_obj_loader.h>

#include "rod/core/log.h"
#include "rod/math/vec.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

constexpr const char* kDefaultMaterial = "rod_obj_default";

// ---------------------------------------------------------------------------------------
// Checking the text before tinyobjloader sees it: tinyobjloader reads out of range
// indices, NaN and junk without complaint (and may index out of bounds while
// triangulating), so every line it will act on is checked here first.

bool obj_space(char c) { return c == ' ' || c == '\t'; }

std::vector<std::string_view> obj_words(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t p = 0;
  while (p < line.size()) {
    while (p < line.size() && obj_space(line[p])) ++p;
    const std::size_t begin = p;
    while (p < line.size() && !obj_space(line[p])) ++p;
    if (p > begin) words.push_back(line.substr(begin, p - begin));
  }
  return words;
}

bool finite_number(std::string_view w) {
  if (!w.empty() && w.front() == '+') w.remove_prefix(1);
  double v = 0;
  const auto [end, ec] = std::from_chars(w.data(), w.data() + w.size(), v);
  return ec == std::errc{} && end == w.data() + w.size() && std::isfinite(v);
}

std::optional<long> integer(std::string_view w) {
  if (!w.empty() && w.front() == '+') w.remove_prefix(1);
  long v = 0;
  const auto [end, ec] = std::from_chars(w.data(), w.data() + w.size(), v);
  if (ec != std::errc{} || end != w.data() + w.size() || w.empty()) return std::nullopt;
  return v;
}

struct Counts {
  long v = 0, vt = 0, vn = 0;
};

/// Checks one index of a face/line/point reference against the elements defined so far.
Expected<void> check_index(std::string_view word, long defined, const char* what,
                           const std::string& where, std::string_view command) {
  const auto idx = integer(word);
  if (!idx || *idx == 0) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: {}: bad {} index \"{}\"", where, command, what, word));
  }
  const bool ok = *idx > 0 ? *idx <= defined : -*idx <= defined;
  if (!ok) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: {}: {} index {} out of range ({} defined so far)", where,
                            command, what, *idx, defined));
  }
  return {};
}

/// A `f`, `l` or `p` vertex reference: v, v/vt, v//vn or v/vt/vn.
Expected<void> check_reference(std::string_view ref, const Counts& n, const std::string& where,
                               std::string_view command) {
  std::array<std::string_view, 3> parts{};
  int count = 0;
  std::size_t start = 0;
  while (true) {
    const std::size_t slash = ref.find('/', start);
    if (count == 3) {
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: {}: bad vertex reference \"{}\"", where, command, ref));
    }
    parts[static_cast<std::size_t>(count++)] = ref.substr(start, slash - start);
    if (slash == std::string_view::npos) break;
    start = slash + 1;
  }
  if (auto r = check_index(parts[0], n.v, "vertex", where, command); !r) return r;
  if (count >= 2 && !(count == 3 && parts[1].empty())) {
    if (auto r = check_index(parts[1], n.vt, "texture coordinate", where, command); !r)
      return r;
  }
  if (count == 3) {
    if (auto r = check_index(parts[2], n.vn, "normal", where, command); !r) return r;
  }
  return {};
}

Expected<void> check_obj_text(std::string_view text, const std::string& name) {
  if (text.find('\0') != std::string_view::npos)
    return fail(ErrorCode::invalid_input, fmt::format("{}: contains a NUL byte, not OBJ text", name));
  Counts n;
  std::size_t triangles = 0;
  int line_number = 0;
  std::size_t p = 0;
  while (p < text.size()) {
    // Lines end at \n, \r or \r\n, as tinyobjloader's reader splits them.
    std::size_t end = p;
    while (end < text.size() && text[end] != '\n' && text[end] != '\r') ++end;
    const std::string_view line = text.substr(p, end - p);
    p = end;
    if (p < text.size()) {
      const bool crlf = text[p] == '\r' && p + 1 < text.size() && text[p + 1] == '\n';
      p += crlf ? 2 : 1;
    }
    ++line_number;

    auto words = obj_words(line);
    // A word starting with '#' comments out the rest of the line.
    const auto comment = std::find_if(words.begin(), words.end(),
                                      [](std::string_view w) { return w.front() == '#'; });
    words.erase(comment, words.end());
    if (words.empty()) continue;
    const std::string_view command = words[0];
    const auto where = [&] { return fmt::format("{}:{}", name, line_number); };
    const auto numbers = [&](std::size_t at_least, const char* expected) -> Expected<void> {
      if (words.size() - 1 < at_least) {
        return fail(ErrorCode::invalid_input, fmt::format("{}: {}: expected {}, found {}",
                                                          where(), command, expected,
                                                          words.size() - 1));
      }
      for (std::size_t k = 1; k < words.size(); ++k) {
        if (!finite_number(words[k])) {
          return fail(ErrorCode::invalid_input,
                      fmt::format("{}: {}: expected {}, found \"{}\"", where(), command,
                                  expected, words[k]));
        }
      }
      return {};
    };
    if (command == "v") {
      if (auto r = numbers(3, "3 numbers"); !r) return r;
      ++n.v;
    } else if (command == "vt") {
      if (auto r = numbers(1, "1 to 3 numbers"); !r) return r;
      ++n.vt;
    } else if (command == "vn") {
      if (auto r = numbers(3, "3 numbers"); !r) return r;
      ++n.vn;
    } else if (command == "f" || command == "l" || command == "p") {
      const std::size_t vertices = words.size() - 1;
      const std::size_t minimum = command == "f" ? 3 : 1;
      if (vertices < minimum) {
        return fail(ErrorCode::invalid_input,
                    fmt::format("{}: {}: {} vertices, expected at least {}", where(), command,
                                vertices, minimum));
      }
      if (vertices > static_cast<std::size_t>(kMaxObjFaceVertices)) {
        return fail(ErrorCode::limit_exceeded,
                    fmt::format("{}: {}: {} vertices, over the limit of {}", where(), command,
                                vertices, kMaxObjFaceVertices));
      }
      for (std::size_t k = 1; k < words.size(); ++k)
        if (auto r = check_reference(words[k], n, where(), command); !r) return r;
      if (command == "f") {
        triangles += vertices - 2;
        if (triangles > kMaxObjTriangles) {
          return fail(ErrorCode::limit_exceeded,
                      fmt::format("{}: more than {} triangles", where(), kMaxObjTriangles));
        }
      }
    }
  }
  return {};
}

// ---------------------------------------------------------------------------------------
// MTL files, read through our reader: no paths outside the OBJ's folder, a size limit.

class MtlReader final : public tinyobj::MaterialReader {
 public:
  explicit MtlReader(fs::path dir) : m_dir(std::move(dir)) {}

  bool operator()(const std::string& name, std::vector<tinyobj::material_t>* materials,
                  std::map<std::string, int>* material_map, std::string* warn,
                  std::string* err) override {
    const fs::path rel(name);
    bool escapes = rel.is_absolute() || rel.has_root_name();
    for (const auto& part : rel)
      if (part == "..") escapes = true;
    if (escapes) {
      if (m_error.empty())
        m_error = fmt::format("mtllib \"{}\": path leaves the OBJ's folder", name);
      return false;
    }
    const fs::path file = m_dir / rel;
    std::error_code ec;
    if (!fs::is_regular_file(file, ec)) {
      if (warn) *warn += fmt::format("material file {} not found\n", file.string());
      return false;
    }
    const auto size = fs::file_size(file, ec);
    if (ec || size > kMaxMtlBytes) {
      if (m_error.empty())
        m_error = fmt::format("{}: larger than {} bytes", file.string(), kMaxMtlBytes);
      return false;
    }
    std::ifstream in(file, std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    if (!in) {
      if (m_error.empty()) m_error = fmt::format("{}: cannot read", file.string());
      return false;
    }
    const std::string contents = text.str();
    if (contents.find('\0') != std::string::npos) {
      if (m_error.empty()) m_error = fmt::format("{}: contains a NUL byte", file.string());
      return false;
    }
    std::istringstream stream(contents);
    tinyobj::LoadMtl(material_map, materials, &stream, warn, err);
    m_files.push_back(file.string());
    return true;
  }

  const std::string& error() const { return m_error; }
  const std::vector<std::string>& files() const { return m_files; }

 private:
  fs::path m_dir;
  std::string m_error;
  std::vector<std::string> m_files;
};

// ---------------------------------------------------------------------------------------
// Materials

std::string identifier(std::string_view raw, std::string_view fallback) {
  std::string s(raw);
  for (char& c : s)
    if (static_cast<unsigned char>(c) <= ' ' || c == 0x7f) c = '_';
  if (s.empty()) s = fallback;
  if (s == "void") s = "void_";  // "void" means "no modifier" in Radiance
  return s;
}

double clamp01(double v) { return std::clamp(v, 0.0, 1.0); }

Expected<RadObject> to_radiance(const tinyobj::material_t& m, const SourceLocation& where) {
  const std::string name = identifier(m.name, "unnamed_material");
  const auto vec = [](const tinyobj::real_t* v) {
    return std::array<double, 3>{double(v[0]), double(v[1]), double(v[2])};
  };
  const auto kd = vec(m.diffuse), ks = vec(m.specular), ke = vec(m.emission),
             tf = vec(m.transmittance);
  for (double v : {kd[0], kd[1], kd[2], ks[0], ks[1], ks[2], ke[0], ke[1], ke[2], tf[0], tf[1],
                   tf[2], double(m.shininess), double(m.ior), double(m.dissolve)}) {
    if (!std::isfinite(v)) {
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: material \"{}\": a value is not finite", to_string(where),
                              m.name));
    }
  }
  const auto max3 = [](const std::array<double, 3>& a) { return std::max({a[0], a[1], a[2]}); };
  const auto mean3 = [](const std::array<double, 3>& a) { return (a[0] + a[1] + a[2]) / 3; };
  const auto clamp3 = [](std::array<double, 3> a) {
    for (double& v : a) v = clamp01(v);
    return a;
  };

  RadObject o;
  o.modifier_name = "void";
  o.name = name;
  o.where = where;
  const std::array<double, 3> d = clamp3(kd), s = clamp3(ks);
  const bool transparent = m.dissolve < 1 || m.illum == 4 || m.illum == 6 || m.illum == 7;
  const bool mirror_like = (m.illum == 3 || m.illum == 5) && max3(s) > 0;
  if (max3(ke) > 0) {
    o.type = "light";
    o.reals = {std::max(ke[0], 0.0), std::max(ke[1], 0.0), std::max(ke[2], 0.0)};
  } else if (transparent) {
    const std::array<double, 3> t = max3(tf) > 0 ? clamp3(tf) : std::array<double, 3>{1, 1, 1};
    if (m.ior > 1 + 1e-6) {
      o.type = "dielectric";
      o.reals = {t[0], t[1], t[2], double(m.ior), 0.0};
    } else {
      o.type = "glass";
      o.reals = {t[0], t[1], t[2]};
    }
  } else if (mirror_like) {
    if (max3(d) <= 0) {
      o.type = "mirror";
      o.reals = {s[0], s[1], s[2]};
    } else {
      const std::array<double, 3> c = clamp3({d[0] + s[0], d[1] + s[1], d[2] + s[2]});
      const double total = mean3(c);
      o.type = "metal";
      o.reals = {c[0], c[1], c[2], total > 0 ? clamp01(mean3(s) / total) : 0.0, 0.0};
    }
  } else {
    const double spec = clamp01(mean3(s));
    const double ns = std::max(double(m.shininess), 0.0);
    o.type = "plastic";
    o.reals = {d[0], d[1], d[2], spec, spec > 0 ? clamp01(std::sqrt(2.0 / (ns + 2.0))) : 0.0};
  }
  return o;
}

RadObject default_material(const SourceLocation& where) {
  RadObject o;
  o.modifier_name = "void";
  o.type = "plastic";
  o.name = kDefaultMaterial;
  o.reals = {0.5, 0.5, 0.5, 0, 0};
  o.where = where;
  return o;
}

void log_warnings(const std::string& name, const std::string& warn) {
  constexpr int kMaxLines = 5;
  std::istringstream lines(warn);
  std::string line;
  int total = 0;
  while (std::getline(lines, line)) {
    if (line.empty()) continue;
    if (++total <= kMaxLines) logger()->warn("{}: {}", name, line);
  }
  if (total > kMaxLines) logger()->warn("{}: {} more warnings", name, total - kMaxLines);
}

}  // namespace

Expected<SceneDescription> load_obj_text(std::string_view obj, std::string_view mtl_dir,
                                         std::string_view source_name) {
  const std::string name(source_name);
  if (obj.size() > kMaxObjBytes) {
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: larger than {} bytes", name, kMaxObjBytes));
  }
  if (auto checked = check_obj_text(obj, name); !checked) return unexpected(checked.error());

  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
  std::string warn, err;
  std::optional<MtlReader> reader;
  if (!mtl_dir.empty()) reader.emplace(fs::path(mtl_dir));
  bool ok = false;
  try {
    std::istringstream stream{std::string(obj)};
    ok = tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, &stream,
                          reader ? &*reader : nullptr, /*triangulate=*/true,
                          /*default_vcols_fallback=*/false);
  } catch (const std::exception& e) {
    return fail(ErrorCode::internal, fmt::format("{}: tinyobjloader failed: {}", name, e.what()));
  }
  if (reader && !reader->error().empty())
    return fail(ErrorCode::invalid_input, fmt::format("{}: {}", name, reader->error()));
  if (!ok) {
    std::string e = err.empty() ? std::string("cannot parse") : err;
    std::replace(e.begin(), e.end(), '\n', ' ');
    while (!e.empty() && e.back() == ' ') e.pop_back();
    return fail(ErrorCode::invalid_input, fmt::format("{}: {}", name, e));
  }
  if (!warn.empty()) log_warnings(name, warn);

  SceneDescription scene;
  scene.files_read.push_back(name);
  if (reader)
    for (const auto& f : reader->files()) scene.files_read.push_back(f);
  const SourceLocation where{name, 0, {}};

  // Materials first, in MTL order; then the default if any face has none.
  std::vector<std::int32_t> material_object(materials.size(), -1);
  for (std::size_t m = 0; m < materials.size(); ++m) {
    auto object = to_radiance(materials[m], where);
    if (!object) return unexpected(object.error());
    material_object[m] = static_cast<std::int32_t>(scene.objects.size());
    scene.objects.push_back(std::move(*object));
  }
  std::int32_t default_object = -1;
  const auto material_for = [&](int id) {
    if (id >= 0 && static_cast<std::size_t>(id) < material_object.size())
      return material_object[static_cast<std::size_t>(id)];
    if (default_object < 0) {
      default_object = static_cast<std::int32_t>(scene.objects.size());
      scene.objects.push_back(default_material(where));
    }
    return default_object;
  };

  const std::size_t vertex_count = attrib.vertices.size() / 3;
  std::size_t degenerate = 0;
  for (const tinyobj::shape_t& shape : shapes) {
    const std::string base = identifier(shape.name, "obj");
    std::size_t offset = 0, triangle = 0;
    for (std::size_t f = 0; f < shape.mesh.num_face_vertices.size(); ++f) {
      const std::size_t fv = shape.mesh.num_face_vertices[f];
      if (offset + fv > shape.mesh.indices.size()) break;
      if (fv != 3) {
        offset += fv;
        continue;
      }
      std::array<Vec3d, 3> p;
      bool valid = true;
      for (std::size_t k = 0; k < 3; ++k) {
        const int vi = shape.mesh.indices[offset + k].vertex_index;
        if (vi < 0 || static_cast<std::size_t>(vi) >= vertex_count) {
          valid = false;
          break;
        }
        const tinyobj::real_t* v = &attrib.vertices[3 * static_cast<std::size_t>(vi)];
        p[k] = Vec3d{double(v[0]), double(v[1]), double(v[2])};
      }
      offset += 3;
      if (!valid) {
        return fail(ErrorCode::internal,
                    fmt::format("{}: tinyobjloader produced a vertex index out of range", name));
      }
      if (length_squared(cross(p[1] - p[0], p[2] - p[0])) == 0.0) {
        ++degenerate;
        continue;
      }
      const int id = f < shape.mesh.material_ids.size() ? shape.mesh.material_ids[f] : -1;
      const std::int32_t modifier = material_for(id);
      RadObject poly;
      poly.modifier_name = scene.objects[static_cast<std::size_t>(modifier)].name;
      poly.modifier = modifier;
      poly.type = "polygon";
      poly.name = fmt::format("{}.{}", base, triangle++);
      poly.reals = {p[0].x, p[0].y, p[0].z, p[1].x, p[1].y, p[1].z, p[2].x, p[2].y, p[2].z};
      poly.where = where;
      scene.objects.push_back(std::move(poly));
    }
  }
  if (degenerate > 0)
    logger()->warn("{}: skipped {} triangles of zero area", name, degenerate);
  return scene;
}

Expected<SceneDescription> load_obj(const fs::path& obj_file) {
  const std::string name = obj_file.string();
  std::error_code ec;
  if (!fs::exists(obj_file, ec))
    return fail(ErrorCode::not_found, fmt::format("{}: no such OBJ file", name));
  const auto size = fs::file_size(obj_file, ec);
  if (ec) return fail(ErrorCode::io, fmt::format("{}: cannot read: {}", name, ec.message()));
  if (size > kMaxObjBytes) {
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: {} bytes, over the limit of {}", name, size, kMaxObjBytes));
  }
  std::ifstream in(obj_file, std::ios::binary);
  if (!in) return fail(ErrorCode::io, fmt::format("{}: cannot open", name));
  std::string text(size, '\0');
  in.read(text.data(), static_cast<std::streamsize>(size));
  if (in.gcount() != static_cast<std::streamsize>(size))
    return fail(ErrorCode::io, fmt::format("{}: read error", name));
  const fs::path dir = obj_file.parent_path().empty() ? fs::path(".") : obj_file.parent_path();
  return load_obj_text(text, dir.string(), name);
}

}  // namespace rod
