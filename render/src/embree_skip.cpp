#include "embree_skip_local.h"

#include <fathom/core/error.h>

#include <embree3/rtcore.h>

#include <algorithm>

namespace fathom::detail {

namespace {

const float* boxes_of(const RTCBoundsFunctionArguments* args) {
    return static_cast<const float*>(args->geometryUserPtr);
}

void box_bounds(const RTCBoundsFunctionArguments* args) {
    const float* b = boxes_of(args) + size_t(args->primID) * 6;
    RTCBounds* o = args->bounds_o;
    o->lower_x = b[0];
    o->lower_y = b[1];
    o->lower_z = b[2];
    o->upper_x = b[3];
    o->upper_y = b[4];
    o->upper_z = b[5];
}

/// Reports the point where a ray enters a block's box, or its tnear when it starts inside;
/// a box the ray leaves at or before tnear does not count.
void box_intersect(const RTCIntersectFunctionNArguments* args) {
    const float* b = static_cast<const float*>(args->geometryUserPtr) + size_t(args->primID) * 6;
    RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, args->N);
    RTCHitN* hit = RTCRayHitN_HitN(args->rayhit, args->N);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        const float org[3] = {RTCRayN_org_x(ray, args->N, i), RTCRayN_org_y(ray, args->N, i),
                              RTCRayN_org_z(ray, args->N, i)};
        const float dir[3] = {RTCRayN_dir_x(ray, args->N, i), RTCRayN_dir_y(ray, args->N, i),
                              RTCRayN_dir_z(ray, args->N, i)};
        const float t0 = RTCRayN_tnear(ray, args->N, i), tfar = RTCRayN_tfar(ray, args->N, i);
        float enter = -3e38f, leave = 3e38f;
        for (int a = 0; a < 3; ++a) {
            if (dir[a] == 0) {
                if (org[a] < b[a] || org[a] > b[3 + a]) {
                    leave = -1;
                    break;
                }
                continue;
            }
            const float inv = 1.0f / dir[a];
            float ta = (b[a] - org[a]) * inv, tb = (b[3 + a] - org[a]) * inv;
            if (ta > tb) std::swap(ta, tb);
            enter = std::max(enter, ta);
            leave = std::min(leave, tb);
        }
        if (!(leave > t0) || enter > leave) continue;
        const float t = std::max(enter, t0);
        if (!(t < tfar)) continue;
        RTCRayN_tfar(ray, args->N, i) = t;
        RTCHitN_primID(hit, args->N, i) = args->primID;
        RTCHitN_geomID(hit, args->N, i) = args->geomID;
        RTCHitN_instID(hit, args->N, i, 0) = RTC_INVALID_GEOMETRY_ID;
    }
}

}  // namespace

EmbreeSkip::EmbreeSkip() {
    RTCDevice dev = rtcNewDevice(nullptr);
    FATHOM_THROW_IF(!dev, Unsupported, "Embree could not start (error %d); use --skip dda",
                    int(rtcGetDeviceError(nullptr)));
    m_device = dev;
    m_native16 = rtcGetDeviceProperty(dev, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED) != 0;
}

EmbreeSkip::~EmbreeSkip() {
    if (m_scene) rtcReleaseScene(static_cast<RTCScene>(m_scene));
    if (m_device) rtcReleaseDevice(static_cast<RTCDevice>(m_device));
}

void EmbreeSkip::build(const KernelBlock* blocks, size_t count, const int blocks_dim[3],
                       const int dims[3]) {
    m_boxes.clear();
    // A float ray within rounding of a face may lie on the other side of it from the double
    // ray the kernel marches, so the boxes are a little larger than the blocks: Embree then
    // finds every block the ray may enter, and the kernel's DDA decides which it does.
    constexpr float kGrow = 1.0f / 64;
    const size_t nx = size_t(blocks_dim[0]), nxy = nx * size_t(blocks_dim[1]);
    for (size_t b = 0; b < count; ++b) {
        if (!blocks[b].needed) continue;
        const int c[3] = {int(b % nx), int((b / nx) % size_t(blocks_dim[1])), int(b / nxy)};
        for (int a = 0; a < 3; ++a) m_boxes.push_back(float(c[a] * 16) - 0.5f - kGrow);
        for (int a = 0; a < 3; ++a)
            m_boxes.push_back(std::min(float(c[a] * 16) + 15.5f, float(dims[a]) - 0.5f) + kGrow);
    }
    const size_t boxes = m_boxes.size() / 6;
    RTCDevice dev = static_cast<RTCDevice>(m_device);
    if (m_scene) rtcReleaseScene(static_cast<RTCScene>(m_scene));
    RTCScene scene = rtcNewScene(dev);
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_MEDIUM);
    if (boxes > 0) {
        RTCGeometry geom = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_USER);
        rtcSetGeometryUserPrimitiveCount(geom, unsigned(boxes));
        rtcSetGeometryUserData(geom, m_boxes.data());
        rtcSetGeometryBoundsFunction(geom, box_bounds, nullptr);
        rtcSetGeometryIntersectFunction(geom, box_intersect);
        rtcCommitGeometry(geom);
        rtcAttachGeometry(scene, geom);
        rtcReleaseGeometry(geom);
    }
    rtcCommitScene(scene);
    m_scene = scene;
    FATHOM_THROW_IF(rtcGetDeviceError(dev) != RTC_ERROR_NONE, Unsupported,
                    "Embree could not build the skipping BVH over %zu blocks; use --skip dda",
                    boxes);
}

}  // namespace fathom::detail
