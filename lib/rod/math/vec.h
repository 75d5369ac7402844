#pragma once
/// Small value types with operators (pbrt style): Vec3 for geometry, Rgb for radiometry.
#include <algorithm>
#include <cmath>

namespace rod {

template <typename T>
struct Vec3 {
  T x = 0, y = 0, z = 0;

  constexpr Vec3() = default;
  constexpr Vec3(T x_, T y_, T z_) : x(x_), y(y_), z(z_) {}
  template <typename U>
  constexpr explicit Vec3(const Vec3<U>& v) : x(T(v.x)), y(T(v.y)), z(T(v.z)) {}

  constexpr T operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  constexpr T& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
  constexpr Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  constexpr Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  constexpr Vec3 operator-() const { return {-x, -y, -z}; }
  constexpr Vec3 operator*(T s) const { return {x * s, y * s, z * s}; }
  constexpr Vec3 operator/(T s) const { return {x / s, y / s, z / s}; }
  constexpr Vec3& operator+=(const Vec3& o) { x += o.x; y += o.y; z += o.z; return *this; }
  constexpr Vec3& operator-=(const Vec3& o) { x -= o.x; y -= o.y; z -= o.z; return *this; }
  constexpr Vec3& operator*=(T s) { x *= s; y *= s; z *= s; return *this; }
  constexpr bool operator==(const Vec3& o) const = default;
};

template <typename T>
constexpr Vec3<T> operator*(T s, const Vec3<T>& v) { return v * s; }
template <typename T>
constexpr T dot(const Vec3<T>& a, const Vec3<T>& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
template <typename T>
constexpr Vec3<T> cross(const Vec3<T>& a, const Vec3<T>& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
template <typename T>
inline T length(const Vec3<T>& v) { return std::sqrt(dot(v, v)); }
template <typename T>
constexpr T length_squared(const Vec3<T>& v) { return dot(v, v); }
template <typename T>
inline Vec3<T> normalize(const Vec3<T>& v) {
  const T len = length(v);
  return len > T(0) ? v / len : v;
}
template <typename T>
constexpr Vec3<T> min(const Vec3<T>& a, const Vec3<T>& b) {
  return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)};
}
template <typename T>
constexpr Vec3<T> max(const Vec3<T>& a, const Vec3<T>& b) {
  return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)};
}

using Vec3f = Vec3<float>;
using Vec3d = Vec3<double>;

/// An orthonormal basis around a unit normal (Duff et al. 2017, "Building an Orthonormal
/// Basis, Revisited"): frame.to_world(local) with local z along the normal.
struct Frame {
  Vec3f s, t, n;
  static Frame from_normal(const Vec3f& n) {
    const float sign = std::copysign(1.0f, n.z);
    const float a = -1.0f / (sign + n.z);
    const float b = n.x * n.y * a;
    return {Vec3f{1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x},
            Vec3f{b, sign + n.y * n.y * a, -n.y}, n};
  }
  Vec3f to_world(const Vec3f& v) const { return s * v.x + t * v.y + n * v.z; }
  Vec3f to_local(const Vec3f& v) const { return {dot(v, s), dot(v, t), dot(v, n)}; }
};

/// Linear RGB radiometric quantity (radiance in W/sr/m^2, reflectance, throughput).
struct Rgb {
  float r = 0, g = 0, b = 0;

  constexpr Rgb() = default;
  constexpr Rgb(float r_, float g_, float b_) : r(r_), g(g_), b(b_) {}
  constexpr explicit Rgb(float v) : r(v), g(v), b(v) {}

  constexpr float operator[](int i) const { return i == 0 ? r : (i == 1 ? g : b); }
  constexpr float& operator[](int i) { return i == 0 ? r : (i == 1 ? g : b); }
  constexpr Rgb operator+(const Rgb& o) const { return {r + o.r, g + o.g, b + o.b}; }
  constexpr Rgb operator-(const Rgb& o) const { return {r - o.r, g - o.g, b - o.b}; }
  constexpr Rgb operator*(const Rgb& o) const { return {r * o.r, g * o.g, b * o.b}; }
  constexpr Rgb operator*(float s) const { return {r * s, g * s, b * s}; }
  constexpr Rgb operator/(float s) const { return {r / s, g / s, b / s}; }
  constexpr Rgb& operator+=(const Rgb& o) { r += o.r; g += o.g; b += o.b; return *this; }
  constexpr Rgb& operator*=(const Rgb& o) { r *= o.r; g *= o.g; b *= o.b; return *this; }
  constexpr Rgb& operator*=(float s) { r *= s; g *= s; b *= s; return *this; }
  constexpr bool operator==(const Rgb& o) const = default;

  constexpr float max_component() const { return std::max(r, std::max(g, b)); }
  constexpr float min_component() const { return std::min(r, std::min(g, b)); }
  constexpr float average() const { return (r + g + b) / 3.0f; }
  constexpr bool is_black() const { return r == 0 && g == 0 && b == 0; }
};

constexpr Rgb operator*(float s, const Rgb& c) { return c * s; }

/// Radiance's luminous efficacy and primaries: luminance in cd/m^2 of an RGB radiance
/// in W/sr/m^2 (Radiance reference manual, "luminance = 179 * (.265 R + .670 G + .065 B)").
constexpr float kWhiteEfficacy = 179.0f;
constexpr float brightness(const Rgb& c) { return 0.265f * c.r + 0.670f * c.g + 0.065f * c.b; }
constexpr float luminance_cd(const Rgb& c) { return kWhiteEfficacy * brightness(c); }

constexpr float kPi = 3.14159265358979323846f;
constexpr double kPiD = 3.14159265358979323846;

}  // namespace rod
