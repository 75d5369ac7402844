// A farm job from outside: any bytes as a rod.v1.JobSpec (what SubmitJob and a stored
// job hold), through the scheduler's checks and every frame's view. Nothing may crash,
// hang or allocate without bound; a spec that passes must give usable settings.
#include <cstddef>
#include <cstdint>

#include "farm/job_settings.h"
#include "rod/core/check.h"
#include "rod/guidance/rays_per_pixel.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  rod::v1::JobSpec spec;
  if (!spec.ParseFromArray(data, int(size))) return 0;
  auto settings = rod::farm::check_job_spec(spec);
  if (!settings) return 0;
  ROD_CHECK(settings->render.spp >= 1 && settings->tiles >= 1);
  ROD_CHECK(settings->guidance.min_rays >= 1 && settings->guidance.min_rays <= settings->guidance.max_rays);
  // An adaptive job's second pass (NaN fails every comparison, so fails here too).
  const auto& g = settings->guidance;
  ROD_CHECK(g.adaptive_floor >= 0.0f && g.adaptive_floor <= 1.0f);
  ROD_CHECK(g.adaptive_budget >= 0.0 && g.adaptive_budget <= double(rod::kMaxRaysPerPixel));
  ROD_CHECK(g.adaptive_max >= 0 && g.adaptive_max <= rod::kMaxRaysPerPixel);
  for (int k = 0; k < spec.frames_size(); ++k) ROD_CHECK(rod::farm::frame_view(spec, k).has_value());
  return 0;
}
