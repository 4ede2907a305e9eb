//! RAY scene files: parsing ([`format`]), command-line overrides ([`overrides`]), OBJ meshes
//! ([`obj`]) and the built [`Scene`].

pub mod format;
pub mod obj;
pub mod overrides;
mod xml;

use std::path::Path;
use std::sync::Arc;

use glam::Vec3;

pub use format::SceneDescription;
use format::{LightShape, Placement, ShapeDescription, TextureDescription};
pub use overrides::Override;

use crate::accel::AcceleratorKind;
use crate::camera::Camera;
use crate::error::SceneError;
use crate::geometry::{Geometry, Mesh, Motion, Object, Shape, Sphere};
use crate::light::{Light, LightShape as BuiltLightShape};
use crate::material::{srgb_to_linear, Bitmap, Material, Texture};
use crate::math::RigidTransform;
use crate::sampling::warp::Shutter;

/// How to render: the `<Render>` settings after the command line's overrides.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    /// An antialiasing bundle per pixel (nested mode): `antialiasing_samples` rays.
    pub antialiasing: bool,
    /// Rays of the nested antialiasing bundle, on a rows × columns grid of cells
    /// ([`crate::sampling::warp::grid_shape`]); 16 (the original's 4 × 4) unless a tool
    /// changes it (`turboray tradeoff --vary samples`).
    pub antialiasing_samples: u32,
    /// Jitter each antialiasing cell.
    pub jitter: bool,
    /// Maximum recursion depth of reflected / refracted rays.
    pub depth: u32,
    /// Render threads; 0 = all cores.
    pub threads: u32,
    pub seed: u64,
    pub background: Vec3,
    /// The file's `<Accelerator>`, if any.
    pub accelerator: Option<AcceleratorKind>,
    /// 5-D sampling: each of `samples_5d` primary rays per pixel draws its own pixel offset,
    /// lens point and time.
    pub raytrace5d: bool,
    pub samples_5d: u32,
    /// How the uniform 5-D pixel places its samples.
    pub sampler_5d: crate::sampling::Sampler5d,
    /// Lens rays per primary ray in nested mode (with depth of field).
    pub lens_samples: u32,
    /// `<SoftShadows>`: point lights become squares of this edge with this many shadow rays.
    pub soft_shadows: Option<(u32, f32)>,
    /// `<SoftShadows probes>`: the fraction of each area light's shadow rays sent first
    /// (shadow prediction); 0 = off.
    pub shadow_probes: f32,
    /// `<BlurryReflection>`: (samples, dispersion) for every reflective material.
    pub blurry_reflection: Option<(u32, f32)>,
    /// `<MotionBlur>` when something in the scene moves: time rays per primary ray (nested)
    /// and the shutter. `None` when nothing moves, so a static scene traces no extra rays.
    pub motion_blur: Option<(u32, Shutter)>,
    /// `<MotionBlur mask="1">`: only pixels that can see motion get the time bundle.
    pub motion_mask: bool,
    /// Adaptive sampling to a noise target (`--noise-target`); `None`: every pixel gets the
    /// same samples.
    pub adaptive: Option<AdaptiveSampling>,
}

/// Adaptive sampling (`--noise-target`): each pixel is sampled in batches until the standard
/// error of its mean luminance is at most `noise_target · (luminance + NOISE_FLOOR)` or it
/// has `max_samples` primary rays ([`crate::render::render_pixel_estimate`] states the exact
/// batches and criterion).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveSampling {
    /// The relative standard error to reach, > 0.
    pub noise_target: f32,
    /// The most primary rays a pixel may take (rounded down to whole batches, at least one).
    pub max_samples: u32,
}

impl AdaptiveSampling {
    /// Checked settings.
    ///
    /// # Errors
    /// A message naming the option (`--noise-target`, `--max-samples`) when the target is not
    /// a finite number > 0 or the maximum is 0 or above [`MAX_PRIMARY_SAMPLES_PER_PIXEL`].
    pub fn new(noise_target: f32, max_samples: u32) -> Result<Self, String> {
        if !(noise_target.is_finite() && noise_target > 0.0) {
            return Err(format!("--noise-target {noise_target}: expected a relative standard error > 0 (for example 0.02)"));
        }
        if max_samples == 0 || u64::from(max_samples) > MAX_PRIMARY_SAMPLES_PER_PIXEL {
            return Err(format!("--max-samples {max_samples}: expected 1 to {MAX_PRIMARY_SAMPLES_PER_PIXEL} primary rays per pixel"));
        }
        Ok(Self { noise_target, max_samples })
    }
}

/// A scene ready to render: world-space geometry, materials, lights, camera, settings.
#[derive(Clone, Debug)]
pub struct Scene {
    pub geometry: Geometry,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    pub camera: Camera,
    pub settings: RenderSettings,
    /// Zero-area triangles dropped while loading (they can never be hit).
    pub degenerate_triangles: usize,
    /// The files the scene file named and building it read (bitmaps in material order, then
    /// OBJ meshes in object order), as resolved against the scene's directory: with the
    /// scene file, what the render depends on ([`crate::farm::identity`] hashes them).
    pub loaded_files: Vec<std::path::PathBuf>,
}

impl Scene {
    /// Parses and builds the scene file at `path`.
    ///
    /// # Errors
    /// A located error for anything wrong in the file or the files it names.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        Self::build(&format::parse_file(path)?)
    }

    /// [`Scene::load`] with command-line `overrides` ([`overrides`]) applied to the file.
    ///
    /// # Errors
    /// As [`Scene::load`]; errors in an override name it instead of a line.
    pub fn load_with(path: &Path, overrides: &[Override]) -> Result<Self, SceneError> {
        Self::build(&format::parse_file_with(path, overrides)?)
    }

    /// Parses and builds scene text; `path` names it in errors and anchors relative paths.
    ///
    /// # Errors
    /// As [`Scene::load`].
    pub fn from_text(text: &str, path: &Path) -> Result<Self, SceneError> {
        Self::build(&format::parse_str(text, path)?)
    }

    /// Builds a parsed description: loads OBJ files and bitmaps, places objects.
    ///
    /// # Errors
    /// A located error for an unreadable or malformed OBJ file or bitmap, or for a feature
    /// this build does not render.
    pub fn build(description: &SceneDescription) -> Result<Self, SceneError> {
        check_supported(description)?;
        let source = &description.source;
        let mut materials = Vec::with_capacity(description.materials.len());
        let mut loaded_files = Vec::new();
        for m in &description.materials {
            let texture = match &m.texture {
                None => None,
                Some(TextureDescription::Checker { scale, colors }) => Some(Texture::Checker { scale: *scale, colors: *colors }),
                Some(TextureDescription::Bitmap { file, offset }) => {
                    let path = if file.is_absolute() { file.clone() } else { description.directory.join(file) };
                    let bitmap = load_bitmap(&path).map_err(|e| source.error(*offset, e))?;
                    loaded_files.push(path);
                    Some(Texture::Bitmap(Arc::new(bitmap)))
                }
            };
            let diffuse = m.diffuse.unwrap_or(if texture.is_some() { Vec3::ONE } else { Vec3::ZERO });
            materials.push(Material {
                name: m.name.clone(),
                ambient: m.ambient,
                diffuse,
                specular: m.specular,
                exponent: m.exponent,
                reflection: m.reflection.color,
                reflection_highlight: m.reflection.highlight,
                reflection_samples: m.reflection.samples,
                reflection_dispersion: m.reflection.dispersion,
                refraction: m.refraction.color,
                refraction_highlight: m.refraction.highlight,
                refraction_samples: m.refraction.samples,
                refraction_dispersion: m.refraction.dispersion,
                index: m.index,
                texture,
            });
        }
        let r = &description.render;
        let shutter = r.motion_blur.map(|m| Shutter { open: m.open, time: m.time, ramp: m.ramp });
        // Without <MotionBlur> every ray is at the instant 0 (the shutter is a single instant).
        let time_range = shutter.map_or((0.0, 0.0), |s| (s.open, s.open + s.time));
        let mut geometry = Geometry { objects: Vec::new(), time_range };
        let mut degenerate_triangles = 0;
        for o in &description.objects {
            let material = description.materials.iter().position(|m| m.name == o.material).expect("checked by the parser") as u32;
            // A moving object keeps its shape in object space; a static one is placed once.
            let (world_from_object, motion) = placement(&o.placement);
            let shape = match &o.shape {
                ShapeDescription::Sphere { radius } => {
                    Shape::Sphere(Sphere { center: world_from_object.transform_point(Vec3::ZERO), radius: *radius, world_from_object })
                }
                ShapeDescription::Triangle(v) => {
                    let mut mesh = Mesh {
                        positions: v.iter().map(|x| world_from_object.transform_point(x.position)).collect(),
                        normals: v[0]
                            .normal
                            .map(|_| v.iter().map(|x| world_from_object.transform_vector(x.normal.unwrap_or(Vec3::Y))).collect()),
                        uvs: v[0].uv.map(|_| v.iter().map(|x| x.uv.unwrap_or_default()).collect()),
                        triangles: vec![[0, 1, 2]],
                    };
                    let [a, b, c] = mesh.corners(0);
                    if (b - a).cross(c - a).length_squared() == 0.0 {
                        degenerate_triangles += 1;
                        mesh.triangles.clear();
                    }
                    Shape::Mesh(mesh)
                }
                ShapeDescription::Model { file } => {
                    let (mut mesh, degenerate) = obj::load_obj(file).map_err(|e| source.error(o.offset, e))?;
                    loaded_files.push(file.clone());
                    degenerate_triangles += degenerate;
                    place_mesh(&mut mesh, &world_from_object);
                    Shape::Mesh(mesh)
                }
            };
            if matches!(&shape, Shape::Mesh(m) if m.triangles.is_empty()) {
                continue;
            }
            geometry.objects.push(Object { shape, material, object_from_world: world_from_object.inverse(), motion });
        }
        let soft_shadows = r.soft_shadows.map(|s| (s.samples, s.size));
        let lights = description
            .lights
            .iter()
            .map(|l| {
                let (world_from_light, motion) = placement(&l.placement);
                let position = world_from_light.transform_point(Vec3::ZERO);
                let (shape, samples, position) = match &l.shape {
                    LightShape::Point => match soft_shadows {
                        Some((samples, size)) => (BuiltLightShape::Square { size }, samples.max(1), position),
                        None => (BuiltLightShape::Point, 1, position),
                    },
                    LightShape::Sphere { radius, samples } => (BuiltLightShape::Sphere { radius: *radius }, (*samples).max(1), position),
                    LightShape::Rectangle { samples, corners } => {
                        let [a, b, c, d] = *corners;
                        (BuiltLightShape::Rectangle { corner: a, edge_x: b - a, edge_y: d - a }, (*samples).max(1), 0.25 * (a + b + c + d))
                    }
                };
                Light { shape, color: l.color, position, samples, motion }
            })
            .collect::<Vec<_>>();
        let anything_moves = geometry.has_motion() || lights.iter().any(|l: &Light| l.motion.is_some());
        let mut camera = Camera::new(&r.camera, r.width, r.height);
        if let Some(dof) = &r.depth_of_field {
            // R = focal / (2 N) millimetres, in scene units through `unit` (metres per unit).
            let radius = r.camera.focal / (2.0 * dof.fnumber) * 1e-3 / description.unit;
            camera.lens = Some(crate::camera::Lens { radius, focus_distance: dof.distance });
        }
        Ok(Self {
            geometry,
            materials,
            lights,
            camera,
            settings: RenderSettings {
                width: r.width,
                height: r.height,
                antialiasing: r.antialiasing,
                antialiasing_samples: 16,
                jitter: r.jitter,
                depth: r.depth,
                threads: r.threads,
                seed: r.seed,
                background: r.background,
                accelerator: r.accelerator,
                raytrace5d: r.raytrace5d,
                samples_5d: r.samples.max(1),
                sampler_5d: r.sampler_5d,
                lens_samples: r.depth_of_field.map_or(1, |d| d.samples.max(1)),
                soft_shadows,
                shadow_probes: r.soft_shadows.map_or(0.0, |s| s.probes),
                blurry_reflection: r.blurry_reflection.map(|b| (b.samples, b.dispersion)),
                motion_mask: r.motion_blur.is_some_and(|m| m.mask) && anything_moves,
                motion_blur: match (shutter, r.motion_blur) {
                    (Some(shutter), Some(m)) if anything_moves => Some((m.samples.max(1), shutter)),
                    _ => None,
                },
                adaptive: None,
            },
            degenerate_triangles,
            loaded_files,
        })
    }

    /// Primary rays per pixel under uniform sampling: the 5D `samples`, or in nested mode
    /// the antialiasing bundle × the time bundle × the lens bundle (without the motion mask,
    /// which gives unmarked pixels one time ray).
    #[must_use]
    pub fn uniform_samples_per_pixel(&self) -> u64 {
        let s = &self.settings;
        if s.raytrace5d {
            return u64::from(s.samples_5d);
        }
        let aa = if s.antialiasing { s.antialiasing_samples.max(1) } else { 1 };
        let times = s.motion_blur.map_or(1, |(n, _)| n);
        let lenses = if self.camera.has_lens() { s.lens_samples } else { 1 };
        u64::from(aa) * u64::from(times) * u64::from(lenses)
    }

    /// The default `--max-samples` of adaptive sampling: 16 × [`Self::uniform_samples_per_pixel`],
    /// within [`MAX_PRIMARY_SAMPLES_PER_PIXEL`].
    #[must_use]
    pub fn default_adaptive_max_samples(&self) -> u32 {
        (16 * self.uniform_samples_per_pixel()).clamp(1, MAX_PRIMARY_SAMPLES_PER_PIXEL) as u32
    }

    /// Sets the image size the command line asks for (`--width` / `--height`): with only one
    /// of them the other keeps the scene's aspect (rounded to the nearest pixel, at least 1);
    /// with neither the scene is unchanged.
    ///
    /// # Errors
    /// A message when the size is not 1 to [`format::MAX_IMAGE_SIDE`] pixels per side and at
    /// most [`format::MAX_IMAGE_PIXELS`] pixels (the bounds of `<Render>`); the scene is then
    /// unchanged.
    pub fn set_requested_resolution(&mut self, width: Option<u32>, height: Option<u32>) -> Result<(), String> {
        let (scene_width, scene_height) = (f64::from(self.settings.width), f64::from(self.settings.height));
        let follow = |given: u32, this: f64, other: f64| ((f64::from(given) * other / this).round() as u32).max(1);
        let (width, height) = match (width, height) {
            (None, None) => return Ok(()),
            (Some(w), Some(h)) => (w, h),
            (Some(w), None) => (w, follow(w, scene_width, scene_height)),
            (None, Some(h)) => (follow(h, scene_height, scene_width), h),
        };
        let side = 1..=format::MAX_IMAGE_SIDE;
        if !side.contains(&width) || !side.contains(&height) || u64::from(width) * u64::from(height) > format::MAX_IMAGE_PIXELS {
            return Err(format!(
                "--width/--height {width}×{height}: expected 1 to {} pixels per side and at most {} pixels",
                format::MAX_IMAGE_SIDE,
                format::MAX_IMAGE_PIXELS
            ));
        }
        self.set_resolution(width, height);
        Ok(())
    }

    /// Changes the image size (and the camera's film with it).
    pub fn set_resolution(&mut self, width: u32, height: u32) {
        self.settings.width = width;
        self.settings.height = height;
        self.camera.width = width;
        self.camera.height = height;
        self.camera.half_height = self.camera.half_width * height as f32 / width as f32;
    }
}

/// A placement as (fixed placement, motion): a moving thing is kept in its own frame (the
/// fixed placement is the identity) with its motion; a motion whose keys are all equal is
/// no motion at all, so it costs nothing at render time.
fn placement(p: &Placement) -> (RigidTransform, Option<Motion>) {
    match p {
        Placement::Static(t) => (*t, None),
        Placement::Moving(m) => {
            let motion = Motion { start: m.start, end: m.end, keys: m.keys.clone() };
            if motion.moves() {
                (RigidTransform::IDENTITY, Some(motion))
            } else {
                (m.keys[0], None)
            }
        }
    }
}

fn place_mesh(mesh: &mut Mesh, world_from_object: &RigidTransform) {
    for p in &mut mesh.positions {
        *p = world_from_object.transform_point(*p);
    }
    if let Some(normals) = &mut mesh.normals {
        for n in normals {
            *n = world_from_object.transform_vector(*n).normalize_or(Vec3::Y);
        }
    }
}

/// Decodes an image file (PNG or JPEG) into linear RGB.
fn load_bitmap(path: &Path) -> Result<Bitmap, String> {
    let image = image::ImageReader::open(path)
        .map_err(|e| format!("cannot read the bitmap \"{}\": {}", path.display(), format::io_reason(&e)))?
        .with_guessed_format()
        .map_err(|e| format!("cannot read the bitmap \"{}\": {}", path.display(), format::io_reason(&e)))?
        .decode()
        .map_err(|e| format!("cannot decode the bitmap \"{}\": {e}", path.display()))?
        .into_rgb8();
    let (width, height) = (image.width() as usize, image.height() as usize);
    let table: Vec<f32> = (0..=255u8).map(|v| srgb_to_linear(f32::from(v) / 255.0)).collect();
    let pixels = image.pixels().map(|p| Vec3::new(table[p[0] as usize], table[p[1] as usize], table[p[2] as usize])).collect();
    Ok(Bitmap { width, height, pixels })
}

/// Refuses, with a located error naming it, every feature of the format that this build
/// parses but does not implement (the speed optimisations): never render something else.
/// The most rays one bundle (shadow, reflection, refraction) may hold.
pub const MAX_BUNDLE_SAMPLES: u32 = 1 << 16;
/// The most primary rays one pixel may get (4 × 4 antialiasing × time × lens, or 5D).
pub const MAX_PRIMARY_SAMPLES_PER_PIXEL: u64 = 1 << 20;

fn check_supported(d: &SceneDescription) -> Result<(), SceneError> {
    let s = &d.source;
    let r = &d.render;
    let too_many =
        |offset: usize, what: &str, n: u64, max: u64| s.error(offset, format!("{what} asks for {n} rays: at most {max} are allowed"));
    for m in &d.materials {
        for (name, b) in [("Reflection", &m.reflection), ("Refraction", &m.refraction)] {
            if b.samples > MAX_BUNDLE_SAMPLES {
                return Err(too_many(b.offset, &format!("<{name}> samples"), b.samples.into(), MAX_BUNDLE_SAMPLES.into()));
            }
        }
    }
    for l in &d.lights {
        let (samples, what) = match l.shape {
            LightShape::Point => (1, ""),
            LightShape::Sphere { samples, .. } => (samples, "<SphereLight> samples"),
            LightShape::Rectangle { samples, .. } => (samples, "<RectangleLight> samples"),
        };
        if samples > MAX_BUNDLE_SAMPLES {
            return Err(too_many(l.offset, what, samples.into(), MAX_BUNDLE_SAMPLES.into()));
        }
    }
    for (offset, samples, what) in [
        (r.soft_shadows.map(|x| x.offset), r.soft_shadows.map_or(0, |x| x.samples), "<SoftShadows> samples"),
        (r.blurry_reflection.map(|x| x.offset), r.blurry_reflection.map_or(0, |x| x.samples), "<BlurryReflection> samples"),
    ] {
        if let Some(offset) = offset {
            if samples > MAX_BUNDLE_SAMPLES {
                return Err(too_many(offset, what, samples.into(), MAX_BUNDLE_SAMPLES.into()));
            }
        }
    }
    let per_pixel = if r.raytrace5d {
        u64::from(r.samples)
    } else {
        (if r.antialiasing { 16 } else { 1 })
            * r.motion_blur.map_or(1, |m| u64::from(m.samples.max(1)))
            * r.depth_of_field.map_or(1, |x| u64::from(x.samples.max(1)))
    };
    if per_pixel > MAX_PRIMARY_SAMPLES_PER_PIXEL {
        return Err(too_many(r.offset, "<Render> (primary rays per pixel)", per_pixel, MAX_PRIMARY_SAMPLES_PER_PIXEL));
    }
    if let Some(x) = &r.motion_blur {
        if x.mask && r.raytrace5d {
            return Err(s.error(
                x.offset,
                "<MotionBlur> mask=\"1\" does nothing with raytrace5d=\"1\" (every 5D ray already has its own time at no extra cost): remove one of them",
            ));
        }
    }
    Ok(())
}
