#pragma once
/// Radiance's BSDF data files with Klems matrices: the LBNL WINDOW XML that genBSDF,
/// WINDOW and the Complex Glazing Database write (`WindowElement`, `AngleBasis`,
/// `WavelengthData` blocks of `ScatteringData`), read as bsdf_m.c reads them. Tensor
/// trees (`IncidentDataStructure` TensorTree3/4) are refused.
///
/// Directions are local to the surface (z its front normal, y its up vector, x = y × z)
/// and point away from it. A matrix maps an incident direction `in` to an outgoing one
/// `out`; m_bsdf.c looks them up with the viewer's direction as `in` and the light's as
/// `out` (its "reverse ray-tracing", the same for a reciprocal BSDF), and so does RoD.
/// Radiance's front and back are WINDOW's reversed (bsdf_m.c): "Transmission Front" in
/// the file is Radiance's tb, and so on.
#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "rod/core/expected.h"
#include "rod/math/vec.h"

namespace rod {

/// A Klems angle basis: rings of polar angle, each split into equal azimuth patches
/// centred on multiples of 360 / phis (bsdf_m.c's fo_getndx()).
class KlemsBasis {
 public:
  /// `bounds`: the rings' polar bounds in degrees, rising from 0, one more than `phis`
  /// (each ring's patch count, 1 only for the first ring); the last bound at most 90.
  /// The message of an error says what is wrong, the caller where.
  static Expected<KlemsBasis> make(const std::vector<double>& bounds, const std::vector<int>& phis);

  int size() const { return m_size; }
  /// The patch a direction with z >= 0 falls in; -1 below the plane or past the last ring.
  int patch(const Vec3f& d) const;
  /// pi (cos^2 of the ring's lower bound - cos^2 of its upper) / phis.
  float projected_solid_angle(int patch) const { return m_psa[std::size_t(m_ring_of[std::size_t(patch)])]; }
  float smallest_projected_solid_angle() const { return *std::min_element(m_psa.begin(), m_psa.end()); }
  /// A direction in `patch` (z >= 0), uniform in projected solid angle for uniform u1, u2.
  Vec3f sample(int patch, float u1, float u2) const;
  /// The middle of a patch (in projected solid angle and azimuth).
  Vec3f centre(int patch) const { return sample(patch, 0.5f, 0.5f); }

 private:
  std::vector<double> m_bounds;  ///< degrees
  std::vector<float> m_cos2;  ///< cos^2 of ring k's lower bound at k, of its upper at k + 1
  std::vector<int> m_phis, m_first, m_ring_of;
  std::vector<float> m_psa;  ///< per ring
  int m_size = 0;
};

/// aBSDF's "through" component for a view direction (m_bsdf.c's compute_through()): the
/// transmittance of the peak straight through (`peak`, the view continues unscattered
/// with it) and the mean BTDF around it (`surround`, 1/sr), both without the Lambertian
/// part; black where the transmission has no peak there. `patches`: the outgoing patches
/// whose rest makes the peak (traced apart, the rest leaves them out, so that they are
/// not counted twice); `reach_psa` the smallest patch's projected solid angle, which
/// sizes the cone of direct light that takes the surround instead of the rest.
struct KlemsThrough {
  Rgb peak, surround;
  float reach_psa = 0;
  std::array<std::int16_t, 29> patches{};
  int count = 0;
  bool in_peak(int out_patch) const {
    for (int k = 0; k < count; ++k)
      if (patches[std::size_t(k)] == out_patch) return true;
    return false;
  }
};

/// One of the four scattering matrices; Radiance's names: rf (in and out on the front),
/// rb, tf (in on the front, out behind), tb.
enum class KlemsPart : std::uint8_t { rf, rb, tf, tb };

class KlemsBsdf {
 public:
  /// Parses the XML in `bytes`; errors name `shown` and the line.
  static Expected<std::shared_ptr<const KlemsBsdf>> parse(std::string_view bytes, const std::string& shown);

  bool has(KlemsPart p) const { return !m_parts[index(p)].value.empty(); }
  bool transmits() const { return has(KlemsPart::tf) || has(KlemsPart::tb); }
  /// The most a direction scatters into part p: its Lambertian part plus the largest
  /// albedo of the rest (loadbsdf.c's checkDF() warns above 1.01), by brightness.
  float max_scattering(KlemsPart p) const;
  /// The Lambertian part that bsdf_m.c's extract_diffuse() takes out of a matrix (its
  /// minimum times pi, if over .01): reflectance or transmittance.
  Rgb lambertian(KlemsPart p) const { return m_parts[index(p)].lambertian; }
  /// The rest (1/sr) from `in` to `out`; black where either is on the wrong side.
  Rgb value(KlemsPart p, const Vec3f& in, const Vec3f& out) const;
  /// value() averaged over `in` moved across a square of side sqrt(projected solid angle)
  /// of the smaller of the two patches, as m_bsdf.c's direct_specular_OK() jitters the
  /// view direction over four random points to "fuzz BSDF cells"; here the mean over the
  /// square by a fixed 4 x 4 grid, so that the value is a smooth function.
  Rgb smoothed_value(KlemsPart p, const Vec3f& in, const Vec3f& out) const;
  /// The rest's directional albedo for `in`: the integral of value · |cos(out)| over out.
  Rgb albedo(KlemsPart p, const Vec3f& in) const;
  /// Draws `out` for `in` from the rest, in proportion to brightness(value) · |cos(out)|
  /// (a patch by its share, as bsdf_m.c's make_cdist(), then a point of it uniform in
  /// projected solid angle); false where the rest is black. `pdf` is per solid angle.
  bool sample(KlemsPart p, const Vec3f& in, float u0, float u1, float u2, Vec3f& out, float& pdf) const;
  /// The solid-angle pdf with which sample() draws `out` for `in`.
  float pdf(KlemsPart p, const Vec3f& in, const Vec3f& out) const;
  /// compute_through() for the view `in` through part p (tf from the front, tb from the
  /// back): the rest and Lambertian part at 29 directions about the straight line, the
  /// peak those that lie in patches as small as the smallest and within 8 times the
  /// brightest's mean, the rest the surround; none without a surround of at least a fifth
  /// of the peak's solid angle or with a peak under 0.05 %.
  KlemsThrough through(KlemsPart p, const Vec3f& in) const;
  const KlemsBasis& basis() const { return m_basis; }
  /// The patches of in and out for part p (bsdf_m.c's fi/bi/fo/bo_getndx()); -1 on the
  /// wrong side.
  int in_patch(KlemsPart p, const Vec3f& in) const;
  int out_patch(KlemsPart p, const Vec3f& out) const;

 private:
  struct Part {
    std::vector<Rgb> value;  ///< [out * n + in], the minimum taken out
    /// Per in patch, n + 1 running sums of brightness(value) · psa over the out patches.
    std::vector<float> cdf;
    std::vector<Rgb> albedo;  ///< per in patch
    Rgb lambertian;
  };
  static std::size_t index(KlemsPart p) { return std::size_t(p); }
  void finish(Part& part);

  KlemsBasis m_basis;
  std::array<Part, 4> m_parts;
  friend class KlemsReader;
};

}  // namespace rod
