#pragma once
/// Radiance's virtual light sources (virtuals.c, m_mirror.c's mir_proj(); rpict -dr): a
/// light seen in a planar mirror lights the scene as if it stood behind the mirror, so
/// that `ic`'s direct component finds the sun that a mirror sends onto a ceiling, which
/// its ambient rays would hit about once in ten thousand. A light seen through a chain of
/// mirrors is one virtual source per chain, as deep as -dr allows. direct_light() finds
/// the pieces of a virtual source from the receiver mirrored through the chain (the
/// light itself then stands where it is), and its shadow ray goes from the receiver to
/// each mirror in turn, reflected at each, to the light. Ambient rays that a relaying
/// mirror reflects then see no light sources (source.c's badcomponent()), which would
/// otherwise count that light twice.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "rod/render/path_integrator.h"
#include "rod/scene/scene.h"

namespace rod {

/// The most mirrors a virtual source's light may pass (-dr's upper bound).
constexpr int kMaxRelays = 8;
/// The most virtual sources of one scene: chains grow as mirrors^relays.
constexpr std::size_t kMaxVirtualSources = 4096;

/// A light source seen through a chain of planar mirrors.
struct VirtualSource {
  std::uint32_t light = 0;  ///< Scene::lights()
  int relays = 0;           ///< mirrors in the chain, 1..kMaxRelays
  /// Scene::mirrors() indices, in the order a ray from a receiver meets them (the light's
  /// last mirror first).
  std::array<std::uint32_t, kMaxRelays> chain{};
  /// The light's bounding sphere as a receiver sees it, reflected by the chain: its
  /// centre and radius; for a distant light (`distant`) its unit direction in `centre`
  /// and the sine of its half angle in `radius`.
  Vec3f centre;
  float radius = 0;
  bool distant = false;
  Rgb tint{1.0f};  ///< the product of the chain's mirror colours (before patterns)
  /// A distant light seen through a prism pane (chain[0], one relay): `centre` is the
  /// direction its redirection `branch` sends the light along, turned back towards the
  /// receiver (m_direct.c's dir_proj() at the pane's centre); `tint` that coefficient.
  bool prism = false;
  int branch = 0;
};

/// The mirror image of a point, and of a direction, in a mirror's plane.
inline Vec3f mirrored_point(const FlatMirror& m, const Vec3f& p) {
  return p - m.normal * (2 * (dot(m.normal, p) - m.offset));
}
inline Vec3f mirrored_direction(const FlatMirror& m, const Vec3f& d) { return d - m.normal * (2 * dot(m.normal, d)); }

class VirtualSources {
 public:
  VirtualSources() = default;
  /// Every light made into virtual sources by the mirrors that it (or a virtual source
  /// of it) lies partly in front of, `relays` generations deep (-dr; 0: none), as
  /// virtuals.c's addvirtuals() makes them. With `pretest` (-dp) > 0, as vstestvis():
  /// shadow rays from points of the mirror that the light meets first towards the light,
  /// as many as the density and the mirror's size (or solid angle) give, at least 16; a
  /// source none of them reaches is not made (a mirror in a room the sun never enters).
  static VirtualSources make(const Scene& scene, int relays, int pretest = 512);

  std::span<const VirtualSource> sources() const { return m_sources; }
  bool empty() const { return m_sources.empty(); }
  /// True when more virtual sources were possible than kMaxVirtualSources: then none
  /// are made (and ambient rays see lights in mirrors, as with -dr 0).
  bool truncated() const { return m_truncated; }
  /// True when the surface met at `hit` is a mirror that relays a light: an ambient ray
  /// it reflects must then see none (their light through it is direct_light()'s).
  bool relays(const SurfaceHit& hit) const;

  /// Where a receiver at `p` stands mirrored through v's chain (in `unfolded`), when a
  /// line from it towards the light can pass every mirror of the chain in turn (within
  /// each one's disc, widened by the light's size); false when none can (Radiance's
  /// spot test of a virtual source). A necessary test: the shadow ray decides.
  bool unfold(const VirtualSource& v, const Vec3f& p, Vec3f& unfolded) const;
  /// A direction at the receiver mirrored through v's chain, as unfold() mirrors the point.
  Vec3f unfold_direction(const VirtualSource& v, Vec3f d) const;
  /// The direction from the receiver that becomes `d` past v's chain (unfold_direction's
  /// inverse: the mirrors in the other order).
  Vec3f fold_direction(const VirtualSource& v, Vec3f d) const;

  /// What a shadow ray from `p` (normal `n`) along `wi` brings from v's light `distance`
  /// away (infinity for a distant one) along the chain: it must meet each mirror's front
  /// in turn, nothing opaque between, and reach the light; the mirrors' colours as their
  /// patterns make them, over v.tint (which the piece's unshadowed value holds), times
  /// what passes through transparent surfaces on the way. Black when blocked. `medium`
  /// (when given): the medium at `p`, whose absorption each segment loses (a mist crossed
  /// on one segment does not carry to the next).
  Rgb transmittance(const Scene& scene, const VirtualSource& v, const Vec3f& p, const Vec3f& n, const Vec3f& wi,
                    float distance, RayCounters& counters, bool back_faces_pass,
                    const Medium* medium = nullptr) const;

 private:
  /// transmittance() of a prism's source: to the pane, redirected there, to the light.
  Rgb through_prism(const Scene& scene, const VirtualSource& v, const Vec3f& p, const Vec3f& n, const Vec3f& wi,
                    RayCounters& counters, bool back_faces_pass, const Medium* medium) const;
  std::span<const FlatMirror> m_mirrors;
  std::vector<VirtualSource> m_sources;
  std::vector<std::uint32_t> m_relaying;  ///< objects of the mirrors in some chain, sorted
  bool m_truncated = false;
};

/// True when a shadow ray from some point of mirror `m` reaches light `l`, of `samples`
/// tried (vstestvis()'s pretest); points of m's disc off its surface are tried again, up
/// to 32 times a sample.
bool light_reaches_mirror(const Scene& scene, const FlatMirror& m, const Light& l, int samples);

}  // namespace rod
