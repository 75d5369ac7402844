#include "rod/scene/cal_program.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstddef>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <vector>

#include <fmt/format.h>

#include "rod/scene/xform_command.h"

namespace rod {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// Nesting of one expression as the parser allows it (parentheses, signs, and the
/// operands of a chain like a + b + c ...): a bound on the compiler's recursion per body.
constexpr int kMaxDepth = 1000;
/// Blocks (bodies and arguments) nested deeper than this in one evaluation give up,
/// marked bad: a definition that calls itself without end (`f(x) = f(x)`, `a = a + 1`)
/// ends instead of overflowing the stack.
constexpr int kMaxEvalDepth = 1000;
/// Parameters of one function, and arguments of one call.
constexpr int kMaxParams = 32;
/// Nodes of one program: a bound on what a hostile file can make us allocate.
constexpr std::size_t kMaxNodes = 4'000'000;
/// Instructions one evaluation may run (a block's size counts at its entry) before it
/// gives up, marked bad: functions that call each other twice over, 30 deep, would
/// otherwise take minutes per point.
constexpr std::int64_t kMaxSteps = 2'000'000;

/// The registers of the blocks under way, in chunks that never move (a block's pointer
/// stays valid while the blocks it runs take theirs).
class RegisterStack {
 public:
  struct Mark {
    std::size_t chunk = 0, top = 0;
  };
  double* push(std::size_t n, Mark& mark) {
    mark = {m_chunk, m_top};
    if (m_chunks.empty()) add(n);
    if (m_top + n > m_sizes[m_chunk]) {
      ++m_chunk;
      // Chunks past the current one hold no live registers: a small one may be replaced.
      if (m_chunk == m_chunks.size()) add(n);
      else if (m_sizes[m_chunk] < n) replace(m_chunk, n);
      m_top = 0;
    }
    double* p = m_chunks[m_chunk].get() + m_top;
    m_top += n;
    return p;
  }
  void pop(const Mark& mark) {
    m_chunk = mark.chunk;
    m_top = mark.top;
  }

 private:
  static constexpr std::size_t kChunk = 1 << 14;
  void add(std::size_t n) {
    m_chunks.emplace_back();
    m_sizes.push_back(0);
    replace(m_chunks.size() - 1, n);
  }
  void replace(std::size_t k, std::size_t n) {
    m_sizes[k] = std::max(n, kChunk);
    m_chunks[k] = std::make_unique<double[]>(m_sizes[k]);
  }
  std::vector<std::unique_ptr<double[]>> m_chunks;
  std::vector<std::size_t> m_sizes;
  std::size_t m_chunk = 0, m_top = 0;
};

/// Per thread, for the evaluation under way: its step count, and each variable's value
/// once computed (Radiance computes a variable once per ray, too), valid where the
/// variable's stamp is the evaluation's.
struct EvalScratch {
  std::int64_t steps = 0;
  bool exhausted = false;  ///< the evaluation ran out of steps or depth
  std::uint32_t clock = 0;
  std::vector<std::uint32_t> stamp;
  std::vector<double> value;
  RegisterStack registers;
};
thread_local EvalScratch t_scratch;

/// Whether running `size` more instructions `depth` blocks deep passes an evaluation's
/// budget (then marked exhausted); counts them otherwise.
bool out_of_budget(EvalScratch& t, int depth, std::int32_t size) {
  if (depth > kMaxEvalDepth || (t.steps += size) > kMaxSteps) {
    t.exhausted = true;
    return true;
  }
  return false;
}

// The ray's variables (func.c), with the index CalProgram's Op::ray nodes carry. Patterns
// are evaluated before textures move the normal.
constexpr std::array<std::string_view, 34> kRayNames{
    "Dx", "Dy", "Dz", "Nx", "Ny", "Nz", "Px", "Py", "Pz", "T", "Ts", "Rdot", "S",
    "Tx", "Ty", "Tz", "Ix", "Iy", "Iz", "Jx", "Jy", "Jz", "Kx", "Ky", "Kz",
    "NxP", "NyP", "NzP", "RdotP", "Lu", "Lv", "CrP", "CgP", "CbP"};

/// Where ray variable k (kRayNames) lies in a CalRay, in bytes; -1 for Lu and Lv (only
/// meshes have (u, v)), which are 0.
constexpr std::ptrdiff_t ray_slot(int k) {
  constexpr std::ptrdiff_t d = sizeof(double);
  if (k < 3) return std::ptrdiff_t(offsetof(CalRay, D)) + k * d;
  if (k < 6) return std::ptrdiff_t(offsetof(CalRay, N)) + (k - 3) * d;
  if (k < 9) return std::ptrdiff_t(offsetof(CalRay, P)) + (k - 6) * d;
  if (k == 9) return offsetof(CalRay, T);
  if (k == 10) return offsetof(CalRay, Ts);
  if (k == 11) return offsetof(CalRay, Rdot);
  if (k == 12) return offsetof(CalRay, S);
  if (k < 16) return std::ptrdiff_t(offsetof(CalRay, origin)) + (k - 13) * d;
  if (k < 25) return std::ptrdiff_t(offsetof(CalRay, axes)) + (k - 16) * d;
  if (k < 28) return std::ptrdiff_t(offsetof(CalRay, NP)) + (k - 25) * d;
  if (k == 28) return offsetof(CalRay, RdotP);
  if (k >= 31 && k < 34) return std::ptrdiff_t(offsetof(CalRay, CP)) + (k - 31) * d;
  return -1;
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

/// A library function other than if, select and arg (compiled apart: Compiler::builtin)
/// on values already evaluated.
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

/// x^n for a whole n, |n| <= 64, by squaring: what pow() gives within a few ulps
/// (Radiance's calcomp calls pow(); the cabin's sky takes (Dz + 1.01)^10 and ^-10 for
/// every direction). A zero x to a negative n gives infinity, as pow() does.
double integer_power(double x, int n) {
  unsigned e = unsigned(n < 0 ? -n : n);
  double result = 1, base = x;
  while (e) {
    if (e & 1u) result *= base;
    base *= base;
    e >>= 1;
  }
  return n < 0 ? 1 / result : result;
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
  compile();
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
  /// Arguments run when the body first uses them, on the caller's registers and in the
  /// caller's frame, and are kept (calcomp's call by need: an argument the body does not
  /// use is never computed). Only the first `count` entries are set, by the caller: left
  /// uninitialised, a frame costs no clear per call.
  mutable std::array<double, kMaxParams> value;
  std::array<std::int32_t, kMaxParams> function;
  const SiteArg* args = nullptr;  ///< the call's arguments (nullptr: all values given)
  double* caller_registers = nullptr;
  const Frame* caller = nullptr;
  mutable std::uint32_t evaluated = 0;  ///< bit k: value[k] is known
  int count = 0;
};

/// Compiles every definition's body, and the arguments of the calls in it, into a block.
class CalProgram::Compiler {
 public:
  explicit Compiler(CalProgram& p) : m_p(p) {}

  void run() {
    m_p.m_code.clear();
    m_p.m_blocks.assign(m_p.m_defs.size(), {});
    m_p.m_sites.clear();
    m_p.m_site_args.clear();
    m_p.m_lists.clear();
    for (std::size_t d = 0; d < m_p.m_defs.size(); ++d)
      if (m_p.m_defs[d].defined()) compile(m_p.m_blocks[d], m_p.m_defs[d].body);
  }

 private:
  using Code = CalProgram::Code;
  using Op = CalProgram::Op;
  /// A value at compile time: a register, or a constant.
  struct Value {
    bool constant = false;
    double k = 0;
    std::int32_t reg = -1;
  };

  void compile(CalProgram::Block& b, std::int32_t node) {
    m_temps = 0;
    m_envs = 0;
    m_inlined_nodes = 0;
    m_known.clear();
    b.first = here();
    emit(Code::ret, 0, reg(expression(node)));
    // The arguments of the calls made so far (and those they make), each ending in ret.
    while (!m_arguments.empty()) {
      const auto [node_at, arg] = m_arguments.back();
      m_arguments.pop_back();
      // An argument runs when the callee first uses it: no register of the body before
      // it is known to hold its variable then.
      m_known.clear();
      const std::int32_t pc = here();
      emit(Code::ret, 0, reg(expression(node_at)));
      CalProgram::SiteArg& sa = m_p.m_site_args[std::size_t(arg)];
      sa.pc = pc;
      sa.size = here() - pc;
    }
    b.size = here() - b.first;
    b.registers = m_temps;
  }

  std::int32_t temp() { return m_temps++; }
  std::int32_t emit(Code op, std::int32_t dst, std::int32_t a = 0, std::int32_t b = 0, std::int32_t ref = 0,
                    double k = 0) {
    m_p.m_code.push_back({op, dst, a, b, ref, k});
    return std::int32_t(m_p.m_code.size() - 1);
  }
  std::int32_t here() const { return std::int32_t(m_p.m_code.size()); }
  std::int32_t arg_node(const CalProgram::Node& n, int k) const { return m_p.m_args[std::size_t(n.a + k)]; }
  /// `v` in a register (a constant is loaded into one).
  std::int32_t reg(const Value& v) {
    if (!v.constant) return v.reg;
    const std::int32_t r = temp();
    emit(Code::konst, r, 0, 0, 0, v.k);
    return r;
  }
  Value in_temp(Code op, std::int32_t a = 0, std::int32_t b = 0, std::int32_t ref = 0, double k = 0) {
    const std::int32_t r = temp();
    emit(op, r, a, b, ref, k);
    return {false, 0, r};
  }
  static Value constant(double k) { return {true, k, -1}; }

  Value expression(std::int32_t at) {
    const CalProgram::Node n = m_p.m_nodes[std::size_t(at)];
    switch (n.op) {
      case Op::number: return constant(n.value);
      case Op::ray:
        if (ray_slot(n.ref) < 0) return constant(0);
        return in_temp(Code::ray, 0, 0, std::int32_t(ray_slot(n.ref)));
      case Op::parameter: {
        if (!m_env) return in_temp(Code::param, 0, 0, n.ref);
        // In a body compiled in place: the call's argument, compiled where first used on
        // this path (calcomp's call by need), in the caller's own terms.
        const std::int32_t key = parameter_key(*m_env, n.ref);
        if (const auto known = m_known.find(key); known != m_known.end()) return known->second;
        const Env* inner = m_env;
        m_env = inner->outer;
        const Value v = expression(arg_node(m_p.m_nodes[std::size_t(inner->call)], n.ref));
        m_env = inner;
        m_known.emplace(key, v);
        return v;
      }
      case Op::variable: {
        const CalProgram::Def& d = m_p.m_defs[std::size_t(n.ref)];
        if (d.params != 0) return in_temp(Code::bad);
        // A variable that is a number, a ray variable or arg(number) (rayinit.cal's A1 =
        // arg(1)) is read where it is used, whatever the limits on compiling in place: the
        // same value, without its once-per-ray bookkeeping.
        const CalProgram::Node& body = m_p.m_nodes[std::size_t(d.body)];
        if (body.op == Op::number || body.op == Op::ray ||
            (body.op == Op::builtin && body.ref == kArgBuiltin &&
             m_p.m_nodes[std::size_t(arg_node(body, 0))].op == Op::number))
          return expression(d.body);
        if (const auto known = m_known.find(n.ref); known != m_known.end()) return known->second;
        if (inlined(n.ref)) {
          // A small variable's body is compiled where it is used, and its register serves
          // its later uses on the same path: no call, no once-per-ray bookkeeping (gensky's
          // sky calls four such variables an evaluation). The same value: a body is pure.
          m_inlining.push_back(n.ref);
          const Value v = expression(d.body);
          m_inlining.pop_back();
          m_known.emplace(n.ref, v);
          return v;
        }
        return in_temp(Code::var, 0, 0, n.ref);
      }
      case Op::function_ref: return in_temp(Code::bad);  // only meaningful as an argument (calls take it)
      case Op::add: return binary(Code::add, Code::add_k, Code::add_k, n);
      case Op::sub: return binary(Code::sub, Code::sub_k, Code::k_sub, n);
      case Op::mul: return binary(Code::mul, Code::mul_k, Code::mul_k, n);
      case Op::div: return binary(Code::div, Code::div_k, Code::k_div, n);
      case Op::pow: return binary(Code::pow, Code::pow_k, Code::k_pow, n);
      case Op::neg: {
        const Value a = expression(n.a);
        if (a.constant) return constant(-a.k);
        return in_temp(Code::neg, a.reg);
      }
      case Op::builtin: return builtin(n);
      case Op::call:
        if (inlined_call(n)) {
          // A small function of arithmetic (wmean(a, x, b, y) of gensky's sky) is compiled
          // in place: its parameters are the call's arguments, each compiled where the
          // body first uses it on a path, as calcomp evaluates arguments by need.
          const Env env{at, m_envs++, m_env};
          m_inlining.push_back(n.ref);
          m_env = &env;
          const Value v = expression(m_p.m_defs[std::size_t(n.ref)].body);
          m_env = env.outer;
          m_inlining.pop_back();
          return v;
        }
        return call(n);
      case Op::call_param: return call(n);
    }
    return in_temp(Code::bad);
  }

  /// a op b; `right_k`: op with a constant b (r[a] op k); `left_k`: with a constant a
  /// (k op r[b]; the same as right_k for + and *, which commute). Two constants fold where the result is a
  /// plain number (a division by zero or a bad power stays, to fail when run).
  Value binary(Code op, Code right_k, Code left_k, const CalProgram::Node& n) {
    const Value a = expression(n.a);
    const Value b = expression(n.b);
    if (a.constant && b.constant) {
      double v = kNaN;
      switch (op) {
        case Code::add: v = a.k + b.k; break;
        case Code::sub: v = a.k - b.k; break;
        case Code::mul: v = a.k * b.k; break;
        case Code::div: v = b.k == 0 ? kNaN : a.k / b.k; break;
        case Code::pow: v = std::pow(a.k, b.k); break;
        default: break;
      }
      if (std::isfinite(v)) return constant(v);
    }
    if (b.constant && !a.constant) {
      // x ^ n for a small whole n: by multiplications (b = 1, ref = n), not libm's pow.
      if (op == Code::pow && b.k == std::trunc(b.k) && std::fabs(b.k) <= 64)
        return in_temp(Code::pow_k, a.reg, 1, std::int32_t(b.k), b.k);
      return in_temp(right_k, a.reg, 0, 0, b.k);
    }
    if (a.constant && !b.constant) {
      if (left_k == right_k) return in_temp(right_k, b.reg, 0, 0, a.k);  // + and * commute
      return in_temp(left_k, 0, b.reg, 0, a.k);
    }
    return in_temp(op, reg(a), reg(b));
  }

  Value builtin(const CalProgram::Node& n) {
    if (n.ref == 0) {  // if(c, a, b): only the branch taken
      const std::int32_t r = temp();
      const Value c = expression(arg_node(n, 0));
      if (c.constant) return c.k > 0 ? expression(arg_node(n, 1)) : expression(arg_node(n, 2));
      const std::int32_t skip = emit(Code::jump_unless, 0, c.reg);
      const auto before = m_known;  // what an arm computes is known in that arm only
      emit(Code::mov, r, reg(expression(arg_node(n, 1))));
      m_known = before;
      const std::int32_t done = emit(Code::jump, 0);
      m_p.m_code[std::size_t(skip)].ref = here();
      emit(Code::mov, r, reg(expression(arg_node(n, 2))));
      m_known = before;
      m_p.m_code[std::size_t(done)].ref = here();
      return {false, 0, r};
    }
    if (n.ref == 1) {  // select(k, a1, ...): only the one chosen; its targets, then the end
      const std::int32_t r = temp();
      const std::int32_t x = reg(expression(arg_node(n, 0)));
      const auto list = std::int32_t(m_p.m_lists.size());
      m_p.m_lists.resize(m_p.m_lists.size() + std::size_t(n.b), 0);
      emit(Code::select, r, x, n.b - 1, list);
      std::vector<std::int32_t> ends;
      const auto before = m_known;
      for (int k = 1; k < n.b; ++k) {
        m_p.m_lists[std::size_t(list + k - 1)] = here();
        emit(Code::mov, r, reg(expression(arg_node(n, k))));
        m_known = before;
        ends.push_back(emit(Code::jump, 0));
      }
      m_p.m_lists[std::size_t(list + n.b - 1)] = here();
      for (const std::int32_t e : ends) m_p.m_code[std::size_t(e)].ref = here();
      return {false, 0, r};
    }
    if (n.ref == kArgBuiltin) {  // arg(k): a constant k is read without a register
      const Value index = expression(arg_node(n, 0));
      if (index.constant) return in_temp(Code::arg_k, 0, 0, 0, index.k);
      return in_temp(Code::arg, reg(index));
    }
    if (n.ref == kSourceCorr || n.ref == kSourceTheta || n.ref == kSourcePhi) {
      const std::int32_t a = reg(expression(arg_node(n, 0)));
      const std::int32_t b = n.ref == kSourceCorr ? reg(expression(arg_node(n, 1))) : a;
      return in_temp(Code::source, a, b, n.ref);
    }
    std::vector<std::int32_t> args;
    for (int k = 0; k < n.b; ++k) args.push_back(reg(expression(arg_node(n, k))));
    const auto list = std::int32_t(m_p.m_lists.size());
    m_p.m_lists.insert(m_p.m_lists.end(), args.begin(), args.end());
    return in_temp(Code::builtin, list, n.b, n.ref);
  }

  Value call(const CalProgram::Node& n) {
    CalProgram::CallSite site;
    site.target = n.ref;
    site.through_parameter = n.op == Op::call_param;
    site.first = std::int32_t(m_p.m_site_args.size());
    site.count = n.b;
    for (int k = 0; k < n.b; ++k) {
      const std::int32_t node = arg_node(n, k);
      const CalProgram::Node& a = m_p.m_nodes[std::size_t(node)];
      CalProgram::SiteArg sa;
      if (a.op == Op::function_ref) {
        sa.function = a.ref;
      } else if (a.op == Op::number) {  // cheap and without errors: given at the call
        sa.known = true;
        sa.value = a.value;
      } else if (a.op == Op::ray) {
        sa.known = true;
        sa.slot = std::int32_t(ray_slot(a.ref));
      } else {
        if (a.op == Op::parameter) sa.parameter = a.ref;
        m_arguments.emplace_back(node, std::int32_t(m_p.m_site_args.size()));
      }
      m_p.m_site_args.push_back(sa);
    }
    m_p.m_sites.push_back(site);
    return in_temp(Code::call, 0, 0, std::int32_t(m_p.m_sites.size() - 1));
  }

  /// A call whose callee's body is being compiled in place: the call's node (its
  /// arguments), a number of its own (its parameters' keys in m_known), the one around it.
  struct Env {
    std::int32_t call = -1;
    std::int32_t id = 0;
    const Env* outer = nullptr;
  };
  static std::int32_t parameter_key(const Env& e, std::int32_t k) { return -1 - (e.id * kMaxParams + k); }

  static constexpr std::size_t kInlineDepth = 6;
  static constexpr int kInlineNodes = 48;
  static constexpr int kBlockInlineNodes = 4096;
  bool inlinable(std::int32_t def) const {
    return m_inlining.size() < kInlineDepth &&
           std::find(m_inlining.begin(), m_inlining.end(), def) == m_inlining.end();
  }
  /// Whether variable `def`'s body is compiled where it is used: at most kInlineNodes
  /// nodes, no parameter (a variable has none), not a definition being compiled in place
  /// already (recursion stays a call, and fails as one), at most kInlineDepth deep.
  bool inlined(std::int32_t def) {
    int budget = kInlineNodes;
    return inlinable(def) && small(m_p.m_defs[std::size_t(def)].body, budget, false, true) && spend(budget);
  }
  /// Counts a body of kInlineNodes - `left` nodes against the block's kBlockInlineNodes:
  /// bodies compiled again in each arm of if() and select() could otherwise multiply
  /// (a file of a hundred definitions, six deep, into billions of instructions).
  bool spend(int left) {
    const int nodes = kInlineNodes - left;
    if (m_inlined_nodes + nodes > kBlockInlineNodes) return false;
    m_inlined_nodes += nodes;
    return true;
  }
  /// Whether call `n`'s callee is: a function of that many parameters whose body of at
  /// most kInlineNodes nodes makes no call (a call's arguments would run later, outside
  /// the body's parameters) and passes no function, called with no function passed.
  bool inlined_call(const CalProgram::Node& n) {
    if (n.ref < 0 || std::size_t(n.ref) >= m_p.m_defs.size()) return false;
    const CalProgram::Def& d = m_p.m_defs[std::size_t(n.ref)];
    if (!d.defined() || d.params != n.b || d.params == 0 || !inlinable(n.ref)) return false;
    for (int k = 0; k < n.b; ++k)
      if (m_p.m_nodes[std::size_t(arg_node(n, k))].op == Op::function_ref) return false;
    int budget = kInlineNodes;
    return small(d.body, budget, true, false) && spend(budget);
  }
  bool small(std::int32_t at, int& budget, bool parameters, bool calls) const {
    if (--budget < 0) return false;
    const CalProgram::Node& n = m_p.m_nodes[std::size_t(at)];
    switch (n.op) {
      case Op::parameter: return parameters;
      case Op::call_param:
      case Op::function_ref: return false;
      case Op::add:
      case Op::sub:
      case Op::mul:
      case Op::div:
      case Op::pow: return small(n.a, budget, parameters, calls) && small(n.b, budget, parameters, calls);
      case Op::neg: return small(n.a, budget, parameters, calls);
      case Op::call:
        if (!calls) return false;
        [[fallthrough]];
      case Op::builtin:
        for (int k = 0; k < n.b; ++k)
          if (!small(arg_node(n, k), budget, parameters, calls)) return false;
        return true;
      default: return true;  // numbers, ray variables, variables (whose calls use no parameter)
    }
  }

  CalProgram& m_p;
  std::vector<std::pair<std::int32_t, std::int32_t>> m_arguments;  // (node, site argument) to compile
  std::int32_t m_temps = 0;
  std::vector<std::int32_t> m_inlining;  ///< definitions whose bodies are being compiled in place
  /// Values of variables compiled in place (key: the definition) and of parameters of
  /// bodies compiled in place (parameter_key) on the path compiled so far.
  std::map<std::int32_t, Value> m_known;
  const Env* m_env = nullptr;  ///< the innermost call compiled in place
  std::int32_t m_envs = 0;
  int m_inlined_nodes = 0;  ///< nodes compiled in place in this block (and its arguments)
};

void CalProgram::compile() { Compiler(*this).run(); }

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
  double v = 0;
  const Def& d = m_defs[std::size_t(id)];
  if (!d.defined() || int(args.size()) != d.params || std::size_t(id) >= m_blocks.size()) {  // or not linked
    v = error_value(failed);
  } else {
    Frame frame;
    frame.count = d.params;
    for (int k = 0; k < d.params; ++k) {
      frame.value[std::size_t(k)] = args[std::size_t(k)];
      frame.function[std::size_t(k)] = -1;
    }
    frame.evaluated = ~0u;
    v = run(id, ray, &frame, 0, failed);
  }
  if (bad) *bad = failed;
  return v;
}

double CalProgram::run(std::int32_t def, const CalRay& ray, const Frame* frame, int depth, bool& bad) const {
  EvalScratch& t = t_scratch;
  const Block& block = m_blocks[std::size_t(def)];
  if (out_of_budget(t, depth, block.size)) return error_value(bad);
  RegisterStack::Mark mark;
  double* const r = t.registers.push(std::size_t(block.registers), mark);
  const double v = exec(m_code.data() + block.first, r, ray, frame, depth, bad);
  t.registers.pop(mark);
  return v;
}

double CalProgram::exec(const Insn* in, double* const r, const CalRay& ray, const Frame* frame, int depth,
                        bool& bad) const {
  const Insn* const code = m_code.data();
  const char* const ray_bytes = reinterpret_cast<const char*>(&ray);
  const auto checked = [&](double v) { return std::isfinite(v) ? v : error_value(bad); };
  const auto argument = [&](double x) {
    const double k = std::floor(x + 0.5);
    if (!std::isfinite(k)) return error_value(bad);
    if (k < 1) return double(ray.args.size());
    return k <= double(ray.args.size()) ? ray.args[std::size_t(k) - 1] : error_value(bad);
  };
  // One jump per instruction, from each instruction's own end (GNU C's labels as values,
  // which GCC and Clang take): a branch predictor learns the sequences of a body.
  static const void* const kDispatch[] = {
      &&op_ray, &&op_konst, &&op_add, &&op_sub, &&op_mul, &&op_div, &&op_pow, &&op_add_k, &&op_sub_k,
      &&op_k_sub, &&op_mul_k, &&op_div_k, &&op_k_div, &&op_pow_k, &&op_k_pow, &&op_neg, &&op_mov, &&op_var,
      &&op_param, &&op_call, &&op_bad, &&op_jump, &&op_jump_unless, &&op_select, &&op_arg, &&op_arg_k,
      &&op_source, &&op_builtin, &&op_ret};
  static_assert(sizeof(kDispatch) / sizeof(kDispatch[0]) == std::size_t(Code::ret) + 1);
#define ROD_CAL_NEXT goto* kDispatch[std::size_t((++in)->op)]
#define ROD_CAL_GO goto* kDispatch[std::size_t(in->op)]
  ROD_CAL_GO;
op_ray:
  std::memcpy(&r[in->dst], ray_bytes + in->ref, sizeof(double));
  ROD_CAL_NEXT;
op_konst:
  r[in->dst] = in->k;
  ROD_CAL_NEXT;
op_add:
  r[in->dst] = r[in->a] + r[in->b];
  ROD_CAL_NEXT;
op_sub:
  r[in->dst] = r[in->a] - r[in->b];
  ROD_CAL_NEXT;
op_mul:
  r[in->dst] = r[in->a] * r[in->b];
  ROD_CAL_NEXT;
op_div:  // Radiance: "Division by zero", 0
  r[in->dst] = r[in->b] == 0 ? error_value(bad) : r[in->a] / r[in->b];
  ROD_CAL_NEXT;
op_pow:  // "Illegal power", 0
  r[in->dst] = checked(std::pow(r[in->a], r[in->b]));
  ROD_CAL_NEXT;
op_add_k:
  r[in->dst] = r[in->a] + in->k;
  ROD_CAL_NEXT;
op_sub_k:
  r[in->dst] = r[in->a] - in->k;
  ROD_CAL_NEXT;
op_k_sub:
  r[in->dst] = in->k - r[in->b];
  ROD_CAL_NEXT;
op_mul_k:
  r[in->dst] = r[in->a] * in->k;
  ROD_CAL_NEXT;
op_div_k:
  r[in->dst] = in->k == 0 ? error_value(bad) : r[in->a] / in->k;
  ROD_CAL_NEXT;
op_k_div:
  r[in->dst] = r[in->b] == 0 ? error_value(bad) : in->k / r[in->b];
  ROD_CAL_NEXT;
op_pow_k:
  r[in->dst] = checked(in->b ? integer_power(r[in->a], in->ref) : std::pow(r[in->a], in->k));
  ROD_CAL_NEXT;
op_k_pow:
  r[in->dst] = checked(std::pow(in->k, r[in->b]));
  ROD_CAL_NEXT;
op_neg:
  r[in->dst] = -r[in->a];
  ROD_CAL_NEXT;
op_mov:
  r[in->dst] = r[in->a];
  ROD_CAL_NEXT;
op_var: {
  // A variable sees no parameters, and is computed once per ray.
  EvalScratch& t = t_scratch;
  const auto k = std::size_t(in->ref);
  if (t.stamp[k] == t.clock) {
    r[in->dst] = t.value[k];
  } else {
    bool failed = false;
    const double v = run(in->ref, ray, nullptr, depth + 1, failed);
    if (failed) {  // not kept: it may have failed only for being deep in a recursion
      bad = true;
    } else {
      t.stamp[k] = t.clock;
      t.value[k] = v;
    }
    r[in->dst] = v;
  }
  ROD_CAL_NEXT;
}
op_param: {
  const auto k = std::size_t(in->ref);
  if (!frame || in->ref >= frame->count) {
    r[in->dst] = error_value(bad);
  } else {
    if (!(frame->evaluated >> k & 1u)) {
      const SiteArg& a = frame->args[k];
      EvalScratch& t = t_scratch;
      if (a.pc < 0) {  // a function passed is no number
        frame->value[k] = error_value(bad);
      } else if (out_of_budget(t, depth, a.size)) {
        frame->value[k] = error_value(bad);
      } else {
        frame->value[k] = exec(code + a.pc, frame->caller_registers, ray, frame->caller, depth + 1, bad);
      }
      frame->evaluated |= 1u << k;
    }
    r[in->dst] = frame->value[k];
  }
  ROD_CAL_NEXT;
}
op_call: {
  const CallSite& site = m_sites[std::size_t(in->ref)];
  std::int32_t target = site.target;
  if (site.through_parameter)
    target = frame && site.target < frame->count ? frame->function[std::size_t(site.target)] : -1;
  if (target < 0 || m_defs[std::size_t(target)].params != site.count) {  // a number called as a function
    r[in->dst] = error_value(bad);
    ROD_CAL_NEXT;
  }
  Frame callee;
  callee.count = site.count;
  callee.caller = frame;
  callee.caller_registers = r;
  callee.args = m_site_args.data() + site.first;
  for (int k = 0; k < site.count; ++k) {
    const SiteArg& a = callee.args[k];
    callee.function[std::size_t(k)] = a.function;
    if (a.parameter >= 0 && frame && a.parameter < frame->count && frame->function[std::size_t(a.parameter)] != -1)
      callee.function[std::size_t(k)] = frame->function[std::size_t(a.parameter)];  // passed on
    if (a.known) {
      if (a.slot >= 0) std::memcpy(&callee.value[std::size_t(k)], ray_bytes + a.slot, sizeof(double));
      else callee.value[std::size_t(k)] = a.value;
      callee.evaluated |= 1u << k;
    }
  }
  r[in->dst] = run(target, ray, &callee, depth + 1, bad);
  ROD_CAL_NEXT;
}
op_bad:
  r[in->dst] = error_value(bad);
  ROD_CAL_NEXT;
op_jump:
  in = code + in->ref;
  ROD_CAL_GO;
op_jump_unless:  // if() takes its first branch when the test is > 0
  if (r[in->a] > 0) ROD_CAL_NEXT;
  in = code + in->ref;
  ROD_CAL_GO;
op_select: {
  const double x = r[in->a];
  const double k = std::floor(x + 0.5);
  const std::int32_t* targets = m_lists.data() + in->ref;
  if (!(x >= -0.5) || !(k <= double(in->b))) {  // NaN too
    r[in->dst] = error_value(bad);
    in = code + targets[in->b];
  } else if (k == 0) {
    r[in->dst] = double(in->b);
    in = code + targets[in->b];
  } else {
    in = code + targets[std::size_t(k) - 1];
  }
  ROD_CAL_GO;
}
op_arg:  // arg(0): how many; arg(k): the k-th real argument
  r[in->dst] = argument(r[in->a]);
  ROD_CAL_NEXT;
op_arg_k:
  r[in->dst] = argument(in->k);
  ROD_CAL_NEXT;
op_source:
  r[in->dst] = checked(source_function(in->ref, r[in->a], r[in->b], ray));
  ROD_CAL_NEXT;
op_builtin: {  // "domain error", 0
  std::array<double, kMaxParams> v;
  for (std::int32_t k = 0; k < in->b; ++k) v[std::size_t(k)] = r[m_lists[std::size_t(in->a + k)]];
  r[in->dst] = checked(apply(in->ref, std::span<const double>(v.data(), std::size_t(in->b))));
  ROD_CAL_NEXT;
}
op_ret:
  return r[in->a];
#undef ROD_CAL_NEXT
#undef ROD_CAL_GO
}

}  // namespace rod
