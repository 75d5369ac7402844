#pragma once
/// Next-event estimation: choose a light in proportion to its estimated power, then a
/// direction towards it (triangles by area, spheres and distant sources by solid angle).
#include "rod/render/sampler.h"
#include "rod/scene/scene.h"

namespace rod {

struct LightSample {
  Vec3f wi;             ///< unit direction from the shading point towards the light
  float distance = 0;   ///< to the sampled point; infinity for distant sources
  Vec3f point;          ///< the sampled point on the light (not for distant sources)
  Rgb radiance;         ///< emitted radiance along -wi (W/sr/m^2)
  float pdf = 0;        ///< solid-angle pdf including the choice of the light
  std::uint32_t light = 0;
};

/// False when no light is chosen or the sample carries no light (back side).
bool sample_light(const Scene& scene, const Vec3f& from, Sampler& sampler, LightSample& out);

}  // namespace rod
