//! RAY scene files: parsing ([`format`]), OBJ meshes ([`obj`]) and the built [`Scene`].

pub mod format;
pub mod obj;
mod xml;

use std::path::Path;
use std::sync::Arc;

use glam::Vec3;

pub use format::SceneDescription;
use format::{LightShape, Placement, ShapeDescription, TextureDescription};

use crate::accel::AcceleratorKind;
use crate::camera::Camera;
use crate::error::SceneError;
use crate::geometry::{Geometry, Mesh, Object, Shape, Sphere};
use crate::light::Light;
use crate::material::{srgb_to_linear, Bitmap, Material, Texture};
use crate::math::RigidTransform;

/// How to render: the `<Render>` settings after the command line's overrides.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    /// 4 × 4 primary rays per pixel.
    pub antialiasing: bool,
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
}

/// A scene ready to render: world-space geometry, materials, lights, camera, settings.
#[derive(Debug)]
pub struct Scene {
    pub geometry: Geometry,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    pub camera: Camera,
    pub settings: RenderSettings,
    /// Zero-area triangles dropped while loading (they can never be hit).
    pub degenerate_triangles: usize,
}

impl Scene {
    /// Parses and builds the scene file at `path`.
    ///
    /// # Errors
    /// A located error for anything wrong in the file or the files it names.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        Self::build(&format::parse_file(path)?)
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
        for m in &description.materials {
            let texture = match &m.texture {
                None => None,
                Some(TextureDescription::Checker { scale, colors }) => Some(Texture::Checker { scale: *scale, colors: *colors }),
                Some(TextureDescription::Bitmap { file, offset }) => {
                    let path = if file.is_absolute() { file.clone() } else { description.directory.join(file) };
                    Some(Texture::Bitmap(Arc::new(load_bitmap(&path).map_err(|e| source.error(*offset, e))?)))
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
                refraction: m.refraction.color,
                refraction_highlight: m.refraction.highlight,
                index: m.index,
                texture,
            });
        }
        let mut geometry = Geometry::default();
        let mut degenerate_triangles = 0;
        for o in &description.objects {
            let material = description.materials.iter().position(|m| m.name == o.material).expect("checked by the parser")
                as u32;
            let Placement::Static(world_from_object) = &o.placement else { unreachable!("refused by check_supported") };
            let shape = match &o.shape {
                ShapeDescription::Sphere { radius } => Shape::Sphere(Sphere {
                    center: world_from_object.transform_point(Vec3::ZERO),
                    radius: *radius,
                    world_from_object: *world_from_object,
                }),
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
                    degenerate_triangles += degenerate;
                    place_mesh(&mut mesh, world_from_object);
                    Shape::Mesh(mesh)
                }
            };
            if matches!(&shape, Shape::Mesh(m) if m.triangles.is_empty()) {
                continue;
            }
            geometry.objects.push(Object { shape, material, object_from_world: world_from_object.inverse() });
        }
        let lights = description
            .lights
            .iter()
            .map(|l| {
                let Placement::Static(world_from_light) = &l.placement else { unreachable!("refused by check_supported") };
                match l.shape {
                    LightShape::Point => {
                        Light::Point { position: world_from_light.transform_point(Vec3::ZERO), color: l.color }
                    }
                    _ => unreachable!("refused by check_supported"),
                }
            })
            .collect();
        let r = &description.render;
        Ok(Self {
            geometry,
            materials,
            lights,
            camera: Camera::new(&r.camera, r.width, r.height),
            settings: RenderSettings {
                width: r.width,
                height: r.height,
                antialiasing: r.antialiasing,
                jitter: r.jitter,
                depth: r.depth,
                threads: r.threads,
                seed: r.seed,
                background: r.background,
                accelerator: r.accelerator,
            },
            degenerate_triangles,
        })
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
    let pixels =
        image.pixels().map(|p| Vec3::new(table[p[0] as usize], table[p[1] as usize], table[p[2] as usize])).collect();
    Ok(Bitmap { width, height, pixels })
}

/// Refuses, with a located error naming it, every feature of the format that this build
/// parses but does not render (the distributed effects): never render something else.
fn check_supported(d: &SceneDescription) -> Result<(), SceneError> {
    const LATER: &str = "this build of turboray parses it but does not render the distributed effects yet";
    let s = &d.source;
    for m in &d.materials {
        for (name, b) in [("Reflection", &m.reflection), ("Refraction", &m.refraction)] {
            if b.samples > 1 && b.dispersion > 0.0 {
                return Err(s.error(
                    b.offset,
                    format!(
                        "<{name}> samples=\"{}\" dispersion=\"{}\" of material \"{}\" asks for a {} bundle: {LATER}",
                        b.samples,
                        b.dispersion,
                        m.name,
                        if name == "Reflection" { "blurry-reflection" } else { "translucency" }
                    ),
                ));
            }
        }
    }
    for o in &d.objects {
        if let Placement::Moving(m) = &o.placement {
            return Err(s.error(m.offset, format!("<Motion> (motion blur of a moving object): {LATER}")));
        }
    }
    for l in &d.lights {
        if let Placement::Moving(m) = &l.placement {
            return Err(s.error(m.offset, format!("<Motion> (a moving light): {LATER}")));
        }
        match l.shape {
            LightShape::Point => {}
            LightShape::Sphere { .. } => {
                return Err(s.error(l.offset, format!("<SphereLight> (an area light, soft shadows): {LATER}")))
            }
            LightShape::Rectangle { .. } => {
                return Err(s.error(l.offset, format!("<RectangleLight> (an area light, soft shadows): {LATER}")))
            }
        }
    }
    let r = &d.render;
    if r.raytrace5d {
        return Err(s.error(r.raytrace5d_offset, format!("raytrace5d=\"1\" (5D sampling): {LATER}")));
    }
    if let Some(x) = &r.depth_of_field {
        return Err(s.error(x.offset, format!("<DepthOfField>: {LATER}")));
    }
    if let Some(x) = &r.soft_shadows {
        return Err(s.error(x.offset, format!("<SoftShadows>: {LATER}")));
    }
    if let Some(x) = &r.blurry_reflection {
        return Err(s.error(x.offset, format!("<BlurryReflection>: {LATER}")));
    }
    if let Some(x) = &r.motion_blur {
        return Err(s.error(x.offset, format!("<MotionBlur>: {LATER}")));
    }
    Ok(())
}
