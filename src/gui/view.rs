//! The play view's real-time image: turboray's own integrator on the room's static geometry in
//! a kd-tree built once, with the balls tested directly, so that moving them costs nothing.
//!
//! Each frame traces one primary ray per pixel (Whitted: hard shadows from point lights,
//! mirror reflections and refraction, no bundles). While the camera and the balls are still,
//! later frames add one more sample per pixel, jittered over the pixel, to the running mean,
//! so the image refines (antialiasing). Any change of the camera or of a ball starts over.

use glam::{Quat, Vec3};
use rayon::prelude::*;

use crate::accel::kdtree::{KdTree, KdTreeOptions};
use crate::accel::Accelerator;
use crate::camera::Camera;
use crate::geometry::{sphere, Geometry, Hit, Mesh, PrimitiveId, Shape};
use crate::integrator::{Integrator, RayCounts};
use crate::light::LightShape;
use crate::math::{Ray, RigidTransform};
use crate::sampling::dimensions::PIXEL_JITTER;
use crate::sampling::SampleKey;
use crate::scene::Scene;

/// The longest mirror chain of the play view (a ball seen in a ball seen in a ball).
pub const PLAY_DEPTH: u32 = 3;

/// The kd-tree of the play view's room: the defaults without SIMD leaf blocks, priced and
/// tested one triangle at a time. A room is a hundred or so large triangles; with blocks the
/// SAH makes fat leaves (7.4 references on average against 3.3) that its camera, shadow and
/// mirror rays test wholesale: without them the play frame loop runs about 1.2× faster
/// (`examples/play_frames.rs`, the camera turning through the room).
pub const PLAY_ROOM_OPTIONS: KdTreeOptions =
    KdTreeOptions { block_leaves_from: usize::MAX, block_intersection_cost: None, ..KdTreeOptions::DEFAULT };

/// The room's static geometry in a kd-tree, and the balls, each a sphere tested directly.
pub struct PlayAccelerator {
    room: KdTree,
    balls: Vec<BallSlot>,
}

/// One ball as the accelerator sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct BallSlot {
    /// Its object in the scene's geometry (the hit's [`PrimitiveId::object`]).
    object: u32,
    center: Vec3,
    radius: f32,
    visible: bool,
}

impl Accelerator for PlayAccelerator {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let mut closest = self.room.intersect(ray);
        for ball in self.balls.iter().filter(|b| b.visible) {
            let bounded = ray.with_t_max(closest.map_or(ray.t_max, |h| h.t));
            if let Some(t) = sphere::intersect(&bounded, ball.center, ball.radius) {
                closest = Some(Hit { t, primitive: PrimitiveId { object: ball.object, index: 0 }, u: 0.0, v: 0.0 });
            }
        }
        closest
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.balls.iter().any(|b| b.visible && sphere::intersect(ray, b.center, b.radius).is_some()) || self.room.occluded(ray)
    }
}

/// Errors of [`PlayView::new`].
#[derive(Debug, thiserror::Error)]
pub enum PlayViewError {
    #[error("object {0} is not a sphere: only spheres can be balls")]
    NotASphere(u32),
    #[error("object {0} does not exist")]
    NoSuchObject(u32),
    #[error("object {0} moves (<Motion>): the play view places the balls itself")]
    Moving(u32),
    #[error("cannot build the kd-tree: {0}")]
    KdTree(String),
}

/// The real-time renderer of the play view: the scene (as the play view shades it), its
/// accelerator and the running mean of the samples so far.
pub struct PlayView {
    scene: Scene,
    accelerator: PlayAccelerator,
    width: u32,
    height: u32,
    /// Per pixel, the sum of its samples' radiance.
    sums: Vec<Vec3>,
    /// Samples per pixel so far (every pixel has the same number).
    samples: u32,
    pool: rayon::ThreadPool,
}

impl PlayView {
    /// The play view of `scene` at `width` × `height` pixels on `threads` threads (0 = all
    /// cores). `balls` are the objects (spheres) the game moves; the rest of the geometry is
    /// put into a kd-tree here, once.
    ///
    /// The scene is shaded as Whitted ray tracing with hard shadows: every light becomes a
    /// point light at its centre, every bundle (soft shadows, glossy reflection, translucency,
    /// depth of field, motion blur, antialiasing) is off and recursion stops at
    /// [`PLAY_DEPTH`].
    ///
    /// # Errors
    /// When a ball is not a static sphere of the scene, or the kd-tree cannot be built.
    ///
    /// # Panics
    /// When the thread pool cannot be created.
    pub fn new(scene: &Scene, balls: &[u32], width: u32, height: u32, threads: usize) -> Result<Self, PlayViewError> {
        let mut scene = scene.clone();
        let mut room = Geometry { objects: scene.geometry.objects.clone(), time_range: (0.0, 0.0) };
        let mut slots = Vec::with_capacity(balls.len());
        for &object in balls {
            let o = scene.geometry.objects.get(object as usize).ok_or(PlayViewError::NoSuchObject(object))?;
            if o.motion.is_some() {
                return Err(PlayViewError::Moving(object));
            }
            let Shape::Sphere(s) = o.shape else { return Err(PlayViewError::NotASphere(object)) };
            slots.push(BallSlot { object, center: s.center, radius: s.radius, visible: true });
            // An empty mesh keeps the other objects' indices.
            room.objects[object as usize].shape = Shape::Mesh(Mesh::default());
        }
        let room = KdTree::try_build(&room, &PLAY_ROOM_OPTIONS).map_err(|e| PlayViewError::KdTree(e.to_string()))?;
        simplify_for_play(&mut scene);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool");
        let mut view =
            Self { scene, accelerator: PlayAccelerator { room, balls: slots }, width: 0, height: 0, sums: Vec::new(), samples: 0, pool };
        view.set_resolution(width, height);
        Ok(view)
    }

    /// The image size, pixels.
    #[must_use]
    pub fn resolution(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Changes the image size (and starts the refinement over).
    pub fn set_resolution(&mut self, width: u32, height: u32) {
        self.width = width.max(1);
        self.height = height.max(1);
        self.sums = vec![Vec3::ZERO; self.width as usize * self.height as usize];
        self.samples = 0;
    }

    /// The scene as the play view shades it (balls where they were last placed).
    #[must_use]
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Samples per pixel of the current image.
    #[must_use]
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// Forgets the samples so far (the next frame starts the refinement over).
    pub fn restart(&mut self) {
        self.samples = 0;
    }

    /// Number of balls.
    #[must_use]
    pub fn ball_count(&self) -> usize {
        self.accelerator.balls.len()
    }

    /// The centre of ball `index` (in the order given to [`PlayView::new`]).
    ///
    /// # Panics
    /// When `index` is not a ball.
    #[must_use]
    pub fn ball_center(&self, index: usize) -> Vec3 {
        self.accelerator.balls[index].center
    }

    /// The ball (its index) that the pinhole ray of `camera` through the film position
    /// (`x`, `y`) meets first, if it meets a visible ball before anything else.
    #[must_use]
    pub fn ball_at(&self, camera: &Camera, x: f32, y: f32) -> Option<usize> {
        let hit = self.accelerator.intersect(&camera.primary_ray(x, y))?;
        self.accelerator.balls.iter().position(|b| b.visible && b.object == hit.primitive.object)
    }

    /// Places ball `index` (in the order given to [`PlayView::new`]) at `center` with
    /// `rotation` (its texture turns with it), shown or hidden. Restarts the refinement when
    /// anything changed.
    ///
    /// # Panics
    /// When `index` is not a ball.
    pub fn set_ball(&mut self, index: usize, center: Vec3, rotation: Quat, visible: bool) {
        let slot = &mut self.accelerator.balls[index];
        let object = &mut self.scene.geometry.objects[slot.object as usize];
        let Shape::Sphere(s) = &mut object.shape else { unreachable!("checked in new") };
        let world_from_object = RigidTransform { rotation, translation: center };
        if slot.center == center && slot.visible == visible && s.world_from_object.rotation == rotation {
            return;
        }
        slot.center = center;
        slot.visible = visible;
        s.center = center;
        s.world_from_object = world_from_object;
        object.object_from_world = world_from_object.inverse();
        self.samples = 0;
    }

    /// Adds one sample per pixel seen by `camera` (whose `width` and `height` are ignored: the
    /// view's resolution is used). A camera other than the previous frame's starts the
    /// refinement over. Sample 0 of each pixel goes through its centre, later ones through a
    /// random point of it (keyed by seed, pixel and sample, so a frame is deterministic).
    /// Returns the rays traced.
    pub fn render_frame(&mut self, camera: &Camera, previous: Option<&Camera>) -> RayCounts {
        let camera = Camera { width: self.width, height: self.height, lens: None, ..*camera };
        if previous.is_some_and(|p| !same_view(p, &camera)) {
            self.samples = 0;
        }
        if self.samples == 0 {
            self.sums.fill(Vec3::ZERO);
        }
        let sample = self.samples;
        let (width, scene, accelerator) = (self.width as usize, &self.scene, &self.accelerator);
        let seed = scene.settings.seed;
        let integrator = Integrator::new(scene, accelerator);
        let sums = &mut self.sums;
        let counts = self.pool.install(|| {
            sums.par_chunks_mut(width)
                .enumerate()
                .map(|(y, row)| {
                    let mut counts = RayCounts::default();
                    for (x, sum) in row.iter_mut().enumerate() {
                        let key = SampleKey::new(seed, x as u32, y as u32, sample);
                        let (dx, dy) = if sample == 0 { (0.5, 0.5) } else { (key.get(PIXEL_JITTER), key.get(PIXEL_JITTER + 1)) };
                        let ray = camera.primary_ray(x as f32 + dx, y as f32 + dy);
                        *sum += integrator.trace_primary(&ray, &key, &mut counts);
                    }
                    counts
                })
                .reduce(RayCounts::default, |mut a, b| {
                    a.add(&b);
                    a
                })
        });
        self.samples += 1;
        counts
    }

    /// The image so far as 8-bit sRGB RGBA, row by row (black before the first frame).
    #[must_use]
    pub fn rgba8(&self) -> Vec<u8> {
        let scale = if self.samples == 0 { 0.0 } else { 1.0 / self.samples as f32 };
        let mut out = Vec::with_capacity(self.sums.len() * 4);
        for sum in &self.sums {
            let c = *sum * scale;
            out.extend([c.x, c.y, c.z].map(super::canvas::srgb8));
            out.push(255);
        }
        out
    }
}

/// Whether two cameras see the same image (position, frame and field of view; not the
/// resolution).
#[must_use]
pub fn same_view(a: &Camera, b: &Camera) -> bool {
    a.position == b.position
        && a.forward == b.forward
        && a.up == b.up
        && a.right == b.right
        && a.half_width == b.half_width
        && a.half_height == b.half_height
}

/// Turns the scene into what the play view traces: point lights, no bundles, depth
/// [`PLAY_DEPTH`] at most.
fn simplify_for_play(scene: &mut Scene) {
    for light in &mut scene.lights {
        light.shape = LightShape::Point;
        light.samples = 1;
    }
    for material in &mut scene.materials {
        material.reflection_samples = 1;
        material.reflection_dispersion = 0.0;
        material.refraction_samples = 1;
        material.refraction_dispersion = 0.0;
    }
    let settings = &mut scene.settings;
    settings.antialiasing = false;
    settings.raytrace5d = false;
    settings.soft_shadows = None;
    settings.shadow_probes = 0.0;
    settings.blurry_reflection = None;
    settings.motion_blur = None;
    settings.motion_mask = false;
    settings.adaptive = None;
    settings.depth = settings.depth.min(PLAY_DEPTH);
    scene.camera.lens = None;
}
