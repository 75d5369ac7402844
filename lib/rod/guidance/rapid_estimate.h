#pragma once
/// The rapid image estimate that selective guidance works on (Debattista et al. 2005,
/// section 3): a cheap picture of the frame, made before the real render, plus what
/// each pixel's primary ray hit, for the task map.
#include <cstdint>
#include <vector>

#include "rod/core/expected.h"
#include "rod/image/image.h"
#include "rod/render/ic_integrator.h"
#include "rod/scene/scene.h"
#include "rod/view/view.h"

namespace rod {

struct EstimateSettings {
  /// The estimate's pixels per side are the image's divided by this (1: full size).
  /// Saliency is summed at pyramid level 4 (1/16 per side) anyway.
  int scale = 2;
  /// Direct light and specular rays only (rpict -ab 0): the estimate never touches the
  /// irradiance cache. The user's -dc -av -lr of the real render are kept; sources are
  /// not split (-ds 0) and only the brightest is tested for shadow (-dt 1): the rest are
  /// predicted from its visibility, as rpict does for sources below -dt.
  IcSettings ic;
  int threads = 0;  ///< 0: all cores
  /// Shade the estimate (the saliency map needs it) and find what each pixel shows (the
  /// task map needs that); each costs rays, so only what is asked for is made.
  bool shade = true;
  bool objects = true;
};

/// Mirrors and panes followed for RapidEstimate::seen.
inline constexpr int kSeenBounces = 8;

struct RapidEstimate {
  Image image;       ///< the estimate, (size.x / scale) x (size.y / scale) rounded up; black unshaded
  ImageSize size;    ///< the size of the image it guides
  /// Per pixel of the full image: the object (index into SceneDescription::objects)
  /// that the ray through the pixel hits first, -1 for none (empty when not asked for). Rays go through the centre
  /// of each estimate pixel's block; blocks where objects meet get one per image pixel.
  std::vector<std::int32_t> object;
  /// Per pixel: what the viewer sees there through mirrors and panes — the first object
  /// along the ray that is not a mirror, glass or invisible surface (mirrors reflect the
  /// ray, panes let it through; at most kSeenBounces of them), -1 for none. The same as
  /// `object` where the first hit is none of those.
  std::vector<std::int32_t> seen;
  double seconds = 0;
  RayCounters rays;
};

/// Errors: a bad scale (not in [1, 64]), or settings the renderer refuses.
[[nodiscard]] Expected<RapidEstimate> rapid_estimate(const Scene& scene, const View& view,
                                                     ImageSize size, const EstimateSettings& settings);

}  // namespace rod
