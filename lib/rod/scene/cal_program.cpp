#include "rod/scene/cal_program.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <vector>

#include <fmt/format.h>

#include "rod/scene/xform_command.h"

namespace rod {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// Nesting of one expression as the parser allows it (parentheses, signs, and the
/// operands of a chain like a + b + c ...): a bound on the evaluator's recursion per body.
constexpr int kMaxDepth = 1000;
/// Nodes deeper than this in one evaluation (bodies calling bodies) give up, marked bad:
/// a definition that calls itself without end (`f(x) = f(x)`, `a = a + 1`) ends instead of
/// overflowing the stack.
constexpr int kMaxEvalDepth = 4000;
/// Parameters of one function, and arguments of one call.
constexpr int kMaxParams = 32;
/// Nodes of one program: a bound on what a hostile file can make us allocate.
constexpr std::size_t kMaxNodes = 4'000'000;
/// Nodes one evaluation may visit before it gives up (marked bad): functions that call
/// each other twice over, 30 deep, would otherwise take minutes per point.
constexpr std::int64_t kMaxSteps = 2'000'000;

/// Per thread, for the evaluation under way: its step count, and each variable's value
/// once computed (Radiance computes a variable once per ray, too), valid where the
/// variable's stamp is the evaluation's.
struct EvalScratch {
  std::int64_t steps = 0;
  bool exhausted = false;  ///< the evaluation ran out of steps or depth
  std::uint32_t clock = 0;
  std::vector<std::uint32_t> stamp;
  std::vector<double> value;
};
thread_local EvalScratch t_scratch;

// The ray's variables (func.c), with the index CalProgram's Op::ray nodes carry. The
// perturbed values of *func materials (NxP, RdotP) are the unperturbed ones here: patterns
// are evaluated before textures move the normal.
constexpr std::array<std::string_view, 31> kRayNames{
    "Dx", "Dy", "Dz", "Nx", "Ny", "Nz", "Px", "Py", "Pz", "T", "Ts", "Rdot", "S",
    "Tx", "Ty", "Tz", "Ix", "Iy", "Iz", "Jx", "Jy", "Jz", "Kx", "Ky", "Kz",
    "NxP", "NyP", "NzP", "RdotP", "Lu", "Lv"};

double ray_value(int k, const CalRay& r) {
  switch (k) {
    case 0: case 1: case 2: return r.D[k];
    case 3: case 4: case 5: return r.N[k - 3];
    case 6: case 7: case 8: return r.P[k - 6];
    case 9: return r.T;
    case 10: return r.Ts;
    case 11: return r.Rdot;
    case 12: return r.S;
    case 13: case 14: case 15: return r.origin[k - 13];
    case 16: case 17: case 18: return r.axes[0][k - 16];
    case 19: case 20: case 21: return r.axes[1][k - 19];
    case 22: case 23: case 24: return r.axes[2][k - 22];
    case 25: case 26: case 27: return r.N[k - 25];
    case 28: return r.Rdot;
    default: return 0;  // Lu, Lv: only meshes have (u, v)
  }
}

struct Builtin {
  std::string_view name;
  int arity;  ///< -1: one or more
};
constexpr std::array<Builtin, 28> kBuiltins{{
    {"if", 3},     {"select", -1}, {"min", -1},   {"max", -1},    {"sqrt", 1},
    {"sin", 1},    {"cos", 1},     {"tan", 1},    {"asin", 1},    {"acos", 1},
    {"atan", 1},   {"atan2", 2},   {"floor", 1},  {"ceil", 1},    {"exp", 1},
    {"log", 1},    {"log10", 1},   {"erf", 1},    {"erfc", 1},    {"rand", 1},
    {"noise3", 3}, {"noise3x", 3}, {"noise3y", 3}, {"noise3z", 3}, {"fnoise3", 3},
    // source.cal's luminaire helpers (Radiance's func.c): they read the ray and A1..
    {"source_corr", 2}, {"source_theta", 1}, {"source_phi", 1},
}};
constexpr int kSourceCorr = 25, kSourceTheta = 26, kSourcePhi = 27;
constexpr int kArgBuiltin = int(kBuiltins.size());  // arg(n): index after the table

int builtin_index(std::string_view name) {
  if (name == "arg") return kArgBuiltin;
  for (std::size_t k = 0; k < kBuiltins.size(); ++k)
    if (kBuiltins[k].name == name) return int(k);
  return -1;
}

int ray_index(std::string_view name) {
  for (std::size_t k = 0; k < kRayNames.size(); ++k)
    if (kRayNames[k] == name) return int(k);
  return -1;
}

/// A library function other than if, select and arg (lazy, in call_builtin) on values
/// already evaluated.
double apply(int b, std::span<const double> v) {
  const auto at = [&](std::size_t k) { return k < v.size() ? v[k] : kNaN; };
  switch (b) {
    case 2: return v.empty() ? kNaN : *std::min_element(v.begin(), v.end());
    case 3: return v.empty() ? kNaN : *std::max_element(v.begin(), v.end());
    case 4: return std::sqrt(at(0));
    case 5: return std::sin(at(0));
    case 6: return std::cos(at(0));
    case 7: return std::tan(at(0));
    case 8: return std::asin(at(0));
    case 9: return std::acos(at(0));
    case 10: return std::atan(at(0));
    case 11: return std::atan2(at(0), at(1));
    case 12: return std::floor(at(0));
    case 13: return std::ceil(at(0));
    case 14: return std::exp(at(0));
    case 15: return std::log(at(0));
    case 16: return std::log10(at(0));
    case 17: return std::erf(at(0));
    case 18: return std::erfc(at(0));
    case 19: return cal_rand(at(0));
    case 20: return cal_noise3(at(0), at(1), at(2));
    case 21: case 22: case 23: return cal_noise3_partial(at(0), at(1), at(2), b - 21);
    case 24: return cal_fnoise3(at(0), at(1), at(2));
    default: return kNaN;
  }
}

/// source.cal's helpers for luminaires (ies2rad's output): the emission angles of the ray
/// (towards the source, so -D leaves it) and the corrections of an intensity `v` for the
/// shape that emits it. NaN where Radiance stops with an error.
double source_function(int which, double a, double b, const CalRay& r) {
  constexpr double kDeg = 180 / 3.14159265358979323846;
  if (which == kSourceTheta) {  // its argument is not used: 0..180 from the -z axis
    if (r.D[2] >= 1) return 0;
    if (r.D[2] <= -1) return 180;
    return std::acos(r.D[2]) * kDeg;
  }
  if (which == kSourcePhi) {  // 0..360 from +x towards +y, folded for symmetric data
    double phi = std::atan2(-r.D[1], -r.D[0]) * kDeg;
    if (phi < 0) phi += 360;
    const double range = std::floor(a + 0.5);
    if (range == 360) return phi;
    if (range == 180) return phi < 180 ? phi : 360 - phi;
    if (range == 90) {
      if (phi >= 180) phi -= 180;
      return phi < 90 ? phi : 180 - phi;
    }
    return kNaN;
  }
  // source_corr(v, type): A1 multiplies when given (source.cal's "optional multiplier", as
  // its earlier .cal definition and ies2rad's one real argument have it).
  const std::span<const double> A = r.args;
  const double u = A.empty() ? a : A[0] * a;
  if (u <= 0) return 0;
  const double rounded = std::floor(b + 0.5);
  if (!(rounded >= 0 && rounded <= 4)) return kNaN;
  const int type = int(rounded);
  const auto need = [&](std::size_t k) { return A.size() >= k; };
  switch (type) {
    case 0: return u;
    case 1: return u / r.Rdot;  // a flat emitter: intensity over its projected area
    case 2:                      // a box of sizes A2, A3, A4
      if (!need(4)) return kNaN;
      return u / (std::fabs(r.D[0]) * A[2] * A[3] + std::fabs(r.D[1]) * A[1] * A[3] + std::fabs(r.D[2]) * A[1] * A[2]);
    case 3: {  // the same box, seen from the shadow ray's origin
      if (!need(4)) return kNaN;
      double o[3];
      for (int k = 0; k < 3; ++k) o[k] = r.P[k] - r.D[k] * r.Ts;
      const double den = std::max(std::fabs(o[0]) - A[1] / 2, 0.0) * A[2] * A[3] +
                         std::max(std::fabs(o[1]) - A[2] / 2, 0.0) * A[1] * A[3] +
                         std::max(std::fabs(o[2]) - A[3] / 2, 0.0) * A[1] * A[2];
      return u * r.Ts / den;
    }
    case 4: {  // a cylinder along z, diameter A2, height A3
      if (!need(3)) return kNaN;
      const double d = std::min(r.D[2], 1 - 1e-6);
      return u / (A[1] * A[2] * std::sqrt(1 - d * d) + 3.14159265358979323846 / 4 * A[1] * A[1] * std::fabs(d));
    }
    default: return kNaN;
  }
}

bool name_start(char c) { return std::isalpha(static_cast<unsigned char>(c)) || c == '_' || c == '`'; }
bool name_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == '`';
}

}  // namespace

/// Recursive descent over one file (calexpr.c's grammar): E1 = E2 {+- E2}, E2 = E3 {*/ E3},
/// E3 = E4 [^ E3], E4 = {+-} E5, E5 = number | name | name(E1, ...) | (E1).
class CalParser {
 public:
  CalParser(CalProgram& p, std::string_view text, std::string_view file, std::string_view context)
      : m_p(p), m_text(text), m_file(file), m_context(context) {}

  Expected<void> run() {
    for (;;) {
      if (auto ok = skip_space(); !ok) return ok;
      if (m_at >= m_text.size()) return {};
      if (auto ok = statement(); !ok) return ok;
    }
  }

 private:
  std::string where() const { return fmt::format("{}:{}", m_file, m_line); }
  tl::unexpected<Error> error(const std::string& what) const {
    return fail(ErrorCode::invalid_input, fmt::format("{}: {}", where(), what));
  }

  Expected<void> skip_space() {
    while (m_at < m_text.size()) {
      const char c = m_text[m_at];
      if (c == '\n') {
        ++m_line;
        ++m_at;
      } else if (std::isspace(static_cast<unsigned char>(c))) {
        ++m_at;
      } else if (c == '{') {
        const int opened = m_line;
        int depth = 0;
        do {
          if (m_at >= m_text.size())
            return fail(ErrorCode::invalid_input, fmt::format("{}:{}: comment never closed", m_file, opened));
          if (m_text[m_at] == '{') ++depth;
          if (m_text[m_at] == '}') --depth;
          if (m_text[m_at] == '\n') ++m_line;
          ++m_at;
        } while (depth > 0);
      } else {
        return {};
      }
    }
    return {};
  }

  char peek() const { return m_at < m_text.size() ? m_text[m_at] : '\0'; }

  Expected<std::string> name() {
    if (!name_start(peek())) return error(fmt::format("expected a name, found {}", shown(peek())));
    const std::size_t start = m_at;
    while (m_at < m_text.size() && name_char(m_text[m_at])) ++m_at;
    return std::string(m_text.substr(start, m_at - start));
  }

  static std::string shown(char c) { return c == '\0' ? "the end of the file" : fmt::format("'{}'", c); }

  Expected<void> expect(char c) {
    if (auto ok = skip_space(); !ok) return ok;
    if (peek() != c) return error(fmt::format("expected '{}', found {}", c, shown(peek())));
    ++m_at;
    return {};
  }

  Expected<void> statement() {
    auto n = name();
    if (!n) return unexpected(n.error());
    const std::string def_where = where();
    if (CalProgram::is_builtin(*n)) return error(fmt::format("\"{}\" is a library function or ray variable", *n));
    m_params.clear();
    if (auto ok = skip_space(); !ok) return ok;
    if (peek() == '(') {
      ++m_at;
      for (;;) {
        if (auto ok = skip_space(); !ok) return ok;
        auto p = name();
        if (!p) return unexpected(p.error());
        if (std::find(m_params.begin(), m_params.end(), *p) != m_params.end())
          return error(fmt::format("{}: parameter \"{}\" given twice", *n, *p));
        m_params.push_back(*p);
        if (m_params.size() > std::size_t(kMaxParams)) return error(fmt::format("{}: over {} parameters", *n, kMaxParams));
        if (auto ok = skip_space(); !ok) return ok;
        if (peek() == ',') {
          ++m_at;
          continue;
        }
        if (auto ok = expect(')'); !ok) return ok;
        break;
      }
      if (auto ok = skip_space(); !ok) return ok;
    }
    const char kind = peek();
    if (kind != '=' && kind != ':') return error(fmt::format("{}: expected '=' or ':', found {}", *n, shown(kind)));
    ++m_at;
    auto body = expression(0);
    if (!body) return unexpected(body.error());
    if (auto ok = skip_space(); !ok) return ok;
    if (peek() == ';') ++m_at;
    else if (m_at < m_text.size()) return error(fmt::format("{}: expected ';', found {}", *n, shown(peek())));
    // A later definition replaces an earlier one, a constant's too (Radiance warns).
    const std::int32_t id = m_p.def_of(definition_name(*n));
    CalProgram::Def& d = m_p.m_defs[std::size_t(id)];
    d.params = int(m_params.size());
    d.body = *body;
    d.where = def_where;
    m_params.clear();
    return {};
  }

  Expected<std::int32_t> node(CalProgram::Node n, int height = 1) {
    if (m_p.m_nodes.size() >= kMaxNodes) return error(fmt::format("over {} expression nodes", kMaxNodes));
    if (height > kMaxDepth) return error(fmt::format("expression nested too deeply (over {} levels)", kMaxDepth));
    m_p.m_nodes.push_back(n);
    m_heights.push_back(height);
    return std::int32_t(m_p.m_nodes.size() - 1);
  }
  int height(std::int32_t k) const { return k < 0 ? 0 : m_heights[std::size_t(k) - m_first_node]; }

  Expected<std::int32_t> binary(CalProgram::Op op, std::int32_t a, std::int32_t b) {
    CalProgram::Node n;
    n.op = op;
    n.a = a;
    n.b = b;
    return node(n, 1 + std::max(height(a), height(b)));
  }

  // E1 (depth counts nesting, so that "((((...))))" cannot overflow the stack).
  Expected<std::int32_t> expression(int depth) {
    if (depth > kMaxDepth) return error("expression nested too deeply");
    return left_associative(depth, &CalParser::term, '+', CalProgram::Op::add, '-', CalProgram::Op::sub);
  }

  Expected<std::int32_t> term(int depth) {
    return left_associative(depth, &CalParser::power, '*', CalProgram::Op::mul, '/', CalProgram::Op::div);
  }

  /// One left-associative level: `next` (op `next`)*, its operators `c1` and `c2`.
  Expected<std::int32_t> left_associative(int depth, Expected<std::int32_t> (CalParser::*next)(int), char c1,
                                          CalProgram::Op op1, char c2, CalProgram::Op op2) {
    auto left = (this->*next)(depth);
    if (!left) return left;
    for (;;) {
      if (auto ok = skip_space(); !ok) return unexpected(ok.error());
      const char c = peek();
      if (c != c1 && c != c2) return left;
      ++m_at;
      auto right = (this->*next)(depth);
      if (!right) return right;
      left = binary(c == c1 ? op1 : op2, *left, *right);
      if (!left) return left;
    }
  }

  Expected<std::int32_t> power(int depth) {
    auto base = unary(depth);
    if (!base) return base;
    if (auto ok = skip_space(); !ok) return unexpected(ok.error());
    if (peek() != '^') return base;
    ++m_at;
    if (depth + 1 > kMaxDepth) return error("expression nested too deeply");
    auto exponent = power(depth + 1);
    if (!exponent) return exponent;
    return binary(CalProgram::Op::pow, *base, *exponent);
  }

  Expected<std::int32_t> unary(int depth) {
    if (auto ok = skip_space(); !ok) return unexpected(ok.error());
    const char c = peek();
    if (c == '-' || c == '+') {
      ++m_at;
      if (depth + 1 > kMaxDepth) return error("expression nested too deeply");
      auto operand = unary(depth + 1);
      if (!operand || c == '+') return operand;
      return binary(CalProgram::Op::neg, *operand, -1);
    }
    return primary(depth);
  }

  Expected<std::int32_t> primary(int depth) {
    const char c = peek();
    if (c == '(') {
      ++m_at;
      auto inner = expression(depth + 1);
      if (!inner) return inner;
      if (auto ok = expect(')'); !ok) return unexpected(ok.error());
      return inner;
    }
    if (std::isdigit(static_cast<unsigned char>(c)) ||
        (c == '.' && m_at + 1 < m_text.size() && std::isdigit(static_cast<unsigned char>(m_text[m_at + 1]))))
      return number();
    auto n = name();
    if (!n) return unexpected(n.error());
    if (auto ok = skip_space(); !ok) return unexpected(ok.error());
    const auto param = std::find(m_params.begin(), m_params.end(), *n);
    const std::int32_t param_index = param == m_params.end() ? -1 : std::int32_t(param - m_params.begin());
    CalProgram::Node out;
    if (peek() != '(') {
      if (param_index >= 0) {
        out.op = CalProgram::Op::parameter;
        out.ref = param_index;
      } else if (const int r = ray_index(*n); r >= 0) {
        out.op = CalProgram::Op::ray;
        out.ref = r;
      } else if (builtin_index(*n) >= 0) {
        return error(fmt::format("library function \"{}\" used without arguments", *n));
      } else {
        out.op = CalProgram::Op::variable;
        out.ref = reference(*n);
        m_p.m_uses.push_back({out.ref, -1, where()});
      }
      return node(out);
    }
    ++m_at;  // '('
    std::vector<std::int32_t> args;
    if (auto ok = skip_space(); !ok) return unexpected(ok.error());
    if (peek() == ')') {
      ++m_at;
    } else {
      for (;;) {
        auto a = expression(depth + 1);
        if (!a) return a;
        args.push_back(*a);
        if (args.size() > std::size_t(kMaxParams)) return error(fmt::format("{}: over {} arguments", *n, kMaxParams));
        if (auto ok = skip_space(); !ok) return unexpected(ok.error());
        if (peek() == ',') {
          ++m_at;
          continue;
        }
        if (auto ok = expect(')'); !ok) return unexpected(ok.error());
        break;
      }
    }
    out.a = std::int32_t(m_p.m_args.size());
    out.b = std::int32_t(args.size());
    m_p.m_args.insert(m_p.m_args.end(), args.begin(), args.end());
    int tallest = 0;
    for (const std::int32_t a : args) tallest = std::max(tallest, height(a));
    if (param_index >= 0) {
      out.op = CalProgram::Op::call_param;
      out.ref = param_index;
    } else if (const int b = builtin_index(*n); b >= 0) {
      const int want = b == kArgBuiltin ? 1 : kBuiltins[std::size_t(b)].arity;
      if ((want >= 0 && int(args.size()) != want) || (want < 0 && args.empty()))
        return error(fmt::format("{}: {} argument(s), expected {}", *n, args.size(),
                                 want < 0 ? std::string("at least 1") : std::to_string(want)));
      out.op = CalProgram::Op::builtin;
      out.ref = b;
    } else if (ray_index(*n) >= 0) {
      return error(fmt::format("ray variable \"{}\" called as a function", *n));
    } else {
      out.op = CalProgram::Op::call;
      out.ref = reference(*n);
      m_p.m_uses.push_back({out.ref, int(args.size()), where()});
    }
    return node(out, 1 + tallest);
  }

  Expected<std::int32_t> number() {
    const std::size_t start = m_at;
    while (m_at < m_text.size() && (std::isdigit(static_cast<unsigned char>(m_text[m_at])) || m_text[m_at] == '.')) ++m_at;
    if (m_at < m_text.size() && (m_text[m_at] == 'e' || m_text[m_at] == 'E')) {
      std::size_t k = m_at + 1;
      if (k < m_text.size() && (m_text[k] == '+' || m_text[k] == '-')) ++k;
      if (k < m_text.size() && std::isdigit(static_cast<unsigned char>(m_text[k]))) {
        m_at = k;
        while (m_at < m_text.size() && std::isdigit(static_cast<unsigned char>(m_text[m_at]))) ++m_at;
      }
    }
    const std::string_view text = m_text.substr(start, m_at - start);
    const double v = is_real_word(text) ? real_word_value(text) : kNaN;
    if (!std::isfinite(v)) return error(fmt::format("bad number \"{}\"", text));
    CalProgram::Node n;
    n.op = CalProgram::Op::number;
    n.value = v;
    return node(n);
  }

  /// The name a definition gets: `name`context` in a file's context; names with a `
  /// are as written (`name`` global, without its last mark).
  std::string definition_name(const std::string& name) const {
    if (name.find('`') != std::string::npos) return explicit_name(name);
    return m_context.empty() ? name : name + "`" + std::string(m_context);
  }
  static std::string explicit_name(const std::string& name) {
    return !name.empty() && name.back() == '`' ? name.substr(0, name.size() - 1) : name;
  }
  /// The definition a use of `name` refers to: the file's own, else a global one, else a
  /// new one of the file's own (defined later, or never: link() says so).
  std::int32_t reference(const std::string& name) {
    if (name.find('`') != std::string::npos) return m_p.def_of(explicit_name(name));
    const std::string local = definition_name(name);
    if (m_p.m_by_name.count(local)) return m_p.m_by_name.at(local);
    if (m_p.m_by_name.count(name)) return m_p.m_by_name.at(name);
    return m_p.def_of(local);
  }

  CalProgram& m_p;
  std::string_view m_text, m_file, m_context;
  std::size_t m_first_node = m_p.m_nodes.size();  ///< nodes of this file start here
  std::vector<int> m_heights;                    ///< of this file's nodes
  std::size_t m_at = 0;
  int m_line = 1;
  std::vector<std::string> m_params;  ///< of the function being parsed
};

Expected<void> CalProgram::load(std::string_view text, std::string_view file_name, std::string_view context) {
  CalParser parser(*this, text, file_name, context);
  return parser.run();
}

std::string CalProgram::context_of(std::string_view file) {
  std::string name(file);
  if (name.size() > 4) {
    std::string tail = name.substr(name.size() - 4);
    for (char& c : tail) c = char(std::tolower(static_cast<unsigned char>(c)));
    if (tail == ".cal") name.resize(name.size() - 4);
  }
  for (char& c : name)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '.') c = '_';
  return name;
}

std::int32_t CalProgram::def_of(const std::string& qualified) {
  auto it = m_by_name.find(qualified);
  if (it != m_by_name.end()) return it->second;
  Def d;
  d.name = qualified;
  m_defs.push_back(std::move(d));
  const auto id = std::int32_t(m_defs.size() - 1);
  m_by_name.emplace(qualified, id);
  return id;
}

Expected<void> CalProgram::link() {
  for (const Use& u : m_uses) {
    const Def& d = m_defs[std::size_t(u.def)];
    const std::string shown = d.name.substr(0, d.name.find('`'));  // without its file's context
    if (!d.defined()) return fail(ErrorCode::invalid_input, fmt::format("{}: \"{}\" is not defined", u.where, shown));
    if (u.arity >= 0 && d.params != u.arity)
      return fail(ErrorCode::invalid_input, fmt::format("{}: {} called with {} argument(s); {} defines {}", u.where,
                                                        shown, u.arity, d.where, d.params));
  }
  // A name of a function given as an argument (`dot(D, N)`) is passed as that function;
  // anywhere else a function's name without arguments is an error.
  std::vector<bool> is_argument(m_nodes.size(), false);
  for (const std::int32_t a : m_args) is_argument[std::size_t(a)] = true;
  for (std::size_t k = 0; k < m_nodes.size(); ++k) {
    Node& n = m_nodes[k];
    if (n.op != Op::variable || m_defs[std::size_t(n.ref)].params == 0) continue;
    if (!is_argument[k]) {
      const auto use = std::find_if(m_uses.begin(), m_uses.end(), [&](const Use& u) { return u.def == n.ref; });
      const std::string& name = m_defs[std::size_t(n.ref)].name;
      return fail(ErrorCode::invalid_input, fmt::format("{}: function \"{}\" used as a variable",
                                                        use == m_uses.end() ? std::string("?") : use->where,
                                                        name.substr(0, name.find('`'))));
    }
    n.op = Op::function_ref;
  }
  return {};
}

std::int32_t CalProgram::find(std::string_view name) const {
  auto it = m_by_name.find(std::string(name));
  return it == m_by_name.end() || !m_defs[std::size_t(it->second)].defined() ? -1 : it->second;
}

bool CalProgram::last_eval_exhausted() { return t_scratch.exhausted; }

std::int32_t CalProgram::find_visible(std::string_view name, std::string_view context) const {
  if (!context.empty() && name.find('`') == std::string_view::npos) {
    const std::int32_t local = find(std::string(name) + "`" + std::string(context));
    if (local >= 0) return local;
  }
  return find(name);
}

bool CalProgram::is_builtin(std::string_view name) { return builtin_index(name) >= 0 || ray_index(name) >= 0; }

/// The values bound to a call's parameters; a parameter bound to a function holds its
/// definition in `function` (-1: a number).
struct CalProgram::Frame {
  /// Arguments are evaluated when the body first uses them, in the caller's frame, and
  /// kept (calcomp's call by need: an argument the body does not use is never computed).
  /// Only the first `count` entries are set, by the caller: left uninitialised, a frame
  /// costs no 512-byte clear per call (13 % of the cabin's window pattern, cal_bench).
  mutable std::array<double, kMaxParams> value;
  std::array<std::int32_t, kMaxParams> function;
  std::array<std::int32_t, kMaxParams> node;  ///< the argument's expression (-1: value given)
  mutable std::uint32_t evaluated = 0;           ///< bit k: value[k] is known
  const Frame* caller = nullptr;
  int count = 0;
};

double CalProgram::eval(std::int32_t id, const CalRay& ray, std::span<const double> args, bool* bad,
                        bool same_ray) const {
  EvalScratch& t = t_scratch;
  t.steps = 0;
  t.exhausted = false;
  // On the same ray the variables of the previous evaluation stand; else a new clock.
  if (!(same_ray && t.clock != 0) && ++t.clock == 0) {  // wrapped: no stamp may match by chance
    std::fill(t.stamp.begin(), t.stamp.end(), 0u);
    t.clock = 1;
  }
  if (t.stamp.size() < m_defs.size()) {
    t.stamp.resize(m_defs.size(), 0u);
    t.value.resize(m_defs.size(), 0.0);
  }
  bool failed = false;
  const double v = eval_def(id, ray, args, failed);
  if (bad) *bad = failed;
  return v;
}

double CalProgram::eval_def(std::int32_t id, const CalRay& ray, std::span<const double> args, bool& bad) const {
  const Def& d = m_defs[std::size_t(id)];
  if (!d.defined() || int(args.size()) != d.params) return error_value(bad);
  Frame frame;
  frame.count = d.params;
  for (int k = 0; k < d.params; ++k) {
    frame.value[std::size_t(k)] = args[std::size_t(k)];
    frame.function[std::size_t(k)] = -1;
    frame.node[std::size_t(k)] = -1;
  }
  frame.evaluated = ~0u;
  return eval_node(d.body, ray, &frame, 0, bad);
}

double CalProgram::eval_node(std::int32_t at, const CalRay& ray, const Frame* frame, int depth, bool& bad) const {
  if (depth > kMaxEvalDepth || ++t_scratch.steps > kMaxSteps) {
    t_scratch.exhausted = true;
    return error_value(bad);
  }
  const Node& n = m_nodes[std::size_t(at)];
  const auto sub = [&](std::int32_t k) { return eval_node(k, ray, frame, depth + 1, bad); };
  switch (n.op) {
    case Op::number: return n.value;
    case Op::ray: return ray_value(n.ref, ray);
    case Op::parameter: {
      if (!frame || n.ref >= frame->count) return error_value(bad);
      const auto k = std::size_t(n.ref);
      if (!(frame->evaluated >> k & 1u)) {
        if (frame->node[k] < 0) return error_value(bad);  // a function passed, used as a number
        frame->value[k] = eval_node(frame->node[k], ray, frame->caller, depth + 1, bad);
        frame->evaluated |= 1u << k;
      }
      return frame->value[k];
    }
    case Op::variable: {
      const Def& d = m_defs[std::size_t(n.ref)];
      if (d.params != 0) return error_value(bad);
      EvalScratch& t = t_scratch;
      const auto k = std::size_t(n.ref);
      if (t.stamp[k] == t.clock) return t.value[k];
      // A variable sees no parameters: its definition is global.
      bool failed = false;
      const double v = eval_node(d.body, ray, nullptr, depth + 1, failed);
      if (failed) {  // not kept: it may have failed only for being deep in a recursion
        bad = true;
        return v;
      }
      t.stamp[k] = t.clock;
      t.value[k] = v;
      return v;
    }
    case Op::function_ref: return error_value(bad);  // only meaningful as an argument (calls take it)
    case Op::add: return sub(n.a) + sub(n.b);
    case Op::sub: return sub(n.a) - sub(n.b);
    case Op::mul: return sub(n.a) * sub(n.b);
    case Op::div: {
      const double num = sub(n.a), den = sub(n.b);
      return den == 0 ? error_value(bad) : num / den;  // Radiance: "Division by zero", 0
    }
    case Op::pow: {
      const double r = std::pow(sub(n.a), sub(n.b));
      return std::isfinite(r) ? r : error_value(bad);  // "Illegal power", 0
    }
    case Op::neg: return -sub(n.a);
    case Op::builtin: return call_builtin(n, ray, frame, depth, bad);
    case Op::call:
    case Op::call_param: return eval_call(n, ray, frame, depth, bad);
  }
  return error_value(bad);
}

double CalProgram::eval_call(const Node& n, const CalRay& ray, const Frame* frame, int depth, bool& bad) const {
  std::int32_t target = n.ref;
  if (n.op == Op::call_param) {
    if (!frame || n.ref >= frame->count) return error_value(bad);
    target = frame->function[std::size_t(n.ref)];
    if (target < 0) return error_value(bad);  // a number called as a function
  }
  const Def& d = m_defs[std::size_t(target)];
  if (d.params != n.b) return error_value(bad);
  Frame callee;
  callee.count = n.b;
  callee.caller = frame;
  for (int k = 0; k < n.b; ++k) {
    const std::int32_t arg = m_args[std::size_t(n.a + k)];
    const Node& a = m_nodes[std::size_t(arg)];
    callee.function[std::size_t(k)] = -1;
    callee.node[std::size_t(k)] = arg;
    if (a.op == Op::function_ref) {
      callee.function[std::size_t(k)] = a.ref;
    } else if (a.op == Op::parameter && frame && a.ref < frame->count && frame->function[std::size_t(a.ref)] != -1) {
      callee.function[std::size_t(k)] = frame->function[std::size_t(a.ref)];  // passed on
    }
  }
  return eval_node(d.body, ray, &callee, depth + 1, bad);
}

double CalProgram::call_builtin(const Node& n, const CalRay& ray, const Frame* frame, int depth, bool& bad) const {
  const auto arg = [&](int k) { return eval_node(m_args[std::size_t(n.a + k)], ray, frame, depth + 1, bad); };
  if (n.ref == kArgBuiltin) {  // arg(0): how many; arg(k): the k-th real argument
    const double k = std::floor(arg(0) + 0.5);
    if (!std::isfinite(k)) return error_value(bad);
    if (k < 1) return double(ray.args.size());
    return k <= double(ray.args.size()) ? ray.args[std::size_t(k) - 1] : error_value(bad);
  }
  if (n.ref == kSourceCorr || n.ref == kSourceTheta || n.ref == kSourcePhi) {
    const double r = source_function(n.ref, arg(0), n.ref == kSourceCorr ? arg(1) : 0, ray);
    return std::isfinite(r) ? r : error_value(bad);
  }
  if (n.ref == 0) return arg(0) > 0 ? arg(1) : arg(2);  // if: only the branch taken
  if (n.ref == 1) {                                     // select: only the one chosen
    const double x = arg(0);
    const double k = std::floor(x + 0.5);
    if (!(x >= -0.5) || !(k <= double(n.b - 1))) return error_value(bad);  // NaN too
    return k == 0 ? double(n.b - 1) : arg(int(k));
  }
  std::array<double, kMaxParams> v{};
  for (int k = 0; k < n.b; ++k) v[std::size_t(k)] = arg(k);
  const double r = apply(n.ref, std::span<const double>(v.data(), std::size_t(n.b)));
  return std::isfinite(r) ? r : error_value(bad);  // "domain error", 0
}

}  // namespace rod
