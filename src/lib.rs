//! turboray: a distributed (stochastic) ray tracer for RAY scenes.
//!
//! The data flow is one-way: a `.ray` file is parsed into a [`scene::SceneDescription`]
//! (plain data with source positions), built into a [`scene::Scene`] (world-space geometry,
//! materials, lights, camera, settings), handed with an [`accel::Accelerator`] to the
//! integrator, which fills a [`film::Film`] that is written as PNG or OpenEXR.

// The Embree bindings (`accel::embree`) are the only module allowed to use `unsafe`, besides
// two calls in `geometry::triangle` (the AVX2 block and packet tests, after
// `is_x86_feature_detected!`).
#![deny(unsafe_code)]

pub mod accel;
pub mod aov;
#[cfg(feature = "billiard")]
pub mod billiard;
pub mod camera;
pub mod denoise;
pub mod error;
pub mod farm;
pub mod film;
pub mod geometry;
#[cfg(feature = "gui")]
pub mod gui;
pub mod integrator;
pub mod light;
pub mod material;
pub mod math;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod stats;
pub mod testkit;
pub mod tools;
