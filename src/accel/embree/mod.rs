//! Intel Embree as an [`Accelerator`](crate::accel::Accelerator): the only `unsafe` code of turboray, behind safe types.
//!
//! * [`Device`] owns an Embree device (released on drop) and turns the errors Embree reports
//!   through its error callback into [`EmbreeError`]s.
//! * [`SceneBuilder`] owns a scene that is being built; [`SceneBuilder::commit`] turns it
//!   into an [`EmbreeAccelerator`], a committed scene that can only be queried. The two are
//!   different types, so a scene is never queried before it is committed nor changed after.
//! * Triangle meshes become Embree triangle geometry over copies of their buffers (or, with
//!   [`TriangleTest::Watertight`], user geometry running the list backend's watertight test);
//!   spheres become one user geometry whose callbacks run
//!   [`crate::geometry::sphere::intersect`], the sphere test every backend shares.
//! * Hits come back as turboray [`PrimitiveId`](crate::geometry::PrimitiveId)s (`geomID`/`primID` are mapped back to
//!   object and triangle index), so they can be compared with the list backend directly.
//!
//! The files: `device.rs` (the device, [`ErrorCode`], [`EmbreeError`]), `scene.rs` (the
//! owned scene and geometry handles, [`TriangleTest`], [`SceneBuilder`]), `callbacks.rs`
//! (the C callbacks of the user geometries and the data they read) and `accelerator.rs`
//! ([`EmbreeAccelerator`] and its queries); `ffi.rs` holds the raw bindings. All of the
//! crate's `unsafe` but one call lives in these files, each use with a SAFETY comment.
//!
//! # Ray interval
//!
//! The trait promises hits with `t` in the open interval (`t_min`, `t_max`); Embree tests a
//! closed interval `[tnear, tfar]`. Embree 3's robust triangle test (the Plücker test the
//! robust scene flag selects) compares the very float t it reports with tnear and tfar, and
//! the user-geometry callbacks here implement the closed interval exactly. So:
//! * [`Accelerator::intersect`](crate::accel::Accelerator::intersect) asks for the closed `[t_min, t_max]` and post-checks the
//!   closest hit: at (or, should Embree ever round, beyond) `t_max` means no hit; at or
//!   before `t_min` repeats the query with tnear just past that hit (at most [`RETRIES`]
//!   times), so a valid hit behind it is still found. The result is exact.
//! * [`Accelerator::occluded`](crate::accel::Accelerator::occluded) cannot post-check (Embree returns no distance), so it asks
//!   for the float-exact closed equivalent of the open interval, `[next_up(t_min),
//!   next_down(t_max)]` (no float lies strictly between `t_min` and `next_up(t_min)`), which
//!   is exact for the same reason.
//! * Embree accepts no interval that starts behind the origin: a negative `t_min` is
//!   treated as 0 (hits at t ≤ 0 are not reported).
//! * A ray with a non-finite or zero direction, a non-finite origin, or an empty interval
//!   hits nothing.
//! * Embree's geometry here is static: `ray.time` is ignored.

#[doc(hidden)]
pub mod ffi;

mod accelerator;
mod callbacks;
mod device;
mod scene;

pub use accelerator::{EmbreeAccelerator, RETRIES};
pub use device::{Device, EmbreeError, ErrorCode};
pub use scene::{SceneBuilder, TriangleTest};
