//! Scenes being built: the owned scene and geometry handles, how mesh triangles are
//! intersected ([`TriangleTest`]), and [`SceneBuilder`], which adds meshes and spheres and
//! commits them into an [`EmbreeAccelerator`].

use std::os::raw::c_void;

use glam::Vec3;

use super::accelerator::EmbreeAccelerator;
use super::callbacks::{
    sphere_bounds, sphere_intersect, sphere_occluded, triangle_bounds, triangle_intersect, triangle_occluded, SpherePrimitive,
    WatertightMesh,
};
use super::device::{Device, EmbreeError};
use super::ffi;
use crate::geometry::Mesh;

/// An owned scene handle, released on drop.
pub(super) struct SceneHandle(pub(super) ffi::RTCScene);

impl Drop for SceneHandle {
    fn drop(&mut self) {
        // SAFETY: we own one reference to this live scene.
        unsafe { ffi::rtcReleaseScene(self.0) };
    }
}

/// An owned geometry handle, released on drop (after attaching, the scene holds its own
/// reference).
struct GeometryHandle(ffi::RTCGeometry);

impl Drop for GeometryHandle {
    fn drop(&mut self) {
        // SAFETY: we own one reference to this live geometry.
        unsafe { ffi::rtcReleaseGeometry(self.0) };
    }
}

/// How the triangles of meshes are intersected.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum TriangleTest {
    /// Embree's own triangle geometry in robust mode: the fast path. Watertight across
    /// shared edges; a ray aimed exactly at a shared vertex can slip through (Embree 3.13.5:
    /// 19 of 41 088 such rays from inside a closed icosphere, 0 of over a million aimed at
    /// its edges). Hits agree with the list backend to rounding.
    #[default]
    Embree,
    /// User geometry whose callbacks run [`crate::geometry::triangle::intersect_watertight`],
    /// the list backend's test: the same t and barycentrics as the list backend, watertight
    /// at vertices too, but slower (Embree's BVH, Rust's per-triangle test: about 1.25× the
    /// time of `Embree` on the bunny's primary rays, `benches/embree_wrapper.rs`).
    Watertight,
}

/// What an Embree geometry id stands for.
#[derive(Clone, Copy, Debug)]
pub(super) enum GeometryKind {
    /// A mesh: `primID` is the triangle index of object `object`.
    Mesh { object: u32 },
    /// The sphere user geometry: `primID` indexes `EmbreeAccelerator::spheres`.
    Spheres,
}

/// A scene being built: add meshes and spheres, then [`commit`](Self::commit). Dropping it
/// releases the scene.
pub struct SceneBuilder {
    // Field order is drop order: the scene goes before the device it belongs to.
    scene: SceneHandle,
    geometries: Vec<Option<GeometryKind>>,
    spheres: Vec<SpherePrimitive>,
    // Boxed on purpose: Embree holds pointers to each mesh, which must not move when the
    // vector grows.
    #[allow(clippy::vec_box)]
    watertight_meshes: Vec<Box<WatertightMesh>>,
    triangle_test: TriangleTest,
    device: Device,
}

impl std::fmt::Debug for SceneBuilder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneBuilder")
            .field("geometries", &self.geometries.len())
            .field("spheres", &self.spheres.len())
            .field("triangle_test", &self.triangle_test)
            .finish_non_exhaustive()
    }
}

impl SceneBuilder {
    /// An empty scene on `device`, with the robust flag (Embree's Plücker triangle test,
    /// watertight along shared edges, and conservative traversal; see [`TriangleTest`] for
    /// rays through shared vertices), meshes intersected by [`TriangleTest::Embree`].
    ///
    /// # Errors
    /// Any error Embree reports while creating the scene.
    pub fn new(device: &Device) -> Result<Self, EmbreeError> {
        // SAFETY: a live device.
        let raw = unsafe { ffi::rtcNewScene(device.raw()) };
        device.check()?;
        if raw.is_null() {
            return Err(EmbreeError::NullHandle { what: "scene" });
        }
        let scene = SceneHandle(raw);
        // SAFETY: a live scene that is not being committed.
        unsafe { ffi::rtcSetSceneFlags(scene.0, ffi::RTCSceneFlags::ROBUST) };
        device.check()?;
        Ok(Self {
            scene,
            geometries: Vec::new(),
            spheres: Vec::new(),
            watertight_meshes: Vec::new(),
            triangle_test: TriangleTest::default(),
            device: device.clone(),
        })
    }

    /// Sets how the meshes added from now on are intersected (default
    /// [`TriangleTest::Embree`]).
    #[must_use]
    pub fn with_triangle_test(mut self, test: TriangleTest) -> Self {
        self.triangle_test = test;
        self
    }

    /// Adds the triangles of `mesh` as object `object`: hits on triangle `i` are reported as
    /// `PrimitiveId { object, index: i }` with Embree's (= turboray's) barycentrics, by the
    /// builder's [`TriangleTest`]. The vertex and index data are copied; a mesh without
    /// triangles adds nothing.
    ///
    /// # Errors
    /// [`EmbreeError::VertexIndexOutOfRange`] if a triangle names a missing vertex,
    /// [`EmbreeError::TooMany`] beyond 2³² − 1 vertices or triangles, or any error Embree
    /// reports.
    pub fn add_mesh(&mut self, object: u32, mesh: &Mesh) -> Result<(), EmbreeError> {
        if mesh.triangles.is_empty() {
            return Ok(());
        }
        let vertex_count = mesh.positions.len();
        for (triangle, corners) in mesh.triangles.iter().enumerate() {
            if let Some(&vertex) = corners.iter().find(|&&v| v as usize >= vertex_count) {
                return Err(EmbreeError::VertexIndexOutOfRange { object, triangle, vertex, vertex_count });
            }
        }
        if u32::try_from(vertex_count).is_err() {
            return Err(EmbreeError::TooMany { object, count: vertex_count, what: "vertices" });
        }
        if u32::try_from(mesh.triangles.len()).is_err() {
            return Err(EmbreeError::TooMany { object, count: mesh.triangles.len(), what: "triangles" });
        }
        if self.triangle_test == TriangleTest::Watertight {
            return self.add_watertight_mesh(object, mesh);
        }
        let device = self.device.clone();
        // SAFETY: a live device; the geometry type exists in every version.
        let raw = unsafe { ffi::rtcNewGeometry(device.raw(), ffi::RTCGeometryType::TRIANGLE) };
        device.check()?;
        if raw.is_null() {
            return Err(EmbreeError::NullHandle { what: "triangle geometry" });
        }
        let geometry = GeometryHandle(raw);
        // Embree allocates these buffers itself, padded so that the last vertex can be read
        // with a 16-byte load (rtcSetNewGeometryBuffer(3)), and frees them with the geometry.
        let vertices = new_buffer(&device, &geometry, ffi::RTCBufferType::VERTEX, ffi::RTCFormat::FLOAT3, 12, vertex_count)?;
        let flat_positions = mesh.positions.iter().flat_map(|p| p.to_array());
        // SAFETY: `vertices` is a fresh, 4-byte aligned buffer of vertex_count · 3 floats.
        let vertex_slice = unsafe { std::slice::from_raw_parts_mut(vertices.cast::<f32>(), vertex_count * 3) };
        for (dst, src) in vertex_slice.iter_mut().zip(flat_positions) {
            *dst = src;
        }
        let triangle_count = mesh.triangles.len();
        let indices = new_buffer(&device, &geometry, ffi::RTCBufferType::INDEX, ffi::RTCFormat::UINT3, 12, triangle_count)?;
        // SAFETY: `indices` is a fresh, 4-byte aligned buffer of triangle_count · 3 u32s.
        let index_slice = unsafe { std::slice::from_raw_parts_mut(indices.cast::<u32>(), triangle_count * 3) };
        for (dst, src) in index_slice.iter_mut().zip(mesh.triangles.iter().flatten()) {
            *dst = *src;
        }
        self.attach(geometry, GeometryKind::Mesh { object })
    }

    /// A mesh as user geometry over a copy of its data (validated by `add_mesh`).
    fn add_watertight_mesh(&mut self, object: u32, mesh: &Mesh) -> Result<(), EmbreeError> {
        let data = Box::new(WatertightMesh { positions: mesh.positions.clone(), triangles: mesh.triangles.clone() });
        let count = data.triangles.len() as u32; // checked to fit by `add_mesh`
        let user = std::ptr::from_ref::<WatertightMesh>(&data).cast_mut().cast::<c_void>();
        let geometry = self.new_user_geometry(count, user, Some(triangle_bounds), Some(triangle_intersect), Some(triangle_occluded))?;
        // The box moves into the list; its heap data, which `user` points to, does not.
        self.watertight_meshes.push(data);
        self.attach(geometry, GeometryKind::Mesh { object })
    }

    /// A user geometry of `count` primitives with the three callbacks and `user` as their
    /// data.
    fn new_user_geometry(
        &self,
        count: u32,
        user: *mut c_void,
        bounds: ffi::RTCBoundsFunction,
        intersect: ffi::RTCIntersectFunctionN,
        occluded: ffi::RTCOccludedFunctionN,
    ) -> Result<GeometryHandle, EmbreeError> {
        let device = &self.device;
        // SAFETY: a live device.
        let raw = unsafe { ffi::rtcNewGeometry(device.raw(), ffi::RTCGeometryType::USER) };
        device.check()?;
        if raw.is_null() {
            return Err(EmbreeError::NullHandle { what: "user geometry" });
        }
        let geometry = GeometryHandle(raw);
        // SAFETY: a live geometry. The caller guarantees that `user` points to data that
        // the accelerator keeps alive (and unchanged) for as long as the scene exists; the
        // callbacks only read it. Bounds, intersect and occluded callbacks are all set (a
        // user geometry without a bounds callback crashes Embree's build).
        unsafe {
            ffi::rtcSetGeometryUserPrimitiveCount(geometry.0, count);
            ffi::rtcSetGeometryUserData(geometry.0, user);
            ffi::rtcSetGeometryBoundsFunction(geometry.0, bounds, user);
            ffi::rtcSetGeometryIntersectFunction(geometry.0, intersect);
            ffi::rtcSetGeometryOccludedFunction(geometry.0, occluded);
        }
        device.check()?;
        Ok(geometry)
    }

    /// Adds a sphere as object `object` (hits reported as `PrimitiveId { object, index: 0 }`,
    /// u = v = 0), intersected by [`crate::geometry::sphere::intersect`].
    pub fn add_sphere(&mut self, object: u32, center: Vec3, radius: f32) {
        self.spheres.push(SpherePrimitive { center, radius, object });
    }

    /// Commits the scene (builds Embree's BVH) and returns the accelerator that queries it.
    ///
    /// # Errors
    /// Any error Embree reports while creating the sphere geometry or building.
    pub fn commit(mut self) -> Result<EmbreeAccelerator, EmbreeError> {
        let spheres: Box<[SpherePrimitive]> = std::mem::take(&mut self.spheres).into_boxed_slice();
        if !spheres.is_empty() {
            let count = u32::try_from(spheres.len()).map_err(|_| EmbreeError::TooMany {
                object: spheres[0].object,
                count: spheres.len(),
                what: "spheres",
            })?;
            // The boxed slice is kept by the accelerator, unchanged, as long as the scene.
            let user = spheres.as_ptr().cast_mut().cast::<c_void>();
            let geometry = self.new_user_geometry(count, user, Some(sphere_bounds), Some(sphere_intersect), Some(sphere_occluded))?;
            self.attach(geometry, GeometryKind::Spheres)?;
        }
        // SAFETY: a live scene with committed geometries, committed from one thread.
        unsafe { ffi::rtcCommitScene(self.scene.0) };
        self.device.check()?;
        let geometries = std::mem::take(&mut self.geometries);
        let watertight_meshes = std::mem::take(&mut self.watertight_meshes);
        Ok(EmbreeAccelerator {
            scene: self.scene,
            spheres,
            watertight_meshes,
            geometries,
            triangle_test: self.triangle_test,
            device: self.device,
        })
    }

    /// Commits `geometry`, attaches it to the scene and records what its id stands for.
    fn attach(&mut self, geometry: GeometryHandle, kind: GeometryKind) -> Result<(), EmbreeError> {
        // SAFETY: a live geometry and scene; the scene takes its own reference on attach and
        // `geometry` releases ours when dropped at the end of this function.
        let id = unsafe {
            ffi::rtcCommitGeometry(geometry.0);
            ffi::rtcAttachGeometry(self.scene.0, geometry.0)
        };
        self.device.check()?;
        let index = id as usize;
        if id == ffi::INVALID_GEOMETRY_ID {
            return Err(EmbreeError::NullHandle { what: "geometry id" });
        }
        if self.geometries.len() <= index {
            self.geometries.resize(index + 1, None);
        }
        self.geometries[index] = Some(kind);
        Ok(())
    }
}

/// `rtcSetNewGeometryBuffer` with the error check; the buffer belongs to the geometry.
fn new_buffer(
    device: &Device,
    geometry: &GeometryHandle,
    kind: ffi::RTCBufferType,
    format: ffi::RTCFormat,
    byte_stride: usize,
    count: usize,
) -> Result<*mut c_void, EmbreeError> {
    // SAFETY: a live geometry; Embree validates the stride and count and reports errors.
    let buffer = unsafe { ffi::rtcSetNewGeometryBuffer(geometry.0, kind, 0, format, byte_stride, count) };
    device.check()?;
    if buffer.is_null() {
        return Err(EmbreeError::NullHandle { what: "buffer" });
    }
    Ok(buffer)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::embree::ErrorCode;

    /// A misaligned buffer stride is an error Embree reports through the error callback
    /// (`RTC_ERROR_INVALID_OPERATION`, "data must be 4 bytes aligned"): it must come back
    /// as an `EmbreeError::Device` with Embree's message, and the device must be clean after.
    #[test]
    fn callback_errors_become_rust_errors() {
        let device = Device::new().expect("device");
        let builder = SceneBuilder::new(&device).expect("scene");
        // SAFETY: a live device; the geometry type exists.
        let geometry = GeometryHandle(unsafe { ffi::rtcNewGeometry(device.raw(), ffi::RTCGeometryType::TRIANGLE) });
        device.check().expect("no error yet");
        let result = new_buffer(&device, &geometry, ffi::RTCBufferType::VERTEX, ffi::RTCFormat::FLOAT3, 6, 3);
        match result {
            Err(EmbreeError::Device { code, message }) => {
                assert_eq!(code, ErrorCode::InvalidOperation);
                assert!(message.contains("aligned"), "message: {message}");
            }
            other => panic!("expected a device error, got {other:?}"),
        }
        assert_eq!(device.check(), Ok(()), "the error must be taken, not left behind");
        drop(geometry);
        drop(builder);
    }
}
