//! The play view's real-time image: turboray's own integrator on the room's static geometry in
//! a kd-tree and in apex buffers ([`ApexBuffer`]: one at each light for its shadow rays, one at
//! the camera for the primary rays), with the balls tested directly, so that moving them costs
//! nothing to rebuild.
//!
//! Each frame traces one primary ray per pixel (Whitted: hard shadows from point lights,
//! mirror reflections and refraction, no bundles). While the camera and the balls are still,
//! later frames add one more sample per pixel, jittered over the pixel, to the running mean,
//! so the image refines (antialiasing). Any change of the camera or of a ball starts over.

use glam::{Quat, Vec3};
use rayon::prelude::*;

use crate::accel::apex_buffer::ApexBuffer;
use crate::accel::kdtree::{KdTree, KdTreeOptions};
use crate::accel::Accelerator;
use crate::camera::Camera;
use crate::geometry::{sphere, Geometry, Hit, Mesh, PrimitiveId, Shape};
use crate::integrator::{Integrator, RayCounts};
use crate::light::LightShape;
use crate::math::{set_bits, Ray, RigidTransform};
use crate::sampling::dimensions::PIXEL_JITTER;
use crate::sampling::SampleKey;
use crate::scene::Scene;

/// The longest mirror chain of the play view (a ball seen in a ball seen in a ball).
pub const PLAY_DEPTH: u32 = 3;

/// The kd-tree of the play view's room, for the rays through neither a light nor the camera
/// (mirror and refracted rays): the defaults without SIMD leaf blocks, priced and tested one
/// triangle at a time. A room is a hundred or so large triangles; with blocks the SAH makes fat
/// leaves (7.4 references on average against 3.3) that rays test wholesale: without them the
/// room's camera and shadow rays ran about 1.2× faster through the kd-tree.
pub const PLAY_ROOM_OPTIONS: KdTreeOptions =
    KdTreeOptions { block_leaves_from: usize::MAX, block_intersection_cost: None, ..KdTreeOptions::DEFAULT };

/// Cells per face side of the [`ApexBuffer`] at each light (built once). With [`CAMERA_CELLS`],
/// the smallest of the pairs tried (lights 64, 96, 128, 192; camera 32, 48, 64) whose frame
/// rate none of the others beat beyond the run-to-run spread (`examples/play_frames.rs`).
pub const LIGHT_CELLS: usize = 64;
/// Cells per face side of the [`ApexBuffer`] at the camera (rebuilt whenever it moves).
pub const CAMERA_CELLS: usize = 32;

/// The room's static geometry in a kd-tree and in [`ApexBuffer`]s: one at each light, for the
/// shadow rays toward it, and one at the camera, for the primary rays; the balls, each a
/// sphere tested directly.
pub struct PlayAccelerator {
    room: KdTree,
    /// By light index.
    lights: Vec<ApexWithBalls>,
    /// At the camera of the last frame.
    camera: ApexWithBalls,
    balls: Vec<BallSlot>,
}

/// The rays through one point (a light's shadow rays, the camera's rays): the room's
/// [`ApexBuffer`] there, and which balls the rays of each of its cells may meet.
struct ApexWithBalls {
    room: ApexBuffer,
    /// By cell, a bit per visible ball (ball `i` is bit `i`) that may meet the cell's rays;
    /// empty when there are more than 32 balls (every ball is then tested).
    ball_masks: Vec<u32>,
    /// By ball, the cells where its bit is set.
    ball_cells: Vec<Vec<u32>>,
}

impl ApexWithBalls {
    fn new(room: ApexBuffer, balls: &[BallSlot]) -> Self {
        let masks = if balls.len() <= 32 { vec![0; room.cell_count()] } else { Vec::new() };
        let mut apex = Self { room, ball_masks: masks, ball_cells: vec![Vec::new(); balls.len()] };
        for (index, ball) in balls.iter().enumerate() {
            apex.place_ball(index, ball);
        }
        apex
    }

    /// Moves ball `index`'s bit to the cells of its new place (none when hidden).
    fn place_ball(&mut self, index: usize, ball: &BallSlot) {
        if self.ball_masks.is_empty() {
            return;
        }
        let bit = 1u32 << index;
        let mut cells = std::mem::take(&mut self.ball_cells[index]);
        for &cell in &cells {
            self.ball_masks[cell as usize] &= !bit;
        }
        cells.clear();
        if ball.visible {
            self.room.cells_of_ball(ball.center, ball.radius, &mut cells);
            for &cell in &cells {
                self.ball_masks[cell as usize] |= bit;
            }
        }
        self.ball_cells[index] = cells;
    }

    /// Moves the apex (rebuilding the room's cells) and every ball's cells with it.
    fn move_apex(&mut self, apex: Vec3, balls: &[BallSlot]) {
        self.room.move_apex(apex);
        for (index, ball) in balls.iter().enumerate() {
            self.place_ball(index, ball);
        }
    }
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
        if !self.camera.ball_masks.is_empty() {
            if let Some(cell) = self.camera.room.cell_from_apex(ray) {
                let balls = set_bits(u64::from(self.camera.ball_masks[cell as usize])).map(|i| &self.balls[i]);
                return nearer_ball(ray, self.camera.room.intersect_in_cell(ray, cell), balls);
            }
        }
        nearer_ball(ray, self.room.intersect(ray), self.balls.iter())
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.ball_occludes(ray) || self.room.occluded(ray)
    }

    fn occluded_toward_light(&self, ray: &Ray, light: usize) -> bool {
        let Some(shadows) = self.lights.get(light).filter(|s| !s.ball_masks.is_empty()) else { return self.occluded(ray) };
        let Some(cell) = shadows.room.cell_toward_apex(ray) else { return self.occluded(ray) };
        let balls = set_bits(u64::from(shadows.ball_masks[cell as usize])).map(|i| &self.balls[i]);
        any_ball_occludes(ray, balls) || shadows.room.occluded_in_cell(ray, cell)
    }
}

/// Whether one of the visible `balls` blocks `ray`.
fn any_ball_occludes<'b>(ray: &Ray, mut balls: impl Iterator<Item = &'b BallSlot>) -> bool {
    balls.any(|b| b.visible && sphere::intersect(ray, b.center, b.radius).is_some())
}

/// `closest`, or the hit on the nearest of the visible `balls` before it (of equal hits, the
/// room's, then the first ball's).
fn nearer_ball<'b>(ray: &Ray, mut closest: Option<Hit>, balls: impl Iterator<Item = &'b BallSlot>) -> Option<Hit> {
    for ball in balls.filter(|b| b.visible) {
        let bounded = ray.with_t_max(closest.map_or(ray.t_max, |h| h.t));
        if let Some(t) = sphere::intersect(&bounded, ball.center, ball.radius) {
            closest = Some(Hit { t, primitive: PrimitiveId { object: ball.object, index: 0 }, u: 0.0, v: 0.0 });
        }
    }
    closest
}

impl PlayAccelerator {
    fn ball_occludes(&self, ray: &Ray) -> bool {
        any_ball_occludes(ray, self.balls.iter())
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
        let kd_tree = KdTree::try_build(&room, &PLAY_ROOM_OPTIONS).map_err(|e| PlayViewError::KdTree(e.to_string()))?;
        simplify_for_play(&mut scene);
        let lights =
            scene.lights.iter().map(|light| ApexWithBalls::new(ApexBuffer::new(&room, light.center(0.0), LIGHT_CELLS), &slots)).collect();
        let camera = ApexWithBalls::new(ApexBuffer::new(&room, scene.camera.position, CAMERA_CELLS), &slots);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool");
        let mut view = Self {
            scene,
            accelerator: PlayAccelerator { room: kd_tree, lights, camera, balls: slots },
            width: 0,
            height: 0,
            sums: Vec::new(),
            samples: 0,
            pool,
        };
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
        let placed = *slot;
        for apex in self.accelerator.lights.iter_mut().chain(std::iter::once(&mut self.accelerator.camera)) {
            apex.place_ball(index, &placed);
        }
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
        if self.accelerator.camera.room.apex() != camera.position {
            let accelerator = &mut self.accelerator;
            accelerator.camera.move_apex(camera.position, &accelerator.balls);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::list::ListAccelerator;
    use crate::billiard::{CameraView, Layout, Room};
    use crate::geometry::plane::Plane;
    use crate::geometry::triangle;
    use crate::gui::app::play_scene;
    use crate::gui::controls::FlyCamera;
    use crate::math::ShadowRayOrigins;

    /// The play view's geometry as the brute-force backend sees it: the hidden balls removed.
    fn shown_geometry(view: &PlayView) -> Geometry {
        let mut geometry = view.scene().geometry.clone();
        for ball in view.accelerator.balls.iter().filter(|b| !b.visible) {
            geometry.objects[ball.object as usize].shape = Shape::Mesh(Mesh::default());
        }
        geometry
    }

    /// Whether a triangle of `geometry` has a hit on `ray` whose plane its segment does not
    /// cross (a rounding hit the apex buffer refuses).
    fn refusable(geometry: &Geometry, ray: &Ray) -> bool {
        geometry.objects.iter().any(|object| match &object.shape {
            Shape::Mesh(mesh) => (0..mesh.triangles.len() as u32).any(|t| {
                let [a, b, c] = mesh.corners(t);
                Plane::of_triangle([a, b, c]).misses(ray) && triangle::intersect_watertight(ray, a, b, c).is_some()
            }),
            Shape::Sphere(_) => false,
        })
    }

    /// The play view's accelerator (the camera's and the lights' apex buffers, the balls'
    /// cells) against the brute-force backend, from the room's camera and from others, with
    /// the balls moved and one hidden: every camera ray's hit is the same, and so is every
    /// answer for the shadow rays from those hits to each light, but for the rounding hits on
    /// the surface a ray leaves that the apex buffer refuses (a handful).
    #[test]
    fn camera_and_shadow_rays_match_the_brute_force_backend() {
        let room = Room::standard();
        let (scene, balls) = play_scene(room, &Layout::rack(room)).expect("the play scene");
        let (width, height) = (192, 108);
        let mut view = PlayView::new(&scene, &balls, width, height, 2).expect("the play view");
        let mut fly = FlyCamera::from_camera(&scene.camera, Vec3::from_array(CameraView::of_room(room).up));
        let (mut shadow_rays, mut blocked, mut refused) = (0, 0, 0);
        for round in 0..4 {
            if round > 0 {
                fly.look(glam::Vec2::new(40.0 * round as f32, 10.0));
                for i in 0..view.ball_count() {
                    let centre = view.ball_center(i) + Vec3::new((i as f32 + round as f32).sin(), 0.0, (i as f32).cos()) * 3.0;
                    view.set_ball(i, centre, Quat::from_rotation_y(round as f32), i != round);
                }
            }
            let camera = Camera { width, height, lens: None, ..fly.camera(width, height) };
            // As a frame does: the camera's apex buffer follows the camera.
            view.render_frame(&camera, None);
            let geometry = shown_geometry(&view);
            let list = ListAccelerator::new(&geometry);
            for (x, y) in (0..height).flat_map(|y| (0..width).map(move |x| (x, y))) {
                let ray = camera.primary_ray(x as f32 + 0.5, y as f32 + 0.5);
                let hit = list.intersect(&ray);
                assert_eq!(view.accelerator.intersect(&ray), hit, "round {round}, pixel ({x}, {y})");
                let Some(hit) = hit else { continue };
                let surface = geometry.surface(&ray, &hit);
                let origins = ShadowRayOrigins::new(surface.point, surface.geometric_normal, surface.magnitude, 0.0);
                for (j, light) in view.scene().lights.iter().enumerate() {
                    let shadow = origins.ray_to(light.center(0.0));
                    let expected = list.occluded(&shadow);
                    shadow_rays += 1;
                    blocked += usize::from(expected);
                    if view.accelerator.occluded_toward_light(&shadow, j) != expected {
                        assert!(expected && refusable(&geometry, &shadow), "round {round}, pixel ({x}, {y}), light {j}");
                        refused += 1;
                    }
                }
            }
        }
        assert!(blocked > shadow_rays / 20, "{blocked} of {shadow_rays} shadow rays blocked: the test tests little");
        assert!(refused <= 8, "{refused} of {shadow_rays} shadow rays refused");
    }
}
