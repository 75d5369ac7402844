// BSDF data files (Klems matrices in LBNL WINDOW XML): the basis against its definition,
// a Lambertian file against its closed form, albedos against a quadrature of the
// values, sampling against the values, Radiance's front/back and view-as-incident
// conventions, and malformed files refused with file:line.
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "rod/render/bsdf.h"
#include "rod/render/sampler.h"
#include "rod/scene/klems_bsdf.h"
#include "rod/scene/scene.h"
#include "light_probes.h"
#include "scene_builder.h"
#include "test_paths.h"

namespace rod {
namespace {

constexpr int kQuarter = 41;  // LBNL/Klems Quarter's patches

/// A WINDOW XML file on the Klems Quarter basis (named, not defined) with one block per
/// (direction, values) pair; each value list has kQuarter^2 numbers, row by row.
std::string window_xml(const std::vector<std::pair<std::string, std::vector<double>>>& blocks,
                       const std::string& structure = "Columns") {
  std::ostringstream x;
  x << "<?xml version=\"1.0\"?>\n<WindowElement xmlns=\"http://windows.lbl.gov\">\n<Optical>\n<Layer>\n"
    << "<DataDefinition><IncidentDataStructure>" << structure << "</IncidentDataStructure>\n"
    << "<AngleBasis><AngleBasisName>LBNL/Klems Quarter</AngleBasisName></AngleBasis></DataDefinition>\n"
    << "<WavelengthData><Wavelength unit=\"Integral\">Visible</Wavelength>\n";
  for (const auto& [direction, values] : blocks) {
    x << "<WavelengthDataBlock><WavelengthDataDirection>" << direction << "</WavelengthDataDirection>\n"
      << "<ColumnAngleBasis>LBNL/Klems Quarter</ColumnAngleBasis><RowAngleBasis>LBNL/Klems Quarter</RowAngleBasis>\n"
      << "<ScatteringData>\n";
    for (std::size_t k = 0; k < values.size(); ++k) x << values[k] << ((k + 1) % kQuarter ? ", " : "\n");
    x << "</ScatteringData></WavelengthDataBlock>\n";
  }
  x << "</WavelengthData>\n</Layer>\n</Optical>\n</WindowElement>\n";
  return x.str();
}

std::shared_ptr<const KlemsBsdf> parsed(const std::string& xml) {
  auto b = KlemsBsdf::parse(xml, "test.xml");
  EXPECT_TRUE(b) << (b ? "" : b.error().message);
  return b ? *b : nullptr;
}

Vec3f from_angles(double theta_deg, double phi_deg) {
  const double t = theta_deg * M_PI / 180, p = phi_deg * M_PI / 180;
  return {float(std::sin(t) * std::cos(p)), float(std::sin(t) * std::sin(p)), float(std::cos(t))};
}

// The patches are bsdf_m.c's: ring by polar angle, azimuth centred on k 360 / phis;
// their projected solid angles sum to pi, and a sample lands in its own patch.
TEST(KlemsBasis, PatchesTileTheHemisphere) {
  auto b = KlemsBasis::make({0, 9, 27, 45, 63, 90}, {1, 8, 12, 12, 8});
  ASSERT_TRUE(b);
  EXPECT_EQ(b->size(), kQuarter);
  double psa = 0;
  for (int k = 0; k < b->size(); ++k) psa += b->projected_solid_angle(k);
  EXPECT_NEAR(psa, M_PI, 1e-5);
  EXPECT_EQ(b->patch(from_angles(4, 200)), 0);
  EXPECT_EQ(b->patch(from_angles(20, 0)), 1);     // ring 2 starts at patch 1, centred on 0
  EXPECT_EQ(b->patch(from_angles(20, 44)), 2);    // 45 degrees each: 22.5 to 67.5 is the second
  EXPECT_EQ(b->patch(from_angles(20, 350)), 1);   // wraps round to the first
  EXPECT_EQ(b->patch(from_angles(50, 90)), 1 + 8 + 12 + 3);
  EXPECT_EQ(b->patch({0, 0, -0.5f}), -1);
  Sampler s(7, 0, 0, 0);
  for (int k = 0; k < b->size(); ++k)
    for (int j = 0; j < 20; ++j) EXPECT_EQ(b->patch(b->sample(k, s.next(), s.next())), k);
  EXPECT_FALSE(KlemsBasis::make({0, 10, 5}, {1, 8}));
  EXPECT_FALSE(KlemsBasis::make({0, 10, 20}, {1, 1}));
}

// A constant matrix c is Lambertian: extract_diffuse() takes it all, reflectance pi c,
// and leaves no rest; the material's f cos is then rho cos / pi for every pair.
TEST(KlemsBsdf, AConstantMatrixIsLambertian) {
  const double c = 0.6 / M_PI;
  auto b = parsed(window_xml({{"Reflection Back", std::vector<double>(kQuarter * kQuarter, c)}}));
  ASSERT_TRUE(b);
  EXPECT_NEAR(b->lambertian(KlemsPart::rf).g, 0.6, 1e-5);
  EXPECT_FALSE(b->transmits());
  EXPECT_NEAR(b->albedo(KlemsPart::rf, from_angles(30, 10)).g, 0, 1e-6);
  Material m;
  m.kind = MaterialKind::bsdf_data;
  m.klems = b.get();
  m.color = Rgb(1.0f);
  m.aniso_u = {0, 1, 0};
  const Vec3f n{0, 0, 1};
  float pdf = 0;
  const Vec3f wo = from_angles(40, 30), wi = from_angles(60, 250);
  const Rgb f = eval_bsdf(m, n, wo, wi, pdf);
  EXPECT_NEAR(f.g, 0.6 * wi.z / M_PI, 1e-5);
  EXPECT_NEAR(pdf, wi.z / M_PI, 1e-5);
  // Nothing behind: the file has no back reflection and no transmission.
  EXPECT_NEAR(eval_bsdf(m, n, {wo.x, wo.y, -wo.z}, {wi.x, wi.y, -wi.z}, pdf).g, 0, 1e-7);
  EXPECT_NEAR(eval_bsdf(m, n, wo, {wi.x, wi.y, -wi.z}, pdf).g, 0, 1e-7);
}

/// A matrix that is 1 + (a value that depends on both patches): not reciprocal, not
/// symmetric, so that swapped roles show.
std::vector<double> lopsided() {
  std::vector<double> v(kQuarter * kQuarter);
  for (int o = 0; o < kQuarter; ++o)
    for (int i = 0; i < kQuarter; ++i) v[std::size_t(o * kQuarter + i)] = 0.05 + (o == (i * 7 + 3) % kQuarter ? 2.0 : 0.0);
  return v;
}

// albedo() is the integral of the rest times cos(out) over out: a midpoint quadrature
// over 720 x 180 directions gives the same; sample() draws out with its pdf (the pdf
// integrates to 1) and value cos / pdf averages to the albedo.
TEST(KlemsBsdf, AlbedoSamplingAndPdfAgreeWithQuadrature) {
  auto b = parsed(window_xml({{"Reflection Back", lopsided()}, {"Transmission Back", lopsided()}}));
  ASSERT_TRUE(b);
  for (const KlemsPart part : {KlemsPart::rf, KlemsPart::tf}) {
    const bool behind = part == KlemsPart::tf;  // out on the back
    for (const Vec3f in : {from_angles(15, 100), from_angles(52, 300), from_angles(80, 20)}) {
      double integral = 0, pdf_sum = 0;
      const int nt = 180, np = 720;
      for (int t = 0; t < nt; ++t)
        for (int p = 0; p < np; ++p) {
          const double th = (t + 0.5) * (M_PI / 2) / nt, ph = (p + 0.5) * 2 * M_PI / np;
          const double d_omega = std::sin(th) * (M_PI / 2 / nt) * (2 * M_PI / np);
          Vec3f out = from_angles(th * 180 / M_PI, ph * 180 / M_PI);
          if (behind) out.z = -out.z;
          integral += double(b->value(part, in, out).g) * std::cos(th) * d_omega;
          pdf_sum += double(b->pdf(part, in, out)) * d_omega;
        }
      const double albedo = b->albedo(part, in).g;
      EXPECT_GT(albedo, 0.01);
      EXPECT_NEAR(integral, albedo, 0.01 * albedo) << "part " << int(part);
      EXPECT_NEAR(pdf_sum, 1.0, 0.01);
      Sampler s(11, 1, 2, 0);
      double mean = 0;
      const int n = 4000;
      for (int k = 0; k < n; ++k) {
        Vec3f out;
        float pdf = 0;
        ASSERT_TRUE(b->sample(part, in, s.next(), s.next(), s.next(), out, pdf));
        EXPECT_EQ(out.z < 0, behind);
        EXPECT_NEAR(pdf, b->pdf(part, in, out), 1e-4f * pdf);
        mean += double(b->value(part, in, out).g) * std::fabs(out.z) / pdf / n;
      }
      EXPECT_NEAR(mean, albedo, 1e-3 * albedo);
    }
  }
}

// Radiance's conventions (bsdf_m.c): WINDOW's "Reflection Back" is Radiance's front
// (rf), "Transmission Front" is tb; the incident patch's azimuth is turned half round
// (fi_getndx()); "Rows" transposes the file; a missing transmission is the other's
// reciprocal.
TEST(KlemsBsdf, FrontBackRowsAndReciprocityAsBsdfM) {
  std::vector<double> one(kQuarter * kQuarter, 0.0);
  const int in_patch = 2, out_patch = 24;  // ring 2's second patch (45 degrees), ring 4's fourth (90)
  one[std::size_t(out_patch * kQuarter + in_patch)] = 3.0;
  auto b = parsed(window_xml({{"Reflection Back", one}, {"Transmission Front", one}}));
  ASSERT_TRUE(b);
  const Vec3f in_centre = from_angles(18, 45), out_centre = from_angles(54, 90);
  const Vec3f turned{-in_centre.x, -in_centre.y, in_centre.z};  // fi: the azimuth half round
  EXPECT_FLOAT_EQ(b->value(KlemsPart::rf, turned, out_centre).g, 3.0f);
  EXPECT_FLOAT_EQ(b->value(KlemsPart::rf, in_centre, out_centre).g, 0.0f);
  EXPECT_FLOAT_EQ(b->value(KlemsPart::rf, out_centre, turned).g, 0.0f);  // not reciprocal: roles count
  EXPECT_FALSE(b->has(KlemsPart::rb));
  // tb: in on the back (bi: reversed), out on the front (fo).
  EXPECT_FLOAT_EQ(b->value(KlemsPart::tb, -in_centre, out_centre).g, 3.0f);
  // tf was not given: tf(in, out) = tb(out, in).
  EXPECT_FLOAT_EQ(b->value(KlemsPart::tf, out_centre, -in_centre).g, 3.0f);
  auto rows = parsed(window_xml({{"Reflection Back", one}}, "Rows"));
  ASSERT_TRUE(rows);
  const Vec3f swapped_in = from_angles(54, 90), swapped_out = from_angles(18, 45);
  EXPECT_FLOAT_EQ(rows->value(KlemsPart::rf, {-swapped_in.x, -swapped_in.y, swapped_in.z}, swapped_out).g, 3.0f);
}

// In a scene: the material reads its file from the pattern files, its up vector from
// its functions, its extra diffuse arguments add to the file's, and a file named by two
// materials is read once.
TEST(KlemsBsdf, TheMaterialReadsItsFileAndAddsItsDiffuse) {
  const auto dir = std::filesystem::temp_directory_path() / "rod_klems_test";
  std::filesystem::create_directories(dir);
  {
    std::ofstream(dir / "lamb.xml") << window_xml({{"Reflection Back", std::vector<double>(kQuarter * kQuarter,
                                                                                           0.3 / M_PI)}});
  }
  test::SceneWriter w;
  w.description.pattern_files["lamb.xml"] = (dir / "lamb.xml").string();
  const int a = w.add(-1, "BSDF", "a", {0.1, 0.1, 0.1}, {"0", "lamb.xml", "0", "1", "0", "."});
  const int b = w.add(-1, "aBSDF", "b", {0, 0, 0, 0.2, 0.2, 0.2, 0.05, 0.05, 0.05}, {"lamb.xml", "1", "0", "0", "."});
  // A proxy whose function file's transform scales it: its thickness grows with it.
  const int c = w.add(-1, "BSDF", "c", {}, {"0.1", "lamb.xml", "0", "1", "0", ".", "-s", "2"});
  w.add(c, "polygon", "pc", {0, 0, 2, 1, 0, 2, 1, 1, 2, 0, 1, 2});
  w.add(a, "polygon", "pa", {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0});
  w.add(b, "polygon", "pb", {0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  const auto mats = (*scene)->materials();
  const Material* ma = nullptr;
  const Material* mb = nullptr;
  const Material* mc = nullptr;
  for (const Material& m : mats) {
    if (m.kind != MaterialKind::bsdf_data) continue;
    if (m.thickness != 0) mc = &m;
    else (ma == nullptr ? ma : mb) = &m;
  }
  ASSERT_NE(mc, nullptr);
  EXPECT_NEAR(mc->thickness, 0.2, 1e-6);
  ASSERT_NE(ma, nullptr);
  ASSERT_NE(mb, nullptr);
  EXPECT_EQ(ma->klems, mb->klems);
  const NormalLobes front = lobes_at(*ma, {0, 0, 1}, from_angles(30, 0));
  EXPECT_NEAR(front.diffuse_reflect.g, 0.4, 1e-5);  // the file's 0.3 and 0.1 added
  const NormalLobes back = lobes_at(*mb, {0, 0, 1}, {0.3f, 0, -0.95f});
  EXPECT_NEAR(back.diffuse_reflect.g, 0.2, 1e-5);  // no back reflection in the file
  EXPECT_NEAR(back.diffuse_transmit.g, 0.05, 1e-5);
  // The up vector (0 1 0) is shaded into the local y at a hit.
  SurfaceHit hit;
  const Ray ray{{0.5f, 0.5f, 0.5f}, {0, 0, -1}};
  ASSERT_TRUE((*scene)->intersect(ray, hit));
  Material scratch;
  const Material& shown = (*scene)->shade(mats[hit.material], hit, ray.dir, hit.t, scratch);
  EXPECT_NEAR(shown.aniso_u.y, 1, 1e-6);
}

// Malformed files: one line naming the file and the line, nothing built.
TEST(KlemsBsdf, MalformedFilesAreRefusedWithFileAndLine) {
  const std::string good = window_xml({{"Reflection Back", std::vector<double>(kQuarter * kQuarter, 0.1)}});
  const auto message = [](const std::string& xml) {
    auto b = KlemsBsdf::parse(xml, "bad.xml");
    return b ? std::string() : b.error().message;
  };
  EXPECT_NE(message("<WindowElement><Optical>").find("bad.xml:1: not well-formed XML"), std::string::npos);
  EXPECT_NE(message("<Other/>").find("bad.xml:1: not a BSDF file"), std::string::npos);
  std::string cut = good;
  cut.replace(cut.find("0.1, 0.1"), 8, "0.1");  // one value short
  EXPECT_NE(message(cut).find("ScatteringData has 1680 values, expected 1681"), std::string::npos) << message(cut);
  std::string word = good;
  word.replace(word.rfind("0.1"), 3, "x.y");
  EXPECT_NE(message(word).find("is not a number"), std::string::npos);
  // <ScatteringData> is on line 10, its values on the 41 lines after it.
  EXPECT_NE(message(word).find("bad.xml:" + std::to_string(10 + kQuarter) + ":"), std::string::npos) << message(word);
  std::string tree = good;
  tree.replace(tree.find("Columns"), 7, "TensorTree3");
  auto t = KlemsBsdf::parse(tree, "bad.xml");
  ASSERT_FALSE(t);
  EXPECT_EQ(t.error().code, ErrorCode::unsupported);
  EXPECT_NE(t.error().message.find("bad.xml:5: tensor-tree"), std::string::npos) << t.error().message;
  std::string basis = good;
  basis.replace(basis.find("<RowAngleBasis>LBNL/Klems Quarter"), 33, "<RowAngleBasis>LBNL/Nothing");
  EXPECT_NE(message(basis).find("undefined RowAngleBasis \"LBNL/Nothing\""), std::string::npos) << message(basis);
  std::string direction = good;
  direction.replace(direction.find("Reflection Back"), 15, "Sideways");
  EXPECT_NE(message(direction).find("unknown WavelengthDataDirection"), std::string::npos);
  std::string nir = good;
  nir.replace(nir.find(">Visible<"), 9, ">NIR<");
  EXPECT_NE(message(nir).find("no Visible"), std::string::npos);
}

/// A Quarter file like clear glazing: front-to-back transmission (tf) `t` straight
/// through (the diagonal: the view's patch and the straight line's are the same one, by
/// fi's and bo's turns) over a floor of 0.02 (its Lambertian part), no reflection.
std::string glazing_xml(double t) {
  auto basis = KlemsBasis::make({0, 9, 27, 45, 63, 90}, {1, 8, 12, 12, 8});
  std::vector<double> v(kQuarter * kQuarter, 0.02);
  for (int i = 0; i < kQuarter; ++i) v[std::size_t(i * kQuarter + i)] += t / basis->projected_solid_angle(i);
  return window_xml({{"Transmission Back", v}});
}

// compute_through(): the diagonal's peak is split off whole (its value times its patch's
// projected solid angle), the floor is the Lambertian part and nothing is left around
// it; a matrix without a peak has no through component.
TEST(KlemsBsdf, ThroughComponentIsThePeak) {
  auto b = parsed(glazing_xml(0.8));
  ASSERT_TRUE(b);
  EXPECT_NEAR(b->lambertian(KlemsPart::tf).g, 0.02 * M_PI, 1e-5);
  for (const Vec3f view : {from_angles(0, 0), from_angles(18, 45), from_angles(40, 200), from_angles(57, 310)}) {
    const KlemsThrough t = b->through(KlemsPart::tf, view);
    EXPECT_NEAR(t.peak.g, 0.8, 1e-4) << view.z;
    EXPECT_NEAR(t.surround.g, 0, 1e-6);
    // The same from the back: tb is tf's reciprocal.
    EXPECT_NEAR(b->through(KlemsPart::tb, -view).peak.g, 0.8, 1e-4);
  }
  auto flat = parsed(window_xml({{"Transmission Back", std::vector<double>(kQuarter * kQuarter, 0.1)}}));
  ASSERT_TRUE(flat);
  EXPECT_TRUE(flat->through(KlemsPart::tf, from_angles(20, 0)).peak.is_black());
}

// In a scene, an aBSDF of that glazing: a view ray through it sees the glow behind times
// the peak (the rest's samples in its cone left out, -ab 0: nothing else), shadow rays
// pass with the peak, and a BSDF of the same file (which stops shadow rays, as m_bsdf.c)
// leaves the floor under it in its shadow.
TEST(KlemsBsdf, AbsdfPassesViewAndShadowRaysWithItsPeak) {
  const std::filesystem::path dir = test::temp_dir("KlemsThrough");
  test::write_text(dir / "glazing.xml", glazing_xml(0.7));
  for (const char* type : {"aBSDF", "BSDF"}) {
    SCOPED_TRACE(type);
    const bool through = std::string(type) == "aBSDF";
    test::write_text(dir / "scene.rad",
                     std::string("void light sun\n0\n0\n3 1000 1000 1000\nsun source disc\n0\n0\n4 0 0 1 1\n"
                                 "void glow wall\n0\n0\n4 2 2 2 0\nwall polygon back\n0\n0\n12 -9 -9 -3 9 -9 -3 9 9 -3 "
                                 "-9 9 -3\nvoid plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
                                 "grey polygon floor\n0\n0\n12 -9 -9 0 9 -9 0 9 9 0 -9 9 0\n") +
                         "void " + type + " pane\n" + (through ? "5 glazing.xml 0 1 0 .\n" : "6 0 glazing.xml 0 1 0 .\n") +
                         "0\n0\npane polygon glazing\n0\n0\n12 -1 -1 1 1 -1 1 1 1 1 -1 1 1\n");
    const auto scene = test::scene_in(dir);
    ASSERT_NE(scene, nullptr);
    IcSettings s = test::ic_direct_settings();
    const Rgb under = test::ic_trace(*scene, Ray{{0, 0, 3}, normalize(Vec3f{0.05f, 0.02f, -1})}, s);
    const Rgb open = test::ic_trace(*scene, Ray{{5, 0, 3}, normalize(Vec3f{0.05f, 0.02f, -1})}, s);
    // The floor under the pane, seen through it: through the peak twice (the view ray
    // down, the shadow ray up), or (BSDF) in shadow and seen through nothing.
    if (through) {
      EXPECT_NEAR(under.g / open.g, 0.7 * 0.7, 0.01 * 0.49);
    } else {
      EXPECT_LT(under.g, 0.01 * open.g);
    }
  }
}

/// A Klems Full file whose front reflection (rf) and front-to-back transmission (tf)
/// are smooth lobes that are neither reciprocal nor symmetric in azimuth: a wrong turn
/// of an index, a swapped role or a mirrored side changes the values.
std::string lobe_xml() {
  auto basis = KlemsBasis::make({0, 5, 15, 25, 35, 45, 55, 65, 75, 90}, {1, 8, 16, 20, 24, 24, 24, 16, 12});
  const int n = basis->size();
  std::ostringstream x;
  x << "<?xml version=\"1.0\"?>\n<WindowElement xmlns=\"http://windows.lbl.gov\"><Optical><Layer>\n"
    << "<DataDefinition><IncidentDataStructure>Columns</IncidentDataStructure>"
    << "<AngleBasis><AngleBasisName>LBNL/Klems Full</AngleBasisName></AngleBasis></DataDefinition>\n"
    << "<WavelengthData><Wavelength>Visible</Wavelength>\n";
  for (const bool transmit : {false, true}) {
    x << "<WavelengthDataBlock><WavelengthDataDirection>" << (transmit ? "Transmission Back" : "Reflection Back")
      << "</WavelengthDataDirection><ColumnAngleBasis>LBNL/Klems Full</ColumnAngleBasis>"
      << "<RowAngleBasis>LBNL/Klems Full</RowAngleBasis><ScatteringData>\n";
    for (int o = 0; o < n; ++o) {
      for (int i = 0; i < n; ++i) {
        const Vec3f in = basis->centre(i), out = basis->centre(o);  // in: the view side (fi turns it)
        const Vec3f toward{in.x, in.y, in.z};  // fi's azimuth turn, then the mirror: the centre again
        const double lobe = std::pow(std::max(0.0f, dot(out, toward)), 6.0);
        const double value = transmit ? 0.02 + 0.6 * lobe * (1.2 + out.y) : 0.03 + 0.8 * lobe * (1.5 + out.x);
        x << value << (i + 1 < n ? " " : "\n");
      }
    }
    x << "</ScatteringData></WavelengthDataBlock>\n";
  }
  x << "</WavelengthData></Layer></Optical></WindowElement>\n";
  return x.str();
}

// The direct light on a floor of that BSDF under a small lamp, seen from above (front
// reflection) and from below (transmission), against rtrace at 49 points each, every
// point's rtrace value the mean of 256 rays (Radiance jitters the view over its patch at
// four random points per ray; RoD takes the mean over the same square by a 4 x 4 grid).
// The up vector is (1, 1, 0).
TEST(KlemsBsdfPeer, DirectLightMatchesRtrace) {
  const std::string bin = test::radiance_bin_dir("rtrace").string();
  if (bin.empty()) GTEST_SKIP() << "Radiance's rtrace not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const std::filesystem::path dir = test::temp_dir("KlemsPeer");
  test::write_text(dir / "lobe.xml", lobe_xml());
  test::write_text(dir / "scene.rad", "void light lamp\n0\n0\n3 10000 10000 10000\n"
                                      "lamp sphere bulb\n0\n0\n4 0.3 0 1.5 .015\n"
                                      "void BSDF floor_mat\n6 0 lobe.xml 1 1 0 .\n0\n0\n"
                                      "floor_mat polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  constexpr int kRepeats = 256;
  for (const float eye_z : {2.0f, -2.0f}) {
    SCOPED_TRACE(eye_z > 0 ? "reflection, from above" : "transmission, from below");
    std::vector<Vec3f> targets;
    for (int j = 0; j < 7; ++j)
      for (int i = 0; i < 7; ++i) targets.push_back(Vec3f{-0.6f + 0.25f * i, -2.0f + 0.33f * j, 0});
    std::string text;
    const std::vector<Ray> rays = test::rays_towards({0, -3, eye_z}, targets, text);
    std::string repeated;
    std::istringstream lines(text);
    for (std::string line; std::getline(lines, line);)
      for (int k = 0; k < kRepeats; ++k) repeated += line + "\n";
    const std::string out = test::rtrace_rays(bin, dir, "scene.rad", repeated, "-ab 0 -st 1 -dj 0 -ds .02 -dt 0 -dc 1");
    std::istringstream in(out);
    std::vector<std::pair<double, double>> pairs;
    double peak = 0;
    for (const Ray& ray : rays) {
      double mean = 0;
      for (int k = 0; k < kRepeats; ++k) {
        double r = 0, g = 0, b = 0;
        ASSERT_TRUE(in >> r >> g >> b) << "rtrace gave: " << out.substr(0, 400);
        mean += g / kRepeats;
      }
      IcSettings s = test::ic_direct_settings();
      s.specular_threshold = 1;  // the rests by the direct computation alone
      pairs.emplace_back(test::ic_trace(*scene, ray, s).g, mean);
      peak = std::max(peak, mean);
    }
    int far = 0;
    for (const auto& [ours, theirs] : pairs) far += std::fabs(ours - theirs) > 0.03 * theirs + 0.01 * peak;
    EXPECT_LE(far, 2);
    double sum_ours = 0, sum_theirs = 0;
    for (const auto& [ours, theirs] : pairs) sum_ours += ours, sum_theirs += theirs;
    EXPECT_NEAR(sum_ours / sum_theirs, 1, 0.02);
    const auto [lo, hi] = std::minmax_element(pairs.begin(), pairs.end(),
                                              [](const auto& a, const auto& b) { return a.second < b.second; });
    EXPECT_GT(hi->second, 3 * lo->second);  // the points span the lobe and its tails
  }
}

// The glazing as an aBSDF pane over a floor in sunlight (a distant source of 1 degree),
// seen through and past its edges from above: against rtrace at 81 points, within 1 %
// (the view through it and its shadow, both by its through component).
TEST(KlemsBsdfPeer, AbsdfGlazingMatchesRtrace) {
  const std::string bin = test::radiance_bin_dir("rtrace").string();
  if (bin.empty()) GTEST_SKIP() << "Radiance's rtrace not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const std::filesystem::path dir = test::temp_dir("KlemsGlazingPeer");
  test::write_text(dir / "glazing.xml", glazing_xml(0.7));
  test::write_text(dir / "scene.rad", "void light sun\n0\n0\n3 1000 1000 1000\nsun source disc\n0\n0\n4 0.3 0.2 1 1\n"
                                      "void plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
                                      "grey polygon floor\n0\n0\n12 -9 -9 0 9 -9 0 9 9 0 -9 9 0\n"
                                      "void aBSDF pane\n5 glazing.xml 0 1 0 .\n0\n0\n"
                                      "pane polygon glazing\n0\n0\n12 -1 -1 1 1 -1 1 1 1 1 -1 1 1\n");
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  std::vector<Vec3f> targets;
  for (int j = 0; j < 9; ++j)
    for (int i = 0; i < 9; ++i) targets.push_back(Vec3f{-2.0f + 0.5f * i, -2.0f + 0.5f * j, 0});
  std::string text;
  const std::vector<Ray> rays = test::rays_towards({0.1f, -0.3f, 4}, targets, text);
  const std::string out = test::rtrace_rays(bin, dir, "scene.rad", text, "-ab 0");
  std::istringstream in(out);
  double peak = 0;
  std::vector<std::pair<double, double>> pairs;
  for (const Ray& ray : rays) {
    double r = 0, g = 0, b = 0;
    ASSERT_TRUE(in >> r >> g >> b) << "rtrace gave: " << out.substr(0, 400);
    pairs.emplace_back(test::ic_trace(*scene, ray, test::ic_direct_settings()).g, g);
    peak = std::max(peak, g);
  }
  for (const auto& [ours, theirs] : pairs) EXPECT_NEAR(ours, theirs, 0.01 * theirs + 0.001 * peak);
  const auto [lo, hi] = std::minmax_element(pairs.begin(), pairs.end(),
                                            [](const auto& a, const auto& b) { return a.second < b.second; });
  EXPECT_GT(hi->second, 1.8 * lo->second);  // through the pane (0.49 of the open floor) and past it
}

// A BSDF proxy (thickness 0.2 over slats that block half of what is below them, as
// pkgBSDF wraps detail geometry): rays that scatter and meet its front go through by its
// data from 0.2 below, past the slats; views and the side it hides see the slats. A plate
// above it, lit from below by a glow floor through the proxy and (around it) directly:
// its underside against rtrace -ab 1 at 9 points, within 5 % each and 2 % on the mean.
// Were the proxy seen through by every ray (RoD before), the plate would be 8-10 % darker
// (the slats in the way), and the test fails.
TEST(KlemsBsdfPeer, ProxyMatchesRtrace) {
  const std::string bin = test::radiance_bin_dir("rtrace").string();
  if (bin.empty()) GTEST_SKIP() << "Radiance's rtrace not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const std::filesystem::path dir = test::temp_dir("KlemsProxyPeer");
  test::write_text(dir / "glazing.xml", glazing_xml(0.7));
  std::string slats;
  for (int k = 0; k < 8; ++k) {
    const double y0 = -1 + 0.25 * k;
    slats += fmt::format("black polygon slat{}\n0\n0\n12 -1 {} 0.9 1 {} 0.9 1 {} 0.9 -1 {} 0.9\n", k, y0, y0,
                         y0 + 0.125, y0 + 0.125);
  }
  test::write_text(dir / "scene.rad",
                   "void glow ground\n0\n0\n4 1 1 1 0\nground polygon below\n0\n0\n12 -20 -20 0 20 -20 0 20 20 0 "
                   "-20 20 0\nvoid plastic black\n0\n0\n5 0 0 0 0 0\n" + slats +
                   "void BSDF proxy\n6 0.2 glazing.xml 0 1 0 .\n0\n0\n"
                   "proxy polygon pane\n0\n0\n12 -1 -1 1 1 -1 1 1 1 1 -1 1 1\n"
                   "void plastic white\n0\n0\n5 .8 .8 .8 0 0\n"
                   "white polygon plate\n0\n0\n12 -3 -3 2 -3 3 2 3 3 2 3 -3 2\n");
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  std::vector<Vec3f> targets;
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) targets.push_back(Vec3f{-0.6f + 0.6f * i, -0.6f + 0.6f * j, 2});
  std::string text;
  const std::vector<Ray> rays = test::rays_towards({0.05f, -0.1f, 1.5f}, targets, text);
  const std::string out = test::rtrace_rays(bin, dir, "scene.rad", text, "-ab 1 -aa 0 -ad 4096 -as 0 -lw 1e-5");
  IcSettings s;
  s.ambient_bounces = 1;
  s.accuracy = 0;
  s.divisions = 4096;
  s.super_samples = 0;
  test::expect_ic_matches_rtrace(*scene, rays, out, s, 0.05, 0.02);
}

}  // namespace
}  // namespace rod
