// The library functions of function files that need more than <cmath>: rand(), and
// noise3/fnoise3 as Radiance 5 and 6 compute them, so that wood grain and marble look
// the same in RoD as in rpict. noise3 is Perlin's improved noise (Perlin 2002, "Improving
// Noise", SIGGRAPH), which Radiance uses since 2013; fnoise3 is Radiance's fractal
// subdivision of hashed lattice values. Written from their published descriptions.
#include <array>
#include <cmath>
#include <cstdint>

#include "rod/scene/cal_program.h"

namespace rod {
namespace {

// Perlin's permutation of 0..255 (the table of his reference implementation).
constexpr std::array<std::uint8_t, 256> kPerm{
    151, 160, 137, 91,  90,  15,  131, 13,  201, 95,  96,  53,  194, 233, 7,   225, 140, 36,  103, 30,  69,  142,
    8,   99,  37,  240, 21,  10,  23,  190, 6,   148, 247, 120, 234, 75,  0,   26,  197, 62,  94,  252, 219, 203,
    117, 35,  11,  32,  57,  177, 33,  88,  237, 149, 56,  87,  174, 20,  125, 136, 171, 168, 68,  175, 74,  165,
    71,  134, 139, 48,  27,  166, 77,  146, 158, 231, 83,  111, 229, 122, 60,  211, 133, 230, 220, 105, 92,  41,
    55,  46,  245, 40,  244, 102, 143, 54,  65,  25,  63,  161, 1,   216, 80,  73,  209, 76,  132, 187, 208, 89,
    18,  169, 200, 196, 135, 130, 116, 188, 159, 86,  164, 100, 109, 198, 173, 186, 3,   64,  52,  217, 226, 250,
    124, 123, 5,   202, 38,  147, 118, 126, 255, 82,  85,  212, 207, 206, 59,  227, 47,  16,  58,  17,  182, 189,
    28,  42,  223, 183, 170, 213, 119, 248, 152, 2,   44,  154, 163, 70,  221, 153, 101, 155, 167, 43,  172, 9,
    129, 22,  39,  253, 19,  98,  108, 110, 79,  113, 224, 232, 178, 185, 112, 104, 218, 246, 97,  228, 251, 34,
    242, 193, 238, 210, 144, 12,  191, 179, 162, 241, 81,  51,  145, 235, 249, 14,  239, 107, 49,  192, 214, 31,
    181, 199, 106, 157, 184, 84,  204, 176, 115, 121, 50,  45,  127, 4,   150, 254, 138, 236, 205, 93,  222, 114,
    67,  29,  24,  72,  243, 141, 128, 195, 78,  66,  215, 61,  156, 180};

int perm(int i) { return kPerm[std::size_t(i & 255)]; }

double fade(double t) { return t * t * t * (t * (t * 6 - 15) + 10); }
double lerp(double t, double a, double b) { return a + t * (b - a); }

/// One of twelve gradient directions (and four repeated) picked by the hash's low bits.
double grad(int hash, double x, double y, double z) {
  const int h = hash & 15;
  const double u = h < 8 ? x : y;
  const double v = h < 4 ? y : (h == 12 || h == 14 ? x : z);
  return ((h & 1) ? -u : u) + ((h & 2) ? -v : v);
}

/// The cell's lower corner: (int)x, one lower for negative x (an exact negative integer
/// too, with fraction 1), as Radiance takes it.
int cell(double x) { return int(x) - (x < 0 ? 1 : 0); }

// Radiance's backward difference step for the noise's partial derivatives.
constexpr double kNoiseStep = 0.0005;

/// The hash of fnoise3's lattice values, in (-1, 1]: 32-bit wrap-around arithmetic gives
/// the low 31 bits that it keeps.
double frand(std::int64_t seed) {
  std::uint32_t s = std::uint32_t(seed);
  s = (s << 13) ^ s;
  const std::uint32_t k = (s * (s * s * 15731u + 789221u) + 1376312589u) & 0x7fffffffu;
  return 1.0 - double(k) / 1073741824.0;
}

double frand3(std::int64_t a, std::int64_t b, std::int64_t c) {
  // Wrapping arithmetic: only the low 32 bits reach frand().
  return frand(std::int64_t(17 * std::uint64_t(a) + 23 * std::uint64_t(b) + 29 * std::uint64_t(c)));
}

/// Coordinates the lattice functions take: finite and within 2^30 (beyond, their
/// integer cells overflow); NaN for the others, a compute error.
constexpr double kMaxNoiseArgument = 1073741824.0;
bool noise_domain(double x, double y, double z) {
  return std::fabs(x) <= kMaxNoiseArgument && std::fabs(y) <= kMaxNoiseArgument && std::fabs(z) <= kMaxNoiseArgument;
}

}  // namespace

double cal_noise3(double x, double y, double z) {
  if (!noise_domain(x, y, z)) return std::nan("");
  int X = cell(x), Y = cell(y), Z = cell(z);
  x -= X;
  y -= Y;
  z -= Z;
  X &= 255;
  Y &= 255;
  Z &= 255;
  const double u = fade(x), v = fade(y), w = fade(z);
  const int A = perm(X) + Y, AA = perm(A) + Z, AB = perm(A + 1) + Z;
  const int B = perm(X + 1) + Y, BA = perm(B) + Z, BB = perm(B + 1) + Z;
  return lerp(w,
              lerp(v, lerp(u, grad(perm(AA), x, y, z), grad(perm(BA), x - 1, y, z)),
                   lerp(u, grad(perm(AB), x, y - 1, z), grad(perm(BB), x - 1, y - 1, z))),
              lerp(v, lerp(u, grad(perm(AA + 1), x, y, z - 1), grad(perm(BA + 1), x - 1, y, z - 1)),
                   lerp(u, grad(perm(AB + 1), x, y - 1, z - 1), grad(perm(BB + 1), x - 1, y - 1, z - 1))));
}

double cal_noise3_partial(double x, double y, double z, int axis) {
  const double n = cal_noise3(x, y, z);
  const double back = cal_noise3(x - (axis == 0 ? kNoiseStep : 0), y - (axis == 1 ? kNoiseStep : 0),
                                 z - (axis == 2 ? kNoiseStep : 0));
  return (n - back) / kNoiseStep;
}

double cal_fnoise3(double x, double y, double z) {
  if (!noise_domain(x, y, z)) return std::nan("");
  // Midpoint displacement on an integer lattice of step s = 1 / kNoiseStep: the cube
  // around the point is split in eight while s halves, each new corner the mean of its
  // neighbours plus a hashed offset that shrinks with s; the last cube's mean is the value.
  const double p[3] = {x, y, z};
  std::int64_t s = 2000;
  std::int64_t t[3], beg[3];
  for (int i = 0; i < 3; ++i) {
    t[i] = std::int64_t(double(s) * p[i]);
    beg[i] = s * std::int64_t(std::floor(p[i]));
  }
  double f[8];
  for (int j = 0; j < 8; ++j)
    f[j] = frand3(beg[0] + s * (j & 1), beg[1] + s * ((j >> 1) & 1), beg[2] + s * ((j >> 2) & 1));
  for (;;) {
    double fc = 0;
    for (const double v : f) fc += v;
    fc *= 0.125;
    s >>= 1;
    if (s == 0) return fc;
    const double amplitude = double(s) * kNoiseStep;
    const std::int64_t c[3] = {beg[0] + s, beg[1] + s, beg[2] + s};
    int br = 0;
    for (int i = 0; i < 3; ++i)
      if (t[i] > c[i]) br |= 1 << i;
    f[~br & 7] = fc + amplitude * frand3(c[0], c[1], c[2]);
    for (int i = 0; i < 3; ++i) {  // the faces' centres
      std::int64_t v[3] = {c[0], c[1], c[2]};
      v[i] += (br >> i & 1) ? s : -s;
      double sum = 0;
      for (int j = 0; j < 8; ++j)
        if (((j ^ br) >> i & 1) == 0) sum += f[j];
      f[~(br ^ (1 << i)) & 7] = 0.25 * sum + amplitude * frand3(v[0], v[1], v[2]);
    }
    for (int i = 0; i < 3; ++i) {  // the edges' midpoints
      std::int64_t v[3] = {c[0], c[1], c[2]};
      for (const int a : {(i + 1) % 3, (i + 2) % 3}) v[a] += (br >> a & 1) ? s : -s;
      f[br ^ (1 << i)] = 0.5 * (f[br] + f[br ^ (1 << i)]) + amplitude * frand3(v[0], v[1], v[2]);
    }
    for (int i = 0; i < 3; ++i)
      if (br >> i & 1) beg[i] += s;
  }
}

double cal_rand(double x) {
  // Radiance's rand(): a chaotic map of x, so that equal arguments give equal values.
  x = x * (1 / (1 + x * x) + 2.71828182845904);
  x = x + 0.785398163397447 - std::floor(x);
  x = 1e5 / x;
  return x - std::floor(x);
}

}  // namespace rod
