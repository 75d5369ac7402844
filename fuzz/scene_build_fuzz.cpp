/// libFuzzer target: Radiance scene text through the loader and into a Scene (materials,
/// illums and light sources, patterns linked, the Embree scene built), then a few rays of
/// both integrators, so that what the parser accepts cannot crash the builder or a
/// renderer. Small limits, as radiance_parser_fuzz; seeds: its corpus.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "rod/cache/irradiance_cache.h"
#include "rod/render/ic_integrator.h"
#include "rod/render/path_integrator.h"
#include "rod/render/virtual_sources.h"
#include "rod/scene/radiance_parser.h"
#include "rod/scene/scene.h"
#include "fuzz_load_options.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const rod::LoadOptions options = rod::fuzz::load_options(20'000);
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto description = rod::parse_radiance_text(text, "fuzz.rad", options);
  if (!description) return 0;
  rod::BuildOptions build;
  build.lenient_materials = true;
  auto scene = rod::Scene::build(*description, build);
  if (!scene) return 0;
  const rod::Scene& s = **scene;
  // Lights: an illum is never chosen, and the choice's cumulative table ends at 1.
  const auto cdf = s.light_cdf();
  if (!cdf.empty() && (cdf.size() != s.lights().size() || cdf.back() != 1.0f)) __builtin_trap();
  for (const rod::Light& l : s.lights())
    if (l.illum && l.select_probability != 0) __builtin_trap();
  // Rays from the middle of the scene's box along the axes and a diagonal.
  const rod::Vec3f mid = (s.bounds_min() + s.bounds_max()) * 0.5f;
  const rod::Vec3f dirs[] = {{1, 0, 0}, {0, -1, 0}, {0, 0, 1}, rod::normalize(rod::Vec3f{1, 1, -1})};
  rod::IcSettings ic;
  ic.ambient_bounces = 1;
  ic.divisions = 16;
  ic.super_samples = 0;
  // A medium everywhere, so that mists the parser accepts change one; scattering sampled.
  ic.medium = rod::MediumSettings{rod::Rgb(0.05f), rod::Rgb(0.5f), 0.3f, 0.5f};
  rod::IrradianceCache cache(s.bounds_min(), s.bounds_max(), rod::cache_settings_for(s, ic));
  // Virtual sources two relays deep, so that what the parser accepts as mirrors reaches
  // them too.
  const rod::VirtualSources virtuals = rod::VirtualSources::make(s, 2);
  rod::IcContext context{s, ic, cache, nullptr};
  context.virtual_sources = &virtuals;
  rod::PathSettings path;
  path.max_reflections = 3;
  std::uint32_t k = 0;
  for (const rod::Vec3f& d : dirs) {
    const rod::Ray ray{mid, d};
    rod::RayCounters rays;
    rod::IcCounters counters;
    rod::Sampler a(1, 0, 0, k), b(2, 0, 0, k);
    ++k;
    const rod::Rgb v = rod::trace_ic(context, ray, a, rays, counters);
    const rod::Rgb p = rod::trace_path(s, ray, b, path, rays);
    // Both return finite values (a non-finite sample is dropped, never passed on).
    if (!std::isfinite(v.r + v.g + v.b) || !std::isfinite(p.r + p.g + p.b)) __builtin_trap();
  }
  return 0;
}
