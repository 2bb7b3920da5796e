//! Intel Embree 3 backend (cargo feature `embree`; links the system's `libembree3`).
//!
//! All triangles go into one Embree triangle mesh in their original order, so Embree's primitive
//! id is the triangle's index. Embree's barycentrics use our convention,
//! point = (1 − u − v)·v0 + u·v1 + v·v2, so they are reported as they come.
//!
//! Ties: where surfaces overlap in one plane (a box's hidden bottom on the floor), several
//! triangles are hit at the same distance up to rounding, and Embree's pick among them depends on
//! its traversal order. `closest_hit` resolves such ties as the brute-force reference does: a
//! second Embree query over a short window around the hit collects every triangle there (a
//! context filter function that records and rejects each candidate), and the hit is the one with
//! the smallest distance by our Möller–Trumbore test, then the lowest index, with our barycentrics.
//!
//! The scene is built with `RTC_SCENE_FLAG_ROBUST`, which makes Embree's triangle test
//! watertight: a ray through an edge shared by two wall triangles of a closed room cannot slip
//! between them, which matters for the occlusion queries of form factors.
//!
//! We call the embree crate's raw `sys` bindings rather than its `Device`/`Scene`/`CommittedScene`
//! wrappers: those borrow one another (`Scene<'a>` borrows the `Device`, `CommittedScene<'a>` the
//! `Scene`), so a caster holding all three would be self-referential. Holding the two reference-
//! counted Embree handles directly is simpler and keeps every `unsafe` block small and local.
//! The bindings were generated from Embree 3.12 headers; the structs used here (`RTCRay`,
//! `RTCHit`, `RTCRayHit`, `RTCIntersectContext` with `RTC_MAX_INSTANCE_LEVEL_COUNT` = 1 and
//! `RTC_MIN_WIDTH` = 0) have the same layout in Debian's Embree 3.13.

use ::embree::sys::{
    RTCBufferType, RTCBuildQuality, RTCDevice, RTCError, RTCFilterFunctionNArguments, RTCFormat, RTCGeometryType,
    RTCHit, RTCIntersectContext, RTCIntersectContextFlags, RTCRay, RTCRayHit, RTCScene, RTCSceneFlags,
    rtcAttachGeometry, rtcCommitGeometry, rtcCommitScene, rtcGetDeviceError, rtcIntersect1, rtcNewDevice,
    rtcNewGeometry, rtcNewScene, rtcOccluded1, rtcReleaseDevice, rtcReleaseGeometry, rtcReleaseScene,
    rtcSetNewGeometryBuffer, rtcSetSceneBuildQuality, rtcSetSceneFlags,
};
use glam::Vec3;

use super::{Hit, RayCaster, RayError, Triangle, intersect_triangle};

/// Embree's "no geometry" id.
const INVALID_ID: u32 = u32::MAX;

/// Embree-backed caster: one device and one committed scene, never modified after `new`.
pub struct EmbreeCaster {
    device: RTCDevice,
    scene: RTCScene,
    /// The triangles, for resolving ties in `closest_hit`.
    triangles: Vec<Triangle>,
}

// SAFETY: the caster owns one reference to each handle and, once `new` returns, only ever
// passes the committed scene to `rtcIntersect1`/`rtcOccluded1`. Embree's API documentation states
// that ray queries on a committed scene may be issued from any number of threads at once
// (each call gets its own ray and context, both on the caller's stack here), and that objects
// may be released from any thread; nothing in the caster is mutated through `&self`. Dropping
// needs ownership, so it cannot race with queries.
unsafe impl Send for EmbreeCaster {}
unsafe impl Sync for EmbreeCaster {}

impl Drop for EmbreeCaster {
    fn drop(&mut self) {
        // SAFETY: both handles are valid, owned references (see `new`); the scene holds its own
        // reference to the device, so the order does not matter, but release the scene first.
        unsafe {
            rtcReleaseScene(self.scene);
            rtcReleaseDevice(self.device);
        }
    }
}

/// Embree's pending error on `device` (or, with a null device, on device creation), if any.
fn device_error(device: RTCDevice, what: &str) -> Result<(), RayError> {
    // SAFETY: `device` is a valid handle or null, both accepted by `rtcGetDeviceError`.
    match unsafe { rtcGetDeviceError(device) } {
        RTCError::NONE => Ok(()),
        e => Err(RayError::Backend(format!("Embree: {what}: {e:?}"))),
    }
}

impl EmbreeCaster {
    pub fn new(triangles: &[Triangle]) -> Result<Self, RayError> {
        let n = triangles.len();
        if n > (u32::MAX / 3) as usize {
            return Err(RayError::Backend(format!(
                "Embree: {n} triangles exceed its 32-bit indices"
            )));
        }
        // SAFETY: a null configuration string selects Embree's defaults.
        let device = unsafe { rtcNewDevice(std::ptr::null()) };
        if device.is_null() {
            device_error(device, "creating the device")?;
            return Err(RayError::Backend("Embree: could not create a device".into()));
        }
        // From here on `caster` owns the device and the scene, releasing them on any early return.
        // SAFETY: `device` is valid.
        let scene = unsafe { rtcNewScene(device) };
        let caster = EmbreeCaster {
            device,
            scene,
            triangles: triangles.to_vec(),
        };
        device_error(device, "creating the scene")?;
        // SAFETY: `scene` is a valid, not yet committed scene.
        unsafe {
            rtcSetSceneFlags(
                scene,
                RTCSceneFlags(RTCSceneFlags::ROBUST.0 | RTCSceneFlags::CONTEXT_FILTER_FUNCTION.0),
            );
            rtcSetSceneBuildQuality(scene, RTCBuildQuality::MEDIUM);
        }
        if n > 0 {
            caster.attach_mesh(triangles)?;
        }
        // SAFETY: `scene` is valid; its geometry is committed.
        unsafe { rtcCommitScene(scene) };
        device_error(device, "building the BVH")?;
        Ok(caster)
    }

    /// Adds all triangles, three unshared vertices each, as one triangle mesh.
    fn attach_mesh(&self, triangles: &[Triangle]) -> Result<(), RayError> {
        let n = triangles.len();
        // SAFETY: `self.device` is valid.
        let geometry = unsafe { rtcNewGeometry(self.device, RTCGeometryType::TRIANGLE) };
        device_error(self.device, "creating the mesh")?;
        // Vertices are FLOAT3 with a 16-byte stride, so Embree's 16-byte loads of the last vertex
        // stay inside the buffer.
        // SAFETY: `geometry` is a valid triangle mesh; Embree allocates buffers of `itemCount`
        // items of `byteStride` bytes, 16-byte aligned, owned by the geometry.
        let (vertices, indices) = unsafe {
            let v = rtcSetNewGeometryBuffer(geometry, RTCBufferType::VERTEX, 0, RTCFormat::FLOAT3, 16, 3 * n)
                as *mut [f32; 4];
            let i =
                rtcSetNewGeometryBuffer(geometry, RTCBufferType::INDEX, 0, RTCFormat::UINT3, 12, n) as *mut [u32; 3];
            (v, i)
        };
        if let Err(e) = device_error(self.device, "allocating the mesh buffers") {
            // SAFETY: we own the one reference to `geometry`.
            unsafe { rtcReleaseGeometry(geometry) };
            return Err(e);
        }
        if vertices.is_null() || indices.is_null() {
            // SAFETY: as above.
            unsafe { rtcReleaseGeometry(geometry) };
            return Err(RayError::Backend("Embree: could not allocate the mesh buffers".into()));
        }
        // SAFETY: the buffers are non-null, suitably aligned and hold 3n vertices and n index
        // triples (allocated just above); nothing else refers to them until the geometry is committed.
        let (vertices, indices) = unsafe {
            (
                std::slice::from_raw_parts_mut(vertices, 3 * n),
                std::slice::from_raw_parts_mut(indices, n),
            )
        };
        for (k, t) in triangles.iter().enumerate() {
            for (j, p) in [t.a, t.b, t.c].into_iter().enumerate() {
                vertices[3 * k + j] = [p.x, p.y, p.z, 0.0];
            }
            let base = 3 * k as u32;
            indices[k] = [base, base + 1, base + 2];
        }
        // SAFETY: `geometry` and `self.scene` are valid; after attaching, the scene holds its own
        // reference to the geometry, so ours is released.
        unsafe {
            rtcCommitGeometry(geometry);
            rtcAttachGeometry(self.scene, geometry);
            rtcReleaseGeometry(geometry);
        }
        device_error(self.device, "attaching the mesh")
    }
}

/// An Embree ray for the segment `0 < t < t_max`. Embree's tests accept `t <= tfar`, so tfar is
/// the float just below `t_max`; `tnear` = 0 is exclusive in Embree's triangle test.
#[inline]
fn segment(origin: Vec3, direction: Vec3, t_max: f32) -> RTCRay {
    RTCRay {
        org_x: origin.x,
        org_y: origin.y,
        org_z: origin.z,
        tnear: 0.0,
        dir_x: direction.x,
        dir_y: direction.y,
        dir_z: direction.z,
        time: 0.0,
        tfar: t_max.next_down(),
        mask: u32::MAX,
        id: 0,
        flags: 0,
    }
}

#[inline]
fn context() -> RTCIntersectContext {
    // What `rtcInitIntersectContext` (an inline function in Embree's header) does.
    RTCIntersectContext {
        flags: RTCIntersectContextFlags::INCOHERENT,
        filter: None,
        instID: [INVALID_ID],
    }
}

/// Most triangles a tie window records; beyond that the tie is left to Embree.
const MAX_TIED: usize = 32;

/// An intersection context extended with the triangles the tie window found. `repr(C)` with the
/// Embree context first, so the pointer Embree hands the filter function points to the whole.
#[repr(C)]
struct CollectContext {
    ctx: RTCIntersectContext,
    found: [u32; MAX_TIED],
    count: usize,
}

/// Context filter function for the tie window: records each candidate and rejects it, so that
/// Embree keeps looking.
unsafe extern "C" fn collect(args: *const RTCFilterFunctionNArguments) {
    // SAFETY: Embree passes valid arguments; `rtcIntersect1` filters one ray at a time (N = 1),
    // for which `RTCHitN` has `RTCHit`'s layout. The context is the `ctx` field of the
    // `CollectContext` that `closest_hit` passed, through a pointer to the whole struct.
    unsafe {
        let args = &*args;
        let hit = &*(args.hit as *const RTCHit);
        let collected = &mut *(args.context as *mut CollectContext);
        if collected.count < MAX_TIED {
            collected.found[collected.count] = hit.primID;
        }
        collected.count += 1;
        *args.valid = 0;
    }
}

impl EmbreeCaster {
    /// Every triangle Embree finds with `t_near < t < t_far`, or `None` if more than `MAX_TIED`.
    fn triangles_between(&self, origin: Vec3, direction: Vec3, t_near: f32, t_far: f32) -> Option<CollectContext> {
        let mut ray = segment(origin, direction, t_far);
        ray.tnear = t_near;
        let mut rayhit = RTCRayHit { ray, hit: no_hit() };
        let mut collected = CollectContext {
            ctx: RTCIntersectContext {
                filter: Some(collect),
                ..context()
            },
            found: [INVALID_ID; MAX_TIED],
            count: 0,
        };
        // SAFETY: as in `closest_hit`; the context pointer covers the whole `CollectContext`,
        // which `collect` writes through, and outlives the call.
        unsafe {
            rtcIntersect1(
                self.scene,
                (&mut collected as *mut CollectContext).cast::<RTCIntersectContext>(),
                &mut rayhit,
            )
        };
        (collected.count <= MAX_TIED).then_some(collected)
    }
}

fn no_hit() -> RTCHit {
    RTCHit {
        Ng_x: 0.0,
        Ng_y: 0.0,
        Ng_z: 0.0,
        u: 0.0,
        v: 0.0,
        primID: INVALID_ID,
        geomID: INVALID_ID,
        instID: [INVALID_ID],
    }
}

impl RayCaster for EmbreeCaster {
    fn occluded(&self, origin: Vec3, direction: Vec3, t_max: f32) -> bool {
        if t_max.is_nan() || t_max <= 0.0 {
            return false;
        }
        let mut ray = segment(origin, direction, t_max);
        let mut ctx = context();
        // SAFETY: the scene is committed and immutable; `ctx` and `ray` are valid, properly
        // aligned (`RTCRay` is `repr(align(16))`) and exclusively ours for the call.
        unsafe { rtcOccluded1(self.scene, &mut ctx, &mut ray) };
        // Embree sets tfar to −∞ when it finds an occluder.
        ray.tfar == f32::NEG_INFINITY
    }

    fn closest_hit(&self, origin: Vec3, direction: Vec3, t_max: f32) -> Option<Hit> {
        if t_max.is_nan() || t_max <= 0.0 {
            return None;
        }
        let mut rayhit = RTCRayHit {
            ray: segment(origin, direction, t_max),
            hit: no_hit(),
        };
        let mut ctx = context();
        // SAFETY: as in `occluded`; `RTCRayHit` is `repr(align(16))`.
        unsafe { rtcIntersect1(self.scene, &mut ctx, &mut rayhit) };
        let t = rayhit.ray.tfar;
        if rayhit.hit.geomID == INVALID_ID || t <= 0.0 || t >= t_max {
            return None;
        }
        let embree_hit = Hit {
            t,
            triangle: rayhit.hit.primID,
            u: rayhit.hit.u,
            v: rayhit.hit.v,
        };
        // The tie window: wide enough for rounding differences between Embree's test and ours.
        let delta = 1e-4 * t.max(1e-2);
        let Some(tied) = self.triangles_between(origin, direction, (t - delta).max(0.0), (t + delta).min(t_max)) else {
            return Some(embree_hit);
        };
        let mut best: Option<Hit> = None;
        for &k in tied.found[..tied.count].iter().chain([&embree_hit.triangle]) {
            if let Some((t, u, v)) = intersect_triangle(&self.triangles[k as usize], origin, direction, t_max)
                && best.is_none_or(|b| (t, k) < (b.t, b.triangle))
            {
                best = Some(Hit { t, triangle: k, u, v });
            }
        }
        // Our test can miss a triangle Embree's robust test hits exactly on an edge.
        Some(best.unwrap_or(embree_hit))
    }
}
