// Image metrics against closed forms.
#include "rod/metrics/metrics.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace rod {
namespace {

Image noise_image(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 2.0f);
  Image image(w, h);
  for (float& v : image.rgb) v = u(rng);
  return image;
}

TEST(Metrics, IdenticalImagesHaveNoError) {
  const Image a = noise_image(40, 30, 1);
  auto d = compare_images(a, a);
  ASSERT_TRUE(d) << d.error().message;
  EXPECT_EQ(d->rmse, 0);
  EXPECT_EQ(d->relmse, 0);
  EXPECT_EQ(d->mean_bias_luminance, 0);
  EXPECT_EQ(d->max_abs_error, 0);
  EXPECT_NEAR(d->ssim, 1.0, 1e-12);
  EXPECT_EQ(d->pixels, 40 * 30);
}

TEST(Metrics, ConstantOffsetGivesClosedFormErrors) {
  // Reference 0.5 everywhere, test 0.6: RMSE = 0.1, relMSE = 0.1^2 / (0.5^2 + 0.01).
  const Image ref(16, 8, Rgb(0.5f));
  const Image test(16, 8, Rgb(0.6f));
  auto d = compare_images(test, ref);
  ASSERT_TRUE(d);
  EXPECT_NEAR(d->rmse, 0.1, 1e-6);
  EXPECT_NEAR(d->relmse, 0.01 / 0.26, 1e-6);
  EXPECT_NEAR(d->max_abs_error, 0.1, 1e-6);
  EXPECT_NEAR(d->mean_bias_luminance, 0.2, 1e-6);  // 0.6 / 0.5 - 1

  // Constant images: the SSIM variances vanish and SSIM = (2 x y + C1) / (x^2 + y^2 + C1)
  // of the display values: scale 0.18 / (0.5 + 1e-6), L / (1 + L), sRGB.
  const auto display = [](double l) {
    const double s = 0.18 / (0.5 + 1e-6) * l;
    const double v = s / (1 + s);
    return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
  };
  const double x = display(0.6), y = display(0.5), c1 = 1e-4;
  EXPECT_NEAR(d->ssim, (2 * x * y + c1) / (x * x + y * y + c1), 1e-6);
}

TEST(Metrics, RelMseWeighsDarkPixelsByEpsilon) {
  // Two pixels: reference 0 and 1, both off by 0.1.
  Image ref(2, 1), test(2, 1);
  ref.set(0, 0, Rgb(0.0f));
  ref.set(1, 0, Rgb(1.0f));
  test.set(0, 0, Rgb(0.1f));
  test.set(1, 0, Rgb(1.1f));
  auto d = compare_images(test, ref);
  ASSERT_TRUE(d);
  EXPECT_NEAR(d->relmse, (0.01 / 0.01 + 0.01 / 1.01) / 2, 1e-6);
  EXPECT_NEAR(d->rmse, 0.1, 1e-6);
}

TEST(Metrics, BiasHasTheSignOfTheTestMinusTheReference) {
  const Image ref = noise_image(20, 20, 2);
  Image brighter = ref, darker = ref;
  for (float& v : brighter.rgb) v *= 1.1f;
  for (float& v : darker.rgb) v *= 0.9f;
  EXPECT_NEAR(compare_images(brighter, ref)->mean_bias_luminance, 0.1, 1e-5);
  EXPECT_NEAR(compare_images(darker, ref)->mean_bias_luminance, -0.1, 1e-5);
  EXPECT_LT(compare_images(darker, ref)->ssim, 1.0);
  // Black reference: the ratio is infinite, JSON says null.
  const Image black(4, 4);
  auto d = compare_images(Image(4, 4, Rgb(1.0f)), black);
  ASSERT_TRUE(d);
  EXPECT_TRUE(std::isinf(d->mean_bias_luminance));
  EXPECT_TRUE(nlohmann::json::parse(to_json(*d))["mean_bias_luminance"].is_null());
  EXPECT_EQ(compare_images(black, black)->mean_bias_luminance, 0);
}

TEST(Metrics, SsimFallsWithNoise) {
  const Image ref = noise_image(64, 64, 3);
  std::mt19937 rng(4);
  std::normal_distribution<float> n(0.0f, 1.0f);
  Image slight = ref, strong = ref;
  for (std::size_t i = 0; i < ref.rgb.size(); ++i) {
    const float e = n(rng);
    slight.rgb[i] = std::max(0.0f, ref.rgb[i] + 0.05f * e);
    strong.rgb[i] = std::max(0.0f, ref.rgb[i] + 0.5f * e);
  }
  const double s1 = compare_images(slight, ref)->ssim;
  const double s2 = compare_images(strong, ref)->ssim;
  EXPECT_LT(s1, 1.0);
  EXPECT_LT(s2, s1);
  EXPECT_GT(s2, -1.0);
}

TEST(Metrics, MaskSelectsPixels) {
  const Image ref(10, 10, Rgb(1.0f));
  Image test = ref;
  Image mask(10, 10);
  // Errors only where the mask is off; the mask is on in the left half, via green only.
  for (int y = 0; y < 10; ++y) {
    for (int x = 0; x < 10; ++x) {
      if (x < 5) mask.set(x, y, Rgb{0.0f, 0.9f, 0.0f});
      else test.set(x, y, Rgb(5.0f));
    }
  }
  auto masked = compare_images(test, ref, &mask);
  ASSERT_TRUE(masked) << masked.error().message;
  EXPECT_EQ(masked->pixels, 50);
  EXPECT_EQ(masked->rmse, 0);
  EXPECT_EQ(masked->max_abs_error, 0);
  auto all = compare_images(test, ref);
  ASSERT_TRUE(all);
  EXPECT_NEAR(all->max_abs_error, 4.0, 1e-6);
  EXPECT_NEAR(all->rmse, std::sqrt(0.5 * 16.0), 1e-5);
  const Image off(10, 10, Rgb(0.5f));  // 0.5 is not > 0.5
  EXPECT_FALSE(compare_images(test, ref, &off));
}

TEST(Metrics, SizeMismatchIsAnError) {
  auto d = compare_images(Image(4, 4), Image(4, 5));
  ASSERT_FALSE(d);
  EXPECT_NE(d.error().message.find("4x5"), std::string::npos);
  const Image mask(3, 3);
  EXPECT_FALSE(compare_images(Image(4, 4), Image(4, 4), &mask));
  EXPECT_FALSE(compare_images(Image(), Image()));
}

TEST(Metrics, JsonHasEveryField) {
  const Image ref(4, 4, Rgb(0.5f));
  auto d = compare_images(Image(4, 4, Rgb(0.6f)), ref);
  ASSERT_TRUE(d);
  const auto j = nlohmann::json::parse(to_json(*d));
  EXPECT_NEAR(j["rmse"].get<double>(), 0.1, 1e-6);
  EXPECT_NEAR(j["relmse"].get<double>(), d->relmse, 1e-15);
  EXPECT_NEAR(j["ssim"].get<double>(), d->ssim, 1e-15);
  EXPECT_NEAR(j["max_abs_error"].get<double>(), 0.1, 1e-6);
  EXPECT_NEAR(j["mean_bias_luminance"].get<double>(), 0.2, 1e-6);
  EXPECT_EQ(j["pixels"].get<int>(), 16);
}

}  // namespace
}  // namespace rod
