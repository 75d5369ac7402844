#include "rod/scene/xform_command.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>

#include <fmt/format.h>

#include "rod/scene/object_types.h"

namespace rod {
namespace {

bool is_digit(char c) { return c >= '0' && c <= '9'; }
bool is_space(char c) { return std::isspace(static_cast<unsigned char>(c)) != 0; }

// words.c iskip(): sign and digits; returns the position after them, or npos.
std::size_t skip_integer(std::string_view s, std::size_t i) {
  if (i < s.size() && (s[i] == '-' || s[i] == '+')) ++i;
  if (i >= s.size() || !is_digit(s[i])) return std::string_view::npos;
  while (i < s.size() && is_digit(s[i])) ++i;
  return i;
}

// words.c fskip(): the end of the real at the start of s, or npos.
std::size_t skip_real(std::string_view s) {
  std::size_t i = 0;
  if (i < s.size() && (s[i] == '-' || s[i] == '+')) ++i;
  std::size_t digits = 0;
  while (i < s.size() && is_digit(s[i])) ++i, ++digits;
  if (i < s.size() && s[i] == '.') {
    ++i;
    while (i < s.size() && is_digit(s[i])) ++i, ++digits;
  }
  if (digits == 0) return std::string_view::npos;
  if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
    ++i;
    if (i < s.size() && is_space(s[i])) return std::string_view::npos;
    return skip_integer(s, i);
  }
  return i;
}

// badarg()'s isfltd(s, " \t\r\n") and isintd(): a number followed by the end or white space.
bool real_then_space(std::string_view s) {
  const auto end = skip_real(s);
  return end != std::string_view::npos && (end == s.size() || is_space(s[end]));
}
bool integer_then_space(std::string_view s) {
  const auto end = skip_integer(s, 0);
  return end != std::string_view::npos && (end == s.size() || is_space(s[end]));
}

// The real at the start of a word that real_then_space accepted.
double leading_real(std::string_view s) {
  return real_word_value(s.substr(0, skip_real(s)));
}

Transform rotation(char axis, double deg) {
  return axis == 'x' ? Transform::rotate_x(deg)
                     : (axis == 'y' ? Transform::rotate_y(deg) : Transform::rotate_z(deg));
}

// `times` applications of `t` in a row (xf() multiplies one by one; squaring beyond a few
// dozen keeps -i 1000000 fast, at a difference far below the 12 digits xform prints).
void repeat_into(XfTransform& total, const Transform& t, double sca, std::int64_t times) {
  if (times <= 64) {
    for (std::int64_t k = 0; k < times; ++k) {
      total.xfm = total.xfm.then(t);
      total.scale *= sca;
    }
    return;
  }
  Transform power = t, acc;
  double power_sca = sca, acc_sca = 1.0;
  for (std::int64_t n = times; n > 0; n >>= 1) {
    if (n & 1) {
      acc = acc.then(power);
      acc_sca *= power_sca;
    }
    power = power.then(power);
    power_sca *= power_sca;
  }
  total.xfm = total.xfm.then(acc);
  total.scale *= acc_sca;
}

// ---- xform.c's main(), doarray() and doargf() ----

struct Planner {
  const XformLimits& limits;
  const ArgumentFileReader& read_argument_file;
  std::vector<XformRun> runs;

  Expected<void> expand(std::vector<std::string> av, int depth);
  Expected<void> argument_file(const std::vector<std::string>& av, std::size_t fi, int depth);
  Expected<void> array(const std::vector<std::string>& av, std::size_t ai, int depth);
  Expected<void> main_run(const std::vector<std::string>& av);
};

Expected<void> Planner::expand(std::vector<std::string> av, int depth) {
  if (depth > limits.max_depth)
    return fail(ErrorCode::limit_exceeded,
                fmt::format("-f and -a nested more than {} deep", limits.max_depth));
  for (std::size_t a = 1; a < av.size(); ++a)
    if (av[a] == "-f") return argument_file(av, a, depth);
  for (std::size_t a = 1; a < av.size(); ++a)
    if (av[a] == "-a") return array(av, a, depth);
  return main_run(av);
}

// fgetline(): lines end at a newline that no backslash escapes; "\r\n" and "\r" end lines too.
std::vector<std::string> argument_lines(std::string_view text) {
  std::vector<std::string> lines;
  std::string line;
  bool any = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    char c = text[i];
    any = true;
    if (c == '\r') {
      if (i + 1 < text.size() && text[i + 1] == '\n') ++i;
      c = '\n';
    }
    if (c == '\n' && (line.empty() || line.back() != '\\')) {
      lines.push_back(std::move(line));
      line.clear();
      any = false;
      continue;
    }
    line += c;
  }
  if (any) lines.push_back(std::move(line));
  return lines;
}

// doargf()'s word splitting: optional leading '!' and "xform ", quoted words, an escaped
// newline is white space. (Unlike doargf, a quote affects only the word it opens.)
std::vector<std::string> argument_words(std::string_view line) {
  std::vector<std::string> words;
  std::size_t i = 0;
  if (i < line.size() && line[i] == '!') ++i;
  if (line.substr(i, 6) == "xform ") i += 6;
  while (true) {
    while (i < line.size() && is_space(line[i])) ++i;
    if (i >= line.size()) break;
    char quote = 0;
    if (line[i] == '"' || line[i] == '\'') quote = line[i++];
    if (i >= line.size()) break;
    if (line[i] == '\\' && i + 1 < line.size()) {
      if (line[++i] == '\n') {
        ++i;
        continue;
      }
    }
    std::string word;
    if (quote) {
      while (i < line.size() && line[i] != quote) word += line[i++];
      if (i < line.size()) ++i;
    } else {
      while (i < line.size() && !is_space(line[i])) word += line[i++];
    }
    words.push_back(std::move(word));
  }
  return words;
}

Expected<void> Planner::argument_file(const std::vector<std::string>& av, std::size_t fi,
                                      int depth) {
  if (fi + 1 >= av.size() || (av[fi + 1].size() > 1 && av[fi + 1][0] == '-'))
    return fail(ErrorCode::invalid_input, "missing file for -f option");
  if (av[fi + 1] == "-")
    return fail(ErrorCode::unsupported, "-f - (arguments from the standard input) is not supported");
  if (!read_argument_file)
    return fail(ErrorCode::unsupported, fmt::format("-f {}: argument files cannot be read here", av[fi + 1]));
  auto text = read_argument_file(av[fi + 1]);
  if (!text) return tl::unexpected(text.error());
  const auto lines = argument_lines(*text);
  std::size_t n = 0;
  for (const auto& l : lines) n += !l.empty() && l[0] != '#';
  if (n == 0)
    return fail(ErrorCode::invalid_input, fmt::format("empty argument file \"{}\"", av[fi + 1]));
  int k = 0;
  for (const auto& line : lines) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> nav(av.begin(), av.begin() + std::ptrdiff_t(fi));
    for (auto& w : argument_words(line)) nav.push_back(std::move(w));
    nav.insert(nav.end(), av.begin() + std::ptrdiff_t(fi) + 2, av.end());
    bool named = false;
    for (std::size_t i = 2; i < nav.size(); ++i)
      if (nav[i - 1] == "-n") {
        nav[i] = fmt::format("{}.{}", nav[i], k);
        named = true;
        break;
      }
    if (!named) {
      const std::string id = fmt::format("i{}", k);
      nav.insert(nav.begin() + 1, {"-n", id});
    }
    if (auto r = expand(std::move(nav), depth + 1); !r) return r;
    ++k;
  }
  return {};
}

Expected<void> Planner::array(const std::vector<std::string>& av, std::size_t ai, int depth) {
  const std::int64_t n = ai + 1 < av.size() ? leading_integer(av[ai + 1]) : 0;
  if (n <= 0) return fail(ErrorCode::invalid_input, "missing count for -a option");
  if (std::uint64_t(n) > limits.max_copies)
    return fail(ErrorCode::limit_exceeded,
                fmt::format("-a {}: more than {} copies", n, limits.max_copies));
  std::optional<std::string> old_id;
  for (std::size_t i = 1; i < av.size(); ++i)
    if (av[i - 1] == "-n") old_id = av[i];
  for (std::int64_t copy = 0; copy < n; ++copy) {
    const std::string id = old_id ? fmt::format("{}.{}", *old_id, copy) : fmt::format("a{}", copy);
    std::vector<std::string> nav = av;
    for (std::size_t i = 1; i < av.size(); ++i)
      if (av[i - 1] == "-n") nav[i] = id;
    nav[ai] = "-i";
    nav[ai + 1] = fmt::format("{}", copy);
    if (!old_id) nav.insert(nav.begin() + 1, {"-n", id});
    if (auto r = expand(std::move(nav), depth + 1); !r) return r;
    if (runs.size() > limits.max_copies)
      return fail(ErrorCode::limit_exceeded,
                  fmt::format("more than {} copies in one xform", limits.max_copies));
  }
  return {};
}

Expected<void> Planner::main_run(const std::vector<std::string>& av) {
  XformRun run;
  std::size_t a = 1;
  for (; a < av.size(); ++a) {
    const std::string& w = av[a];
    if (w.size() < 2 || w[0] != '-') break;
    const bool bare = w.size() == 2;
    if ((w[1] == 'm' || w[1] == 'n') && bare && a + 1 < av.size()) {
      const std::string& value = av[++a];
      if (w[1] == 'm') {
        if (!run.new_modifier) run.new_modifier = value;
      } else {
        run.id_prefix = run.id_prefix ? *run.id_prefix + "." + value : value;
      }
      continue;
    }
    if ((w[1] == 'c' || w[1] == 'e') && bare) continue;  // we always expand commands
    if (w[1] == 'I' && bare) {
      run.invert = !run.invert;
      continue;
    }
    break;
  }
  const std::size_t xfa = a;
  auto used = parse_xf(std::span(av).subspan(xfa), run.transform, limits.max_copies);
  if (!used) return tl::unexpected(used.error());
  a += *used;
  if (a < av.size() && !av[a].empty() && av[a][0] == '-')
    return fail(ErrorCode::invalid_input, fmt::format("command line error at '{}'", av[a]));
  run.transform_words.assign(av.begin() + std::ptrdiff_t(xfa), av.begin() + std::ptrdiff_t(a));
  run.files.assign(av.begin() + std::ptrdiff_t(a), av.end());
  runs.push_back(std::move(run));
  if (runs.size() > limits.max_copies)
    return fail(ErrorCode::limit_exceeded,
                fmt::format("more than {} copies in one xform", limits.max_copies));
  return {};
}

// ---- per-type rewriting (xform.c's o_*/m_* functions) ----

Vec3d point_at(const std::vector<double>& r, std::size_t i) { return {r[i], r[i + 1], r[i + 2]}; }
void store(std::vector<double>& r, std::size_t i, const Vec3d& v) {
  r[i] = v.x;
  r[i + 1] = v.y;
  r[i + 2] = v.z;
}

std::string inverse_type(const std::string& t) {
  if (t == "sphere") return "bubble";
  if (t == "bubble") return "sphere";
  if (t == "cone") return "cup";
  if (t == "cup") return "cone";
  if (t == "cylinder") return "tube";
  if (t == "tube") return "cylinder";
  return t;
}

// Rewrites the arguments of one object; returns the digits its reals are printed with.
int transform_arguments(const XformRun& run, bool reverse, RadObject& o) {
  const Transform& m = run.transform.xfm;
  const double sca = run.transform.scale;
  auto& r = o.reals;
  const std::string& t = o.type;
  const ObjectType* info = find_object_type(t);
  if (t == "polygon") {
    std::vector<double> out(r.size());
    const std::size_t n = r.size() / 3;
    for (std::size_t i = 0; i < n; ++i)
      store(out, 3 * i, m.point(point_at(r, 3 * (reverse ? n - 1 - i : i))));
    r = std::move(out);
  } else if (t == "sphere" || t == "bubble") {
    store(r, 0, m.point(point_at(r, 0)));
    r[3] *= sca;
  } else if (t == "cone" || t == "cup" || t == "cylinder" || t == "tube") {
    store(r, 0, m.point(point_at(r, 0)));
    store(r, 3, m.point(point_at(r, 3)));
    for (std::size_t i = 6; i < r.size(); ++i) r[i] *= sca;
  } else if (t == "ring") {
    store(r, 0, m.point(point_at(r, 0)));
    const Vec3d n = m.vector(point_at(r, 3));
    store(r, 3, run.invert ? -n : n);
    r[6] *= sca;
    r[7] *= sca;
  } else if (t == "source") {
    store(r, 0, m.vector(point_at(r, 0)));
  } else if (t == "glow") {
    r[3] *= sca;
  } else if (t == "spotlight") {
    store(r, 4, m.vector(point_at(r, 4)));
  } else if (t == "dielectric" || t == "interface") {
    for (std::size_t i : {0, 1, 2, 4, 5, 6})
      if (i < 3 || t == "interface") r[i] = std::pow(r[i], 1.0 / sca);
    return 6;
  } else if (t == "mist") {
    if (run.id_prefix) {
      for (auto& s : o.strings) {  // every '>'-separated source name gets the prefix
        std::string named;
        for (std::size_t at = 0; at < s.size();) {
          const auto end = s.find('>', at);
          const auto stop = end == std::string::npos ? s.size() : end + 1;
          named += *run.id_prefix + "." + s.substr(at, stop - at);
          at = stop;
        }
        s = std::move(named);
      }
    }
    if (r.size() > 2)
      for (std::size_t i = 0; i < 3; ++i) r[i] /= sca;
    return 6;
  } else if (info != nullptr && info->text) {
    store(r, 0, m.point(point_at(r, 0)));
    store(r, 3, m.vector(point_at(r, 3)));
    store(r, 6, m.vector(point_at(r, 6)));
  }
  if (info != nullptr && (info->function || info->volume) && !run.transform_words.empty()) {
    if (run.transform_words.front() != "-i") {
      o.strings.emplace_back("-i");
      o.strings.emplace_back("1");
    }
    o.strings.insert(o.strings.end(), run.transform_words.begin(), run.transform_words.end());
  }
  return 12;
}

}  // namespace

bool is_real_word(std::string_view word) { return skip_real(word) == word.size(); }

bool is_integer_word(std::string_view word) { return skip_integer(word, 0) == word.size(); }

double real_word_value(std::string_view word) {
  if (!word.empty() && word[0] == '+') word.remove_prefix(1);
  double v = 0;
  const auto result = std::from_chars(word.data(), word.data() + word.size(), v);
  if (result.ec != std::errc::result_out_of_range) return v;
  // Overflow or underflow: the decimal exponent of the first significant digit tells which.
  const bool negative = !word.empty() && word[0] == '-';
  std::size_t i = negative ? 1 : 0;
  long int_digits = 0, leading_zeros = 0;
  bool significant = false;
  for (; i < word.size() && is_digit(word[i]); ++i)
    if (significant || word[i] != '0') significant = true, ++int_digits;
  if (i < word.size() && word[i] == '.')
    for (++i; i < word.size() && is_digit(word[i]); ++i) {
      if (significant) continue;
      if (word[i] == '0') ++leading_zeros;
      else significant = true;
    }
  long exponent = 0;
  if (i < word.size() && (word[i] == 'e' || word[i] == 'E'))
    exponent = long(std::clamp<std::int64_t>(leading_integer(word.substr(i + 1)), -1000000, 1000000));
  const long magnitude = (int_digits > 0 ? int_digits - 1 : -(leading_zeros + 1)) + exponent;
  if (significant && magnitude > 0) return negative ? -HUGE_VAL : HUGE_VAL;
  return negative ? -0.0 : 0.0;
}

std::int64_t leading_integer(std::string_view word) {
  std::size_t i = 0;
  while (i < word.size() && is_space(word[i])) ++i;
  bool negative = false;
  if (i < word.size() && (word[i] == '-' || word[i] == '+')) negative = word[i++] == '-';
  constexpr std::int64_t kMax = std::int64_t(1) << 62;
  std::int64_t v = 0;
  for (; i < word.size() && is_digit(word[i]); ++i)
    v = v > (kMax - (word[i] - '0')) / 10 ? kMax : v * 10 + (word[i] - '0');
  return negative ? -v : v;
}

double print_round(double value, int digits) {
  if (!std::isfinite(value)) return value;
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, value, std::chars_format::general, digits);
  double v = value;
  std::from_chars(buf, res.ptr, v);
  return v;
}

Expected<std::size_t> parse_xf(std::span<const std::string> av, XfTransform& out,
                               std::uint64_t max_repeat) {
  out = XfTransform{};
  Transform group;
  double group_sca = 1.0;
  std::int64_t count = 1;
  std::size_t i = 0;
  // checkarg(): the option word is exactly `len` long and `n` good numbers follow.
  auto args_ok = [&](std::size_t len, std::size_t n, bool integer) {
    if (av[i].size() != len || av.size() - i - 1 < n) return false;
    for (std::size_t k = 1; k <= n; ++k)
      if (!(integer ? integer_then_space(av[i + k]) : real_then_space(av[i + k]))) return false;
    return true;
  };
  for (; i < av.size() && !av[i].empty() && av[i][0] == '-'; ++i) {
    const std::string& w = av[i];
    if (w.size() < 2) break;
    Transform step;
    double step_sca = 1.0;
    if (w[1] == 't') {
      if (!args_ok(2, 3, false)) break;
      step = Transform::translate({leading_real(av[i + 1]), leading_real(av[i + 2]),
                                   leading_real(av[i + 3])});
      i += 3;
    } else if (w[1] == 'r' && w.size() >= 3 && w[2] >= 'x' && w[2] <= 'z') {
      if (!args_ok(3, 1, false)) break;
      step = rotation(w[2], leading_real(av[++i]));
    } else if (w[1] == 's') {
      if (!args_ok(2, 1, false)) break;
      const double s = leading_real(av[i + 1]);
      if (s == 0.0) break;
      ++i;
      step = Transform::scale(s);
      step_sca = s;
    } else if (w[1] == 'm' && w.size() >= 3 && w[2] >= 'x' && w[2] <= 'z') {
      if (!args_ok(3, 0, false)) break;
      step = Transform::mirror(w[2] - 'x');
      step_sca = -1.0;
    } else if (w[1] == 'i') {
      if (!args_ok(2, 1, true)) break;
      repeat_into(out, group, group_sca, count);
      count = leading_integer(av[++i]);
      if (count > 0 && std::uint64_t(count) > max_repeat)
        return fail(ErrorCode::limit_exceeded,
                    fmt::format("-i {}: more than {} repetitions", count, max_repeat));
      group = Transform{};
      group_sca = 1.0;
      continue;
    } else {
      break;
    }
    group = group.then(step);
    group_sca *= step_sca;
  }
  repeat_into(out, group, group_sca, count);
  out.mirrored = out.scale < 0;
  out.scale = std::fabs(out.scale);
  return i;
}

Expected<std::vector<XformRun>> plan_xform(std::span<const std::string> args,
                                           const XformLimits& limits,
                                           const ArgumentFileReader& read_argument_file) {
  Planner planner{limits, read_argument_file, {}};
  std::vector<std::string> av{"xform"};
  av.insert(av.end(), args.begin(), args.end());
  if (auto r = planner.expand(std::move(av), 0); !r) return tl::unexpected(r.error());
  return std::move(planner.runs);
}

Expected<void> apply_xform(const XformRun& run, std::span<RadObject> objects, bool printed) {
  const bool reverse = run.transform.mirrored != run.invert;
  for (RadObject& o : objects) {
    const ObjectType* info = find_object_type(o.type);
    const int digits = transform_arguments(run, reverse, o);
    for (double& v : o.reals) {
      if (!std::isfinite(v))
        return object_error(o, "the transform makes a real argument non-finite");
      if (printed) v = print_round(v, digits);
    }
    if (info == nullptr || is_modifier(info->cls)) continue;
    if (run.new_modifier) o.modifier_name = *run.new_modifier;
    if (run.id_prefix) o.name = *run.id_prefix + "." + o.name;
    if (run.invert) o.type = inverse_type(o.type);
  }
  return {};
}

}  // namespace rod
