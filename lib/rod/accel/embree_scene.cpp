#include "rod/accel/embree_scene.h"

#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <embree3/rtcore.h>

#include "rod/core/check.h"
#include "rod/core/log.h"

namespace rod {

struct EmbreeScene::Handles {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  unsigned quadric_geom = RTC_INVALID_GEOMETRY_ID;
  std::vector<RTCScene> prototypes;
  std::vector<unsigned> prototype_quadric_geom;  ///< per prototype
  std::vector<std::int32_t> instance_of_geom;    ///< top-level geometry id -> instance, or -1
  std::vector<std::uint32_t> prototype_of_instance;
  ~Handles() {
    if (scene) rtcReleaseScene(scene);
    for (RTCScene p : prototypes) rtcReleaseScene(p);
    if (device) rtcReleaseDevice(device);
  }
  /// What build() calls is_quadric for a hit of geometry `geom` in instance `instance`.
  bool is_quadric(unsigned geom, unsigned inst_geom, std::int32_t& instance) const {
    if (inst_geom == RTC_INVALID_GEOMETRY_ID) {
      instance = -1;
      return geom == quadric_geom;
    }
    instance = instance_of_geom[inst_geom];
    return geom == prototype_quadric_geom[prototype_of_instance[std::size_t(instance)]];
  }
};

namespace {

void quadric_bounds_fn(const RTCBoundsFunctionArguments* args) {
  const auto* quadrics = static_cast<const Quadric*>(args->geometryUserPtr);
  Vec3d lo, hi;
  quadric_bounds(quadrics[args->primID], lo, hi);
  // Round outwards so that float bounds contain the double surface.
  constexpr float grow = 1e-6f;
  auto* b = args->bounds_o;
  b->lower_x = float(lo.x) - grow * (1 + std::fabs(float(lo.x)));
  b->lower_y = float(lo.y) - grow * (1 + std::fabs(float(lo.y)));
  b->lower_z = float(lo.z) - grow * (1 + std::fabs(float(lo.z)));
  b->upper_x = float(hi.x) + grow * (1 + std::fabs(float(hi.x)));
  b->upper_y = float(hi.y) + grow * (1 + std::fabs(float(hi.y)));
  b->upper_z = float(hi.z) + grow * (1 + std::fabs(float(hi.z)));
}

/// rtcIntersect1/rtcOccluded1 call these with N == 1, rtcIntersect16 (EmbreeScene::
/// intersect_packet) with N == 16; `valid` marks the lanes to test.
void quadric_intersect_fn(const RTCIntersectFunctionNArguments* args) {
  const auto* quadrics = static_cast<const Quadric*>(args->geometryUserPtr);
  const Quadric& q = quadrics[args->primID];
  const unsigned n = args->N;
  RTCRayN* rays = RTCRayHitN_RayN(args->rayhit, n);
  RTCHitN* hits = RTCRayHitN_HitN(args->rayhit, n);
  for (unsigned k = 0; k < n; ++k) {
    if (!args->valid[k]) continue;
    const Vec3d org{RTCRayN_org_x(rays, n, k), RTCRayN_org_y(rays, n, k), RTCRayN_org_z(rays, n, k)};
    const Vec3d dir{RTCRayN_dir_x(rays, n, k), RTCRayN_dir_y(rays, n, k), RTCRayN_dir_z(rays, n, k)};
    const double t = intersect_quadric(q, org, dir, RTCRayN_tnear(rays, n, k), RTCRayN_tfar(rays, n, k));
    if (t < 0) continue;
    RTCRayN_tfar(rays, n, k) = float(t);
    RTCHitN_u(hits, n, k) = RTCHitN_v(hits, n, k) = 0;
    RTCHitN_Ng_x(hits, n, k) = RTCHitN_Ng_y(hits, n, k) = 0;
    RTCHitN_Ng_z(hits, n, k) = 1;
    RTCHitN_primID(hits, n, k) = args->primID;
    RTCHitN_geomID(hits, n, k) = args->geomID;
    // Inside an instance the context holds the instance's id, which the hit must carry.
    RTCHitN_instID(hits, n, k, 0) = args->context->instID[0];
  }
}

void quadric_occluded_fn(const RTCOccludedFunctionNArguments* args) {
  const auto* quadrics = static_cast<const Quadric*>(args->geometryUserPtr);
  const Quadric& q = quadrics[args->primID];
  const unsigned n = args->N;
  for (unsigned k = 0; k < n; ++k) {
    if (!args->valid[k]) continue;
    const Vec3d org{RTCRayN_org_x(args->ray, n, k), RTCRayN_org_y(args->ray, n, k), RTCRayN_org_z(args->ray, n, k)};
    const Vec3d dir{RTCRayN_dir_x(args->ray, n, k), RTCRayN_dir_y(args->ray, n, k), RTCRayN_dir_z(args->ray, n, k)};
    if (intersect_quadric(q, org, dir, RTCRayN_tnear(args->ray, n, k), RTCRayN_tfar(args->ray, n, k)) >= 0)
      RTCRayN_tfar(args->ray, n, k) = -std::numeric_limits<float>::infinity();
  }
}

void embree_error(void*, RTCError code, const char* message) {
  logger()->error("embree error {}: {}", int(code), message ? message : "");
}

}  // namespace

namespace {

/// Attaches `g`'s triangles and quadrics to `scene`; returns the quadrics' geometry id.
Expected<unsigned> attach_geometry(RTCDevice device, RTCScene scene, const GeometryView& g) {
  if (!g.triangles.empty()) {
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    // Embree reads vertex buffers with 16-byte loads: the shared buffer it allocates
    // is padded; we copy the positions in once at build time.
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0,
                                                          RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                          g.vertices.size()));
    auto* idx = static_cast<std::uint32_t*>(
        rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                3 * sizeof(std::uint32_t), g.triangles.size()));
    if (!v || !idx) {
      rtcReleaseGeometry(geom);
      return fail(ErrorCode::internal, "embree: cannot allocate the triangle buffers");
    }
    std::memcpy(v, g.vertices.data(), g.vertices.size_bytes());
    std::memcpy(idx, g.triangles.data(), g.triangles.size_bytes());
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
  }
  unsigned quadric_geom = RTC_INVALID_GEOMETRY_ID;
  if (!g.quadrics.empty()) {
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_USER);
    rtcSetGeometryUserPrimitiveCount(geom, unsigned(g.quadrics.size()));
    rtcSetGeometryUserData(geom, const_cast<Quadric*>(g.quadrics.data()));
    rtcSetGeometryBoundsFunction(geom, quadric_bounds_fn, nullptr);
    rtcSetGeometryIntersectFunction(geom, quadric_intersect_fn);
    rtcSetGeometryOccludedFunction(geom, quadric_occluded_fn);
    rtcCommitGeometry(geom);
    quadric_geom = rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
  }
  return quadric_geom;
}

RTCScene new_scene(RTCDevice device) {
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
  return scene;
}

}  // namespace

Expected<std::unique_ptr<EmbreeScene>> EmbreeScene::build(const GeometryView& world,
                                                          std::span<const GeometryView> prototypes,
                                                          std::span<const InstanceView> instances) {
  std::unique_ptr<EmbreeScene> result(new EmbreeScene());
  result->m_handles = std::make_unique<Handles>();
  Handles& h = *result->m_handles;
  h.device = rtcNewDevice(nullptr);
  if (!h.device)
    return fail(ErrorCode::internal, "embree: cannot create a device (error " +
                                         std::to_string(int(rtcGetDeviceError(nullptr))) + ")");
  rtcSetDeviceErrorFunction(h.device, embree_error, nullptr);
  for (const GeometryView& p : prototypes) {
    h.prototypes.push_back(new_scene(h.device));
    auto q = attach_geometry(h.device, h.prototypes.back(), p);
    if (!q) return unexpected(q.error());
    h.prototype_quadric_geom.push_back(*q);
    rtcCommitScene(h.prototypes.back());
  }
  h.scene = new_scene(h.device);
  auto q = attach_geometry(h.device, h.scene, world);
  if (!q) return unexpected(q.error());
  h.quadric_geom = *q;
  for (std::size_t i = 0; i < instances.size(); ++i) {
    const InstanceView& inst = instances[i];
    ROD_CHECK(inst.prototype < h.prototypes.size());
    RTCGeometry geom = rtcNewGeometry(h.device, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(geom, h.prototypes[inst.prototype]);
    rtcSetGeometryTimeStepCount(geom, 1);
    rtcSetGeometryTransform(geom, 0, RTC_FORMAT_FLOAT3X4_ROW_MAJOR, inst.to_world.data());
    rtcCommitGeometry(geom);
    const unsigned id = rtcAttachGeometry(h.scene, geom);
    rtcReleaseGeometry(geom);
    if (h.instance_of_geom.size() <= id) h.instance_of_geom.resize(id + 1, -1);
    h.instance_of_geom[id] = std::int32_t(i);
    h.prototype_of_instance.push_back(inst.prototype);
  }
  rtcCommitScene(h.scene);
  if (const RTCError err = rtcGetDeviceError(h.device); err != RTC_ERROR_NONE)
    return fail(ErrorCode::internal, "embree: scene build failed (error " +
                                         std::to_string(int(err)) + ")");
  return result;
}

EmbreeScene::~EmbreeScene() = default;

bool EmbreeScene::intersect(const Vec3f& org, const Vec3f& dir, float tnear, float tfar,
                            RawHit& hit) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  rh.ray.org_x = org.x;
  rh.ray.org_y = org.y;
  rh.ray.org_z = org.z;
  rh.ray.dir_x = dir.x;
  rh.ray.dir_y = dir.y;
  rh.ray.dir_z = dir.z;
  rh.ray.tnear = tnear;
  rh.ray.tfar = tfar;
  rh.ray.time = 0;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(m_handles->scene, &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  hit.t = rh.ray.tfar;
  hit.u = rh.hit.u;
  hit.v = rh.hit.v;
  hit.is_quadric = m_handles->is_quadric(rh.hit.geomID, rh.hit.instID[0], hit.instance);
  hit.prim = rh.hit.primID;
  return true;
}

void EmbreeScene::intersect_packet(std::span<const RawRay> rays, std::span<RawHit> hits,
                                   std::span<bool> found) const {
  ROD_CHECK(rays.size() <= kPacketSize && hits.size() == rays.size() && found.size() == rays.size());
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) int valid[kPacketSize];
  alignas(64) RTCRayHit16 rh;
  for (std::size_t k = 0; k < kPacketSize; ++k) {
    valid[k] = k < rays.size() ? -1 : 0;
    const RawRay& r = rays[k < rays.size() ? k : 0];
    rh.ray.org_x[k] = r.org.x;
    rh.ray.org_y[k] = r.org.y;
    rh.ray.org_z[k] = r.org.z;
    rh.ray.dir_x[k] = r.dir.x;
    rh.ray.dir_y[k] = r.dir.y;
    rh.ray.dir_z[k] = r.dir.z;
    rh.ray.tnear[k] = r.tnear;
    rh.ray.tfar[k] = r.tfar;
    rh.ray.time[k] = 0;
    rh.ray.mask[k] = 0xFFFFFFFFu;
    rh.ray.id[k] = unsigned(k);
    rh.ray.flags[k] = 0;
    rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
  }
  rtcIntersect16(valid, m_handles->scene, &context, &rh);
  for (std::size_t k = 0; k < rays.size(); ++k) {
    found[k] = rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
    if (!found[k]) continue;
    hits[k].t = rh.ray.tfar[k];
    hits[k].u = rh.hit.u[k];
    hits[k].v = rh.hit.v[k];
    hits[k].is_quadric = m_handles->is_quadric(rh.hit.geomID[k], rh.hit.instID[0][k], hits[k].instance);
    hits[k].prim = rh.hit.primID[k];
  }
}

bool EmbreeScene::occluded(const Vec3f& org, const Vec3f& dir, float tnear, float tfar) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray;
  ray.org_x = org.x;
  ray.org_y = org.y;
  ray.org_z = org.z;
  ray.dir_x = dir.x;
  ray.dir_y = dir.y;
  ray.dir_z = dir.z;
  ray.tnear = tnear;
  ray.tfar = tfar;
  ray.time = 0;
  ray.mask = 0xFFFFFFFFu;
  ray.id = 0;
  ray.flags = 0;
  rtcOccluded1(m_handles->scene, &context, &ray);
  return ray.tfar < 0;
}

void* EmbreeScene::native_scene() const { return m_handles->scene; }

}  // namespace rod
