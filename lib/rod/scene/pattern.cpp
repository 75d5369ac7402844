#include "rod/scene/pattern.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <fstream>
#include <iterator>

#include <fmt/format.h>

#include "rod/core/log.h"
#include "rod/image/radiance_picture.h"
#include "rod/scene/object_types.h"
#include "rod/scene/xform_command.h"

namespace rod {

const char* const kCalPrelude = R"cal(
{ RoD's stand-in for rayinit.cal: the names the reference manual lists for function files }
AC = arg(0);
A1 = arg(1); A2 = arg(2); A3 = arg(3); A4 = arg(4); A5 = arg(5);
A6 = arg(6); A7 = arg(7); A8 = arg(8); A9 = arg(9); A10 = arg(10);
PI : 3.14159265358979323846;
DEGREE : PI/180;
FTINY : 1e-7;
bound(lo, x, hi) : if(lo - x, lo, if(x - hi, hi, x));
Acos(x) : acos(bound(-1, x, 1));
Asin(x) : asin(bound(-1, x, 1));
Atan2(y, x) : if(x*x + y*y, atan2(y, x), 0);
Exp(x) : if(-x - 100, 0, exp(x));
Sqrt(x) : if(x, sqrt(x), 0);
and(a, b) : if(a, b, a);
or(a, b) : if(a, a, b);
not(a) : if(a, -1, 1);
xor(a, b) : if(a, not(b), b);
abs(x) : if(x, x, -x);
sgn(x) : if(x, 1, if(-x, -1, 0));
sq(x) : x*x;
inside(lo, x, hi) : and(x - lo, hi - x);
frac(x) : x - floor(x);
mod(n, d) : n - floor(n/d)*d;
tri(n, d) : abs(d - mod(n - d, 2*d));
linterp(t, a, b) : (1 - t)*a + t*b;
noop(v) : v;
clip(v) : bound(0, v, 1);
noneg(v) : max(v, 0);
red(r, g, b) : max(r, 0);
green(r, g, b) : max(g, 0);
blue(r, g, b) : max(b, 0);
grey(r, g, b) : noneg(.265074126*r + .670114631*g + .064811243*b);
clip_r(r, g, b) : bound(0, r, 1);
clip_g(r, g, b) : bound(0, g, 1);
clip_b(r, g, b) : bound(0, b, 1);
clipgrey(r, g, b) : min(grey(r, g, b), 1);
D(i) = select(i, Dx, Dy, Dz);
N(i) = select(i, Nx, Ny, Nz);
P(i) = select(i, Px, Py, Pz);
dot(u, v) : u(1)*v(1) + u(2)*v(2) + u(3)*v(3);
{ The *func and *data materials' local frame: z the perturbed normal, x the up vector that
  the last three real arguments give, made perpendicular to it, y = z cross x; Ldx, Ldy,
  Ldz a direction away from the surface in it, Idx, Idy, Idz the incident ray's reverse. }
rod`upx = arg(AC-2); rod`upy = arg(AC-1); rod`upz = arg(AC);
rod`yx = rod`upy*NzP - rod`upz*NyP;
rod`yy = rod`upz*NxP - rod`upx*NzP;
rod`yz = rod`upx*NyP - rod`upy*NxP;
rod`ylen = sqrt(rod`yx*rod`yx + rod`yy*rod`yy + rod`yz*rod`yz);
rod`xx = (NyP*rod`yz - NzP*rod`yy)/rod`ylen;
rod`xy = (NzP*rod`yx - NxP*rod`yz)/rod`ylen;
rod`xz = (NxP*rod`yy - NyP*rod`yx)/rod`ylen;
Ldx(dx, dy, dz) = dx*rod`xx + dy*rod`xy + dz*rod`xz;
Ldy(dx, dy, dz) = (dx*rod`yx + dy*rod`yy + dz*rod`yz)/rod`ylen;
Ldz(dx, dy, dz) = dx*NxP + dy*NyP + dz*NzP;
Idx = Ldx(-Dx, -Dy, -Dz);
Idy = Ldy(-Dx, -Dy, -Dz);
Idz = RdotP;
)cal";

namespace {

/// The inverse of a transform that xf() builds (rotations, uniform scale, mirrors and
/// translations): its linear part is s R, so the inverse's is R^T / s = L^T / s^2.
Transform inverse_similarity(const Transform& t) {
  const double s = t.scale_factor();
  Transform inv;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) inv.m[std::size_t(r)][std::size_t(c)] = t.m[std::size_t(c)][std::size_t(r)] / (s * s);
  for (int r = 0; r < 3; ++r) {
    double v = 0;
    for (int c = 0; c < 3; ++c) v -= inv.m[std::size_t(r)][std::size_t(c)] * t.m[std::size_t(c)][3];
    inv.m[std::size_t(r)][3] = v;
  }
  return inv;
}

Vec3d unit(const Vec3d& v) {
  const double len = std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
  return len > 0 ? Vec3d{v.x / len, v.y / len, v.z / len} : v;
}

}  // namespace

Expected<std::string> found_file(const PatternSet::FileMap& files, const RadObject& o, const std::string& name,
                                 std::string_view what) {
  const auto found = files.find(name);
  if (found == files.end())
    return fail(ErrorCode::not_found,
                fmt::format("{}: {} \"{}\" not found on the search path (RAYPATH)", describe(o), what, name));
  return found->second;
}

Expected<std::string> read_whole(const std::filesystem::path& path, std::string_view what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return fail(ErrorCode::not_found, fmt::format("{}: cannot read {} file", path.string(), what));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return fail(ErrorCode::io, fmt::format("{}: cannot read {} file", path.string(), what));
  return text;
}

Expected<void> PatternSet::load_file(const std::string& name, const std::filesystem::path& path) {
  // rayinit.cal is global; every other file has a context of its own, named after the
  // file as the pattern writes it: two spellings of one file are two contexts.
  const std::string context = name == "rayinit.cal" ? "" : CalProgram::context_of(name);
  const std::string key = path.string() + '\n' + context;
  if (std::find(m_loaded.begin(), m_loaded.end(), key) != m_loaded.end()) return {};
  auto text = read_whole(path, "function");
  if (!text) return unexpected(text.error());
  if (auto ok = m_program.load(*text, name, context); !ok) return ok;
  m_loaded.push_back(key);
  return {};
}

Expected<void> PatternSet::load_prelude(const FileMap& files) {
  if (m_prelude_loaded) return {};
  // Radiance reads rayinit.cal before any function file; RoD's own stand-in when the
  // search path has none.
  m_prelude_loaded = true;
  if (auto it = files.find("rayinit.cal"); it != files.end()) return load_file("rayinit.cal", it->second);
  return m_program.load(kCalPrelude, "(RoD's rayinit.cal)");
}

Expected<std::string> PatternSet::set_frame(Pattern& p, const RadObject& o, std::size_t file_at, std::size_t words_at,
                                            const FileMap& files) {
  const std::string& file = o.strings[file_at];
  const std::string context = file == "." ? std::string() : CalProgram::context_of(file);
  if (file != ".") {
    auto found = found_file(files, o, file, "function file");
    if (!found) return unexpected(found.error());
    if (auto ok = load_file(file, *found); !ok) return unexpected(ok.error());
  }
  const std::span<const std::string> words(o.strings.data() + words_at, o.strings.size() - words_at);
  XfTransform xf;
  auto used = parse_xf(words, xf);
  if (!used) return fail(ErrorCode::invalid_input, describe(o) + ": " + used.error().message);
  if (*used != words.size())
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: \"{}\" is not a transform (after the function file)", describe(o), words[*used]));
  p.from_world = inverse_similarity(xf.xfm);
  p.identity = p.from_world.is_identity();
  p.to_world = xf.xfm;
  p.scale = 1 / xf.xfm.scale_factor();
  // What the ray variables hold for every ray: S, the world origin and axes (Tx.., I J K)
  // in the pattern's frame.
  p.frame.S = p.scale;
  const Vec3d origin = p.from_world.point(Vec3d{0, 0, 0});
  p.frame.origin[0] = origin.x, p.frame.origin[1] = origin.y, p.frame.origin[2] = origin.z;
  const Vec3d axes[3] = {unit(p.from_world.vector(Vec3d{1, 0, 0})), unit(p.from_world.vector(Vec3d{0, 1, 0})),
                         unit(p.from_world.vector(Vec3d{0, 0, 1}))};
  for (int a = 0; a < 3; ++a) {
    p.frame.axes[a][0] = axes[a].x;
    p.frame.axes[a][1] = axes[a].y;
    p.frame.axes[a][2] = axes[a].z;
  }
  p.args = o.reals;
  return context;
}

Expected<std::int32_t> PatternSet::define_in(const RadObject& o, const std::string& context, const std::string& name,
                                             const std::string& params, const std::string& body) {
  // Each expression argument (a variable's name at its simplest) becomes a definition of its
  // own, parsed in the function file's context and linked with the files.
  // In parentheses: the string is one expression, not statements that could redefine names.
  if (auto ok = m_program.load(fmt::format("{}`{} = ({});", name, params, body), to_string(o.where), context); !ok)
    return fail(ErrorCode::invalid_input, fmt::format("{}: \"{}\": {}", describe(o), body, ok.error().message));
  return m_program.find(name);
}

Expected<std::uint32_t> PatternSet::add(const RadObject& o, const FileMap& files) {
  if (o.type == "brighttext" || o.type == "colortext" || o.type == "mixtext") return add_text(o, files);
  if (auto ok = load_prelude(files); !ok) return unexpected(ok.error());
  Pattern p;
  p.label = describe(o);
  // Where the string arguments are: `exprs` expressions from `first`, the function file at
  // `file_at`, the transform words after them. A mixture's coefficient is the pattern its
  // arguments after the two modifiers make: mixfunc's a brightfunc, mixdata's a
  // brightdata, mixpict's a colorpict whose three functions are its one.
  const PatternFileSlots slots = pattern_file_slots(o.type);
  const std::size_t file_at = slots.function;
  const std::size_t shift = is_evaluated_mixture(o.type) ? 2 : 0;  // past foreground, background
  if (o.strings.size() < shift)
    return fail(ErrorCode::invalid_input, fmt::format("{}: {} string arguments, expected at least 2 modifiers",
                                                      describe(o), o.strings.size()));
  const std::string_view type = o.type == "mixfunc" ? "brightfunc"
                                : o.type == "mixdata" ? "brightdata"
                                : o.type == "mixpict" ? "colorpict"
                                                      : std::string_view(o.type);
  std::size_t exprs = 0, first = shift;  // expression arguments: how many, from where
  if (type == "brightfunc") {
    p.kind = PatternKind::brightfunc;
    exprs = 1;
  } else if (type == "colorfunc" || type == "texfunc") {
    p.kind = type == "colorfunc" ? PatternKind::colorfunc : PatternKind::texfunc;
    exprs = 3;
  } else if (type == "brightdata") {  // func datafile funcfile x1 .. xN
    p.kind = PatternKind::brightdata;
    if (o.strings.size() <= file_at)
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: {} string arguments, expected at least {} (function, data file, function file)",
                              describe(o), o.strings.size(), file_at + 1));
    auto loaded = load_grid(files, o, o.strings[slots.data]);
    if (!loaded) return unexpected(loaded.error());
    p.grid = *loaded;
    exprs = m_grids[std::size_t(p.grid)].second.dimensions(), first = file_at + 1;
  } else if (type == "colordata" || type == "texdata") {  // 3 functions, 3 data files, funcfile x1 .. xN
    p.kind = type == "colordata" ? PatternKind::colordata : PatternKind::texdata;
    if (o.strings.size() <= file_at)
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: {} string arguments, expected at least 7 (three functions, three data files, "
                              "function file)", describe(o), o.strings.size()));
    for (std::size_t c = 0; c < 3; ++c) {
      auto loaded = load_grid(files, o, o.strings[slots.data + c]);
      if (!loaded) return unexpected(loaded.error());
      p.grids[c] = *loaded;
    }
    const std::size_t dims = m_grids[std::size_t(p.grids[0])].second.dimensions();
    for (std::size_t c = 1; c < 3; ++c)
      if (m_grids[std::size_t(p.grids[c])].second.dimensions() != dims)
        return fail(ErrorCode::invalid_input,
                    fmt::format("{}: data files \"{}\" and \"{}\" have {} and {} dimensions", describe(o),
                                o.strings[slots.data], o.strings[slots.data + c], dims,
                                m_grids[std::size_t(p.grids[c])].second.dimensions()));
    exprs = dims, first = file_at + 1;
  } else if (type == "colorpict") {  // rfunc gfunc bfunc picture funcfile u v
    p.kind = PatternKind::colorpict;
    if (o.strings.size() < file_at + 3)
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: {} string arguments, expected at least {} (functions, picture, function "
                              "file, u, v)", describe(o), o.strings.size(), file_at + 3));
    auto loaded = load_picture(files, o, o.strings[slots.data]);
    if (!loaded) return unexpected(loaded.error());
    p.grid = *loaded;
    exprs = 2, first = file_at + 1;
  } else {
    return fail(ErrorCode::unsupported, describe(o) + ": not a pattern RoD evaluates");
  }
  const std::size_t words_at = std::max(file_at + 1, first + exprs);
  if (o.strings.size() < words_at)
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: {} string arguments, expected at least {}", describe(o), o.strings.size(), words_at));
  auto context = set_frame(p, o, file_at, words_at, files);
  if (!context) return unexpected(context.error());
  const auto define = [&](const std::string& name, const std::string& params, const std::string& body) {
    return define_in(o, *context, name, params, body);
  };
  const std::string tag = fmt::format("rod`pattern{}", m_patterns.size());
  for (std::size_t k = 0; k < exprs; ++k) {
    auto id = define(fmt::format("{}.{}", tag, k), "", o.strings[first + k]);
    if (!id) return unexpected(id.error());
    if (p.kind == PatternKind::brightdata || p.kind == PatternKind::colorpict || p.kind == PatternKind::colordata ||
        p.kind == PatternKind::texdata)
      p.coordinates.push_back(*id);
    else p.functions[k] = *id;
  }
  if (p.kind == PatternKind::brightdata) {  // the function of the table's value
    // Parameter names with a context mark: no function file can name them.
    auto id = define(tag + ".f", "(rod`v)", o.strings[shift] + "(rod`v)");
    if (!id) return unexpected(id.error());
    p.functions[0] = *id;
  }
  if (p.kind == PatternKind::colorpict || p.kind == PatternKind::colordata || p.kind == PatternKind::texdata) {
    // Each function takes the picture's (r, g, b) (colordata: the three tables' values)
    // when defined with three parameters or more, else its own channel (Radiance's rule);
    // texdata's always take the three.
    for (std::size_t c = 0; c < 3; ++c) {
      const std::string& f = o.strings[shift == 0 ? c : shift];
      const std::int32_t known = m_program.find_visible(f, *context);
      const bool three_args = p.kind == PatternKind::texdata || known < 0 || m_program.arity(known) >= 3;
      const char* channel = c == 0 ? "rod`r" : c == 1 ? "rod`g" : "rod`b";
      auto id = define(fmt::format("{}.c{}", tag, c), "(rod`r, rod`g, rod`b)",
                       three_args ? f + "(rod`r, rod`g, rod`b)" : f + "(" + channel + ")");
      if (!id) return unexpected(id.error());
      p.functions[c] = *id;
    }
  }
  if (p.kind == PatternKind::brightfunc || p.kind == PatternKind::brightdata) p.functions[1] = p.functions[2] = p.functions[0];
  m_patterns.push_back(std::move(p));
  return std::uint32_t(m_patterns.size() - 1);
}

Expected<std::uint32_t> PatternSet::add_text(const RadObject& o, const FileMap& files) {
  // brighttext, colortext: font, text file (or "." and words); anchor, right, down, the
  // two values (one each, or three each), [spacing]. mixtext: foreground and background
  // modifiers first; no values (its coefficient is 1 inside a character, 0 outside).
  const bool mixture = o.type == "mixtext";
  const std::size_t font_at = mixture ? 2 : 0, text_at = font_at + 1;
  const std::size_t values = o.type == "brighttext" ? 2 : o.type == "colortext" ? 6 : 0;
  const std::size_t spacing_at = 9 + values;
  if (o.strings.size() <= text_at)
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: {} string arguments, expected at least {} ({}font file, text file or . and words)",
                            describe(o), o.strings.size(), text_at + 1, mixture ? "two modifiers, " : ""));
  if (o.reals.size() < spacing_at)
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: {} real arguments, expected at least {} (anchor, right and down vectors{})",
                            describe(o), o.reals.size(), spacing_at,
                            values == 2 ? ", foreground and background" : values ? ", foreground and background colours" : ""));
  const auto& r = o.reals;
  // Finite as floats too: the values multiply colours.
  for (std::size_t k = 0; k < std::min(r.size(), spacing_at + 1); ++k)
    if (!std::isfinite(float(r[k])))
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: real argument {} ({}) is not a finite number", describe(o), k + 1, r[k]));
  auto font = load_font(files, o, o.strings[font_at]);
  if (!font) return unexpected(font.error());
  std::vector<std::string> lines;
  if (o.strings.size() > text_at + 1) {  // one line: the words after the text file's place
    // TextBlock cuts it at 511 bytes (text.c joins the words into a buffer of 512).
    std::string line;
    for (std::size_t k = text_at + 1; k < o.strings.size() && line.size() <= kTextLineBytes; ++k)
      line += (line.empty() ? "" : " ") + o.strings[k];
    lines.push_back(std::move(line));
  } else if (o.strings[text_at] != ".") {  // "." and no words: no text
    const std::string& name = o.strings[text_at];
    auto found = found_file(files, o, name, "text file");
    if (!found) return unexpected(found.error());
    auto text = read_whole(*found, "text");
    if (!text) return unexpected(text.error());
    lines = text_file_lines(*text);
  }
  const std::optional<double> spacing = r.size() > spacing_at ? std::optional<double>(r[spacing_at]) : std::nullopt;
  auto block = TextBlock::make(std::move(*font), std::move(lines), Vec3d{r[0], r[1], r[2]}, Vec3d{r[3], r[4], r[5]},
                               Vec3d{r[6], r[7], r[8]}, spacing);
  if (!block) return fail(ErrorCode::invalid_input, describe(o) + ": " + block.error().message);
  const auto rgb = [&](std::size_t at) {
    return values == 2 ? Rgb(float(r[at])) : Rgb(float(r[at]), float(r[at + 1]), float(r[at + 2]));
  };
  m_texts.push_back(TextPattern{std::move(*block), mixture ? Rgb(1.0f) : rgb(9),
                                mixture ? Rgb(0.0f) : rgb(values == 2 ? 10 : 12)});
  Pattern p;
  p.kind = PatternKind::text;
  p.label = describe(o);
  p.text = std::int32_t(m_texts.size() - 1);
  m_patterns.push_back(std::move(p));
  return std::uint32_t(m_patterns.size() - 1);
}

Expected<std::shared_ptr<const PolygonFont>> PatternSet::load_font(const FileMap& files, const RadObject& o,
                                                                  const std::string& name) {
  auto found = found_file(files, o, name, "font file");
  if (!found) return unexpected(found.error());
  for (const auto& [path, font] : m_fonts)
    if (path == *found) return font;
  auto text = read_whole(*found, "font");
  if (!text) return unexpected(text.error());
  auto font = PolygonFont::parse(*text, *found);
  if (!font) return fail(font.error().code, describe(o) + ": " + font.error().message);
  m_fonts.emplace_back(*found, std::make_shared<const PolygonFont>(std::move(*font)));
  return m_fonts.back().second;
}

Expected<std::int32_t> PatternSet::load_picture(const FileMap& files, const RadObject& o,
                                               const std::string& name) {
  auto found = found_file(files, o, name, "picture");
  if (!found) return unexpected(found.error());
  const std::string key = "picture:" + *found;  // a file may parse as a table too
  for (std::size_t k = 0; k < m_grids.size(); ++k)
    if (m_grids[k].first == key) return std::int32_t(k);
  auto image = read_radiance_picture(*found);
  if (!image) return fail(image.error().code, describe(o) + ": " + image.error().message);
  if (image->width < 2 || image->height < 2)
    return fail(ErrorCode::invalid_input, fmt::format("{}: picture \"{}\" is {} x {}, expected at least 2 x 2",
                                                      describe(o), name, image->width, image->height));
  // Radiance's picture coordinates: the shorter side spans 0..1, v upwards from the
  // bottom row, the first and last pixels' centres on the edges; three tables of (v, u).
  const double w = image->width, h = image->height;
  const double extents[2] = {w <= h ? h / w : 1.0, w <= h ? 1.0 : w / h};
  const int counts[2] = {image->height, image->width};
  for (int c = 0; c < 3; ++c) {
    std::vector<double> values(image->pixel_count());
    for (int y = 0; y < image->height; ++y)
      for (int x = 0; x < image->width; ++x)
        values[std::size_t(y) * std::size_t(image->width) + std::size_t(x)] =
            image->rgb[3 * (std::size_t(image->height - 1 - y) * std::size_t(image->width) + std::size_t(x)) +
                       std::size_t(c)];
    m_grids.emplace_back(c == 0 ? key : std::string(), DataGrid::regular(extents, counts, std::move(values)));
  }
  return std::int32_t(m_grids.size() - 3);
}

Expected<std::int32_t> PatternSet::load_grid(const FileMap& files, const RadObject& o, const std::string& name) {
  auto found = found_file(files, o, name, "data file");
  if (!found) return unexpected(found.error());
  const std::string key = "data:" + *found;
  for (std::size_t k = 0; k < m_grids.size(); ++k)
    if (m_grids[k].first == key) return std::int32_t(k);
  auto text = read_whole(*found, "data");
  if (!text) return unexpected(text.error());
  auto grid = DataGrid::parse(*text, name);
  if (!grid) return unexpected(grid.error());
  m_grids.emplace_back(key, std::move(*grid));
  return std::int32_t(m_grids.size() - 1);
}

std::int32_t PatternSet::add_chain(std::vector<std::uint32_t> patterns) {
  m_chains.push_back(std::move(patterns));
  return std::int32_t(m_chains.size() - 1);
}

Expected<void> PatternSet::link() {
  m_disabled = std::make_unique<std::atomic<bool>[]>(m_patterns.size());
  return m_program.link();
}

Rgb PatternSet::tint(std::int32_t chain, const Vec3f& p, const Vec3f& n, const Vec3f& dir, float t) const {
  Rgb out(1.0f);
  Vec3f unused;
  apply(chain, p, n, dir, t, out, unused);
  return out;
}

CalRay PatternSet::ray_for(const Pattern& pat, const Vec3f& p, const Vec3f& n, const Vec3f& dir, float t) const {
  CalRay r = pat.frame;
  r.args = pat.args;
  Vec3d pp{p.x, p.y, p.z}, dd{dir.x, dir.y, dir.z}, nn{n.x, n.y, n.z};
  if (!pat.identity) {
    pp = pat.from_world.point(pp);
    dd = pat.from_world.vector(dd);
    nn = pat.from_world.vector(nn);
  }
  dd = unit(dd);
  nn = unit(nn);
  r.P[0] = pp.x, r.P[1] = pp.y, r.P[2] = pp.z;
  r.D[0] = dd.x, r.D[1] = dd.y, r.D[2] = dd.z;
  r.N[0] = nn.x, r.N[1] = nn.y, r.N[2] = nn.z;
  r.Rdot = std::clamp(-double(dot(dir, n)), -1.0, 1.0);  // not transformed, as Radiance's
  // A pattern sees the unperturbed normal as NxP (only m_brdf.c's materials set it).
  r.NP[0] = r.N[0], r.NP[1] = r.N[1], r.NP[2] = r.N[2];
  r.RdotP = r.Rdot;
  // A distant source is met at Radiance's FHUGE.
  r.T = (std::isfinite(t) ? double(t) : 1e10) * pat.scale;
  r.Ts = r.T;
  return r;
}

bool PatternSet::evaluate(std::uint32_t k, const CalRay& r, const std::int32_t* ids, std::size_t n,
                          std::span<const double> args, double* out, bool& same_ray) const {
  for (std::size_t c = 0; c < n; ++c) {
    bool failed = false;
    out[c] = m_program.eval(ids[c], r, args, &failed, same_ray);
    same_ray = true;
    if (!failed && std::isfinite(out[c])) continue;
    // Asked at once: the next channel's evaluation would reset it.
    if (CalProgram::last_eval_exhausted() && !m_disabled[k].exchange(true))
      logger()->warn("{}: its functions recurse too deep or take too long; the pattern is skipped from here on",
                     m_patterns[k].label);
    return false;
  }
  return true;
}

bool PatternSet::apply(std::int32_t chain, const Vec3f& p, const Vec3f& n, const Vec3f& dir, float t, Rgb& tint,
                       Vec3f& perturbation) const {
  tint = Rgb(1.0f);
  perturbation = Vec3f{0, 0, 0};
  if (chain < 0) return false;
  bool textured = false;
  for (const std::uint32_t k : m_chains[std::size_t(chain)]) {
    const Pattern& pat = m_patterns[k];
    if (pat.kind == PatternKind::text) {  // in the frame of the surface (an instance's own)
      const TextPattern& text = m_texts[std::size_t(pat.text)];
      tint *= text.block.covers(Vec3d{p.x, p.y, p.z}) ? text.inside : text.outside;
      continue;
    }
    // A division by zero or a domain error skips the pattern, as Radiance's "compute
    // error" does; a pattern too costly to evaluate is skipped from then on.
    if (m_disabled[k].load(std::memory_order_relaxed)) continue;
    const CalRay r = ray_for(pat, p, n, dir, t);
    double v[3] = {0, 0, 0};
    // The pattern's evaluations share one ray: its variables are computed once for all.
    bool same_ray = false;
    const auto evaluate = [&](const std::int32_t* ids, std::size_t count, std::span<const double> args, double* out) {
      return this->evaluate(k, r, ids, count, args, out, same_ray);
    };
    if (pat.kind == PatternKind::brightdata) {
      double at[8];  // a table has at most 6 dimensions
      if (!evaluate(pat.coordinates.data(), pat.coordinates.size(), {}, at)) continue;
      const double table = m_grids[std::size_t(pat.grid)].second.value(std::span<const double>(at, pat.coordinates.size()));
      if (!evaluate(pat.functions.data(), 1, std::span<const double>(&table, 1), v)) continue;
    } else if (pat.kind == PatternKind::colordata || pat.kind == PatternKind::texdata) {
      double at[8];  // a table has at most 6 dimensions
      if (!evaluate(pat.coordinates.data(), pat.coordinates.size(), {}, at)) continue;
      double values[3];
      for (std::size_t c = 0; c < 3; ++c)
        values[c] = m_grids[std::size_t(pat.grids[c])].second.value(std::span<const double>(at, pat.coordinates.size()));
      if (!evaluate(pat.functions.data(), 3, values, v)) continue;
    } else if (pat.kind == PatternKind::colorpict) {
      double uv[2];
      if (!evaluate(pat.coordinates.data(), 2, {}, uv)) continue;
      const double at[2] = {uv[1], uv[0]};  // the tables are (v, u)
      double rgb[3];
      for (int c = 0; c < 3; ++c) rgb[c] = m_grids[std::size_t(pat.grid + c)].second.value(at);
      if (!evaluate(pat.functions.data(), 3, rgb, v)) continue;
    } else if (!evaluate(pat.functions.data(), pat.kind == PatternKind::brightfunc ? 1 : 3, {}, v)) {
      continue;
    }
    // Values past float's range count as a compute error too.
    if (!std::isfinite(float(v[0])) || !std::isfinite(float(v[1])) || !std::isfinite(float(v[2]))) continue;
    if (pat.kind == PatternKind::texfunc || pat.kind == PatternKind::texdata) {
      // Back by the transform's rotation (its scale divided out), then added up.
      const Vec3d w = pat.to_world.vector(Vec3d{v[0], v[1], v[2]});
      const double inv = pat.scale;  // 1 / the transform's scale
      perturbation += Vec3f{float(w.x * inv), float(w.y * inv), float(w.z * inv)};
      textured = true;
    } else if (pat.kind == PatternKind::brightfunc || pat.kind == PatternKind::brightdata) {
      tint *= Rgb(float(v[0]));
    } else {
      tint *= Rgb(float(v[0]), float(v[1]), float(v[2]));
    }
  }
  return textured;
}

Expected<std::int32_t> PatternSet::define_call(const RadObject& o, const std::string& context,
                                               const std::string& wrapper, const std::vector<std::string>& params,
                                               const std::string& name) {
  // As calcomp's funvalue(): a function gets the arguments it takes (a variable none),
  // one not defined yet all of them.
  const std::int32_t known = m_program.find_visible(name, context);
  const std::size_t takes = known < 0 ? params.size() : std::min<std::size_t>(std::size_t(m_program.arity(known)), params.size());
  std::string list, call;
  for (std::size_t k = 0; k < params.size(); ++k) list += (k ? ", " : "") + params[k];
  for (std::size_t k = 0; k < takes; ++k) call += (k ? ", " : "") + params[k];
  return define_in(o, context, wrapper, "(" + list + ")", takes ? name + "(" + call + ")" : name);
}

Expected<std::uint32_t> PatternSet::add_brdf(const RadObject& o, const FileMap& files) {
  if (auto ok = load_prelude(files); !ok) return unexpected(ok.error());
  const bool brtd = o.type == "BRTDfunc", data = is_brdf_data_material(o.type);
  Pattern p;
  p.kind = PatternKind::brdf;
  p.label = describe(o);
  const std::size_t file_at = brtd ? 9 : data ? 2 : 1;
  const auto too_few = [&](std::size_t needed, std::string_view what) {
    return fail(ErrorCode::invalid_input, fmt::format("{}: {} string arguments, expected at least {} ({})",
                                                      describe(o), o.strings.size(), needed, what));
  };
  if (o.strings.size() <= file_at)
    return too_few(file_at + 1, brtd   ? "six coefficients, three functions and a function file"
                                : data ? "function, data file and function file"
                                       : "function and function file");
  std::size_t words_at = file_at + 1;
  if (data) {
    auto loaded = load_grid(files, o, o.strings[1]);
    if (!loaded) return unexpected(loaded.error());
    p.grid = *loaded;
    words_at += m_grids[std::size_t(p.grid)].second.dimensions();
    if (o.strings.size() < words_at) return too_few(words_at, "a coordinate function per dimension of the data");
  }
  auto context = set_frame(p, o, file_at, words_at, files);
  if (!context) return unexpected(context.error());
  const std::string tag = fmt::format("rod`brdf{}", m_patterns.size());
  // Parameter names with a context mark: no function file can name them.
  const std::vector<std::string> light{"rod`x", "rod`y", "rod`z", "rod`o"};
  if (brtd) {
    for (std::size_t k = 0; k < 6; ++k) {  // expressions, as getfunc()'s flagged arguments
      auto id = define_in(o, *context, fmt::format("{}.s{}", tag, k), "", o.strings[k]);
      if (!id) return unexpected(id.error());
      p.specular[k] = *id;
    }
    for (std::size_t c = 0; c < 3; ++c) {
      const std::string& f = o.strings[6 + c];
      if (f == "0") continue;  // m_brdf.c's special case: no function
      const std::size_t same = f == o.strings[6] ? 0 : f == o.strings[7] ? 1 : c;
      if (same < c) {
        p.functions[c] = p.functions[same];
        continue;
      }
      auto id = define_call(o, *context, fmt::format("{}.f{}", tag, c), light, f);
      if (!id) return unexpected(id.error());
      p.functions[c] = *id;
    }
  } else {
    std::vector<std::string> params = light;
    if (data) {
      for (std::size_t k = 3; k < words_at; ++k) {
        auto id = define_call(o, *context, fmt::format("{}.x{}", tag, k - 3), light, o.strings[k]);
        if (!id) return unexpected(id.error());
        p.coordinates.push_back(*id);
      }
      params.insert(params.begin(), "rod`v");
    }
    auto id = define_call(o, *context, tag + ".f", params, o.strings[0]);
    if (!id) return unexpected(id.error());
    p.functions = {*id, *id, *id};
  }
  m_patterns.push_back(std::move(p));
  return std::uint32_t(m_patterns.size() - 1);
}

namespace {

/// The ray variables m_brdf.c's setbrdfunc() adds (the perturbed normal in the function's
/// frame, made unit as it divides by the transform's scale; RdotP; the colour).
void set_brdf_variables(CalRay& r, const Pattern& pat, const BrdfPoint& at) {
  Vec3d np{at.perturbed.x, at.perturbed.y, at.perturbed.z};
  if (!pat.identity) np = unit(pat.from_world.vector(np));
  r.NP[0] = np.x, r.NP[1] = np.y, r.NP[2] = np.z;
  r.RdotP = std::clamp(double(at.perturbed_dot), -1.0, 1.0);
  r.CP[0] = at.color.r, r.CP[1] = at.color.g, r.CP[2] = at.color.b;
}

}  // namespace

Rgb PatternSet::brdf_value(std::uint32_t k, const BrdfPoint& at, const Vec3f& wi, float omega) const {
  const Pattern& pat = m_patterns[k];
  if (m_disabled[k].load(std::memory_order_relaxed)) return {};
  CalRay r = ray_for(pat, at.position, at.normal, at.dir, at.t);
  set_brdf_variables(r, pat, at);
  Vec3d l{wi.x, wi.y, wi.z};
  if (!pat.identity) l = unit(pat.from_world.vector(l));
  double args[5] = {0, l.x, l.y, l.z, double(omega)};
  const std::span<const double> light(args + 1, 4);
  bool same_ray = false;
  double v[3] = {0, 0, 0};
  if (pat.grid >= 0) {  // the data forms: the table where the coordinates say, then the function of its value
    double x[8];  // a table has at most 6 dimensions
    if (!evaluate(k, r, pat.coordinates.data(), pat.coordinates.size(), light, x, same_ray)) return {};
    args[0] = m_grids[std::size_t(pat.grid)].second.value(std::span<const double>(x, pat.coordinates.size()));
    if (!evaluate(k, r, pat.functions.data(), 1, args, v, same_ray)) return {};
    v[1] = v[2] = v[0];
  } else {
    for (std::size_t c = 0; c < 3; ++c) {
      const std::int32_t id = pat.functions[c];
      if (id < 0) continue;
      if (c > 0 && id == pat.functions[c - 1]) v[c] = v[c - 1];
      else if (c > 1 && id == pat.functions[0]) v[c] = v[0];
      else if (!evaluate(k, r, &id, 1, light, v + c, same_ray)) return {};
    }
  }
  const Rgb value{float(v[0]), float(v[1]), float(v[2])};
  if (!std::isfinite(value.r) || !std::isfinite(value.g) || !std::isfinite(value.b)) return {};
  return value;
}

void PatternSet::brdf_specular(std::uint32_t k, const BrdfPoint& at, Rgb& reflect, Rgb& transmit) const {
  const Pattern& pat = m_patterns[k];
  reflect = transmit = Rgb{};
  if (pat.specular[0] < 0 || m_disabled[k].load(std::memory_order_relaxed)) return;
  CalRay r = ray_for(pat, at.position, at.normal, at.dir, at.t);
  set_brdf_variables(r, pat, at);
  bool same_ray = false;
  double v[3];
  const auto coefficients = [&](std::size_t first, Rgb& out) {
    if (!evaluate(k, r, pat.specular.data() + first, 3, {}, v, same_ray)) return;
    const Rgb c{float(v[0]), float(v[1]), float(v[2])};
    if (std::isfinite(c.r) && std::isfinite(c.g) && std::isfinite(c.b))
      out = Rgb(std::max(c.r, 0.0f), std::max(c.g, 0.0f), std::max(c.b, 0.0f));
  };
  coefficients(3, transmit);  // m_brdf(): the transmitted ray's first
  coefficients(0, reflect);
}

Rgb BrdfShade::value(const Vec3f& wi, float omega, bool reflected) const {
  const Rgb& scale = reflected ? reflect_scale : transmit_scale;
  if (functions == nullptr || scale.is_black()) return {};
  const Vec3f local = to_local != nullptr ? Vec3f(normalize(to_local->vector(Vec3d(wi)))) : wi;
  const Rgb f = functions->brdf_value(entry, at, local, omega);
  if (brightness(f) <= 1e-6f) return {};  // Radiance's FTINY
  return Rgb(std::max(f.r, 0.0f), std::max(f.g, 0.0f), std::max(f.b, 0.0f)) * scale;
}

}  // namespace rod
