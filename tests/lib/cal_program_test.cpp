// Radiance's function-file language: values against the same arithmetic written in C++,
// the noise functions against values of Radiance's own noise3.c (Radiance 6, computed by
// its C functions), and malformed files refused with file:line.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <fmt/format.h>

#include "rod/scene/cal_program.h"
#include "rod/scene/pattern.h"

namespace rod {
namespace {

/// Loads `text` (after RoD's rayinit stand-in), links, and evaluates variable `name`.
CalProgram linked(const std::string& text);

double value_of(const std::string& text, const std::string& name, const CalRay& ray = {}) {
  const CalProgram p = linked(text);
  const std::int32_t id = p.find(name);
  EXPECT_GE(id, 0) << name;
  return id < 0 ? std::nan("") : p.eval(id, ray);
}

/// A program of RoD's rayinit stand-in and `text`, linked.
CalProgram linked(const std::string& text) {
  CalProgram p;
  EXPECT_TRUE(p.load(kCalPrelude, "prelude"));
  auto loaded = p.load(text, "test.cal");
  EXPECT_TRUE(loaded) << loaded.error().message;
  auto ok = p.link();
  EXPECT_TRUE(ok) << ok.error().message;
  return p;
}

std::string error_of(const std::string& text) {
  CalProgram p;
  auto loaded = p.load(text, "bad.cal");
  if (!loaded) return loaded.error().message;
  auto linked = p.link();
  return linked ? std::string() : linked.error().message;
}

TEST(CalProgram, OperatorsFollowCalcompsPrecedence) {
  EXPECT_DOUBLE_EQ(value_of("x = 2 + 3 * 4 - 10 / 4;", "x"), 2 + 3 * 4 - 10.0 / 4);
  EXPECT_DOUBLE_EQ(value_of("x = 2 ^ 3 ^ 2;", "x"), std::pow(2.0, 9.0));  // right-associative
  EXPECT_DOUBLE_EQ(value_of("x = -2 ^ 2;", "x"), 4.0);                    // the sign binds tighter
  EXPECT_DOUBLE_EQ(value_of("x = 2 ^ -2;", "x"), 0.25);
  EXPECT_DOUBLE_EQ(value_of("x = 10 - 4 - 3;", "x"), 3.0);                // left-associative
  EXPECT_DOUBLE_EQ(value_of("x = (1 + 2) * -(3 - 5) / 4;", "x"), 1.5);
  EXPECT_DOUBLE_EQ(value_of("x = 1e-3 + .5 + 5. + 2.5E2;", "x"), 0.001 + 0.5 + 5 + 250);
}

TEST(CalProgram, DefinitionsFunctionsAndCommentsBehaveAsInRadiance) {
  // Forward references, nested comments, a constant, recursion through the lazy if(), and
  // the last statement without its ';'.
  const std::string text =
      "y = f(3) + k;  { a { nested } comment }\n"
      "k : 0.5;\n"
      "f(n) = if(n - 0.5, n * f(n - 1), 1);\n"
      "z = y * 2";
  EXPECT_DOUBLE_EQ(value_of(text, "y"), 6.5);
  EXPECT_DOUBLE_EQ(value_of(text, "z"), 13.0);
  // A later definition replaces an earlier one.
  EXPECT_DOUBLE_EQ(value_of("a = 1; b = a * 3; a = 2;", "b"), 6.0);
  // Functions passed by name (rayinit.cal's dot(D, N)), and select/min/max.
  CalRay ray;
  ray.D[0] = 0.6, ray.D[1] = 0, ray.D[2] = -0.8;
  ray.N[0] = 0, ray.N[1] = 0, ray.N[2] = 1;
  EXPECT_DOUBLE_EQ(value_of("x = dot(D, N);", "x", ray), -0.8);
  EXPECT_DOUBLE_EQ(value_of("x = select(2, 10, 20, 30) + select(0, 7, 8);", "x"), 22.0);
  EXPECT_DOUBLE_EQ(value_of("x = min(3, -1, 2) * max(1, 4, 2);", "x"), -4.0);
  // if() evaluates only the branch it takes: the other's division by zero never happens.
  EXPECT_DOUBLE_EQ(value_of("x = if(1, 5, 1/0) + if(-1, 1/0, 2) + if(0, 1, 3);", "x"), 10.0);
}

TEST(CalProgram, EachFileKeepsItsOwnNamesBesideTheGlobalOnes) {
  CalProgram p;
  ASSERT_TRUE(p.load("g = 100;", "rayinit.cal", ""));
  ASSERT_TRUE(p.load("x = 1; v = x + g;", "a.cal", "a"));
  ASSERT_TRUE(p.load("x = 2; v = x + g; w = v`a;", "b.cal", "b"));
  ASSERT_TRUE(p.link());
  const CalRay ray;
  EXPECT_DOUBLE_EQ(p.eval(p.find("v`a"), ray), 101.0);
  EXPECT_DOUBLE_EQ(p.eval(p.find("v`b"), ray), 102.0);
  EXPECT_DOUBLE_EQ(p.eval(p.find("w`b"), ray), 101.0);
}

TEST(CalProgram, RayVariablesAndArgumentsReachTheFunctions) {
  CalRay ray;
  ray.P[0] = 1.5, ray.P[1] = -2, ray.P[2] = 0.25;
  ray.T = 3;
  const double args[] = {4, 5, 6};
  ray.args = args;
  EXPECT_DOUBLE_EQ(value_of("x = Px * Py + Pz * T;", "x", ray), 1.5 * -2 + 0.25 * 3);
  EXPECT_DOUBLE_EQ(value_of("x = A1 + A3 * arg(0) + arg(2);", "x", ray), 4 + 6 * 3 + 5);
}

TEST(CalProgram, NumericErrorsGiveZeroAndMarkTheEvaluationBad) {
  CalProgram p;
  ASSERT_TRUE(p.load("d = 1 / (2 - 2); s = sqrt(-1); a = arg(3); ok = 2;", "e.cal"));
  ASSERT_TRUE(p.link());
  const CalRay ray;
  for (const char* name : {"d", "s", "a"}) {
    bool bad = false;
    EXPECT_EQ(p.eval(p.find(name), ray, {}, &bad), 0.0) << name;
    EXPECT_TRUE(bad) << name;
  }
  bool bad = true;
  EXPECT_EQ(p.eval(p.find("ok"), ray, {}, &bad), 2.0);
  EXPECT_FALSE(bad);
  // Endless recursion ends (no stack overflow), marked bad.
  CalProgram loop;
  ASSERT_TRUE(loop.load("f(x) = f(x + 1); a = b + 1; b = a;", "loop.cal"));
  ASSERT_TRUE(loop.link());
  loop.eval(loop.find("a"), ray, {}, &bad);
  EXPECT_TRUE(bad);
  // Functions that each call the next twice, 40 deep (2^40 calls), give up instead of
  // running for hours; variables that do the same are computed once each.
  std::string twice, vars;
  for (int k = 0; k < 40; ++k) {
    twice += "f" + std::to_string(k) + "(x) = f" + std::to_string(k + 1) + "(x) + f" + std::to_string(k + 1) + "(x);\n";
    vars += "v" + std::to_string(k) + " = v" + std::to_string(k + 1) + " + v" + std::to_string(k + 1) + ";\n";
  }
  twice += "f40(x) = x;\nstart = f0(1);\n";
  vars += "v40 = 1;\n";
  CalProgram wide;
  ASSERT_TRUE(wide.load(twice + vars, "wide.cal"));
  ASSERT_TRUE(wide.link());
  wide.eval(wide.find("start"), ray, {}, &bad);
  EXPECT_TRUE(bad);
  EXPECT_EQ(wide.eval(wide.find("v0"), ray, {}, &bad), std::ldexp(1.0, 40));
  EXPECT_FALSE(bad);
}

TEST(CalProgram, ArgumentsAreEvaluatedOnlyWhenUsed) {
  // calcomp calls by need: and(0, 1/0) never divides, and recursion guarded by a user's
  // own if-wrapper ends.
  const CalProgram p = linked("a = and(0, 1/0);\nifelse(c, t, e) = if(c, t, e);\nf(n) = ifelse(n - 0.5, n * f(n - 1), 1);\n"
                              "b = f(4);\nsq2(x) = x * x;\nc = sq2(sqrt(2));\n");
  const CalRay ray;
  for (const auto& [name, want] : {std::pair{"a", 0.0}, {"b", 24.0}, {"c", 2.0}}) {
    bool bad = true;
    EXPECT_NEAR(p.eval(p.find(name), ray, {}, &bad), want, 1e-12) << name;
    EXPECT_FALSE(bad) << name;
  }
}

// Small variables and functions are compiled where they are used, and a register one use
// filled serves the uses after it on the same path only: x below is used in an if() arm
// not taken, in a select() arm, in a call's argument and then again; h's parameter in an
// arm and after it; g's second argument only when its first is positive (by need: 1/0
// never runs otherwise). Each value worked by hand, with x = 2 Dx = 3.
TEST(CalProgram, AVariableUsedOnSeveralPathsHasItsValueOnEach) {
  const CalProgram p = linked(
      "x = Dx * 2;\ny = if(Dy, x + 1, 3);\nz = y + x;\ns = select(Dz, x, 7) + x;\n"
      "f(a) = a + 1;\nw = f(x) + x;\nv = if(Dy, 0, x) + x * x;\n"
      "h(p) = if(Dy, p, 1) + p * 2;\ne = h(x);\ng(p, q) = if(p, q, 0) + p;\nd = g(Dy, 1 / 0);\n");
  for (const double dy : {-1.0, 1.0}) {
    CalRay ray;
    ray.D[0] = 1.5, ray.D[1] = dy, ray.D[2] = 2;
    SCOPED_TRACE(testing::Message() << "Dy " << dy);
    for (const auto& [name, want] : {std::pair{"z", dy > 0 ? 4.0 + 3 : 3.0 + 3}, {"s", 7.0 + 3},
                                     {"w", 4.0 + 3}, {"v", (dy > 0 ? 0.0 : 3.0) + 9},
                                     {"e", (dy > 0 ? 3.0 : 1.0) + 6}}) {
      bool bad = true;
      EXPECT_DOUBLE_EQ(p.eval(p.find(name), ray, {}, &bad), want) << name;
      EXPECT_FALSE(bad) << name;
    }
    bool bad = false;
    const double d = p.eval(p.find("d"), ray, {}, &bad);
    if (dy > 0) {
      EXPECT_TRUE(bad) << "g's second argument, 1/0, is used";
    } else {
      EXPECT_FALSE(bad) << "g's second argument is not used";
      EXPECT_DOUBLE_EQ(d, -1.0);
    }
  }
}

// Bodies compiled in place again in each if() arm would multiply: here 20 variables a
// level, each the sum of the 20 below it inside an if(), six levels deep. Compiled in
// place without a per-block limit that is 20^5 bodies, over a hundred million
// instructions; with it the file links at once. Its value: 20^6 Dx.
TEST(CalProgram, DefinitionsCompiledInPlaceDoNotMultiplyWithoutBound) {
  constexpr int kFan = 20, kLevels = 6;
  std::string text;
  for (int j = 0; j < kFan; ++j) text += fmt::format("a0_{} = Dx;\n", j);
  for (int k = 1; k <= kLevels; ++k)
    for (int j = 0; j < kFan; ++j) {
      text += fmt::format("a{}_{} = if(Dy", k, j);
      for (int i = 0; i < kFan; ++i) text += fmt::format("{}a{}_{}", i ? " + " : ", ", k - 1, i);
      text += ", 0);\n";
    }
  CalRay ray;
  ray.D[0] = 1.5, ray.D[1] = 1;
  EXPECT_DOUBLE_EQ(value_of(text, fmt::format("a{}_0", kLevels), ray), std::pow(double(kFan), kLevels) * 1.5);
}

TEST(CalProgram, NaNsAndHugeValuesAreErrorsNotCrashes) {
  const CalProgram p = linked("nan = 1e300 * 1e300 * 0;\ns = select(nan, 1, 2);\na = arg(nan);\n"
                              "n = noise3(1e30, 0, 0) + fnoise3(1e16, 0, 0);\nd = D(nan);\n");
  CalRay ray;
  const double args[] = {1};
  ray.args = args;
  for (const char* name : {"s", "a", "n", "d"}) {
    bool bad = false;
    EXPECT_EQ(p.eval(p.find(name), ray, {}, &bad), 0.0) << name;
    EXPECT_TRUE(bad) << name;
  }
}

TEST(CalProgram, LongSumsEvaluateAndOverlyDeepOnesAreRefused) {
  std::string sum = "x = 1";
  for (int k = 1; k < 900; ++k) sum += " + 1";
  EXPECT_DOUBLE_EQ(value_of(sum + ";", "x"), 900.0);
  std::string longer = "x = 1";
  for (int k = 1; k < 1500; ++k) longer += " + 1";
  EXPECT_EQ(error_of(longer + ";"), "bad.cal:1: expression nested too deeply (over 1000 levels)");
}

TEST(CalProgram, MalformedFilesAreRefusedWithFileAndLine) {
  EXPECT_EQ(error_of("a = 1;\nb = (2 + 3;"), "bad.cal:2: expected ')', found ';'");
  EXPECT_EQ(error_of("a = 1\nb = 2;"), "bad.cal:2: a: expected ';', found 'b'");
  EXPECT_EQ(error_of("{ open\n\n"), "bad.cal:1: comment never closed");
  EXPECT_EQ(error_of("a = 1;\n\nb = c + 1;"), "bad.cal:3: \"c\" is not defined");
  EXPECT_EQ(error_of("f(x) = x;\na = f(1, 2);"), "bad.cal:2: f called with 2 argument(s); bad.cal:1 defines 1");
  EXPECT_EQ(error_of("f(x) = x;\na = f + 1;"), "bad.cal:2: function \"f\" used as a variable");
  EXPECT_EQ(error_of("a = sqrt(1, 2);"), "bad.cal:1: sqrt: 2 argument(s), expected 1");
  EXPECT_EQ(error_of("Px = 1;"), "bad.cal:1: \"Px\" is a library function or ray variable");
  EXPECT_EQ(error_of("a = 1e999;"), "bad.cal:1: bad number \"1e999\"");
  // Nesting deeper than the parser allows is an error, not a stack overflow.
  EXPECT_NE(error_of("a = " + std::string(100000, '(') + "1" + std::string(100000, ')') + ";").find("too deeply"),
            std::string::npos);
  EXPECT_NE(error_of("a = " + std::string(100000, '-') + "1;").find("too deeply"), std::string::npos);
}

// source.cal's helpers against the angles and corrections computed here: a ray with
// direction D = (0.6, 0.8, 0) leaves the source along -D, 233.13 degrees round from +x.
TEST(CalProgram, SourceFunctionsGiveTheEmissionAnglesAndCorrections) {
  CalRay ray;
  ray.D[0] = 0.6, ray.D[1] = 0.8, ray.D[2] = 0;
  ray.Rdot = 0.5;
  const double args[] = {3, 2, 0.5, 4};
  ray.args = args;
  const double phi = std::atan2(-0.8, -0.6) * 180 / M_PI + 360;
  EXPECT_NEAR(value_of("x = source_theta(180);", "x", ray), 90, 1e-12);
  EXPECT_NEAR(value_of("x = source_phi(360);", "x", ray), phi, 1e-12);
  EXPECT_NEAR(value_of("x = source_phi(180);", "x", ray), 360 - phi, 1e-12);
  EXPECT_NEAR(value_of("x = source_phi(90);", "x", ray), phi - 180, 1e-12);
  EXPECT_DOUBLE_EQ(value_of("x = source_corr(2, 0);", "x", ray), 3 * 2);
  EXPECT_DOUBLE_EQ(value_of("x = source_corr(2, 1);", "x", ray), 3 * 2 / 0.5);  // over Rdot
  EXPECT_DOUBLE_EQ(value_of("x = source_corr(-1, 1);", "x", ray), 0);
  // A box of 2 x 0.5 x 4 seen along D: projected area |Dx| 0.5 * 4 + |Dy| 2 * 4.
  EXPECT_DOUBLE_EQ(value_of("x = source_corr(2, 2);", "x", ray), 6 / (0.6 * 0.5 * 4 + 0.8 * 2 * 4));
  // A cylinder of diameter 2 and height 0.5 seen from the side.
  EXPECT_DOUBLE_EQ(value_of("x = source_corr(2, 4);", "x", ray), 6 / (2 * 0.5));
}

// Values of Radiance 6's noise3.c functions (its C code run on these points) and of its
// rand(): RoD's wood and marble are rpict's.
TEST(CalProgram, NoiseFunctionsMatchRadiancesValues) {
  struct Case {
    double x, y, z, noise, dx, dy, dz, fractal;
  };
  const Case cases[] = {
      {0.1, 0.2, 0.3, 0.3512292488, 0.2836923275, -0.8274128437, 0.8548567564, -0.3803307459},
      {1.5, -2.25, 3.75, 0.0182971954, 0.0276711214, -0.1474065654, -0.2279244558, 0.1931620323},
      {-0.3, 0.7, -1.2, 0.0784146054, 0.8829887367, -1.0359405167, -0.2067505237, -0.1224046243},
      {12.34, 5.67, -8.9, -0.0609645879, -1.5297673480, 0.6463181597, 0.5034740548, 0.2328951417},
      {0.5, 0.5, 0.5, -0.25, -0.6879681247, 0.2495312503, 0, -0.3412551155},
  };
  for (const Case& c : cases) {
    EXPECT_NEAR(cal_noise3(c.x, c.y, c.z), c.noise, 1e-9) << c.x;
    EXPECT_NEAR(cal_noise3_partial(c.x, c.y, c.z, 0), c.dx, 1e-7) << c.x;
    EXPECT_NEAR(cal_noise3_partial(c.x, c.y, c.z, 1), c.dy, 1e-7) << c.x;
    EXPECT_NEAR(cal_noise3_partial(c.x, c.y, c.z, 2), c.dz, 1e-7) << c.x;
    EXPECT_NEAR(cal_fnoise3(c.x, c.y, c.z), c.fractal, 1e-9) << c.x;
  }
  EXPECT_NEAR(cal_rand(0), 0.9544735165, 1e-9);
  EXPECT_NEAR(cal_rand(1), 0.3500830598, 1e-9);
  EXPECT_NEAR(cal_rand(-3), 0.7387386614, 1e-9);
  EXPECT_NEAR(cal_rand(123.456), 0.6582308337, 1e-9);
}

}  // namespace
}  // namespace rod
