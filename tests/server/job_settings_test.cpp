// A job's settings through the farm's protobuf and back: what a worker renders with is
// what `rod render` would use (here: --selective-aa and the reach it gives pixels).
#include <gtest/gtest.h>

#include "farm/job_settings.h"
#include "rod/guidance/selective_render.h"

namespace rod {
namespace {

farm::JobSettings selective_ic(ImportanceMode mode, bool selective_aa) {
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
  for (const bool on : {true, false})
    for (const ImportanceMode mode :
         {ImportanceMode::task, ImportanceMode::saliency, ImportanceMode::combined, ImportanceMode::adaptive}) {
      SCOPED_TRACE(std::string(to_string(mode)) + (on ? " on" : " off"));
      const farm::JobSettings sent = selective_ic(mode, on);
      auto got = farm::settings_from_proto(farm::settings_to_proto(sent));
      ASSERT_TRUE(got) << got.error().message;
      EXPECT_EQ(got->guidance.selective_aa, on);
      // Adaptive never scales (its first pass gives every pixel the same rays).
      EXPECT_EQ(reach_rays(got->guidance), on && mode != ImportanceMode::adaptive ? 6 : 0);
    }
  // A message without the field (an older client) gets the default: off.
  v1::RenderSettings message = farm::settings_to_proto(selective_ic(ImportanceMode::task, true));
  message.mutable_guidance()->clear_selective_accuracy();
  auto got = farm::settings_from_proto(message);
  ASSERT_TRUE(got) << got.error().message;
  EXPECT_FALSE(got->guidance.selective_aa);
}

}  // namespace
}  // namespace rod
