// The only file that includes Embree.
#include "speculum/geometry/accel.h"
#include "speculum/core/error.h"

#include <embree3/rtcore.h>

#include <fmt/format.h>

#include <bit>
#include <cstdio>
#include <immintrin.h>

namespace speculum {

namespace {

/// Embree's context, extended with the double-precision ray so analytic shapes intersect it
/// exactly rather than its single-precision copy.
struct RayContext {
    RTCIntersectContext ctx;
    const Ray *ray;
    /// The exact hit of the nearest analytic shape so far (written by user_intersect).
    PreliminaryHit analytic;
};

void error_callback(void *, RTCError code, const char *str) {
    std::fprintf(stderr, "Embree error %d: %s\n", int(code), str ? str : "");
}

void user_bounds(const RTCBoundsFunctionArguments *args) {
    const Shape *shape = static_cast<const Shape *>(args->geometryUserPtr);
    const Bounds3 b = shape->bounds();
    // Pad by a relative epsilon so float rounding of the bounds never culls a real hit.
    const Vec3 pad = (vabs(b.min) + vabs(b.max)) * 1e-6 + Vec3(1e-12, 1e-12, 1e-12);
    args->bounds_o->lower_x = float(b.min.x - pad.x);
    args->bounds_o->lower_y = float(b.min.y - pad.y);
    args->bounds_o->lower_z = float(b.min.z - pad.z);
    args->bounds_o->upper_x = float(b.max.x + pad.x);
    args->bounds_o->upper_y = float(b.max.y + pad.y);
    args->bounds_o->upper_z = float(b.max.z + pad.z);
}

void user_intersect(const RTCIntersectFunctionNArguments *args) {
    if (!args->valid[0]) return;
    const auto *rc = reinterpret_cast<const RayContext *>(args->context);
    const Shape *shape = static_cast<const Shape *>(args->geometryUserPtr);
    RTCRayHit *rh = reinterpret_cast<RTCRayHit *>(args->rayhit);
    Ray r = *rc->ray;
    r.tmax = std::min(r.tmax, Float(rh->ray.tfar));
    PreliminaryHit hit;
    if (!shape->intersect(r, hit)) return;
    rh->ray.tfar = float(hit.t);
    rh->hit.u = float(hit.uv.x);
    rh->hit.v = float(hit.uv.y);
    rh->hit.primID = hit.prim_index;
    rh->hit.geomID = args->geomID;
    rh->hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rh->hit.Ng_x = rh->hit.Ng_y = 0;
    rh->hit.Ng_z = 1;
    const_cast<RayContext *>(rc)->analytic = hit;
}

void user_occluded(const RTCOccludedFunctionNArguments *args) {
    if (!args->valid[0]) return;
    const auto *rc = reinterpret_cast<const RayContext *>(args->context);
    const Shape *shape = static_cast<const Shape *>(args->geometryUserPtr);
    RTCRay *ray = reinterpret_cast<RTCRay *>(args->ray);
    Ray r = *rc->ray;
    PreliminaryHit hit;
    if (shape->intersect(r, hit)) ray->tfar = -std::numeric_limits<float>::infinity();
}

} // namespace

struct Accel::Impl {
    RTCDevice device = nullptr;
    RTCScene scene = nullptr;
    const std::vector<ShapePtr> *shapes = nullptr;
};

Accel::Accel(const std::vector<ShapePtr> &shapes) : m_impl(std::make_unique<Impl>()) {
    m_impl->shapes = &shapes;
#ifdef SPECULUM_TSAN
    // ThreadSanitizer builds (core/parallel.h): Debian's Embree and oneTBB are not instrumented,
    // so TSan would see the BVH build's TBB workers run our bounds callbacks and Embree's
    // allocations without the synchronisation between them. One thread builds on the caller.
    m_impl->device = rtcNewDevice("threads=1");
#else
    m_impl->device = rtcNewDevice("threads=0");
#endif
    if (!m_impl->device) throw std::runtime_error("could not create the Embree device");
    rtcSetDeviceErrorFunction(m_impl->device, error_callback, nullptr);
    m_impl->scene = rtcNewScene(m_impl->device);
    rtcSetSceneFlags(m_impl->scene, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(m_impl->scene, RTC_BUILD_QUALITY_HIGH);

    for (size_t i = 0; i < shapes.size(); ++i) {
        const Shape &shape = *shapes[i];
        SPECULUM_CHECK(shape.index() == i);
        RTCGeometry geom;
        if (const MeshBuffers *mb = shape.mesh_buffers()) {
            geom = rtcNewGeometry(m_impl->device, RTC_GEOMETRY_TYPE_TRIANGLE);
            rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                       mb->positions, 0, 3 * sizeof(float), mb->vertex_count);
            rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                       mb->indices, 0, 3 * sizeof(uint32_t), mb->triangle_count);
        } else {
            geom = rtcNewGeometry(m_impl->device, RTC_GEOMETRY_TYPE_USER);
            rtcSetGeometryUserPrimitiveCount(geom, 1);
            rtcSetGeometryUserData(geom, const_cast<Shape *>(&shape));
            rtcSetGeometryBoundsFunction(geom, user_bounds, nullptr);
            rtcSetGeometryIntersectFunction(geom, user_intersect);
            rtcSetGeometryOccludedFunction(geom, user_occluded);
        }
        rtcCommitGeometry(geom);
        const unsigned id = rtcAttachGeometry(m_impl->scene, geom);
        SPECULUM_CHECK(id == i);
        rtcReleaseGeometry(geom);
    }
    rtcCommitScene(m_impl->scene);
}

Accel::~Accel() {
    if (m_impl->scene) rtcReleaseScene(m_impl->scene);
    if (m_impl->device) rtcReleaseDevice(m_impl->device);
}

/// Converts our double-precision ray to Embree's, one 16-byte row at a time: scalar float stores
/// followed by Embree's vector loads stall store forwarding (measured in bench_intersect).
static void fill_ray(RTCRay &r, const Ray &ray) {
    const float tfar = ray.tmax >= Float(std::numeric_limits<float>::max())
                           ? std::numeric_limits<float>::infinity()
                           : float(ray.tmax);
    _mm_store_ps(&r.org_x, _mm_setr_ps(float(ray.o.x), float(ray.o.y), float(ray.o.z), float(ray.tmin)));
    _mm_store_ps(&r.dir_x, _mm_setr_ps(float(ray.d.x), float(ray.d.y), float(ray.d.z), 0.f));
    _mm_store_si128(reinterpret_cast<__m128i *>(&r.tfar),
                    _mm_setr_epi32(std::bit_cast<int>(tfar), -1, 0, 0));
}

bool Accel::intersect(const Ray &ray, PreliminaryHit &hit) const {
    RayContext rc;
    rtcInitIntersectContext(&rc.ctx);
    rc.ray = &ray;
    RTCRayHit rh;
    fill_ray(rh.ray, ray);
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(m_impl->scene, &rc.ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    hit.shape_index = rh.hit.geomID;
    hit.prim_index = rh.hit.primID;
    hit.uv = Vec2(rh.hit.u, rh.hit.v);
    const Shape &shape = *(*m_impl->shapes)[hit.shape_index];
    if (shape.mesh_buffers()) {
        hit.t = rh.ray.tfar;
    } else {
        // The analytic shape's own double-precision result.
        hit.t = rc.analytic.t;
        hit.uv = rc.analytic.uv;
        hit.prim_index = rc.analytic.prim_index;
    }
    return true;
}

bool Accel::occluded(const Ray &ray) const {
    RayContext rc;
    rtcInitIntersectContext(&rc.ctx);
    rc.ray = &ray;
    RTCRay r;
    fill_ray(r, ray);
    rtcOccluded1(m_impl->scene, &rc.ctx, &r);
    return r.tfar < 0;
}

} // namespace speculum
