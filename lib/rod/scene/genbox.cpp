#include "rod/scene/genbox.h"

#include <array>
#include <cmath>
#include <initializer_list>

#include <fmt/format.h>

#include "rod/scene/xform_command.h"

namespace rod {
namespace {

// genbox names a face by its vertex numbers written with these letters (genbox.c `let`).
constexpr std::string_view kLetters =
    "0123456789._ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz";

struct BoxOptions {
  std::string material, name;
  std::array<double, 3> size{};
  bool reverse = false;   // -i
  bool round = false;     // -r
  bool mesh_output = false;  // -o
  double bevel = 0.0;     // -b bevel or -r radius
  long segments = 1;      // -n
};

Expected<BoxOptions> parse_options(std::span<const std::string> args) {
  auto usage = [](std::string what) {
    return fail(ErrorCode::invalid_input,
                what + ", expected: genbox material name xsize ysize zsize [-i] "
                       "[-b bevel | -r round [-n nsegs][-s]] [-o]");
  };
  if (args.size() < 5) return usage(fmt::format("{} arguments", args.size()));
  BoxOptions o;
  o.material = args[0];
  o.name = args[1];
  static constexpr std::array<const char*, 3> kAxis{"xsize", "ysize", "zsize"};
  for (int i = 0; i < 3; ++i) {
    const std::string& w = args[std::size_t(2 + i)];
    o.size[std::size_t(i)] = is_real_word(w) ? real_word_value(w) : 0.0;
    if (!(o.size[std::size_t(i)] > 0.0) || !std::isfinite(o.size[std::size_t(i)]))
      return usage(fmt::format("{} \"{}\" is not a number > 0", kAxis[std::size_t(i)], w));
  }
  for (std::size_t i = 5; i < args.size(); ++i) {
    const std::string& w = args[i];
    if (w.size() < 2 || w[0] != '-') return usage(fmt::format("unexpected argument \"{}\"", w));
    switch (w[1]) {  // genbox.c looks at the second character only
      case 'o': o.mesh_output = true; break;
      case 'i': o.reverse = true; break;
      case 's': break;  // smoothing applies to the tessellated output only
      case 'r':
        o.round = true;
        [[fallthrough]];
      case 'b': {
        const std::string v = i + 1 < args.size() ? args[++i] : std::string();
        o.bevel = is_real_word(v) ? real_word_value(v) : 0.0;
        if (!(o.bevel > 0.0) || !std::isfinite(o.bevel))
          return usage(fmt::format("{} \"{}\" is not a number > 0", w, v));
        break;
      }
      case 'n': {
        const std::string v = i + 1 < args.size() ? args[++i] : std::string();
        o.segments = is_integer_word(v) ? long(leading_integer(v)) : 0;
        if (o.segments <= 0) return usage(fmt::format("-n \"{}\" is not an integer > 0", v));
        break;
      }
      default:
        return usage(fmt::format("unknown option \"{}\"", w));
    }
  }
  return o;
}

// genbox.c: with -o, or rounding in more than one step, it tessellates.
bool tessellates(const BoxOptions& o) {
  if (o.mesh_output) return true;
  if (!o.round) return false;
  long segments = o.segments;
  if (o.reverse && segments == 1) segments = 32;
  int steps = 1;
  for (long n = segments - 1; (n >>= 1) != 0;) ++steps;
  return steps > 1;
}

class Writer {
 public:
  explicit Writer(const BoxOptions& o) : m_o(o) {}

  // A vertex number: bits 0-2 pick 0 or the size on x, y, z; bits 3-5 inset that
  // coordinate by the bevel (genbox.c vertex()).
  void vertex(int v, std::vector<double>& out) const {
    for (int i = 0; i < 3; ++i) {
      const bool inset = (v >> (3 + i)) & 1;
      const bool high = (((v >> i) & 1) != 0) != m_o.reverse;
      const double s = m_o.size[std::size_t(i)];
      const double c = inset ? (high ? s - m_o.bevel : m_o.bevel) : (high ? s : 0.0);
      out.push_back(print_round(c));
    }
  }

  void face(std::initializer_list<int> vertices) {
    RadObject p = make("polygon");
    for (const int v : vertices) {
      p.name += kLetters[std::size_t(v)];
      vertex(v, p.reals);
    }
    m_out.push_back(std::move(p));
  }

  void edge(int v0, int v1) {
    RadObject c = make("cylinder");
    c.name += kLetters[std::size_t(v0)];
    c.name += kLetters[std::size_t(v1)];
    vertex(v0, c.reals);
    vertex(v1, c.reals);
    c.reals.push_back(print_round(m_o.bevel));
    m_out.push_back(std::move(c));
  }

  void corner(int v) {
    RadObject s = make("sphere");
    s.name += kLetters[std::size_t(v)];
    vertex(v, s.reals);
    s.reals.push_back(print_round(m_o.bevel));
    m_out.push_back(std::move(s));
  }

  std::vector<RadObject> take() { return std::move(m_out); }

 private:
  RadObject make(const char* type) const {
    RadObject o;
    o.modifier_name = m_o.material;
    o.type = type;
    o.name = m_o.name + ".";
    return o;
  }

  const BoxOptions& m_o;
  std::vector<RadObject> m_out;
};

}  // namespace

bool genbox_is_native(std::span<const std::string> args) {
  const auto o = parse_options(args);
  return !o || !tessellates(*o);
}

Expected<std::vector<RadObject>> run_genbox(std::span<const std::string> args) {
  const auto parsed = parse_options(args);
  if (!parsed) return tl::unexpected(parsed.error());
  const BoxOptions& o = *parsed;
  if (tessellates(o))
    return fail(ErrorCode::unsupported,
                "genbox -o, and -r with more than 2 segments per edge, write a tessellated "
                "mesh, which is not built in");
  // Vertex numbers in octal as genbox.c writes them.
  Writer w(o);
  if (o.bevel > 0.0) {  // the six faces, inset
    w.face({051, 055, 054, 050});
    w.face({064, 066, 062, 060});
    w.face({032, 033, 031, 030});
    w.face({053, 052, 056, 057});
    w.face({065, 061, 063, 067});
    w.face({036, 034, 035, 037});
  }
  if (o.bevel > 0.0 && !o.round) {  // bevelled edges and corners
    w.face({031, 051, 050, 030});
    w.face({060, 062, 032, 030});
    w.face({050, 054, 064, 060});
    w.face({034, 036, 066, 064});
    w.face({037, 057, 056, 036});
    w.face({052, 062, 066, 056});
    w.face({052, 053, 033, 032});
    w.face({057, 067, 063, 053});
    w.face({061, 031, 033, 063});
    w.face({065, 067, 037, 035});
    w.face({055, 051, 061, 065});
    w.face({034, 054, 055, 035});
    w.face({030, 050, 060});
    w.face({051, 031, 061});
    w.face({032, 062, 052});
    w.face({064, 054, 034});
    w.face({036, 056, 066});
    w.face({065, 035, 055});
    w.face({053, 063, 033});
    w.face({037, 067, 057});
  }
  if (o.bevel > 0.0 && o.round) {  // rounded edges and corners
    static constexpr std::array<std::array<int, 2>, 12> kEdges{
        {{070, 071}, {070, 074}, {070, 072}, {073, 071}, {073, 072}, {073, 077},
         {075, 071}, {075, 074}, {075, 077}, {076, 072}, {076, 074}, {076, 077}}};
    for (const auto& e : kEdges) w.edge(e[0], e[1]);
    for (int v = 070; v <= 077; ++v) w.corner(v);
  }
  if (o.bevel == 0.0) {  // the six faces
    w.face({1, 5, 4, 0});
    w.face({4, 6, 2, 0});
    w.face({2, 3, 1, 0});
    w.face({3, 2, 6, 7});
    w.face({5, 1, 3, 7});
    w.face({6, 4, 5, 7});
  }
  return w.take();
}

}  // namespace rod
