#pragma once
/// Next-event estimation: choose a light in proportion to its estimated power, then a
/// direction towards it (triangles by area, spheres and distant sources by solid angle).
#include <algorithm>
#include <cmath>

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

/// The distance along unit `dir` to the near side of a sphere whose centre lies
/// `to_centre` away and whose squared radius is `r2`, from a point outside it; a direction
/// that misses it gets the distance of its closest approach.
inline float sphere_near_distance(const Vec3f& dir, const Vec3f& to_centre, float r2) {
  const float b = dot(dir, to_centre);
  const float disc = std::max(0.0f, r2 - (length_squared(to_centre) - b * b));
  return std::max(0.0f, b - std::sqrt(disc));
}

/// False when no light is chosen or the sample carries no light (back side).
bool sample_light(const Scene& scene, const Vec3f& from, Sampler& sampler, LightSample& out);

}  // namespace rod
