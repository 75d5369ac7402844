#pragma once
/// The one place that calls Embree 3 (STYLE.md): a device and a scene built once from
/// triangles and exact quadrics (user geometry), then only traversed.
#include <array>
#include <cstdint>
#include <memory>
#include <span>

#include "rod/accel/quadric.h"
#include "rod/core/expected.h"
#include "rod/math/vec.h"

namespace rod {

struct RawHit {
  float t = 0;
  float u = 0, v = 0;           ///< barycentrics for triangles
  bool is_quadric = false;
  std::uint32_t prim = 0;       ///< triangle or quadric index (of the instance's prototype)
  std::int32_t instance = -1;   ///< index into build()'s instances, -1 for the scene's own
};

/// Primitives in one coordinate frame, as build() reads them; `quadrics` must outlive the
/// scene (the intersection callbacks read it).
struct GeometryView {
  std::span<const Vec3f> vertices;
  std::span<const std::array<std::uint32_t, 3>> triangles;
  std::span<const Quadric> quadrics;
};

/// One placement of a prototype: its local-to-world transform, row-major 3 x 4.
struct InstanceView {
  std::uint32_t prototype = 0;
  std::array<float, 12> to_world{};
};

struct RawRay {
  Vec3f org, dir;
  float tnear = 0, tfar = 1e30f;
};

class EmbreeScene {
 public:
  /// Builds the BVH of `world`, and one of each prototype that `instances` place (Embree
  /// instances: a prototype's primitives are stored once however often it is placed).
  static Expected<std::unique_ptr<EmbreeScene>> build(const GeometryView& world,
                                                      std::span<const GeometryView> prototypes = {},
                                                      std::span<const InstanceView> instances = {});
  ~EmbreeScene();
  EmbreeScene(const EmbreeScene&) = delete;
  EmbreeScene& operator=(const EmbreeScene&) = delete;

  /// Nearest hit with tnear < t < tfar.
  bool intersect(const Vec3f& org, const Vec3f& dir, float tnear, float tfar, RawHit& hit) const;
  /// Up to kPacketSize rays at once (rtcIntersect16), for coherent rays such as a row of
  /// primary rays, which then traverse the BVH together; found[k] is what intersect()
  /// would return for rays[k], and hits[k] its hit.
  static constexpr std::size_t kPacketSize = 16;
  void intersect_packet(std::span<const RawRay> rays, std::span<RawHit> hits, std::span<bool> found) const;
  /// Any hit with tnear < t < tfar.
  bool occluded(const Vec3f& org, const Vec3f& dir, float tnear, float tfar) const;

  /// The raw Embree scene handle, for the micro-benchmark of plain rtcIntersect1.
  void* native_scene() const;

 private:
  EmbreeScene() = default;
  struct Handles;
  std::unique_ptr<Handles> m_handles;
};

}  // namespace rod
