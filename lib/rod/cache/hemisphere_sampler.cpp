#include "rod/cache/hemisphere_sampler.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

namespace rod {
namespace {

struct Stratum {
  Rgb sum;        ///< summed radiance of its samples
  int count = 0;
  float min_distance = std::numeric_limits<float>::infinity();
  float inv_distance_sum = 0;  ///< for the harmonic mean over all samples
  /// Summed second derivatives of the samples' form factors (tangent plane xx, xy, yy),
  /// weighted by their brightness (`lit`) and not (`geometric`).
  std::array<float, 3> lit{}, geometric{};
  float lit_gradient[2] = {0, 0};  ///< likewise the first derivatives (x, y), by brightness
  Rgb mean() const { return count > 0 ? sum / float(count) : Rgb{}; }
};

/// The first and second derivatives, in the tangent plane, of the form factor of a small
/// patch hit at distance r in direction w (unit; tangent part wt), whose normal mu (the
/// hit's normal turned along w) makes cos_e = mu . w, per unit of the patch's share of the
/// hemisphere. Derivation: a patch of area A = r^2 dOmega / cos_e contributes
/// L A (n . D)(mu . D) / (pi |D|^4) with D = hit - x; differentiating in x at the record's
/// point and keeping the tangential part gives, per L dOmega cos(theta) / pi,
///   gradient (4 wt - mu_t / cos_e) / r,
///   Hessian  (24 wt wt^T - 4 I - 4 (mu_t wt^T + wt mu_t^T) / cos_e) / r^2.
/// Checks: the Hessian integrates to zero over a sphere around the point and under a
/// parallel plane (irradiance that does not change), and gives -3/h^2 under a small
/// sphere at height h (tests/lib/irradiance_cache_test.cpp).
struct PatchDerivatives {
  float gradient[2];
  std::array<float, 3> hessian;  ///< xx, xy, yy
};

PatchDerivatives patch_derivatives(float wx, float wy, float mx, float my, float cos_e, float r) {
  const float c = std::max(cos_e, 0.1f);  // grazing hits: bounded, not infinite
  const float k = 4 / c, inv_cos = 1 / c;
  const float inv_r2 = 1 / (r * r);
  return {{(4 * wx - mx * inv_cos) / r, (4 * wy - my * inv_cos) / r},
          {(24 * wx * wx - 4 - 2 * k * mx * wx) * inv_r2,
           (24 * wx * wy - k * (mx * wy + wx * my)) * inv_r2,
           (24 * wy * wy - 4 - 2 * k * my * wy) * inv_r2}};
}

/// Largest |eigenvalue| of the symmetric 2 x 2 matrix (xx, xy, yy).
float largest_eigenvalue(const std::array<float, 3>& h) {
  const float mean = 0.5f * (h[0] + h[2]);
  const float d = std::sqrt(0.25f * (h[0] - h[2]) * (h[0] - h[2]) + h[1] * h[1]);
  return std::max(std::fabs(mean + d), std::fabs(mean - d));
}

/// Antiderivative of tan(theta) over s = sin^2(theta): asin(sqrt s) - sqrt(s (1 - s)).
float ring_tan_integral(float s) {
  s = std::clamp(s, 0.0f, 1.0f);
  return std::asin(std::sqrt(s)) - std::sqrt(s * (1 - s));
}

}  // namespace

HemisphereResult sample_hemisphere(const Vec3f& p, const Vec3f& n, int level, float weight,
                                   const HemisphereSettings& settings, const CacheSettings& cache,
                                   Sampler& s, const HemisphereTrace& trace) {
  HemisphereResult result;
  // Ward & Heckbert's M x N strata with N ~ pi M (Radiance 4's divsample layout): M
  // rings of equal projected area in theta, N sectors in phi.
  const int divisions = std::max(settings.divisions, 12);
  const int m = std::max(2, int(std::sqrt(divisions / kPi) + 0.5));
  const int nphi = std::max(6, int(kPi * m + 0.5));
  const Frame frame = Frame::from_normal(n);
  std::vector<Stratum> strata(std::size_t(m * nphi));
  auto at = [&](int j, int k) -> Stratum& { return strata[std::size_t(j * nphi + ((k + nphi) % nphi))]; };
  auto shoot = [&](int j, int k) {
    const float u = s.next(), v = s.next();
    const float sin2 = (float(j) + u) / float(m);
    const float sin_t = std::sqrt(sin2), cos_t = std::sqrt(std::max(0.0f, 1 - sin2));
    const float phi = 2 * kPi * (float(k) + v) / float(nphi);
    const float wx = sin_t * std::cos(phi), wy = sin_t * std::sin(phi);
    const Vec3f dir = frame.to_world({wx, wy, cos_t});
    SampleHit hit;
    const Rgb l = trace(dir, hit);
    const float distance = hit.distance;
    ++result.rays;
    Stratum& st = at(j, k);
    st.sum += l;
    ++st.count;
    if (distance < st.min_distance) st.min_distance = distance;
    if (distance > 0 && std::isfinite(distance)) {
      st.inv_distance_sum += 1 / distance;
      Vec3f mu = length_squared(hit.normal) > 0.5f ? hit.normal : dir;  // unknown: facing
      if (dot(mu, dir) < 0) mu = -mu;
      const PatchDerivatives d =
          patch_derivatives(wx, wy, dot(mu, frame.s), dot(mu, frame.t), dot(mu, dir), distance);
      const float b = brightness(l);
      for (std::size_t c = 0; c < 3; ++c) {
        st.lit[c] += b * d.hessian[c];
        st.geometric[c] += d.hessian[c];
      }
      st.lit_gradient[0] += b * d.gradient[0];
      st.lit_gradient[1] += b * d.gradient[1];
    }
  };
  for (int j = 0; j < m; ++j)
    for (int k = 0; k < nphi; ++k) shoot(j, k);

  // Super-sampling: extra samples where the light changes most (Radiance 4's idea,
  // ambsupersamp). Radiance and Ward's own estimate measure how much a stratum's first
  // sample differs from its neighbours, which makes the allocation depend on that very
  // sample: a stratum whose first sample caught a bright spot gets more samples and is
  // pulled back, one whose sample missed it keeps its dark value, and the record comes
  // out dark (-5.7% at -ad 128 -as 128 in the corridor). Here a stratum's need is
  // judged from its neighbours alone, the differences across it, (left - right)^2 +
  // (below - above)^2, and its share is taken of a total that leaves out the needs its
  // own sample entered (its neighbours'), so its count is independent of its own
  // samples and its mean stays unbiased (a total over all strata made the mean lean
  // bright by 2%: a bright first sample raised the total and so lowered its own count).
  // Counts follow the square root of the need (Neyman's allocation: proportional to the
  // standard deviation).
  if (settings.super_samples > 0) {
    std::vector<float> need(strata.size(), 0.0f);
    float total = 0;
    auto b = [&](int j, int k) { return brightness(at(j, k).mean()); };
    for (int j = 0; j < m; ++j) {
      for (int k = 0; k < nphi; ++k) {
        const float across = b(j, k - 1) - b(j, k + 1);
        float e = across * across;
        if (j > 0 && j + 1 < m) {
          const float up = b(j - 1, k) - b(j + 1, k);
          e += up * up;
        }
        need[std::size_t(j * nphi + k)] = std::sqrt(e);
        total += need[std::size_t(j * nphi + k)];
      }
    }
    auto need_at = [&](int j, int k) { return need[std::size_t(j * nphi + (k + nphi) % nphi)]; };
    const float strata_count = float(strata.size());
    if (total > 0) {
      for (int j = 0; j < m; ++j) {
        for (int k = 0; k < nphi; ++k) {
          // The needs that used this stratum's brightness: left and right always, the
          // rows above and below where they are inner rows (they look across rows).
          float own = need_at(j, k - 1) + need_at(j, k + 1);
          int left_out = 2;
          if (j - 1 >= 1 && j - 1 <= m - 2) own += need_at(j - 1, k), ++left_out;
          if (j + 1 >= 1 && j + 1 <= m - 2) own += need_at(j + 1, k), ++left_out;
          const float others = (total - own) * strata_count / (strata_count - float(left_out));
          if (!(others > 0)) continue;
          const float want = need[std::size_t(j * nphi + k)] / others * float(settings.super_samples);
          int extra = int(want);
          if (s.next() < want - float(extra)) ++extra;
          for (int i = 0; i < extra; ++i) shoot(j, k);
        }
      }
    }
  }

  Rgb value;
  float inv_sum = 0;
  int samples = 0;
  std::array<float, 3> lit{}, geometric{};
  float patch_gradient[2] = {0, 0};
  for (const Stratum& st : strata) {
    value += st.mean();
    inv_sum += st.inv_distance_sum;
    samples += st.count;
    if (st.count == 0) continue;
    for (std::size_t c = 0; c < 3; ++c) {
      lit[c] += st.lit[c] / float(st.count);
      geometric[c] += st.geometric[c] / float(st.count);
    }
    patch_gradient[0] += st.lit_gradient[0] / float(st.count);
    patch_gradient[1] += st.lit_gradient[1] / float(st.count);
  }
  value = value / float(strata.size());
  if (samples == 0) return result;

  // The Hessian relative to the value, with 1% of it as if every sample were as bright
  // as the mean (Radiance's floor, so that a black neighbourhood still has a radius).
  const float b_value = brightness(value);
  for (std::size_t c = 0; c < 3; ++c) {
    const float g = geometric[c] / float(strata.size());
    result.hessian[c] = b_value > 0 ? 0.99f * lit[c] / float(strata.size()) / b_value + 0.01f * g : g;
  }
  const float lambda = largest_eigenvalue({result.hessian[0], result.hessian[1], result.hessian[2]});
  if (lambda > 0) result.radius_hessian = std::sqrt(2 / lambda);

  // Gradients of E = pi * value (Ward & Heckbert 1992), by brightness; stored relative.
  const float e_total = kPi * b_value;
  Vec3f rot, trans, edge_trans;
  // A boundary between strata is an occluder's edge when one side's nearest hit is more
  // than twice as far as the other's (or escaped): moving the point uncovers or hides what
  // lies behind it.
  constexpr float kEdgeRatio = 2;
  auto is_edge = [&](const Stratum& a, const Stratum& b) {
    return std::max(a.min_distance, b.min_distance) > kEdgeRatio * std::min(a.min_distance, b.min_distance);
  };
  for (int k = 0; k < nphi; ++k) {
    const float phi_c = 2 * kPi * (float(k) + 0.5f) / float(nphi);
    const float phi_lo = 2 * kPi * float(k) / float(nphi);
    const Vec3f u_k = frame.to_world({std::cos(phi_c), std::sin(phi_c), 0});
    const Vec3f v_k = frame.to_world({-std::sin(phi_c), std::cos(phi_c), 0});
    const Vec3f v_lo = frame.to_world({-std::sin(phi_lo), std::cos(phi_lo), 0});
    float rot_sum = 0, radial = 0, azimuthal = 0, radial_edge = 0, azimuthal_edge = 0;
    for (int j = 0; j < m; ++j) {
      const float lj = brightness(at(j, k).mean());
      const float sin2_c = (float(j) + 0.5f) / float(m);
      // The ring's mean of tan(theta) over sin^2(theta) in [j/M, (j+1)/M], exactly:
      // the midpoint value misses the pole of tan at the horizon (6% low at M = 36).
      // Sign: tilting the normal towards azimuth phi_k raises the cosines of the samples
      // there, so bright light at phi_k gives a gradient along v_k (Ward & Heckbert's
      // formula writes -tan with the opposite orientation of v_k).
      rot_sum += float(m) * (ring_tan_integral(float(j + 1) / float(m)) - ring_tan_integral(float(j) / float(m))) * lj;
      if (j > 0) {
        const float sin2_lo = float(j) / float(m);
        const float r = std::min(at(j, k).min_distance, at(j - 1, k).min_distance);
        if (std::isfinite(r) && r > 0) {
          const float term = std::sqrt(sin2_lo) * (1 - sin2_lo) / r * (lj - brightness(at(j - 1, k).mean()));
          radial += term;
          if (is_edge(at(j, k), at(j - 1, k))) radial_edge += term;
        }
      }
      const float r = std::min(at(j, k).min_distance, at(j, k - 1).min_distance);
      if (std::isfinite(r) && r > 0) {
        const float cos_lo = std::sqrt(1 - float(j) / float(m));
        const float cos_hi = std::sqrt(std::max(0.0f, 1 - float(j + 1) / float(m)));
        const float term = (cos_lo - cos_hi) / (std::sqrt(sin2_c) * r) * (lj - brightness(at(j, k - 1).mean()));
        azimuthal += term;
        if (is_edge(at(j, k), at(j, k - 1))) azimuthal_edge += term;
      }
    }
    rot += v_k * (rot_sum * kPi / float(m * nphi));
    trans += u_k * (radial * 2 * kPi / float(nphi)) + v_lo * azimuthal;
    edge_trans += u_k * (radial_edge * 2 * kPi / float(nphi)) + v_lo * azimuthal_edge;
  }

  IrradianceRecord& rec = result.record;
  rec.position = p;
  rec.normal = n;
  rec.value = value;
  rec.level = std::uint8_t(std::clamp(level, 0, 255));
  rec.weight = weight;
  // Ward & Heckbert's translational gradient over the occluders' edges alone sees what an
  // edge uncovers as the point moves (the light in a slot under a cabinet); the patch
  // gradient does not.
  float occlusion_gradient = 0;
  if (e_total > 0) {
    rec.rot_gradient = rot / e_total;
    rec.trans_gradient = trans / e_total;
    occlusion_gradient = length(edge_trans) / e_total;
    if (cache.model == RecordModel::hessian) {
      // The patches' first derivative, relative (value = E / pi, the same units).
      const float k = 1 / (float(strata.size()) * b_value);
      rec.trans_gradient = frame.s * (patch_gradient[0] * k) + frame.t * (patch_gradient[1] * k);
    }
  }
  // Harmonic mean distance (Ward 1988), escaped samples counting as infinitely far.
  const float harmonic = inv_sum > 0 ? float(samples) / inv_sum : std::numeric_limits<float>::infinity();
  float radius = cache.model == RecordModel::hessian ? result.radius_hessian : harmonic;
  if (!std::isfinite(radius)) radius = cache.max_radius;
  const float g = length(rec.trans_gradient);
  // With the occlusion guard a level-0 record's limit takes the larger of the stored
  // gradient and Ward & Heckbert's over the occluders' edges (as Radiance's Hessian records
  // see them): with the patch gradient alone, records in the corner scene's gaps were 3-4x
  // Radiance's and lit them 2x too bright. At level 0 only: at every level it cost 47-97 %
  // more time on four of the eight ic_peers scenes (records crowd at every bounce). Over
  // the edges alone, not every stratum boundary: the corner's 0.00207 falls to 0.00118
  // (all boundaries: 0.00110; rpict 0.00121) for 2 % more time (64 x 64 -ab 8 -aa .2,
  // medians of 3), and a cold 500 x 500 -ab 1 corridor frame makes 1.5x the records in
  // 1.4x the time, where all boundaries made 2.4x in 2.1x.
  const bool occlusion_limit = cache.guards.occlusion_gradient && level == 0;
  const float g_limit = occlusion_limit ? std::max(g, occlusion_gradient) : g;
  if (cache.guards.gradient_limit && g_limit * radius > 1) radius = 1 / g_limit;
  // -ar's minimum radius keeps records from crowding. But where a wall stands closer than
  // the minimum reach, the irradiance changes on the scale of that distance (a sunlit
  // plinth 1.7 cm away on the colonnade, a record inflated to reach 31 cm at -aa .1 and
  // light the floor at its foot 2-4x too bright). At level 0, at most one record per
  // primary sample, the reach may stop at the nearest hit instead, down to a quarter of
  // the minimum radius: as if -ar were 4x larger there. Colonnade, 64 x 64 -ab 8, relMSE
  // (no guard / quarter / unbounded): -aa .2 0.0149 / 0.0098 / 0.0101, -aa .1 0.0178 /
  // 0.0087 / 0.0085; but a warm 500 x 500 -ab 2 cache took 5.8 / 8.2 / 12.7 s and a frame
  // from it 1.98 / 2.08 / 2.74 s, unbounded records crowding every column's foot.
  constexpr float kNearestRefinement = 4;
  float lower = cache.min_radius;
  if (cache.guards.near_occluder && level == 0 && cache.accuracy > 0) {
    float nearest = std::numeric_limits<float>::infinity();
    for (const Stratum& st : strata) nearest = std::min(nearest, st.min_distance);
    if (std::isfinite(nearest) && nearest > 0)
      lower = std::max(cache.min_radius / kNearestRefinement, std::min(lower, nearest / cache.accuracy));
    // Nor below the camera ray's pixel: a reach under the pixel's footprint resolves
    // nothing the pixel shows, and every new sample position inside the pixel would miss
    // the records its earlier samples made (Tabellion & Lamorlette 2004 clamp radii in
    // screen space for the same reason). Never above -ar's minimum, so a record keeps at
    // most Radiance's own size when a later frame comes closer.
    lower = std::max(lower, std::min(cache.min_radius, settings.min_reach / cache.accuracy));
  }
  radius = std::max(radius, lower);
  radius /= std::sqrt(std::max(weight, 1e-6f));
  radius = std::min(radius, cache.max_radius);
  rec.radius = radius;
  if (cache.guards.gradient_limit && g * radius > 1) rec.trans_gradient = rec.trans_gradient / (g * radius);

  // The corral: sectors where a near-horizontal sample hit inside the record's reach.
  const float reach = radius * cache.accuracy;
  for (int j = std::max(0, m - 2); j < m; ++j) {
    const float sin_t = std::sqrt((float(j) + 0.5f) / float(m));
    for (int k = 0; k < nphi; ++k) {
      if (at(j, k).min_distance * sin_t >= reach) continue;
      const float phi = 2 * kPi * (float(k) + 0.5f) / float(nphi);
      rec.corral |= std::uint16_t(1u << std::min(15, int(phi * (16 / (2 * kPi)))));
    }
  }
  result.ok = true;
  return result;
}

}  // namespace rod
