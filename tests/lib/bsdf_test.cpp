// Each material's energy balance: sampling weights against closed forms and against an
// independent integral of eval_bsdf over the sphere.
#include <gtest/gtest.h>

#include <cmath>

#include "rod/render/bsdf.h"

namespace rod {
namespace {

Material make(MaterialKind kind, Rgb color, float spec = 0, float rough = 0, float trans = 0,
              float tspec = 0) {
  Material m;
  m.kind = kind;
  m.color = color;
  m.specularity = spec;
  m.roughness = rough;
  m.transmissivity = trans;
  m.transmitted_specular = tspec;
  return m;
}

/// Mean of the sampling weights (the directional albedo as the sampler sees it).
double sampled_albedo(const Material& m, const Vec3f& wo, int n = 200000) {
  const Vec3f normal{0, 0, 1};
  double sum = 0;
  for (int k = 0; k < n; ++k) {
    Sampler s(3, 0, 0, std::uint32_t(k));
    BsdfSample b;
    if (sample_bsdf(m, normal, wo, s, b)) sum += b.weight.average();
  }
  return sum / n;
}

/// The integral of eval_bsdf (f |cos|) over the sphere by uniform sampling, and of its pdf.
void integrated(const Material& m, const Vec3f& wo, double& albedo, double& pdf_integral,
                int n = 400000) {
  const Vec3f normal{0, 0, 1};
  double sum = 0, pdf_sum = 0;
  for (int k = 0; k < n; ++k) {
    Sampler s(5, 0, 0, std::uint32_t(k));
    const float z = 1 - 2 * s.next(), phi = 2 * kPi * s.next();
    const float r = std::sqrt(std::max(0.0f, 1 - z * z));
    const Vec3f wi{r * std::cos(phi), r * std::sin(phi), z};
    float pdf = 0;
    sum += eval_bsdf(m, normal, wo, wi, pdf).average();
    pdf_sum += pdf;
  }
  albedo = sum * 4 * kPiD / n;
  pdf_integral = pdf_sum * 4 * kPiD / n;
}

TEST(Bsdf, LambertianPlasticAlbedoIsItsColour) {
  const Material m = make(MaterialKind::plastic, Rgb(0.6f, 0.4f, 0.2f));
  const Vec3f wo = normalize(Vec3f{0.3f, 0.1f, 0.8f});
  EXPECT_NEAR(sampled_albedo(m, wo), 0.4, 1e-6);  // every weight is the colour exactly
  double albedo = 0, pdf = 0;
  integrated(m, wo, albedo, pdf);
  EXPECT_NEAR(albedo, 0.4, 0.004);
  EXPECT_NEAR(pdf, 1.0, 0.01);
}

TEST(Bsdf, PlasticIsTwoSided) {
  const Material m = make(MaterialKind::plastic, Rgb(0.5f));
  float pdf_front = 0, pdf_back = 0;
  const Rgb front = eval_bsdf(m, {0, 0, 1}, normalize(Vec3f{0, 0.2f, 1}), normalize(Vec3f{0.3f, 0, 1}), pdf_front);
  const Rgb back = eval_bsdf(m, {0, 0, 1}, normalize(Vec3f{0, 0.2f, -1}), normalize(Vec3f{0.3f, 0, -1}), pdf_back);
  EXPECT_FLOAT_EQ(front.r, back.r);
  EXPECT_FLOAT_EQ(pdf_front, pdf_back);
}

// A rough plastic: the sampler's weights and the integral of eval agree (the sampler
// and the evaluation describe the same BSDF), and energy is not created.
TEST(Bsdf, RoughPlasticSamplingMatchesEvaluation) {
  for (const float rough : {0.05f, 0.2f}) {
    const Material m = make(MaterialKind::plastic, Rgb(0.5f), 0.05f, rough);
    for (const float theta_deg : {0.0f, 45.0f, 70.0f}) {
      const float t = theta_deg * kPi / 180;
      const Vec3f wo{std::sin(t), 0, std::cos(t)};
      double albedo = 0, pdf = 0;
      integrated(m, wo, albedo, pdf, 800000);
      const double sampled = sampled_albedo(m, wo, 400000);
      SCOPED_TRACE(testing::Message() << "rough " << rough << " theta " << theta_deg);
      EXPECT_NEAR(sampled, albedo, 0.01);
      EXPECT_LE(sampled, 1.0);
      // The pdf integrates to one less what the facet sampler sends below the horizon.
      EXPECT_LE(pdf, 1.01);
      EXPECT_GT(pdf, 0.9);
    }
  }
}

/// plastic2 / metal2 / trans2 as Scene::shade() leaves them: roughness `au` along
/// u = (1, 1, 0) / sqrt 2 and `av` along v = n x u, n = +z.
Material anisotropic(MaterialKind kind, float spec, float au, float av, float trans = 0, float tspec = 0) {
  Material m = make(kind, Rgb(0.5f), spec, au, trans, tspec);
  m.roughness_v = av;
  m.aniso_u = normalize(Vec3f{1, 1, 0});
  m.aniso_v = cross(Vec3f{0, 0, 1}, m.aniso_u);
  return m;
}

// Ward's anisotropic lobes and Ashikhmin-Shirley's: the sampler's weights and the
// integral of eval agree, for reflection (plastic, metal, ashik2) and transmission
// (trans), viewed along u, along v and between; the pdf integrates to one less what falls
// below the horizon.
TEST(Bsdf, AnisotropicSamplingMatchesEvaluation) {
  const std::pair<float, float> roughness[] = {{0.08f, 0.25f}, {0.3f, 0.1f}};
  for (const auto& [au, av] : roughness) {
    // ashik2: powers of about the same widths, n = 2 / alpha^2 - 2.
    Material ashik = anisotropic(MaterialKind::plastic, 0, 2 / (au * au) - 2, 2 / (av * av) - 2);
    ashik.ashikhmin = true;
    ashik.color = Rgb(0.4f);
    ashik.specular_color = Rgb(0.1f, 0.15f, 0.2f);
    for (const Material& m : {anisotropic(MaterialKind::plastic, 0.1f, au, av),
                              anisotropic(MaterialKind::metal, 0.6f, au, av),
                              anisotropic(MaterialKind::trans, 0.05f, au, av, 0.6f, 0.7f), ashik}) {
      for (const float azimuth_deg : {45.0f, 135.0f, 0.0f}) {  // along u, along v, between
        for (const float theta_deg : {0.0f, 50.0f}) {
          const float t = theta_deg * kPi / 180, a = azimuth_deg * kPi / 180;
          const Vec3f wo{std::sin(t) * std::cos(a), std::sin(t) * std::sin(a), std::cos(t)};
          double albedo = 0, pdf = 0;
          integrated(m, wo, albedo, pdf, 800000);
          const double sampled = sampled_albedo(m, wo, 400000);
          SCOPED_TRACE(testing::Message() << (m.ashikhmin ? "ashik2" : to_string(m.kind)) << " au " << au << " av " << av << " azimuth "
                                          << azimuth_deg << " theta " << theta_deg);
          EXPECT_NEAR(sampled, albedo, 0.012);
          EXPECT_LE(pdf, 1.015);
          EXPECT_GT(pdf, 0.8);
        }
      }
    }
  }
}

// The highlight is wider along the rougher direction: light from 20 degrees off the
// mirror direction, tilted towards u or towards v.
TEST(Bsdf, AnisotropicHighlightStretchesAlongTheRougherAxis) {
  const Material m = anisotropic(MaterialKind::plastic, 0.2f, 0.3f, 0.05f);
  const Vec3f wo{0, 0, 1};
  const float t = 20 * kPi / 180;
  float pdf = 0;
  const Rgb along_u = eval_bsdf(m, {0, 0, 1}, wo, m.aniso_u * std::sin(t) + Vec3f{0, 0, std::cos(t)}, pdf);
  const Rgb along_v = eval_bsdf(m, {0, 0, 1}, wo, m.aniso_v * std::sin(t) + Vec3f{0, 0, std::cos(t)}, pdf);
  const float diffuse = 0.5f * 0.8f * std::cos(t) / kPi;
  EXPECT_GT(along_u.g - diffuse, 10 * (along_v.g - diffuse));
  EXPECT_GT(along_v.g - diffuse, -1e-6f);
}

TEST(Bsdf, MetalSpecularIsColoured) {
  const Material m = make(MaterialKind::metal, Rgb(0.9f, 0.5f, 0.2f), 0.9f, 0);
  Sampler s(1, 0, 0, 0);
  // Pure specular metal: the mirror lobe's weight is colour * specularity plus Radiance's
  // Fresnel estimate, which tends to 0 at normal incidence.
  const Vec3f wo{0, 0, 1};
  const float fest = radiance_fresnel_estimate(1.0f);
  const float rspec = 0.9f + fest * (1 - 0.9f);
  int specular = 0;
  for (int k = 0; k < 2000; ++k) {
    Sampler sk(2, 0, 0, std::uint32_t(k));
    BsdfSample b;
    ASSERT_TRUE(sample_bsdf(m, {0, 0, 1}, wo, sk, b));
    if (!b.delta) continue;
    ++specular;
    const float d = rspec * (1 - fest);
    // weight = lobe value / lobe probability: the ratio of channels is the lobe's colour.
    EXPECT_NEAR(b.weight.g / b.weight.r, (fest + 0.5f * d) / (fest + 0.9f * d), 1e-5);
  }
  EXPECT_GT(specular, 1500);
}

TEST(Bsdf, MirrorReflectsWithItsColour) {
  const Material m = make(MaterialKind::mirror, Rgb(0.8f, 0.7f, 0.6f));
  Sampler s(1, 0, 0, 0);
  BsdfSample b;
  const Vec3f wo = normalize(Vec3f{0.5f, 0, 1});
  ASSERT_TRUE(sample_bsdf(m, {0, 0, 1}, wo, s, b));
  EXPECT_TRUE(b.delta);
  EXPECT_NEAR(b.wi.x, -wo.x, 1e-6);
  EXPECT_NEAR(b.wi.z, wo.z, 1e-6);
  EXPECT_EQ(b.weight, Rgb(0.8f, 0.7f, 0.6f));
}

// Thin glass at normal incidence without absorption: each face reflects
// r = ((n-1)/(n+1))^2, and summing the interreflections gives T = (1-r)/(1+r), R = 2r/(1+r).
TEST(Bsdf, ThinGlassAtNormalIncidenceMatchesClosedForm) {
  const float n = 1.52f;
  const double r = std::pow((n - 1) / (n + 1), 2);
  Rgb refl, trans;
  thin_glass(Rgb(1.0f), n, 1.0f, refl, trans);
  EXPECT_NEAR(trans.r, (1 - r) / (1 + r), 1e-5);
  EXPECT_NEAR(refl.r, 2 * r / (1 + r), 1e-5);
  // With absorption d per pass: T = (1-r)^2 d / (1 - r^2 d^2).
  thin_glass(Rgb(0.9f), n, 1.0f, refl, trans);
  EXPECT_NEAR(trans.r, (1 - r) * (1 - r) * 0.9 / (1 - r * r * 0.81), 1e-5);
  // Energy is conserved without absorption at any angle.
  for (const float c : {1.0f, 0.7f, 0.3f, 0.05f}) {
    thin_glass(Rgb(1.0f), n, c, refl, trans);
    EXPECT_NEAR(refl.r + trans.r, 1.0, 1e-4) << "cos " << c;
  }
}

TEST(Bsdf, DielectricFresnelAtNormalIncidenceAndTotalInternalReflection) {
  float cos_t = 0;
  const float f = fresnel_dielectric(1.0f, 1.5f, cos_t);
  EXPECT_NEAR(f, 0.04, 1e-6);
  EXPECT_NEAR(cos_t, 1.0, 1e-6);
  // From inside glass (eta = 1/1.5) beyond the critical angle asin(1/1.5) = 41.8 deg.
  EXPECT_EQ(fresnel_dielectric(std::cos(50.0f * kPi / 180), 1 / 1.5f, cos_t), 1.0f);
  // Snell: sin_t = sin_i / eta.
  const float ci = std::cos(30.0f * kPi / 180);
  fresnel_dielectric(ci, 1.5f, cos_t);
  EXPECT_NEAR(std::sqrt(1 - cos_t * cos_t), 0.5 / 1.5, 1e-6);
}

TEST(Bsdf, DielectricRefractsBySnellsLaw) {
  Material m = make(MaterialKind::dielectric, Rgb(1.0f));
  m.ior = 1.5f;
  const float ti = 40.0f * kPi / 180;
  const Vec3f wo{std::sin(ti), 0, std::cos(ti)};
  int refracted = 0;
  for (int k = 0; k < 200; ++k) {
    Sampler s(9, 0, 0, std::uint32_t(k));
    BsdfSample b;
    ASSERT_TRUE(sample_bsdf(m, {0, 0, 1}, wo, s, b));
    EXPECT_EQ(b.weight, Rgb(1.0f));
    if (!b.transmitted) continue;
    ++refracted;
    EXPECT_LT(b.wi.z, 0);
    EXPECT_NEAR(-b.wi.x, std::sin(ti) / 1.5, 1e-5);  // tangential component continues
  }
  EXPECT_GT(refracted, 150);
}

TEST(Bsdf, TransSplitsEnergyAsRadiance) {
  // trans with no specular: reflectance c (1 - t), diffuse transmittance c t.
  const Material m = make(MaterialKind::trans, Rgb(0.8f), 0, 0, 0.5f, 0);
  double albedo = 0, pdf = 0;
  integrated(m, {0, 0, 1}, albedo, pdf);
  EXPECT_NEAR(albedo, 0.8, 0.008);
  EXPECT_NEAR(pdf, 1.0, 0.01);
  EXPECT_NEAR(sampled_albedo(m, {0, 0, 1}), 0.8, 1e-5);
}

// The direct component's lobes widen with the source's solid angle omega as normal.c's
// dirnorm() widens them: reflection off a flat surface with alpha^2 + omega / (4 pi),
// transmission with alpha^2 + omega / pi. At the mirror direction and straight through,
// Radiance's Gaussians are rs / (4 pi a^2 cos_o) and ts / (pi a^2), with the diffuse
// parts unchanged.
TEST(Bsdf, DirectLobesWidenWithTheSourceAsRadiance) {
  const float omega = 0.1f;
  const Vec3f n{0, 0, 1};
  const float t = 30 * kPi / 180;
  const Vec3f wo{std::sin(t), 0, std::cos(t)}, mirror{-wo.x, -wo.y, wo.z};
  const Material plastic = make(MaterialKind::plastic, Rgb(0.5f), 0.05f, 0.1f);
  const NormalLobes p = normal_lobes(plastic, wo.z);
  const double a2 = p.alpha2;
  for (const bool flat : {true, false}) {
    const double widened = a2 + (flat ? omega / (4 * kPiD) : 0.0);
    const double expected =
        p.diffuse_reflect.g * mirror.z / kPiD + p.specular_reflect.g / (4 * kPiD * widened * wo.z);
    EXPECT_NEAR(eval_lobes(p, n, wo, mirror, wo.z, omega, flat).g, expected, 1e-4 * expected) << "flat " << flat;
  }
  const Material trans = make(MaterialKind::trans, Rgb(0.8f), 0.02f, 0.1f, 0.6f, 0.5f);
  const Vec3f up{0, 0, 1};
  const NormalLobes l = normal_lobes(trans, 1);
  const double expected = l.diffuse_transmit.g / kPiD + l.specular_transmit.g / (kPiD * (l.alpha2 + omega / kPiD));
  EXPECT_NEAR(eval_lobes(l, n, up, -up, 1, omega, false).g, expected, 1e-4 * expected);
  // Without a source size the lobes are eval_bsdf's.
  float pdf = 0;
  EXPECT_NEAR(eval_lobes(p, n, wo, mirror, wo.z, 0, true).g, eval_bsdf(plastic, n, wo, mirror, pdf).g, 1e-6);
}

TEST(Bsdf, EmittersAbsorb) {
  const Material m = make(MaterialKind::light, Rgb(10.0f));
  Sampler s(1, 0, 0, 0);
  BsdfSample b;
  EXPECT_FALSE(sample_bsdf(m, {0, 0, 1}, {0, 0, 1}, s, b));
}

}  // namespace
}  // namespace rod
