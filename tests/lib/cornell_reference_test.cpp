// Cornell box (../shared/scenes/cornell) against Mitsuba 3's ground truth. The bounds come
// from the noise measured in the same run, not from a guessed constant:
//  - two RoD renders with different seeds, A and B, give the variance part of the error:
//    E[relMSE(A, B)] = 2 var, so an unbiased A has E[relMSE(A, ref)] = var + var_ref;
//  - the reference's own noise var_ref is var * spp / spp_ref (same estimator family);
//  - each mean has a standard error computed from the per-pixel terms.
// Mitsuba's emitter rectangle reflects light (white BSDF), Radiance's `light` does not; the
// project's reference scenes/cornell-reference/ was rendered with a black emitter BSDF, and
// the shared (white-emitter) reference is checked against the measured ratio between the two.
#include <gtest/gtest.h>

#include <cmath>

#include "rod/image/image_io.h"
#include "rod/render/renderer.h"
#include "rod/scene/scene_loader.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

struct Moments {
  double mean = 0;
  double stderr_mean = 0;
};

template <typename F>
Moments moments(std::size_t n, F term) {
  double s = 0, s2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double v = term(i);
    s += v;
    s2 += v * v;
  }
  const double mean = s / double(n);
  return {mean, std::sqrt(std::max(0.0, s2 / double(n) - mean * mean) / double(n))};
}

/// relMSE per pixel (channels averaged), (a-b)^2 / (b^2 + 1e-2) as in metrics.h.
Moments relmse(const Image& a, const Image& b) {
  return moments(a.pixel_count(), [&](std::size_t p) {
    double sum = 0;
    for (int c = 0; c < 3; ++c) {
      const double d = a.rgb[3 * p + std::size_t(c)] - b.rgb[3 * p + std::size_t(c)];
      const double r = b.rgb[3 * p + std::size_t(c)];
      sum += d * d / (r * r + 1e-2);
    }
    return sum / 3;
  });
}

double luminance(const Image& a, std::size_t p) {
  return double(brightness(Rgb(a.rgb[3 * p], a.rgb[3 * p + 1], a.rgb[3 * p + 2])));
}

Moments mean_luminance(const Image& a) {
  return moments(a.pixel_count(), [&](std::size_t p) { return luminance(a, p); });
}

/// Mean of the per-pixel luminance difference a - b: its standard error is the noise of
/// the difference of the means (the scene's own variation across pixels cancels).
Moments mean_difference(const Image& a, const Image& b) {
  return moments(a.pixel_count(), [&](std::size_t p) { return luminance(a, p) - luminance(b, p); });
}

struct Reference {
  fs::path file;
  int spp = 0;
};

Reference find_black_emitter_reference() {
  // mitsuba-black-emitter-<spp>spp.exr (no std::regex: GCC 12 warns inside it under ASan)
  const std::string prefix = "mitsuba-black-emitter-", suffix = "spp.exr";
  Reference best;
  const fs::path dir = test::source_dir() / "scenes" / "cornell-reference";
  if (!fs::exists(dir)) return best;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string f = e.path().filename().string();
    if (f.size() <= prefix.size() + suffix.size() || f.rfind(prefix, 0) != 0 ||
        f.compare(f.size() - suffix.size(), suffix.size(), suffix) != 0)
      continue;
    const std::string digits = f.substr(prefix.size(), f.size() - prefix.size() - suffix.size());
    if (digits.find_first_not_of("0123456789") != std::string::npos || digits.size() > 7) continue;
    if (std::stoi(digits) > best.spp) best = {e.path(), std::stoi(digits)};
  }
  return best;
}

// One test, one pair of renders (each ctest entry is its own process).
TEST(CornellReference, AgreesWithMitsubaGroundTruth) {
  const fs::path cornell = test::shared_scenes_dir() / "cornell";
  if (test::shared_scenes_dir().empty() || !fs::exists(cornell / "cornell.rad"))
    GTEST_SKIP() << "../shared/scenes/cornell not found (set ROD_SHARED_SCENES)";
  const Reference ref = find_black_emitter_reference();
  ASSERT_FALSE(ref.file.empty()) << "scenes/cornell-reference/mitsuba-black-emitter-*spp.exr missing";
  auto black = read_image(ref.file);
  ASSERT_TRUE(black) << black.error().message;
  auto white = read_image(cornell / "reference-mitsuba-4096spp.exr");
  ASSERT_TRUE(white) << white.error().message;

  LoadOptions options;
  const std::vector<fs::path> files = {cornell / "cornell.rad"};
  auto desc = load_scene_files(files, options);
  ASSERT_TRUE(desc) << desc.error().message;
  auto scene = Scene::build(*desc);
  ASSERT_TRUE(scene) << scene.error().message;
  auto view = read_view_file(cornell / "cornell.vf").and_then(setup_view);
  ASSERT_TRUE(view);
  const ImageSize size = image_size(*view, 256, 256);
  ASSERT_EQ(size.x, black->width);
  ASSERT_EQ(size.y, black->height);
  constexpr int kSpp = 16;
  RenderSettings settings;
  settings.spp = kSpp;
  settings.path.max_reflections = -1;  // unbounded, as Mitsuba's max_depth = -1
  settings.path.min_weight = 1e-4f;
  RenderStats stats;
  settings.seed = 1;
  auto a = render_image(**scene, *view, size, settings, stats);
  settings.seed = 2;
  auto b = render_image(**scene, *view, size, settings, stats);
  ASSERT_TRUE(a && b);

  {
    SCOPED_TRACE("relMSE is noise only");
    const Moments ab = relmse(*a, *b);
    const Moments ar = relmse(*a, *black);
    const double var = ab.mean / 2;
    const double var_ref = var * double(kSpp) / double(ref.spp);
    // A 4.5-sigma bound on the difference of the two measured means.
    const double slack = 4.5 * std::hypot(ar.stderr_mean, ab.stderr_mean / 2);
    EXPECT_LE(ar.mean, var + var_ref + slack)
        << "relMSE(A, ref) " << ar.mean << " vs noise " << var << " (A-B " << ab.mean << ")";
    RecordProperty("relmse_vs_reference", std::to_string(ar.mean));
    RecordProperty("relmse_noise_only", std::to_string(var + var_ref));
  }
  const double ma = mean_luminance(*a).mean, mb = mean_luminance(*black).mean,
               mw = mean_luminance(*white).mean;
  const Moments d_black = mean_difference(*a, *black), d_white = mean_difference(*a, *white),
                d_refs = mean_difference(*white, *black);
  {
    SCOPED_TRACE("mean luminance unbiased");
    EXPECT_NEAR(ma / mb, 1.0, 0.01);
    EXPECT_NEAR(d_black.mean, 0.0, 4.5 * d_black.stderr_mean) << "ratio " << ma / mb;
    RecordProperty("mean_luminance_ratio", std::to_string(ma / mb));
  }
  {
    // The shared ground truth (white emitter BSDF) is brighter by what the emitter
    // reflects. RoD's `light` reflects nothing, as Radiance's: its mean must sit at the
    // black-emitter reference, measurably below the shared one.
    SCOPED_TRACE("emitter reflects nothing, as in Radiance");
    EXPECT_GT(d_refs.mean, 4.5 * d_refs.stderr_mean) << "the references must differ beyond their noise";
    EXPECT_LT(d_white.mean, -4.5 * d_white.stderr_mean) << "RoD must be darker than the white-emitter reference";
    RecordProperty("white_over_black_emitter", std::to_string(mw / mb));
  }
}

}  // namespace
}  // namespace rod
