#include "rpict_options.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <span>
#include <sstream>
#include <string_view>

#include <fmt/format.h>

#include "rod/render/virtual_sources.h"
#include "rod/scene/pattern.h"

namespace rod::cli {
namespace {

/// rpict's parameter options that take a fixed number of values (rpict(1) and
/// `rpict -defaults`), other than the view, -x/-y/-pa and -lr/-lw which RoD uses.
/// Boolean toggles (-bv, -i, -u, -w, ...) may carry a trailing + or -.
const std::map<std::string, int>& rpict_value_options() {
  static const std::map<std::string, int> options = {
      {"-ab", 1}, {"-aa", 1}, {"-ar", 1}, {"-ad", 1}, {"-as", 1}, {"-av", 3}, {"-aw", 1},
      {"-af", 1}, {"-ae", 1}, {"-ai", 1}, {"-aE", 1}, {"-aI", 1}, {"-ap", 1}, {"-am", 1},
      {"-dj", 1}, {"-ds", 1}, {"-dt", 1}, {"-dc", 1}, {"-dr", 1}, {"-dp", 1}, {"-ss", 1},
      {"-st", 1}, {"-ps", 1}, {"-pt", 1}, {"-pj", 1}, {"-pm", 1}, {"-pd", 1},
      {"-t", 1},  {"-e", 1},  {"-n", 1},  {"-r", 1},
      {"-z", 1},  {"-S", 1},  {"-ro", 1}, {"-P", 1},  {"-PP", 1}, {"-cs", 1}, {"-cw", 2},
      {"-pc", 8}, {"-pr", 1}, {"-lr", 1}, {"-lw", 1}};
  return options;
}

bool is_toggle(const std::string& word) {
  static const char* toggles[] = {"-u", "-w", "-I", "-co"};
  for (const char* t : toggles) {
    const std::string s = t;
    if (word == s || word == s + "+" || word == s + "-") return true;
  }
  return false;
}

Expected<double> number(const std::vector<std::string>& args, std::size_t i, const std::string& opt) {
  if (i >= args.size()) return fail(ErrorCode::invalid_input, opt + ": missing value");
  const char* s = args[i].c_str();
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0' || errno == ERANGE || !std::isfinite(v))
    return fail(ErrorCode::invalid_input, fmt::format("{}: expected a number, found \"{}\"", opt, args[i]));
  return v;
}

Expected<int> integer(const std::vector<std::string>& args, std::size_t i, const std::string& opt,
                      int lo, int hi) {
  auto v = number(args, i, opt);
  if (!v) return unexpected(v.error());
  if (*v != std::floor(*v) || *v < lo || *v > hi)
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: {} is not a whole number in [{}, {}]", opt, args[i], lo, hi));
  return int(*v);
}

/// The ambient and direct options that --method ic uses: nullopt when `args[i]` is not
/// one, else the number of words taken (or the error).
std::optional<Expected<int>> take_ambient_option(const std::vector<std::string>& args, std::size_t i,
                                                 RpictOptions& out) {
  const std::string& a = args[i];
  auto real = [&](double& field, double lo, double hi) -> Expected<int> {
    auto v = number(args, i + 1, a);
    if (!v) return unexpected(v.error());
    if (*v < lo || *v > hi)
      return fail(ErrorCode::invalid_input, fmt::format("{}: {} not in [{}, {}]", a, args[i + 1], lo, hi));
    field = *v;
    out.ambient_given.push_back(a + " " + args[i + 1]);
    return 2;
  };
  auto whole = [&](int& field, int lo, int hi) -> Expected<int> {
    auto v = integer(args, i + 1, a, lo, hi);
    if (!v) return unexpected(v.error());
    field = *v;
    out.ambient_given.push_back(a + " " + args[i + 1]);
    return 2;
  };
  if (a == "-ab") return whole(out.ab, 0, 100);
  if (a == "-aa") return real(out.aa, 0, 1);
  if (a == "-ar") return whole(out.ar, 0, 1 << 20);
  if (a == "-ad") return whole(out.ad, 0, 1 << 20);
  if (a == "-as") return whole(out.as, 0, 1 << 20);
  if (a == "-aw") return whole(out.aw, 0, 1 << 20);
  if (a == "-dt") return real(out.dt, 0, 1);
  if (a == "-dc") return real(out.dc, 0, 1);
  if (a == "-dj") return real(out.dj, 0, 1);
  if (a == "-ds") return real(out.ds, 0, 1e6);
  if (a == "-dr") return whole(out.dr, 0, kMaxRelays);
  if (a == "-dp") return whole(out.dp, 0, 1 << 20);
  if (a == "-st") return real(out.st, 0, 1);
  if (a == "-mg") return real(out.mg, -1, 1);
  if (a == "-ms") return real(out.ms, 0, 1e30);
  if (a == "-pj") {  // used by every method: not an ambient option for the warning
    auto used = real(out.pj, 0, 1);
    if (used) out.ambient_given.pop_back();
    return used;
  }
  // Three values each, at least 0 (and an albedo at most 1).
  auto colour = [&](double (&field)[3], double hi) -> Expected<int> {
    for (int k = 0; k < 3; ++k) {
      auto v = number(args, i + 1 + std::size_t(k), a);
      if (!v) return unexpected(v.error());
      if (*v < 0 || *v > hi)
        return fail(ErrorCode::invalid_input, fmt::format("{}: {} not in [0, {}]", a, args[i + 1 + std::size_t(k)], hi));
      field[k] = *v;
    }
    out.ambient_given.push_back(fmt::format("{} {} {} {}", a, args[i + 1], args[i + 2], args[i + 3]));
    return 4;
  };
  if (a == "-av") return colour(out.av, 1e30);
  if (a == "-me") return colour(out.me, 1e30);
  if (a == "-ma") return colour(out.ma, 1);
  if (a == "-af") {
    if (i + 1 >= args.size() || args[i + 1].empty())
      return fail(ErrorCode::invalid_input, "-af: missing file name");
    out.af = args[i + 1];
    out.ambient_given.push_back("-af " + args[i + 1]);
    return 2;
  }
  return std::nullopt;
}

/// rpict's expandarg(): a word "@FILE" stands for the whitespace-separated words of FILE
/// (an options file such as a .rif's render.opt), "$NAME" for those of the environment
/// variable NAME, and their words are expanded again where they begin so.
Expected<void> expand_word(const std::string& word, int depth, std::vector<std::string>& out) {
  constexpr int kMaxDepth = 16;
  constexpr std::size_t kMaxWords = 1 << 16;  // rpict stops at 4096 (MAXARGEXP)
  const bool file = word.size() > 1 && word[0] == '@';
  const bool variable = word.size() > 1 && word[0] == '$';
  if (!file && !variable) {
    if (out.size() >= kMaxWords)
      return fail(ErrorCode::limit_exceeded, fmt::format("options expand to more than {} words", kMaxWords));
    out.push_back(word);
    return {};
  }
  if (depth >= kMaxDepth)
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: options files nested more than {} deep (does one name itself?)", word, kMaxDepth));
  std::string text;
  if (file) {
    // A regular file of at most 1 MiB: "@/dev/zero" must not read forever.
    std::error_code ec;
    const std::string name = word.substr(1);
    const auto status = std::filesystem::status(name, ec);
    if (std::filesystem::exists(status) && !std::filesystem::is_regular_file(status))
      return fail(ErrorCode::invalid_input, fmt::format("{}: options file is not a regular file", name));
    if (std::filesystem::is_regular_file(status) && std::filesystem::file_size(name, ec) > (1u << 20))
      return fail(ErrorCode::limit_exceeded, fmt::format("{}: options file over 1 MiB", name));
    auto read = read_whole(name, "options");
    if (!read) return unexpected(read.error());
    text = std::move(*read);
  } else {
    const char* value = std::getenv(word.c_str() + 1);
    if (value == nullptr) return fail(ErrorCode::not_found, fmt::format("{}: no such environment variable", word));
    text = value;
  }
  std::istringstream in(text);
  for (std::string w; in >> w;)
    if (auto ok = expand_word(w, depth + 1, out); !ok) return ok;
  return {};
}

}  // namespace

Expected<std::vector<std::string>> expand_options(const std::vector<std::string>& given) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < given.size(); ++i) {
    if (given[i] == "--") {  // what follows is positional, as written
      out.insert(out.end(), given.begin() + std::ptrdiff_t(i), given.end());
      break;
    }
    if (auto ok = expand_word(given[i], 0, out); !ok) return unexpected(ok.error());
  }
  return out;
}

Expected<std::vector<std::string>> take_rpict_options(const std::vector<std::string>& given,
                                                      RpictOptions& out) {
  auto expanded = expand_options(given);
  if (!expanded) return unexpected(expanded.error());
  const std::vector<std::string>& args = *expanded;
  std::vector<std::string> rest;
  const std::span<const std::string> words(args);
  for (std::size_t i = 0; i < args.size();) {
    const std::string& a = args[i];
    if (a == "--") {  // everything after is positional
      rest.insert(rest.end(), args.begin() + std::ptrdiff_t(i), args.end());
      break;
    }
    if (a.rfind("-v", 0) == 0 && a.size() >= 3) {
      auto used = parse_view_option(words, i, out.view);
      if (!used) return unexpected(used.error());
      if (*used > 0) {
        i += std::size_t(*used);
        continue;
      }
    }
    if (a == "-x" || a == "-y") {
      auto v = integer(args, i + 1, a, 1, 32768);
      if (!v) return unexpected(v.error());
      (a == "-x" ? out.x_max : out.y_max) = *v;
      i += 2;
      continue;
    }
    if (a == "-pa") {
      auto v = number(args, i + 1, a);
      if (!v) return unexpected(v.error());
      if (*v < 0) return fail(ErrorCode::invalid_input, "-pa: pixel aspect must be >= 0");
      out.pixel_aspect = *v;
      i += 2;
      continue;
    }
    if (a == "-lr") {
      auto v = integer(args, i + 1, a, -1000000, 1000000);
      if (!v) return unexpected(v.error());
      out.lr = *v;
      i += 2;
      continue;
    }
    if (a == "-lw") {
      auto v = number(args, i + 1, a);
      if (!v) return unexpected(v.error());
      if (*v < 0 || *v >= 1) return fail(ErrorCode::invalid_input, "-lw: must be in [0, 1)");
      out.lw = *v;
      i += 2;
      continue;
    }
    bool* flag = a.rfind("-dv", 0) == 0   ? &out.sources_visible
                 : a.rfind("-bv", 0) == 0 ? &out.back_faces_visible
                 : a.rfind("-i", 0) == 0  ? &out.irradiance
                                          : nullptr;
    if (flag) {
      // rpict's check_bool(): bare toggles; y, t, + or 1 sets; n, f, - or 0 clears.
      constexpr std::string_view kOn = "yYtT+1", kOff = "nNfF-0";
      const std::size_t name = a[1] == 'i' ? 2 : 3;
      if (a.size() == name) {
        *flag = !*flag;
        ++i;
        continue;
      }
      if (a.size() == name + 1 && (kOn.find(a[name]) != kOn.npos || kOff.find(a[name]) != kOff.npos)) {
        *flag = kOn.find(a[name]) != kOn.npos;
        ++i;
        continue;
      }
    }
    if (auto used = take_ambient_option(args, i, out)) {
      if (!*used) return unexpected(used->error());
      i += std::size_t(**used);
      continue;
    }
    if (const auto it = rpict_value_options().find(a); it != rpict_value_options().end()) {
      const int n = it->second;
      if (i + std::size_t(n) >= args.size())
        return fail(ErrorCode::invalid_input, fmt::format("{}: expected {} value(s)", a, n));
      std::string shown = a;
      for (int k = 1; k <= n; ++k) shown += " " + args[i + std::size_t(k)];
      out.not_used.push_back(shown);
      i += std::size_t(n) + 1;
      continue;
    }
    if (is_toggle(a)) {
      out.not_used.push_back(a);
      ++i;
      continue;
    }
    rest.push_back(a);
    ++i;
  }
  return rest;
}

std::string rpict_options_help() {
  return R"(rpict options (same names and meanings as rpict(1)):
  @FILE $VAR   the words of options file FILE or of environment variable VAR, in place
  -vt{v|l|c|h|a|s} -vp X Y Z -vd X Y Z -vu X Y Z -vh DEG -vv DEG -vo D -va D -vs S -vl L
  -vf FILE     view file (lines starting rview/rpict/VIEW=; the last one counts)
  -x N -y N    maximum picture size (default 512 x 512), shrunk to keep -pa
  -pa F        pixel aspect (default 1; 0 = exact -x/-y)
  -lr N        reflection limit (default 7; <= 0: Russian roulette only)
  -lw F        Russian roulette weight (default 1e-4)
  -ab N -aa F -ar N -ad N -as N -av R G B -aw N -af FILE
               ambient (irradiance cache) settings of --method ic (defaults as rpict's:
               -ab 0 -aa 0.2 -ar 64 -ad 512 -as 128 -av 0 0 0 -aw 0)
  -dt F -dc F -dj F -ds F -st F
               direct threshold/certainty/jitter/sampling and specular threshold of
               --method ic (defaults -dt 0.05 -dc 0.5 -dj 0 -ds 0.25 -st 0.15)
  -i[+|-]      irradiance (W/m^2) at the first surface instead of radiance, as rpict -i:
               that surface a Lambertian white, transparent materials passed, light
               sources as they are (both methods)
  -dv[+|-]     light sources visible (default); -dv-: black to every ray but a shadow
               ray, so that they light the scene through the direct calculation alone
  -bv[+|-]     back faces visible (default); -bv-: rays but shadow rays pass through
               the back of plastic, metal, trans, mirror, glass and light sources
  -pj F        pixel jitter: 1 (RoD's default) spreads samples over the whole pixel, as a
               one-pixel box filter does; 0 puts them at the centre (rpict's default is 0.67)
  -dr N        virtual light sources through planar mirrors, N relays deep, 0..8 (default
               1, as rpict's; 0: none) for --method ic
  -dp D        their pretest density (default 512; 0: none): a virtual source whose light
               no pretest ray from its mirror reaches is not made
  -me R G B -ma R G B -mg G -ms D
               the medium that fills the scene (extinction per unit length, scattering
               albedo, Henyey-Greenstein eccentricity, in-scattering sample distance;
               default none), and with `mist` volumes single scattering of the lights
               they name, as rpict's, for --method ic
  -ps -pt -u ...
               accepted and ignored with a warning (every pixel is traced))";
}

}  // namespace rod::cli
