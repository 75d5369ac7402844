#include "rod/render/bsdf.h"

#include <array>
#include <cmath>

namespace rod {
namespace {

constexpr float kTiny = 1e-6f;  // Radiance's FTINY

Vec3f reflect(const Vec3f& wo, const Vec3f& n) { return n * (2 * dot(wo, n)) - wo; }

Vec3f cosine_hemisphere(const Vec3f& n, Sampler& s) {
  // Malley's method: a uniform point on the disc lifted to the hemisphere.
  const float u1 = s.next(), u2 = s.next();
  const float r = std::sqrt(u1), phi = 2 * kPi * u2;
  const float z = std::sqrt(std::max(0.0f, 1 - u1));
  return Frame::from_normal(n).to_world({r * std::cos(phi), r * std::sin(phi), z});
}

/// Radiance's Gaussian facet distribution (Ward 1992, as sampled by normal.c's
/// gaussamp): tan(delta) = sqrt(-alpha^2 ln u); density over the solid angle of the
/// direction m about the axis `a`, normalised over the hemisphere.
float gaussian_density(float alpha2, float cos_delta) {
  if (cos_delta <= 0) return 0;
  const float c2 = cos_delta * cos_delta;
  const float tan2 = (1 - c2) / c2;
  return std::exp(-tan2 / alpha2) / (kPi * alpha2 * c2 * cos_delta);
}

Vec3f sample_gaussian(const Vec3f& axis, float alpha2, Sampler& s) {
  const float phi = 2 * kPi * s.next();
  const float u = 1 - s.next();  // (0, 1]
  const float tan_delta = std::sqrt(-alpha2 * std::log(u));
  const Frame f = Frame::from_normal(axis);
  return normalize(f.to_world({tan_delta * std::cos(phi), tan_delta * std::sin(phi), 1}));
}

/// Ward's anisotropic slope distribution about the unit axis `a`, with unit tangents `t`
/// and `b` and mean square slopes a2t, a2b: the slopes (m.t, m.b) / (m.a) of the direction
/// m are Gaussian, density exp(-(st^2 / a2t + sb^2 / a2b)) / (pi sqrt(a2t a2b)), so over
/// the solid angle of m that divided by (m.a)^3. With a2t = a2b, gaussian_density().
float aniso_density(const Vec3f& m, const Vec3f& a, const Vec3f& t, const Vec3f& b, float a2t, float a2b) {
  const float c = dot(m, a);
  if (c <= 0) return 0;
  const float st = dot(m, t) / c, sb = dot(m, b) / c;
  return std::exp(-(st * st / a2t + sb * sb / a2b)) / (kPi * std::sqrt(a2t * a2b) * c * c * c);
}

/// A direction drawn from aniso_density() (aniso.c's agaussamp(): the slopes as a 2-D
/// Gaussian, r^2 = -ln u).
Vec3f sample_aniso(const Vec3f& a, const Vec3f& t, const Vec3f& b, float a2t, float a2b, Sampler& s) {
  const float phi = 2 * kPi * s.next();
  const float r = std::sqrt(-std::log(1 - s.next()));  // 1 - next() in (0, 1]
  return normalize(a + t * (std::sqrt(a2t) * r * std::cos(phi)) + b * (std::sqrt(a2b) * r * std::sin(phi)));
}

/// Schlick's Fresnel factor (1 - cos)^5, as ashikhmin.c's schlick_fres().
float schlick(float cos_theta) {
  const float p = 1 - cos_theta;
  return p * p * p * p * p;
}

/// A half vector drawn from Ashikhmin and Shirley's distribution, as ashikhmin.c's
/// ashiksamp(): density sqrt((nu + 1)(nv + 1)) / (2 pi) (h.n)^(nu cos^2 phi + nv sin^2 phi)
/// over the solid angle of h; false when it falls at the horizon.
bool sample_ashikhmin(const Vec3f& n, const Vec3f& u, const Vec3f& v, float nu, float nv, Sampler& s, Vec3f& h) {
  const float phi = 2 * kPi * s.next();
  float c = std::sqrt(nv + 1) * std::cos(phi), sn = std::sqrt(nu + 1) * std::sin(phi);
  const float norm = 1 / std::sqrt(c * c + sn * sn);
  c *= norm;
  sn *= norm;
  const float cos_t = std::pow(1 - s.next(), 1 / (nu * c * c + nv * sn * sn + 1));
  if (!(cos_t > kTiny)) return false;
  const float sin_t = std::sqrt(std::max(0.0f, 1 - cos_t * cos_t));
  h = u * (c * sin_t) + v * (sn * sin_t) + n * cos_t;
  return true;
}

/// The frame of an anisotropic transmission lobe about a = -wo: u made perpendicular to
/// it (or, when u is along it, v made perpendicular and u's direction across that).
void transmit_frame(const NormalLobes& l, const Vec3f& a, Vec3f& t, Vec3f& b) {
  t = l.u - a * dot(l.u, a);
  if (length_squared(t) >= 1e-8f) {
    t = normalize(t);
    b = cross(a, t);
  } else {  // u along the axis: v sets b, and t (u's roughness) is across it
    b = normalize(l.v - a * dot(l.v, a));
    t = cross(b, a);
  }
}

/// The lobes' brightness, in NormalLobes::p's order: what sample_bsdf() chooses them by.
std::array<float, 4> lobe_brightness(const NormalLobes& l) {
  return {brightness(l.diffuse_reflect), brightness(l.specular_reflect), brightness(l.diffuse_transmit),
          brightness(l.specular_transmit)};
}

/// Sets each lobe's selection probability to its weight's share of all weights and
/// `through`'s (an aBSDF's through component) into through_p; a negative weight is
/// chosen never but counts in the sum as it is.
void choose_lobes(NormalLobes& l, const std::array<float, 4>& w, float through = 0) {
  const float total = w[0] + w[1] + w[2] + w[3] + through;
  for (int i = 0; i < 4; ++i) l.p[i] = total > 0 ? std::max(0.0f, w[std::size_t(i)]) / total : 0;
  l.through_p = total > 0 ? through / total : 0;
}

}  // namespace

NormalLobes normal_lobes(const Material& m, float cos_o) {
  NormalLobes l;
  if (m.ashikhmin) {  // ashikhmin.c: the diffuse colour as it is, the specular's Fresnel by Schlick
    l.aniso = l.ashikhmin = true;
    l.power_u = m.roughness;
    l.power_v = m.roughness_v;
    l.alpha2 = 2 / (l.power_u + 2);
    l.alpha_v2 = 2 / (l.power_v + 2);
    l.u = m.aniso_u;
    l.v = m.aniso_v;
    l.diffuse_reflect = m.color;
    if (m.specular_color.max_component() > kTiny)
      l.specular_reflect = m.specular_color + (Rgb(1.0f) - m.specular_color) * schlick(cos_o);
    const float d = std::max(0.0f, brightness(l.diffuse_reflect)), sp = std::max(0.0f, brightness(l.specular_reflect));
    if (d + sp > 0) l.p[0] = d / (d + sp), l.p[1] = sp / (d + sp);
    return l;
  }
  l.alpha2 = m.roughness * m.roughness;
  if (m.is_anisotropic()) {
    // The build refuses roughness at or below Radiance's FTINY; a mixture with a pure
    // material may come closer to 0, kept off it.
    l.aniso = true;
    l.alpha2 = std::max(l.alpha2, 1e-12f);
    l.alpha_v2 = std::max(m.roughness_v * m.roughness_v, 1e-12f);
    l.u = m.aniso_u;
    l.v = m.aniso_v;
  }
  l.pure = !l.aniso && l.alpha2 <= kTiny;
  float rspec = m.specularity, fest = 0;
  if (l.pure && rspec >= 0.01f) {
    fest = radiance_fresnel_estimate(cos_o);
    rspec += fest * (1 - rspec);
  }
  float trans = 0, tspec = 0;
  if (m.kind == MaterialKind::trans) {
    trans = m.transmissivity * (1 - rspec);
    tspec = trans * m.transmitted_specular;
  }
  const float tdiff = trans - tspec;
  const float rdiff = std::max(0.0f, 1 - trans - rspec);
  l.diffuse_reflect = m.color * rdiff;
  l.diffuse_transmit = m.color * tdiff;
  l.specular_transmit = m.color * tspec;
  if (m.kind != MaterialKind::metal) {
    l.specular_reflect = Rgb(rspec);
  } else if (fest > kTiny) {
    const float d = rspec * (1 - fest);
    l.specular_reflect = Rgb(fest) + m.color * d;
  } else {
    l.specular_reflect = m.color * rspec;
  }
  choose_lobes(l, lobe_brightness(l));
  return l;
}

namespace {

/// The local frame of BSDF data (z the front normal, y the up vector, x = y x z) and the
/// parts seen from wo.
void klems_frame(const Material& m, const Vec3f& n_front, const Vec3f& wo, NormalLobes& l) {
  const bool front = dot(n_front, wo) >= 0;
  l.klems = m.klems;
  l.kz = n_front;
  l.ky = m.aniso_u;
  l.kx = cross(l.ky, n_front);
  l.klems_reflect = front ? KlemsPart::rf : KlemsPart::rb;
  l.klems_transmit = front ? KlemsPart::tf : KlemsPart::tb;
  l.tint = m.color;
}

Vec3f to_klems(const NormalLobes& l, const Vec3f& d) { return {dot(d, l.kx), dot(d, l.ky), dot(d, l.kz)}; }

/// The through component for the local view `lo` in `l`'s frame, tinted by the pattern.
KlemsThrough tinted_through(const Material& m, const NormalLobes& l, const Vec3f& lo) {
  KlemsThrough t = m.klems->through(l.klems_transmit, lo);
  t.peak *= m.color;
  t.surround *= m.color;
  return t;
}

}  // namespace

NormalLobes one_side(const NormalLobes& lobes, bool reflection) {
  NormalLobes l = lobes;
  if (reflection) {
    l.diffuse_transmit = l.specular_transmit = Rgb{};
    l.only_reflect = true;
  } else {
    l.diffuse_reflect = l.specular_reflect = Rgb{};
    l.only_transmit = true;
  }
  return l;
}

KlemsThrough bsdf_through(const Material& m, const Vec3f& n_front, const Vec3f& wo) {
  if (!m.through || m.klems == nullptr || m.kind != MaterialKind::bsdf_data) return {};
  NormalLobes l;
  klems_frame(m, n_front, wo, l);
  return tinted_through(m, l, to_klems(l, wo));
}

namespace {

/// A brdf_function's lobes as Scene::shade() computed them (m_brdf.c): the diffuse parts,
/// BRTDfunc's mirror and straight rays as pure specular lobes, and the function.
NormalLobes brdf_function_lobes(const Material& m) {
  const BrdfShade& b = m.brdf;
  NormalLobes l;
  l.pure = true;
  l.function = b.functions != nullptr ? &b : nullptr;
  l.diffuse_reflect = b.diffuse_reflect;
  l.diffuse_transmit = b.diffuse_transmit;
  l.specular_reflect = b.mirror;
  l.specular_transmit = b.through;
  // The function's share of path's samples: its scale's brightness (its albedo is not
  // known without integrating it).
  const float fr = l.function && b.reflects() ? std::max(0.0f, brightness(b.reflect_scale)) : 0.0f;
  const float ft = l.function && b.transmits() ? std::max(0.0f, brightness(b.transmit_scale)) : 0.0f;
  std::array<float, 4> w = lobe_brightness(l);
  for (float& x : w) x = std::max(0.0f, x);
  w[0] += fr;
  w[2] += ft;
  choose_lobes(l, w);
  return l;
}

}  // namespace

NormalLobes lobes_at(const Material& m, const Vec3f& n_front, const Vec3f& wo, bool through_apart) {
  if (m.kind == MaterialKind::brdf_function) return brdf_function_lobes(m);
  const float d = dot(n_front, wo);
  if (m.kind != MaterialKind::bsdf_data || m.klems == nullptr) return normal_lobes(m, std::max(std::fabs(d), 0.001f));
  // m_bsdf.c: seen from the front, rf, tf and the front's Lambertian parts; from the
  // back, rb, tb and the back's. The matrices are looked up with wo as their incident
  // direction and wi as the outgoing one, as m_bsdf.c does.
  NormalLobes l;
  const KlemsBsdf& k = *m.klems;
  const bool front = d >= 0;
  klems_frame(m, n_front, wo, l);
  const Vec3f lo = to_klems(l, wo);
  l.diffuse_reflect = (k.lambertian(l.klems_reflect) + (front ? m.extra_front : m.extra_back)) * m.color;
  l.diffuse_transmit = (k.lambertian(l.klems_transmit) + m.extra_transmit) * m.color;
  l.specular_reflect = k.albedo(l.klems_reflect, lo);
  l.specular_transmit = k.albedo(l.klems_transmit, lo) * m.color;
  if (m.through) {
    l.through = tinted_through(m, l, lo);
    l.through_apart = through_apart && !l.through.peak.is_black();
    // Traced apart, the peak leaves the sampled rest what is left of its albedo
    // (sample_sdf(): SDdirectHemi() less the through component's brightness).
    if (l.through_apart) {
      const Rgb& a = l.specular_transmit;
      const Rgb& t = l.through.peak;
      l.specular_transmit = Rgb(std::max(0.0f, a.r - t.r), std::max(0.0f, a.g - t.g), std::max(0.0f, a.b - t.b));
    }
  }
  choose_lobes(l, lobe_brightness(l), l.through_apart ? std::max(0.0f, brightness(l.through.peak)) : 0.0f);
  return l;
}

namespace {

/// Whether wi lies in the cone about the through direction of wo (m_bsdf.c compares the
/// sum of the two local vectors' x and y with a squared radius).
bool in_through_cone(const Vec3f& lo, const Vec3f& li, float radius2) {
  const float dx = lo.x + li.x, dy = lo.y + li.y;
  return dx * dx + dy * dy <= radius2;
}

/// Draws wi from the reflected (or transmitted) rest of the BSDF data; `weight` its
/// f |cos| / pdf.
bool sample_klems(const NormalLobes& l, bool transmit, const Vec3f& wo, Sampler& s, Vec3f& wi, Rgb& weight) {
  const KlemsPart part = transmit ? l.klems_transmit : l.klems_reflect;
  const Vec3f lo = to_klems(l, wo);
  Vec3f lw;
  float pdf = 0;
  const float u0 = s.next(), u1 = s.next(), u2 = s.next();
  if (!l.klems->sample(part, lo, u0, u1, u2, lw, pdf)) return false;
  // The view's through component traced apart: samples in its patches are left out
  // (sample_sdcomp() leaves out a cone about the through direction; a large patch
  // reaches past it, and its part of the peak would count twice).
  if (transmit && l.through_apart && l.through.in_peak(l.klems->out_patch(part, lw))) return false;
  wi = l.kx * lw.x + l.ky * lw.y + l.kz * lw.z;
  weight = l.klems->value(part, lo, lw) * (std::fabs(lw.z) / pdf);
  if (transmit) weight *= l.tint;
  return true;
}

/// eval_normal() for BSDF data: its diffuse lobes and the rest of the side wi is on; for
/// light of solid angle `omega` near an aBSDF's through direction the surround instead of
/// the rest (direct_specular_OK()'s "check indirect over-counting"). `smooth`: the rest
/// fuzzed over the view's patch as direct_specular_OK() does (ic's direct light); path
/// evaluates the table itself, whose pdf sample_klems() follows.
Rgb eval_klems(const NormalLobes& l, const Vec3f& n, const Vec3f& wo, const Vec3f& wi, float& pdf, float omega,
               bool smooth) {
  const float cos_i = dot(n, wi);
  Rgb value;
  pdf = 0;
  if (cos_i == 0) return value;
  const bool reflected = cos_i > 0;
  if (reflected ? l.only_transmit : l.only_reflect) return value;
  value += (reflected ? l.diffuse_reflect : l.diffuse_transmit) * (std::fabs(cos_i) / kPi);
  pdf += l.p[reflected ? 0 : 2] * std::fabs(cos_i) / kPi;
  const float chosen = l.p[reflected ? 1 : 3];
  const KlemsPart part = reflected ? l.klems_reflect : l.klems_transmit;
  const Vec3f lo = to_klems(l, wo), li = to_klems(l, wi);
  // Traced apart, the peak's patches carry no rest (sample_klems() leaves them out).
  const bool peak_patch = !reflected && l.through_apart && l.through.in_peak(l.klems->out_patch(part, li));
  if (!reflected && !l.through.peak.is_black()) {
    const float t = omega * std::fabs(li.z), a = l.through.reach_psa;
    if (in_through_cone(lo, li, (2.5f * 4 / kPi) * (t + a + 2 * std::sqrt(t * a)))) {
      value += l.through.surround * std::fabs(li.z);
      if (chosen > 0 && !peak_patch) pdf += chosen * l.klems->pdf(part, lo, li);
      return value;
    }
  }
  if (peak_patch) return value;
  Rgb rest = (smooth ? l.klems->smoothed_value(part, lo, li) : l.klems->value(part, lo, li)) * std::fabs(li.z);
  if (!reflected) rest *= l.tint;
  value += rest;
  if (chosen > 0) pdf += chosen * l.klems->pdf(part, lo, li);
  return value;
}

/// f |cos| of the lobes and the pdf of sample_bsdf(); the specular values with roughness
/// `a2r` (reflection) and `a2t` (transmission), the pdf with the lobes' own; `omega` the
/// source's solid angle, which a brdf_function's functions get.
Rgb eval_normal(const NormalLobes& l, const Vec3f& n, const Vec3f& wo, const Vec3f& wi,
                float cos_o, float& pdf, float a2r, float a2t, float omega = 0) {
  if (l.klems) return eval_klems(l, n, wo, wi, pdf, 0.0f, false);  // path: no source size
  const float cos_i = dot(n, wi);
  Rgb value;
  pdf = 0;
  // m_brdf.c's dirbrdf(): nothing within FTINY of grazing.
  if (l.function && std::fabs(cos_i) > kTiny) value += l.function->value(wi, omega, cos_i > 0) * std::fabs(cos_i);
  if (cos_i > 0) {
    value += l.diffuse_reflect * (cos_i / kPi * (l.ashikhmin ? 1 - schlick(cos_i) : 1.0f));
    pdf += l.p[0] * cos_i / kPi;
    if (l.ashikhmin && l.p[1] > 0) {
      // ashikhmin.c's dirashik(): with the unit half vector h,
      // f cos_i = s sqrt((nu + 1)(nv + 1)) (h.n)^((nu (h.u)^2 + nv (h.v)^2) / (1 - (h.n)^2))
      //           cos_i / (8 pi (wi.h) max(cos_i, cos_o)).
      const Vec3f h = normalize(wi + wo);
      const float hn = dot(h, n);
      if (hn > 0) {
        const float hu = dot(h, l.u), hv = dot(h, l.v), sin2 = 1 - hn * hn;
        const float exponent = sin2 > 1e-12f ? (l.power_u * hu * hu + l.power_v * hv * hv) / sin2 : 0.0f;
        const float lobe = std::pow(hn, exponent) * std::sqrt((l.power_u + 1) * (l.power_v + 1));
        const float hw = std::max(dot(wi, h), kTiny);
        value += l.specular_reflect * (lobe * cos_i / (8 * kPi * hw * std::max(cos_i, cos_o)));
        pdf += l.p[1] * lobe / (2 * kPi) / (4 * hw);
      }
    } else if (l.aniso && l.p[1] > 0) {
      // aniso.c's diraniso(): with the unnormalised half vector h = wi + wo,
      // f cos_i = rs exp(-((h.u)^2 / au^2 + (h.v)^2 / av^2) / (h.n)^2) (h.h) cos_i
      //           / (pi au av (h.n)^4); a flat source's width widens both roughnesses.
      const float widen = a2r - l.alpha2, a2u = l.alpha2 + widen, a2v = l.alpha_v2 + widen;
      const Vec3f h = wi + wo;
      const float hn = dot(h, n);
      if (hn > 0) {
        const float hu = dot(h, l.u), hv = dot(h, l.v), hn2 = hn * hn;
        const float e = (hu * hu / a2u + hv * hv / a2v) / hn2;
        value += l.specular_reflect * (std::exp(-e) * dot(h, h) * cos_i / (kPi * hn2 * hn2 * std::sqrt(a2u * a2v)));
        const Vec3f hu_unit = normalize(h);
        pdf += l.p[1] * aniso_density(hu_unit, n, l.u, l.v, l.alpha2, l.alpha_v2) /
               (4 * std::max(dot(wo, hu_unit), kTiny));
      }
    } else if (!l.pure && l.p[1] > 0) {
      const Vec3f h = normalize(wi + wo);
      const float cos_d = dot(n, h);
      const float c2 = cos_d * cos_d;
      if (cos_d > 0) {
        // normal.c's dirnorm: f cos_i = rs exp(-tan^2 d / a^2) / (4 pi a^2 cos_o).
        value += l.specular_reflect * (std::exp(-((1 - c2) / c2) / a2r) / (4 * kPi * a2r * cos_o));
        pdf += l.p[1] * gaussian_density(l.alpha2, cos_d) / (4 * std::max(dot(wo, h), kTiny));
      }
    }
  } else if (cos_i < 0) {
    value += l.diffuse_transmit * (-cos_i / kPi);
    pdf += l.p[2] * (-cos_i) / kPi;
    if (l.aniso && l.p[3] > 0) {
      // aniso.c's diraniso(): h = wi + wo, how far wi is from straight through; the
      // Gaussian's width along the direction of h's part in the surface's plane,
      // f |cos_i| = ts exp(-|h|^2 (cos^2 psi / au^2 + sin^2 psi / av^2))
      //             sqrt(|cos_i| / (cos_o au^2 av^2)) / pi; a source's width widens both.
      const float widen = a2t - l.alpha2, a2u = l.alpha2 + widen, a2v = l.alpha_v2 + widen;
      const Vec3f h = wi + wo;
      const float hh = dot(h, h);
      float e = 0;
      if (hh > 1e-12f) {
        const float hn = dot(h, n), in_plane = 1 - hn * hn / hh;
        if (in_plane > 1e-12f) {
          const float hu = dot(h, l.u), hv = dot(h, l.v);
          e = (hu * hu / a2u + hv * hv / a2v) / in_plane;
        }
      }
      value += l.specular_transmit * (std::exp(-e) * std::sqrt(-cos_i / (cos_o * a2u * a2v)) / kPi);
      Vec3f t, b;
      transmit_frame(l, -wo, t, b);
      pdf += l.p[3] * aniso_density(wi, -wo, t, b, l.alpha2, l.alpha_v2);
    } else if (!l.pure && l.p[3] > 0) {
      value += l.specular_transmit * gaussian_density(a2t, dot(wi, -wo));
      pdf += l.p[3] * gaussian_density(l.alpha2, dot(wi, -wo));
    }
  }
  return value;
}

Rgb eval_normal(const NormalLobes& l, const Vec3f& n, const Vec3f& wo, const Vec3f& wi, float cos_o, float& pdf) {
  return eval_normal(l, n, wo, wi, cos_o, pdf, l.alpha2, l.alpha2);
}

}  // namespace

Rgb eval_lobes(const NormalLobes& lobes, const Vec3f& n, const Vec3f& wo, const Vec3f& wi, float cos_o,
               float source_omega, bool flat) {
  float pdf = 0;
  if (lobes.klems) return eval_klems(lobes, n, wo, wi, pdf, source_omega, true);
  const float a2r = lobes.alpha2 + (flat ? source_omega / (4 * kPi) : 0.0f);
  return eval_normal(lobes, n, wo, wi, cos_o, pdf, a2r, lobes.alpha2 + source_omega / kPi, source_omega);
}

bool sample_rough_specular(const NormalLobes& l, const Vec3f& n, const Vec3f& wo, bool transmit,
                           Sampler& s, Vec3f& wi, Rgb& weight) {
  if (l.klems) return sample_klems(l, transmit, wo, s, wi, weight);
  if (l.pure) return false;
  const float pdot = std::max(dot(n, wo), 0.001f);
  if (l.aniso) {
    if (!transmit) {
      Vec3f h;
      if (!l.ashikhmin) h = sample_aniso(n, l.u, l.v, l.alpha2, l.alpha_v2, s);
      else if (!sample_ashikhmin(n, l.u, l.v, l.power_u, l.power_v, s, h)) return false;
      wi = reflect(wo, h);
      if (dot(wi, n) <= 0) return false;
    } else {
      Vec3f t, b;
      transmit_frame(l, -wo, t, b);
      wi = sample_aniso(-wo, t, b, l.alpha2, l.alpha_v2, s);
      if (dot(wi, n) >= 0) return false;
    }
    NormalLobes one = l;  // the one lobe drawn from, alone
    one.diffuse_reflect = one.diffuse_transmit = Rgb{};
    (transmit ? one.specular_reflect : one.specular_transmit) = Rgb{};
    one.p[0] = one.p[2] = 0;
    one.p[1] = transmit ? 0.0f : 1.0f;
    one.p[3] = transmit ? 1.0f : 0.0f;
    float pdf = 0;
    const Rgb value = eval_normal(one, n, wo, wi, pdot, pdf);
    if (!(pdf > 0)) return false;
    weight = value / pdf;
    return true;
  }
  float pdf = 0;
  Rgb value;
  if (!transmit) {
    const Vec3f h = sample_gaussian(n, l.alpha2, s);
    wi = reflect(wo, h);
    if (dot(wi, n) <= 0) return false;
    const float cos_d = dot(n, h), c2 = cos_d * cos_d;
    value = l.specular_reflect * (std::exp(-((1 - c2) / c2) / l.alpha2) / (4 * kPi * l.alpha2 * pdot));
    pdf = gaussian_density(l.alpha2, cos_d) / (4 * std::max(dot(wo, h), kTiny));
  } else {
    wi = sample_gaussian(-wo, l.alpha2, s);
    if (dot(wi, n) >= 0) return false;
    const float d = gaussian_density(l.alpha2, dot(wi, -wo));
    value = l.specular_transmit * d;
    pdf = d;
  }
  if (!(pdf > 0)) return false;
  weight = value / pdf;
  return true;
}

float radiance_fresnel_estimate(float cos_incidence) {
  return std::exp(-5.85f * cos_incidence) - 0.00287989916f;
}

void thin_glass(const Rgb& tn, float ior, float pdot, Rgb& reflect, Rgb& transmit) {
  pdot = std::max(pdot, 1e-4f);
  const float cos2 = std::sqrt(1 - (1 - pdot * pdot) / (ior * ior));
  const float se = (pdot - ior * cos2) / (pdot + ior * cos2);
  const float sm = (1 / pdot - ior / cos2) / (1 / pdot + ior / cos2);
  const float re = se * se, rm = sm * sm;
  for (int c = 0; c < 3; ++c) {
    const float d = std::pow(std::max(tn[c], 0.0f), 1 / cos2);
    const float d2 = d * d;
    transmit[c] = 0.5f * ((1 - re) * (1 - re) * d / (1 - re * re * d2) +
                          (1 - rm) * (1 - rm) * d / (1 - rm * rm * d2));
    reflect[c] = 0.5f * (re * (1 + (1 - 2 * re) * d2) / (1 - re * re * d2) +
                         rm * (1 + (1 - 2 * rm) * d2) / (1 - rm * rm * d2));
  }
}

Rgb straight_transmittance(const Material& m, float cos_incidence) {
  switch (m.kind) {
    case MaterialKind::glass: {
      Rgb refl, trans;
      thin_glass(m.color, m.ior, cos_incidence, refl, trans);
      return trans;
    }
    case MaterialKind::trans: {
      const NormalLobes l = normal_lobes(m, std::max(cos_incidence, 0.001f));
      return l.pure ? l.specular_transmit : Rgb{};
    }
    case MaterialKind::brdf_function:  // BRTDfunc's straight ray, as shaded (m_brdf() passes shadow rays so)
      return m.brdf.through;
    case MaterialKind::invisible:
    case MaterialKind::antimatter:  // Scene::intersect() passes it; never met here
      return Rgb(1.0f);
    case MaterialKind::mixture:  // Scene::shade() resolves it first; never met here
    case MaterialKind::prism:    // it redirects; shadow rays do not pass it
      return {};
    default:
      return {};
  }
}

float fresnel_dielectric(float cos_i, float eta, float& cos_t) {
  const float sin2_t = (1 - cos_i * cos_i) / (eta * eta);
  if (sin2_t >= 1) {
    cos_t = 0;
    return 1;
  }
  cos_t = std::sqrt(1 - sin2_t);
  const float rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
  const float rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
  return 0.5f * (rs * rs + rp * rp);
}

Rgb eval_bsdf(const Material& m, const Vec3f& n_front, const Vec3f& wo, const Vec3f& wi,
              float& pdf) {
  pdf = 0;
  switch (m.kind) {
    case MaterialKind::plastic:
    case MaterialKind::metal:
    case MaterialKind::trans:
    case MaterialKind::bsdf_data:
    case MaterialKind::brdf_function: {
      const Vec3f n = dot(n_front, wo) < 0 ? -n_front : n_front;  // two-sided, as Radiance
      const float cos_o = std::max(dot(n, wo), 0.001f);            // normal.c's pdot floor
      return eval_normal(lobes_at(m, n_front, wo, true), n, wo, wi, cos_o, pdf);
    }
    default:
      return {};
  }
}

bool sample_bsdf(const Material& m, const Vec3f& n_front, const Vec3f& wo, Sampler& s,
                 BsdfSample& out) {
  const bool front = dot(n_front, wo) >= 0;
  const Vec3f n = front ? n_front : -n_front;
  const float cos_o = dot(n, wo);
  out = BsdfSample{};
  switch (m.kind) {
    case MaterialKind::plastic:
    case MaterialKind::metal:
    case MaterialKind::trans:
    case MaterialKind::bsdf_data:
    case MaterialKind::brdf_function: {
      const float pdot = std::max(cos_o, 0.001f);
      const NormalLobes l = lobes_at(m, n_front, wo, true);
      const float u = s.next();
      if (u < l.through_p) {  // an aBSDF's through component: straight on, a delta lobe
        out.delta = out.transmitted = out.straight = true;
        out.wi = -wo;
        out.weight = l.through.peak / l.through_p;
        out.pdf = l.through_p;
        return true;
      }
      int lobe = 0;
      float acc = l.through_p + l.p[0];
      while (lobe < 3 && u >= acc) acc += l.p[++lobe];
      if (l.p[lobe] <= 0) return false;
      if (l.pure && (lobe == 1 || lobe == 3)) {
        out.delta = true;
        out.transmitted = lobe == 3;
        out.straight = lobe == 3;
        out.wi = lobe == 1 ? reflect(wo, n) : -wo;
        out.weight = (lobe == 1 ? l.specular_reflect : l.specular_transmit) / l.p[lobe];
        out.pdf = l.p[lobe];
        return true;
      }
      switch (lobe) {
        case 0: out.wi = cosine_hemisphere(n, s); break;
        case 1: {
          Rgb unused;
          if (l.klems) {
            if (!sample_klems(l, false, wo, s, out.wi, unused)) return false;
            break;
          }
          Vec3f h;
          if (l.ashikhmin) {
            if (!sample_ashikhmin(n, l.u, l.v, l.power_u, l.power_v, s, h)) return false;
          } else {
            h = l.aniso ? sample_aniso(n, l.u, l.v, l.alpha2, l.alpha_v2, s) : sample_gaussian(n, l.alpha2, s);
          }
          out.wi = reflect(wo, h);
          if (dot(out.wi, n) <= 0) return false;  // below the surface: absorbed
          break;
        }
        case 2: out.wi = cosine_hemisphere(-n, s); break;
        default:
          if (l.klems) {
            Rgb unused;
            if (!sample_klems(l, true, wo, s, out.wi, unused)) return false;
          } else if (l.aniso) {
            Vec3f t, b;
            transmit_frame(l, -wo, t, b);
            out.wi = sample_aniso(-wo, t, b, l.alpha2, l.alpha_v2, s);
          } else {
            out.wi = sample_gaussian(-wo, l.alpha2, s);
          }
          if (dot(out.wi, n) >= 0) return false;
          break;
      }
      out.transmitted = dot(out.wi, n) < 0;
      // One-sample MIS over the lobes: the weight is the sum of the lobes over the sum of
      // their pdfs; with pure specular lobes only the continuous ones are summed.
      float pdf = 0;
      const Rgb value = eval_normal(l, n, wo, out.wi, pdot, pdf);
      if (!(pdf > 0)) return false;
      out.pdf = pdf;
      out.weight = value / pdf;
      return true;
    }
    case MaterialKind::mirror:
      if (!front) return false;  // m_mirror(): its back is black (with -bv-, passed before here)
      out.delta = true;
      out.wi = reflect(wo, n);
      out.weight = m.color;
      out.pdf = 1;
      return true;
    case MaterialKind::glass: {
      Rgb refl, trans;
      thin_glass(m.color, m.ior, std::fabs(cos_o), refl, trans);
      const float br = std::max(0.0f, brightness(refl)), bt = std::max(0.0f, brightness(trans));
      if (br + bt <= 0) return false;
      const float pr = br / (br + bt);
      out.delta = true;
      if (s.next() < pr) {
        out.wi = reflect(wo, n);
        out.weight = refl / pr;
        out.pdf = pr;
      } else {
        out.wi = -wo;
        out.weight = trans / (1 - pr);
        out.pdf = 1 - pr;
        out.transmitted = true;
        out.straight = true;
      }
      return true;
    }
    case MaterialKind::dielectric: {
      // Entering when wo is on the front (outside) side; eta = n_transmitted / n_incident.
      const float eta = front ? m.ior : 1 / m.ior;
      float cos_t = 0;
      const float f = fresnel_dielectric(std::fabs(cos_o), eta, cos_t);
      out.delta = true;
      out.weight = Rgb(1.0f);
      if (s.next() < f) {
        out.wi = reflect(wo, n);
        out.pdf = f;
      } else {
        out.wi = normalize(-wo / eta + n * (std::fabs(cos_o) / eta - cos_t));
        out.pdf = 1 - f;
        out.transmitted = true;
      }
      return true;
    }
    case MaterialKind::invisible:
    case MaterialKind::antimatter:
      out.delta = true;
      out.wi = -wo;
      out.weight = Rgb(1.0f);
      out.pdf = 1;
      out.transmitted = true;
      out.straight = true;
      return true;
    case MaterialKind::prism: {
      // One of its (at most two) redirections, chosen by its coefficient's share.
      const float c0 = std::max(0.0f, m.redirect_coef[0]), c1 = std::max(0.0f, m.redirect_coef[1]);
      if (!(c0 + c1 > 0)) return false;
      const int k = s.next() * (c0 + c1) < c0 ? 0 : 1;
      out.delta = true;
      out.wi = m.redirect[std::size_t(k)];
      out.weight = Rgb(c0 + c1);
      out.pdf = 1;
      out.transmitted = dot(out.wi, n) < 0;
      return length_squared(out.wi) > 0;
    }
    case MaterialKind::light:
    case MaterialKind::glow:
    case MaterialKind::mixture:  // resolved by Scene::shade() before
      return false;
  }
  return false;
}

}  // namespace rod
