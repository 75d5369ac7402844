#include "rod/scene/object_types.h"

#include <array>
#include <cmath>

#include <fmt/format.h>

#include "rod/math/vec.h"
#include "rod/scene/xform_command.h"

namespace rod {
namespace {

using C = ObjectClass;

// Flags written as Radiance's otypes.h writes them: F function, D data, I picture, E text,
// L light, V volume.
constexpr ObjectType type(std::string_view name, C cls, std::string_view flags = {}) {
  ObjectType t{name, cls};
  for (const char f : flags) {
    if (f == 'F') t.function = true;
    if (f == 'D') t.data = true;
    if (f == 'I') t.picture = true;
    if (f == 'E') t.text = true;
    if (f == 'L') t.light = true;
    if (f == 'V') t.volume = true;
  }
  return t;
}

// Every type of Radiance 6 (otypes.h INIT_OTYPE), in its order.
constexpr std::array kTypes{
    type("polygon", C::surface),       type("cone", C::surface),
    type("sphere", C::surface),        type("texfunc", C::texture, "F"),
    type("ring", C::surface),          type("cylinder", C::surface),
    type("instance", C::surface, "V"), type("cup", C::surface),
    type("bubble", C::surface),        type("tube", C::surface),
    type("mesh", C::surface, "V"),     type("alias", C::alias),
    type("plastic", C::material),      type("metal", C::material),
    type("glass", C::material),        type("trans", C::material),
    type("dielectric", C::material),   type("plastic2", C::material, "F"),
    type("metal2", C::material, "F"),  type("trans2", C::material, "F"),
    type("interface", C::material),    type("plasfunc", C::material, "F"),
    type("metfunc", C::material, "F"), type("brightfunc", C::pattern, "F"),
    type("brightdata", C::pattern, "DF"), type("brighttext", C::pattern, "E"),
    type("colorpict", C::pattern, "IF"),  type("glow", C::material, "L"),
    type("source", C::surface),        type("light", C::material, "L"),
    type("illum", C::material, "L"),   type("spotlight", C::material, "L"),
    type("mist", C::material),         type("mirror", C::material),
    type("transfunc", C::material, "F"), type("BRTDfunc", C::material, "F"),
    type("BSDF", C::material, "DF"),   type("aBSDF", C::material, "DF"),
    type("WGMDfunc", C::material, "F"), type("plasdata", C::material, "DF"),
    type("metdata", C::material, "DF"), type("transdata", C::material, "DF"),
    type("colorfunc", C::pattern, "F"), type("antimatter", C::material),
    type("colordata", C::pattern, "DF"), type("colortext", C::pattern, "E"),
    type("texdata", C::texture, "DF"),  type("mixfunc", C::mixture, "F"),
    type("mixdata", C::mixture, "DF"),  type("mixtext", C::mixture, "E"),
    type("mixpict", C::mixture, "IF"),  type("prism1", C::material, "F"),
    type("prism2", C::material, "F"),   type("ashik2", C::material, "F"),
    type("spectrum", C::pattern),       type("specfile", C::pattern, "D"),
    type("specfunc", C::pattern, "F"),  type("specdata", C::pattern, "DF"),
    type("specpict", C::pattern, "IF"),
};

struct NamedCounts {
  std::string_view type;
  ArgumentCounts counts;
};

// Reference manual counts; spotlight, interface, mist and the text types are the counts
// that xform.c needs before it rewrites their reals.
constexpr std::array kCounts{
    NamedCounts{"polygon", {0, 0, 9, -1, 3}},   NamedCounts{"sphere", {0, 0, 4, 4, 1}},
    NamedCounts{"bubble", {0, 0, 4, 4, 1}},     NamedCounts{"cone", {0, 0, 8, 8, 1}},
    NamedCounts{"cup", {0, 0, 8, 8, 1}},        NamedCounts{"cylinder", {0, 0, 7, 7, 1}},
    NamedCounts{"tube", {0, 0, 7, 7, 1}},       NamedCounts{"ring", {0, 0, 8, 8, 1}},
    NamedCounts{"source", {0, 0, 4, 4, 1}},     NamedCounts{"plastic", {0, 0, 5, 5, 1}},
    NamedCounts{"metal", {0, 0, 5, 5, 1}},      NamedCounts{"trans", {0, 0, 7, 7, 1}},
    NamedCounts{"mirror", {0, 1, 3, 3, 1}},     NamedCounts{"glass", {0, 0, 3, 4, 1}},
    NamedCounts{"dielectric", {0, 0, 5, 5, 1}}, NamedCounts{"interface", {0, 0, 8, 8, 1}},
    NamedCounts{"light", {0, 0, 3, 3, 1}},      NamedCounts{"glow", {0, 0, 4, 4, 1}},
    NamedCounts{"illum", {0, 1, 3, 3, 1}},      NamedCounts{"spotlight", {0, 0, 7, 7, 1}},
    NamedCounts{"mist", {0, -1, 0, 7, 1}},      NamedCounts{"brighttext", {0, -1, 9, -1, 1}},
    NamedCounts{"colortext", {0, -1, 9, -1, 1}}, NamedCounts{"mixtext", {0, -1, 9, -1, 1}},
    NamedCounts{"instance", {1, -1, 0, 0, 1}},  NamedCounts{"mesh", {1, -1, 0, 0, 1}},
};

// Radiance's FTINY for double precision (src/common/fvect.h).
constexpr double kTiny = 1e-6;

std::string plural(std::size_t n, std::string_view what) {
  return fmt::format("{} {} argument{}", n, what, n == 1 ? "" : "s");
}

std::string expected_range(int lo, int hi, int multiple) {
  if (multiple > 1) return fmt::format("a multiple of {}, at least {}", multiple, lo);
  if (hi < 0) return fmt::format("at least {}", lo);
  if (lo == hi) return fmt::format("{}", lo);
  if (hi == lo + 1) return fmt::format("{} or {}", lo, hi);
  return fmt::format("{} to {}", lo, hi);
}

double length3(const std::vector<double>& r, std::size_t at) {
  return std::sqrt(r[at] * r[at] + r[at + 1] * r[at + 1] + r[at + 2] * r[at + 2]);
}

// Radiance's sign with a dead zone (cone.c): -1, 0 or 1.
int tiny_sign(double v) { return v < -kTiny ? -1 : (v > kTiny ? 1 : 0); }

}  // namespace

const ObjectType* find_object_type(std::string_view word) {
  for (const auto& t : kTypes)
    if (t.name == word) return &t;
  return nullptr;
}

Expected<ObjectClass> classify_object_type(std::string_view word) {
  if (const ObjectType* t = find_object_type(word)) return t->cls;
  return fail(ErrorCode::invalid_input,
              fmt::format("\"{}\" is not a Radiance object type, expected a surface (polygon, "
                          "sphere, ...), a material (plastic, ...), a pattern, a texture, a "
                          "mixture or alias",
                          word));
}

std::string_view to_string(ObjectClass cls) {
  switch (cls) {
    case C::surface: return "surface";
    case C::material: return "material";
    case C::pattern: return "pattern";
    case C::texture: return "texture";
    case C::mixture: return "mixture";
    case C::alias: return "alias";
  }
  return "surface";
}

const ArgumentCounts* expected_arguments(std::string_view type) {
  for (const auto& c : kCounts)
    if (c.type == type) return &c.counts;
  return nullptr;
}

std::string describe(const RadObject& obj) {
  return fmt::format("{}: {} \"{}\"", to_string(obj.where), obj.type, obj.name);
}

tl::unexpected<Error> object_error(const RadObject& obj, std::string_view what, ErrorCode code) {
  std::string message = describe(obj) + ": " + std::string(what);
  if (!obj.where.via.empty()) message += " (" + obj.where.via + ")";
  return fail(code, std::move(message));
}

Expected<void> check_arguments(const RadObject& obj) {
  if (!obj.integers.empty())
    return object_error(obj, plural(obj.integers.size(), "integer") + ", expected 0");
  const ArgumentCounts* c = expected_arguments(obj.type);
  if (c == nullptr) return {};
  const auto ns = obj.strings.size();
  if (int(ns) < c->min_strings || (c->max_strings >= 0 && int(ns) > c->max_strings))
    return object_error(obj, plural(ns, "string") + ", expected " +
                                 expected_range(c->min_strings, c->max_strings, 1));
  const auto nr = obj.reals.size();
  if (int(nr) < c->min_reals || (c->max_reals >= 0 && int(nr) > c->max_reals) ||
      nr % std::size_t(c->real_multiple) != 0)
    return object_error(obj, plural(nr, "real") + ", expected " +
                                 expected_range(c->min_reals, c->max_reals, c->real_multiple));
  if (obj.type == "instance" || obj.type == "mesh") {
    // getinstance(), getmeshinst(): the words after the file name are one transform.
    XfTransform xf;
    const std::span<const std::string> words(obj.strings.begin() + 1, obj.strings.end());
    auto used = parse_xf(words, xf);
    if (!used) return object_error(obj, used.error().message, used.error().code);
    if (*used != words.size())
      return object_error(obj, fmt::format("bad transform at \"{}\"", words[*used]));
  }
  if (obj.type == "source") {
    if (length3(obj.reals, 0) == 0.0)
      return object_error(obj, "direction 0 0 0, expected a non-zero vector");
    if (obj.reals[3] * kPiD / 360.0 <= kTiny)
      return object_error(obj, fmt::format("angle {:g} degrees, expected more than 0",
                                           obj.reals[3]));
  }
  return {};
}

GeometryVerdict check_geometry(RadObject& obj, std::string& warning) {
  warning.clear();
  auto& r = obj.reals;
  const std::string& t = obj.type;
  if (t == "sphere" || t == "bubble") {
    if (r[3] < -kTiny) {
      warning = fmt::format("negative radius {:g}: made a {}", r[3], t == "sphere" ? "bubble" : "sphere");
      obj.type = t == "sphere" ? "bubble" : "sphere";
      r[3] = -r[3];
    } else if (r[3] <= kTiny) {
      warning = fmt::format("radius {:g}, expected more than 0; skipped", r[3]);
      return GeometryVerdict::drop;
    }
    return GeometryVerdict::keep;
  }
  if (t == "cylinder" || t == "tube") {
    if (r[6] < -kTiny) {
      warning = fmt::format("negative radius {:g}: made a {}", r[6], t == "cylinder" ? "tube" : "cylinder");
      obj.type = t == "cylinder" ? "tube" : "cylinder";
      r[6] = -r[6];
    } else if (r[6] <= kTiny) {
      warning = fmt::format("radius {:g}, expected more than 0; skipped", r[6]);
      return GeometryVerdict::drop;
    }
  } else if (t == "cone" || t == "cup" || t == "ring") {
    const int s0 = tiny_sign(r[6]), s1 = tiny_sign(r[7]);
    if (s0 + s1 == 0 || (t == "ring" && (s0 < 0 || s1 < 0))) {
      warning = fmt::format("illegal radii {:g} {:g}; skipped", r[6], r[7]);
      return GeometryVerdict::drop;
    }
    if (s0 < 0 || s1 < 0) {
      warning = fmt::format("negative radii {:g} {:g}: made a {}", r[6], r[7], t == "cone" ? "cup" : "cone");
      obj.type = t == "cone" ? "cup" : "cone";
    }
    r[6] *= s0;
    r[7] *= s1;
    if (t == "ring") {
      if (std::fabs(r[7] - r[6]) <= kTiny) {
        warning = fmt::format("illegal radii {:g} {:g}; skipped", r[6], r[7]);
        return GeometryVerdict::drop;
      }
      if (r[6] > r[7]) std::swap(r[6], r[7]);
    }
  } else {
    return GeometryVerdict::keep;
  }
  // The axis (cone, cylinder) or normal (ring) must have a direction.
  const double axis = t == "ring" ? length3(r, 3)
                                  : std::sqrt((r[3] - r[0]) * (r[3] - r[0]) +
                                              (r[4] - r[1]) * (r[4] - r[1]) +
                                              (r[5] - r[2]) * (r[5] - r[2]));
  if (axis == 0.0) {
    warning = t == "ring" ? "zero normal; skipped" : "zero-length axis; skipped";
    return GeometryVerdict::drop;
  }
  return GeometryVerdict::keep;
}

PatternFileSlots pattern_file_slots(std::string_view type) {
  constexpr std::size_t none = std::string::npos;
  if (type == "brightfunc") return {none, 1};
  if (type == "brighttext" || type == "colortext") return {0, 1};  // fontfile textfile|. words..
  if (type == "mixtext") return {2, 3};                            // foreground background fontfile ..
  if (type == "brightdata") return {1, 2};   // func datafile funcfile x1 .. xN
  if (type == "colorpict") return {3, 4};    // rfunc gfunc bfunc picture funcfile u v
  if (type == "mixdata") return {3, 4};      // foreground background func datafile funcfile x1 ..
  if (type == "colordata" || type == "texdata") return {3, 6, 3};  // 3 functions, 3 data files, funcfile x1 ..
  if (type == "prism1") return {none, 4};    // coef dx dy dz funcfile
  if (type == "prism2") return {none, 8};    // coef1 dx1 dy1 dz1 coef2 dx2 dy2 dz2 funcfile
  if (type == "mixpict") return {3, 4};      // foreground background func picture funcfile u v
  if (type == "BSDF") return {1, 5};         // thickness xmlfile ux uy uz funcfile
  if (type == "aBSDF") return {0, 4};        // xmlfile ux uy uz funcfile
  if (type == "plasfunc" || type == "metfunc" || type == "transfunc") return {none, 1};  // func funcfile
  if (is_brdf_data_material(type)) return {1, 2};  // func datafile funcfile x1 .. xN
  if (type == "BRTDfunc") return {none, 9};  // 6 expressions, 3 functions, funcfile
  return {none, 3};  // colorfunc, texfunc; mixfunc (fore back vname funcfile); plastic2 .. ashik2 (ux uy uz funcfile)
}

std::vector<std::string> pattern_file_names(const RadObject& o) {
  const PatternFileSlots slots = pattern_file_slots(o.type);
  std::vector<std::string> names;
  for (std::size_t k = 0; k < slots.data_count && slots.data != std::string::npos; ++k)
    if (slots.data + k < o.strings.size()) names.push_back(o.strings[slots.data + k]);
  if (slots.function < o.strings.size()) names.push_back(o.strings[slots.function]);
  return names;
}

Expected<void> for_each_evaluated_pattern(const SceneDescription& desc,
                                          const std::function<Expected<void>(const RadObject&)>& visit) {
  auto scan = [&](const std::vector<RadObject>& objects) -> Expected<void> {
    for (const RadObject& o : objects)
      if (is_evaluated_pattern(o.type) || is_evaluated_mixture(o.type) || is_evaluated_prism(o.type) ||
          is_oriented_material(o.type) || is_bsdf_material(o.type) || is_brdf_function_material(o.type))
        if (auto ok = visit(o); !ok) return ok;
    return {};
  };
  if (auto ok = scan(desc.objects); !ok) return ok;
  for (const Prototype& p : desc.prototypes)
    if (auto ok = scan(p.objects); !ok) return ok;
  return {};
}

}  // namespace rod
