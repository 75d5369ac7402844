// A job's settings through the farm's protobuf and back: what a worker renders with is
// what `rod render` would use (here: --selective-aa and the reach it gives pixels).
#include <gtest/gtest.h>

#include <limits>

#include "farm/job_settings.h"
#include "rod/guidance/selective_render.h"

namespace rod {
namespace {

farm::JobSettings selective_ic(ImportanceMode mode, SelectiveAccuracy selective_aa) {
  farm::JobSettings s;
  s.render.method = Method::ic;
  s.guidance.importance.mode = mode;
  s.guidance.task_patterns = {"task_*"};
  s.guidance.min_rays = 1;
  s.guidance.max_rays = 6;
  s.guidance.selective_aa = selective_aa;
  return s;
}

TEST(JobSettings, SelectiveAaCrossesTheProtoAndGivesTheReachRodRenderGives) {
  for (const SelectiveAccuracy aa : {SelectiveAccuracy::off, SelectiveAccuracy::fallback, SelectiveAccuracy::on})
    for (const ImportanceMode mode :
         {ImportanceMode::task, ImportanceMode::saliency, ImportanceMode::combined, ImportanceMode::adaptive}) {
      SCOPED_TRACE(std::string(to_string(mode)) + " " + std::string(to_string(aa)));
      const farm::JobSettings sent = selective_ic(mode, aa);
      auto got = farm::settings_from_proto(farm::settings_to_proto(sent));
      ASSERT_TRUE(got) << got.error().message;
      EXPECT_EQ(got->guidance.selective_aa, aa);
      // What a worker renders a tile with (worker/tile_renderer.cpp), against what
      // render_selective would: adaptive scales with fallback only (its first pass gives
      // every pixel the same few rays).
      RenderSettings worker, local;
      set_selective_reach(worker, got->guidance);
      set_selective_reach(local, sent.guidance);
      const bool scaled = mode == ImportanceMode::adaptive ? aa == SelectiveAccuracy::fallback
                                                           : aa != SelectiveAccuracy::off;
      EXPECT_EQ(worker.reach_rays, scaled ? 6 : 0);
      EXPECT_EQ(worker.reach_on_miss, aa == SelectiveAccuracy::fallback);
      EXPECT_EQ(worker.reach_rays, local.reach_rays);
      EXPECT_EQ(worker.reach_on_miss, local.reach_on_miss);
    }
  // A message without the field reads as protocol 3 read it, so that a job stored then
  // resumes as it began: off, or on with protocol 3's bool; a number that names no mode is
  // refused, naming the field.
  v1::RenderSettings message = farm::settings_to_proto(selective_ic(ImportanceMode::task, SelectiveAccuracy::fallback));
  message.mutable_guidance()->clear_selective_accuracy();
  auto got = farm::settings_from_proto(message);
  ASSERT_TRUE(got) << got.error().message;
  EXPECT_EQ(got->guidance.selective_aa, SelectiveAccuracy::off);
  message.mutable_guidance()->set_selective_accuracy_on(true);
  got = farm::settings_from_proto(message);
  ASSERT_TRUE(got) << got.error().message;
  EXPECT_EQ(got->guidance.selective_aa, SelectiveAccuracy::on);
  // The bool is never written, and a mode given wins over it.
  EXPECT_FALSE(farm::settings_to_proto(selective_ic(ImportanceMode::task, SelectiveAccuracy::on))
                   .guidance()
                   .selective_accuracy_on());
  message.mutable_guidance()->set_selective_accuracy(v1::SELECTIVE_ACCURACY_FALLBACK);
  got = farm::settings_from_proto(message);
  ASSERT_TRUE(got) << got.error().message;
  EXPECT_EQ(got->guidance.selective_aa, SelectiveAccuracy::fallback);
  message.mutable_guidance()->set_selective_accuracy(v1::SelectiveAccuracy(9));
  got = farm::settings_from_proto(message);
  ASSERT_FALSE(got);
  EXPECT_NE(got.error().message.find("settings.guidance.selective_accuracy"), std::string::npos) << got.error().message;
}

// --adaptive-floor crosses the proto as given; outside [0, 1] (NaN too) it is refused,
// naming the field.
TEST(JobSettings, AdaptiveFloorCrossesTheProtoAndIsRefusedOutsideZeroToOne) {
  farm::JobSettings sent = selective_ic(ImportanceMode::adaptive, SelectiveAccuracy::fallback);
  sent.guidance.adaptive_floor = 0.3f;
  auto got = farm::settings_from_proto(farm::settings_to_proto(sent));
  ASSERT_TRUE(got) << got.error().message;
  EXPECT_EQ(got->guidance.adaptive_floor, 0.3f);
  for (const float bad : {-0.1f, 1.5f, std::numeric_limits<float>::quiet_NaN()}) {
    v1::RenderSettings message = farm::settings_to_proto(sent);
    message.mutable_guidance()->set_adaptive_floor(bad);
    got = farm::settings_from_proto(message);
    ASSERT_FALSE(got) << bad;
    EXPECT_NE(got.error().message.find("settings.guidance.adaptive_floor"), std::string::npos) << got.error().message;
  }
}

// rpict's -i, -dv and -bv cross the proto, to both integrators' settings; a job without them
// renders radiance with its sources visible.
TEST(JobSettings, IrradianceAndSourceVisibilityCrossTheProto) {
  farm::JobSettings sent = selective_ic(ImportanceMode::none, SelectiveAccuracy::fallback);
  sent.render.path.irradiance = true;
  auto got = farm::settings_from_proto(farm::settings_to_proto(sent));
  ASSERT_TRUE(got) << got.error().message;
  EXPECT_TRUE(got->render.path.irradiance);
  EXPECT_TRUE(got->render.ic.limits.irradiance);
  EXPECT_TRUE(got->render.ic.limits.sources_visible);  // -dv+ and -bv+ unless told
  EXPECT_TRUE(got->render.ic.limits.back_faces_visible);
  sent.render.path.irradiance = false;
  sent.render.path.sources_visible = false;
  sent.render.path.back_faces_visible = false;
  got = farm::settings_from_proto(farm::settings_to_proto(sent));
  ASSERT_TRUE(got) << got.error().message;
  EXPECT_FALSE(got->render.ic.limits.irradiance);
  EXPECT_FALSE(got->render.ic.limits.sources_visible);
  EXPECT_FALSE(got->render.ic.limits.back_faces_visible);
}

// The medium (-me -ma -mg -ms) crosses the proto as given, none when none was given (an
// older job's message has no such fields); a bad value is refused, naming the field.
TEST(JobSettings, MediumCrossesTheProtoAndBadValuesAreRefused) {
  farm::JobSettings sent;
  sent.render.method = Method::ic;
  auto got = farm::settings_from_proto(farm::settings_to_proto(sent));
  ASSERT_TRUE(got) << got.error().message;
  EXPECT_TRUE(got->render.ic.medium.extinction.is_black());
  EXPECT_TRUE(got->render.ic.medium.albedo.is_black());
  EXPECT_EQ(farm::settings_to_proto(sent).ic().medium_extinction_size(), 0);
  sent.render.ic.medium = MediumSettings{Rgb(0.1f, 0.2f, 0.4f), Rgb(0.9f, 0.8f, 0.7f), 0.3f, 0.25f};
  got = farm::settings_from_proto(farm::settings_to_proto(sent));
  ASSERT_TRUE(got) << got.error().message;
  const MediumSettings& m = got->render.ic.medium;
  EXPECT_EQ(m.extinction, Rgb(0.1f, 0.2f, 0.4f));
  EXPECT_EQ(m.albedo, Rgb(0.9f, 0.8f, 0.7f));
  EXPECT_EQ(m.eccentricity, 0.3f);
  EXPECT_EQ(m.sample_distance, 0.25f);
  const v1::RenderSettings good = farm::settings_to_proto(sent);
  const auto refused = [](const v1::RenderSettings& message, const std::string& field) {
    auto r = farm::settings_from_proto(message);
    ASSERT_FALSE(r) << field;
    EXPECT_NE(r.error().message.find(field), std::string::npos) << r.error().message;
  };
  v1::RenderSettings bad = good;
  bad.mutable_ic()->add_medium_extinction(1);  // four values
  refused(bad, "settings.ic.medium_extinction");
  bad = good;
  bad.mutable_ic()->set_medium_albedo(1, 1.5f);
  refused(bad, "settings.ic.medium_albedo");
  bad = good;
  bad.mutable_ic()->set_medium_extinction(0, -1);
  refused(bad, "settings.ic.medium_extinction");
  bad = good;
  bad.mutable_ic()->set_medium_eccentricity(std::numeric_limits<float>::quiet_NaN());
  refused(bad, "settings.ic.medium_eccentricity");
  bad = good;
  bad.mutable_ic()->set_medium_sample_distance(-2);
  refused(bad, "settings.ic.medium_sample_distance");
}

}  // namespace
}  // namespace rod
