#pragma once
/// One irradiance-cache record (Ward, Rubinstein & Clear 1988; gradients after Ward &
/// Heckbert 1992). The value is Radiance's "ambient value": the cosine-weighted mean
/// radiance arriving over the hemisphere, E / pi, so a diffuse surface of reflectance
/// rho reflects rho * value.
#include <cstdint>

#include "rod/math/vec.h"

namespace rod {

struct IrradianceRecord {
  Vec3f position;
  /// Unit normal of the side whose hemisphere was sampled.
  Vec3f normal;
  /// E / pi (W/sr/m^2) over that hemisphere.
  Rgb value;
  /// Validity radius R_i in scene units, before the -aa scaling: the harmonic mean
  /// distance to the surfaces the hemisphere samples hit, clamped to [min, max] of
  /// the -ar resolution, then by the guards (gradient limit, neighbour clamping).
  float radius = 0;
  /// Relative rotational gradient: value(n) ~ value * (1 + rot_gradient . (normal x n)).
  Vec3f rot_gradient;
  /// Relative translational gradient (per scene unit):
  /// value(x) ~ value * (1 + trans_gradient . (x - position)).
  Vec3f trans_gradient;
  /// Azimuth sectors (16 of 22.5 degrees, counted from Frame::from_normal(normal).s
  /// towards .t) in which a hemisphere sample hit something closer than the record's
  /// reach: a wall may cut the disk there, so a lookup from that side tests for a leak.
  std::uint16_t corral = 0;
  /// Ambient level: 0 for a value computed at the first ambient bounce, k for one
  /// computed k ambient bounces deeper (with fewer divisions, usable only at depth >= k).
  std::uint8_t level = 0;
  std::uint8_t reserved = 0;
  /// Radiance's record weight (ambient.c, makeambient): 0.5^level, or 1.25 times the
  /// weight of a ray that mattered less than a tenth of that, whose record was made with
  /// fewer divisions. A lookup at the record's own level uses it only for rays of at most
  /// 1/0.9 times this weight, so that a coarse record never serves a ray that matters.
  float weight = 1;
  /// Who made it (farm worker id; 0 locally), kept for statistics.
  std::uint32_t origin = 0;
};

/// Two records are the same when position, normal and level are bit for bit equal: a
/// record that travelled through the farm and came back is not inserted twice.
bool same_record(const IrradianceRecord& a, const IrradianceRecord& b);

/// A hash consistent with same_record().
std::uint64_t record_key(const IrradianceRecord& r);

}  // namespace rod
