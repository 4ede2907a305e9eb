//! The RAY XML format (`docs/ray-format.md`) → [`SceneDescription`]: plain data,
//! every value checked, every element and attribute accounted for, with the byte offsets
//! that later errors (unreadable OBJ, unknown material) are reported at.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};

use super::overrides::{self, Override};
use super::xml::{self, XmlAttribute, XmlElement};
use crate::accel::AcceleratorKind;
use crate::camera::{focal_from_fov, fov_from_focal};
use crate::error::{SceneError, SourceMap};
use crate::math::RigidTransform;

/// The largest accepted image side, in pixels.
pub const MAX_IMAGE_SIDE: u32 = 65_536;
/// The largest accepted image, in pixels (2^27: a 1.5 GiB film).
pub const MAX_IMAGE_PIXELS: u64 = 1 << 27;
/// The most render threads accepted, in the file's `threads` and on the command line. A fixed
/// number, not one that depends on the machine, so that a scene file valid on one machine is
/// valid on every other: above any machine's hardware threads today (a two-socket server of
/// 2 × 192 cores with SMT has 768), and small enough to start quickly (1,000 threads take
/// 1.6 s; 100,000 were still starting after two minutes).
pub const MAX_THREADS: u32 = 1024;

/// A parsed scene file: what it says, not yet loaded (OBJ files and bitmaps are read when
/// the scene is built).
#[derive(Debug, Clone)]
pub struct SceneDescription {
    /// The file's text and name, for located errors.
    pub source: SourceMap,
    /// Directory that relative `file=` paths start from.
    pub directory: PathBuf,
    /// Metres per scene unit ([`SceneDescription::DEFAULT_UNIT`] when the file does not say).
    pub unit: f32,
    pub materials: Vec<MaterialDescription>,
    pub objects: Vec<ObjectDescription>,
    pub lights: Vec<LightDescription>,
    pub render: RenderDescription,
}

impl SceneDescription {
    /// Metres per scene unit when `<TurboRAY>` has no `unit`: one unit is 1 cm.
    pub const DEFAULT_UNIT: f32 = 0.01;
}

/// A reflected or transmitted part of a material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BundleDescription {
    pub color: Vec3,
    /// Rays in the distributed bundle (0 or 1: one exact ray).
    pub samples: u32,
    /// Edge of the square the bundle is spread over.
    pub dispersion: f32,
    /// Extra gain on light sources seen along this path.
    pub highlight: f32,
    /// Byte offset of the element (of the material when absent).
    pub offset: usize,
}

/// No bundle: black, one exact ray, no spread, no highlight (what an absent `<Reflection>` or
/// `<Refraction>` describes, and the default of each attribute of a present one).
impl Default for BundleDescription {
    fn default() -> Self {
        Self { color: Vec3::ZERO, samples: 1, dispersion: 0.0, highlight: 0.0, offset: 0 }
    }
}

/// A material: Phong terms, mirror and transmitted parts, and an optional texture.
#[derive(Debug, Clone)]
pub struct MaterialDescription {
    pub name: String,
    pub offset: usize,
    pub ambient: Vec3,
    /// `None` when the file has no `<Diffuse>` (a textured material then has Diffuse 1).
    pub diffuse: Option<Vec3>,
    pub specular: Vec3,
    pub exponent: f32,
    pub reflection: BundleDescription,
    pub refraction: BundleDescription,
    pub index: f32,
    pub texture: Option<TextureDescription>,
}

/// A `<Material>` without children: black, exponent 32, no bundles, index 1, no texture (the
/// default of every element and attribute of a material; the name and offset are the file's).
impl Default for MaterialDescription {
    fn default() -> Self {
        Self {
            name: String::new(),
            offset: 0,
            ambient: Vec3::ZERO,
            diffuse: None,
            specular: Vec3::ZERO,
            exponent: 32.0,
            reflection: BundleDescription::default(),
            refraction: BundleDescription::default(),
            index: 1.0,
            texture: None,
        }
    }
}

/// A material's texture.
#[derive(Debug, Clone, PartialEq)]
pub enum TextureDescription {
    /// Two colours alternating on a 3-D grid of cubes of edge `scale`.
    Checker { scale: f32, colors: [Vec3; 2] },
    /// An image sampled at the surface's texture coordinates.
    Bitmap { file: PathBuf, offset: usize },
}

impl TextureDescription {
    /// The cell edge of a `<Checker>` without `scale`.
    pub const DEFAULT_CHECKER_SCALE: f32 = 1.0;
}

/// A vertex of a `Triangle` or `RectangleLight`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VertexDescription {
    pub position: Vec3,
    pub normal: Option<Vec3>,
    pub uv: Option<Vec2>,
}

/// Where an object is: a fixed placement or a motion over time.
#[derive(Debug, Clone, PartialEq)]
pub enum Placement {
    Static(RigidTransform),
    Moving(MotionDescription),
}

/// `<Motion>`: keys evenly spaced from `start` to `end` (ms).
#[derive(Debug, Clone, PartialEq)]
pub struct MotionDescription {
    pub start: f32,
    pub end: f32,
    pub keys: Vec<RigidTransform>,
    pub offset: usize,
}

/// The shape of a scene object.
#[derive(Debug, Clone, PartialEq)]
pub enum ShapeDescription {
    Triangle([VertexDescription; 3]),
    Sphere { radius: f32 },
    Model { file: PathBuf },
}

/// A `Triangle`, `Sphere` or `Model`.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectDescription {
    pub shape: ShapeDescription,
    pub material: String,
    pub material_offset: usize,
    pub placement: Placement,
    pub offset: usize,
}

/// The kind of a light source.
#[derive(Debug, Clone, PartialEq)]
pub enum LightShape {
    Point,
    Sphere {
        radius: f32,
        samples: u32,
    },
    /// Corners A B C D in order.
    Rectangle {
        samples: u32,
        corners: [Vec3; 4],
    },
}

impl LightShape {
    /// Shadow rays of a `<SphereLight>` or `<RectangleLight>` without `samples`.
    pub const DEFAULT_SAMPLES: u32 = 16;
}

/// A light source.
#[derive(Debug, Clone, PartialEq)]
pub struct LightDescription {
    pub shape: LightShape,
    pub color: Vec3,
    pub placement: Placement,
    pub offset: usize,
}

/// `<Camera>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraDescription {
    pub position: Vec3,
    pub look_at: Vec3,
    pub up: Vec3,
    /// Horizontal field of view, degrees.
    pub fov: f32,
    /// Focal length in millimetres (36 mm film: [`crate::camera::FILM_HALF_WIDTH_MM`]).
    pub focal: f32,
    pub offset: usize,
}

/// The camera of a file without `<Camera>`: at (0, 0, 10) looking at the origin, up +y, a
/// field of view of 50° and the focal length that frames it; each element and attribute of a
/// `<Camera>` defaults to this camera's value.
impl Default for CameraDescription {
    fn default() -> Self {
        let fov = 50.0f32;
        Self { position: Vec3::new(0.0, 0.0, 10.0), look_at: Vec3::ZERO, up: Vec3::Y, fov, focal: focal_from_fov(fov), offset: 0 }
    }
}

/// `<DepthOfField>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthOfFieldDescription {
    pub distance: f32,
    pub samples: u32,
    pub fnumber: f32,
    pub offset: usize,
}

impl DepthOfFieldDescription {
    /// Lens rays per primary ray (nested mode) of a `<DepthOfField>` without `samples`.
    pub const DEFAULT_SAMPLES: u32 = 16;
    /// The f-number of a `<DepthOfField>` without `fnumber`.
    pub const DEFAULT_FNUMBER: f32 = 11.0;
}

/// `<SoftShadows>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftShadowsDescription {
    pub samples: u32,
    pub size: f32,
    pub probes: f32,
    pub offset: usize,
}

/// `<SoftShadows/>`: 16 shadow rays, squares of edge 1, no prediction.
impl Default for SoftShadowsDescription {
    fn default() -> Self {
        Self { samples: 16, size: 1.0, probes: 0.0, offset: 0 }
    }
}

/// `<BlurryReflection>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlurryReflectionDescription {
    pub samples: u32,
    pub dispersion: f32,
    pub offset: usize,
}

/// `<BlurryReflection/>`: 9 rays over a square of edge 0.1.
impl Default for BlurryReflectionDescription {
    fn default() -> Self {
        Self { samples: 9, dispersion: 0.1, offset: 0 }
    }
}

/// `<MotionBlur>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionBlurDescription {
    pub samples: u32,
    pub open: f32,
    pub time: f32,
    pub ramp: f32,
    pub mask: bool,
    pub offset: usize,
}

/// `<MotionBlur/>`: 16 time rays, a shutter open for no time from 0, ramps of 0.1, no mask.
impl Default for MotionBlurDescription {
    fn default() -> Self {
        Self { samples: 16, open: 0.0, time: 0.0, ramp: 0.1, mask: false, offset: 0 }
    }
}

/// `<Render>` and its children.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderDescription {
    pub width: u32,
    pub height: u32,
    pub antialiasing: bool,
    pub raytrace5d: bool,
    /// Byte offset of the `raytrace5d` attribute, when present.
    pub raytrace5d_offset: usize,
    pub samples: u32,
    pub sampler_5d: crate::sampling::Sampler5d,
    pub threads: u32,
    pub depth: u32,
    pub jitter: bool,
    pub seed: u64,
    pub camera: CameraDescription,
    pub background: Vec3,
    pub depth_of_field: Option<DepthOfFieldDescription>,
    pub soft_shadows: Option<SoftShadowsDescription>,
    pub blurry_reflection: Option<BlurryReflectionDescription>,
    pub motion_blur: Option<MotionBlurDescription>,
    pub accelerator: Option<AcceleratorKind>,
    pub offset: usize,
}

impl RenderDescription {
    /// The backend of an `<Accelerator>` without `type`.
    pub const DEFAULT_ACCELERATOR: AcceleratorKind = AcceleratorKind::KdTree;
}

/// The settings of a file without `<Render>`: 640 × 480, one ray through each pixel's centre,
/// depth 5, seed 0, the default camera, black background, no effects, no `<Accelerator>`;
/// each attribute of a `<Render>` defaults to these values.
impl Default for RenderDescription {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            antialiasing: false,
            raytrace5d: false,
            raytrace5d_offset: 0,
            samples: 16,
            sampler_5d: crate::sampling::Sampler5d::default(),
            threads: 0,
            depth: 5,
            jitter: false,
            seed: 0,
            camera: CameraDescription::default(),
            background: Vec3::ZERO,
            depth_of_field: None,
            soft_shadows: None,
            blurry_reflection: None,
            motion_blur: None,
            accelerator: None,
            offset: 0,
        }
    }
}

/// Reads and parses the scene file at `path`.
///
/// # Errors
/// `file:1:1` errors when the file cannot be read; located errors for anything that breaks
/// the format.
pub fn parse_file(path: &Path) -> Result<SceneDescription, SceneError> {
    parse_file_with(path, &[])
}

/// [`parse_file`] with command-line `overrides` applied to the file's XML before it is
/// checked ([`super::overrides`]).
///
/// # Errors
/// As [`parse_file`]; errors in an override name it instead of a line.
pub fn parse_file_with(path: &Path, overrides: &[Override]) -> Result<SceneDescription, SceneError> {
    let bytes = std::fs::read(path).map_err(|e| SceneError {
        file: path.to_path_buf(),
        line: 1,
        column: 1,
        message: format!("cannot read the scene file: {}", io_reason(&e)),
        argument: None,
    })?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let valid = e.utf8_error().valid_up_to();
        let prefix = String::from_utf8_lossy(&e.as_bytes()[..valid]).into_owned();
        SourceMap::new(path, &prefix).error(valid, "the file is not valid UTF-8 text")
    })?;
    parse_str_with(&text, path, overrides)
}

/// The reason of an I/O error, without Rust's "(os error N)" suffix.
#[must_use]
pub fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        _ => {
            let s = e.to_string();
            s.split(" (os error").next().unwrap_or(&s).to_owned()
        }
    }
}

/// Parses scene text; `path` names it in errors and anchors relative paths.
///
/// # Errors
/// Located errors for anything that breaks the format.
pub fn parse_str(text: &str, path: &Path) -> Result<SceneDescription, SceneError> {
    parse_str_with(text, path, &[])
}

/// [`parse_str`] with command-line `overrides` applied to the XML before it is checked: every
/// value an override sets is checked, and defaults, as if the file said it.
///
/// # Errors
/// As [`parse_str`]; errors in an override name it instead of a line.
pub fn parse_str_with(text: &str, path: &Path, overrides: &[Override]) -> Result<SceneDescription, SceneError> {
    let source = SourceMap::new(path, text).with_arguments(overrides.iter().map(Override::shown).collect());
    let mut root = xml::parse(text, &source)?;
    overrides::apply(&mut root, overrides, &source)?;
    let parser = Parser { source: &source };
    let directory = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parser.document(&root, directory)
}

struct Parser<'s> {
    source: &'s SourceMap,
}

/// The children a `<Render>` may have.
pub(super) const RENDER_CHILDREN: &[&str] =
    &["DepthOfField", "Camera", "Background", "SoftShadows", "BlurryReflection", "MotionBlur", "Accelerator"];
/// The children a `<Camera>` may have.
pub(super) const CAMERA_CHILDREN: &[&str] = &["Position", "LookAt", "Up", "Lens"];
/// The children a `<Material>` may have.
pub(super) const MATERIAL_CHILDREN: &[&str] = &["Ambient", "Diffuse", "Specular", "Reflection", "Refraction", "Checker", "Bitmap"];

const COLOR: &[&str] = &["r", "g", "b"];
const XYZ: &[&str] = &["x", "y", "z"];
const TRANSFORMS: &[&str] = &["Translate", "RotateX", "RotateY", "RotateZ"];

impl Parser<'_> {
    fn err(&self, offset: usize, message: impl Into<String>) -> SceneError {
        self.source.error(offset, message)
    }

    fn attributes(&self, e: &XmlElement, allowed: &[&str]) -> Result<(), SceneError> {
        for a in &e.attributes {
            if !allowed.contains(&a.name.as_str()) {
                let expected =
                    if allowed.is_empty() { "it takes no attributes".to_owned() } else { format!("expected: {}", allowed.join(", ")) };
                return Err(self.err(a.offset, format!("<{}> has no attribute \"{}\" ({expected})", e.name, a.name)));
            }
        }
        Ok(())
    }

    fn children<'e>(&self, e: &'e XmlElement, allowed: &[&str]) -> Result<&'e [XmlElement], SceneError> {
        for c in &e.children {
            if !allowed.contains(&c.name.as_str()) {
                let expected =
                    if allowed.is_empty() { "it has no child elements".to_owned() } else { format!("expected: {}", allowed.join(", ")) };
                return Err(self.err(c.offset, format!("<{}> cannot contain <{}> ({expected})", e.name, c.name)));
            }
        }
        Ok(&e.children)
    }

    /// At most one child named `name`.
    fn single<'e>(&self, e: &'e XmlElement, name: &str) -> Result<Option<&'e XmlElement>, SceneError> {
        let mut found = e.children.iter().filter(|c| c.name == name);
        let first = found.next();
        if let Some(second) = found.next() {
            return Err(self.err(second.offset, format!("<{}> may contain only one <{name}>", e.name)));
        }
        Ok(first)
    }

    fn attribute<'e>(e: &'e XmlElement, name: &str) -> Option<&'e XmlAttribute> {
        e.attributes.iter().find(|a| a.name == name)
    }

    /// The value of attribute `name` as written in the file (`value` when it is absent), for
    /// messages that quote it.
    fn shown(e: &XmlElement, name: &str, value: f32) -> String {
        Self::attribute(e, name).map_or_else(|| value.to_string(), |a| a.value.clone())
    }

    /// Where a message about attribute `name` of `e` points: at the attribute's name, or at
    /// the element's `<` when the attribute is absent.
    fn location(e: &XmlElement, name: &str) -> usize {
        Self::attribute(e, name).map_or(e.offset, |a| a.offset)
    }

    /// `value` (attribute `name` of `e`, or its default when absent) if `acceptable`; otherwise
    /// the error `<E> name="VALUE AS WRITTEN": expected` at [`Self::location`]. Every value
    /// outside its range is explained this way.
    fn accept(&self, e: &XmlElement, name: &str, value: f32, acceptable: bool, expected: &str) -> Result<f32, SceneError> {
        if acceptable {
            return Ok(value);
        }
        Err(self.err(Self::location(e, name), format!("<{}> {name}=\"{}\": {expected}", e.name, Self::shown(e, name, value))))
    }

    /// The error `<E> name="VALUE": problem` about the attribute `a` of `e` as written, at its
    /// name.
    fn invalid(&self, e: &XmlElement, a: &XmlAttribute, problem: &str) -> SceneError {
        self.err(a.offset, format!("<{}> {}=\"{}\": {problem}", e.name, a.name, a.value))
    }

    /// The error for a required attribute `name` that `e` lacks, at the element.
    fn missing(&self, e: &XmlElement, name: &str) -> SceneError {
        self.err(e.offset, format!("<{}> needs the attribute \"{name}\"", e.name))
    }

    fn float(&self, e: &XmlElement, name: &str, default: f32) -> Result<f32, SceneError> {
        match Self::attribute(e, name) {
            None => Ok(default),
            Some(a) => self.parse_float(e, a),
        }
    }

    /// Attribute `name` of `e` (`default` when absent) if `acceptable`, else the error of
    /// [`Self::accept`].
    fn float_where(
        &self,
        e: &XmlElement,
        name: &str,
        default: f32,
        acceptable: impl Fn(f32) -> bool,
        expected: &str,
    ) -> Result<f32, SceneError> {
        let value = self.float(e, name, default)?;
        self.accept(e, name, value, acceptable(value), expected)
    }

    /// A finite number (never NaN: the range checks compare with plain `<`, `<=`).
    fn parse_float(&self, e: &XmlElement, a: &XmlAttribute) -> Result<f32, SceneError> {
        let v = a.value.trim();
        let parsed: Result<f64, _> = v.parse();
        match parsed {
            Ok(x) if x.is_finite() && (x as f32).is_finite() => Ok(x as f32),
            Ok(x) if x.is_finite() => Err(self.invalid(e, a, "the number is too large (at most about ±3.4e38)")),
            Ok(_) => Err(self.invalid(e, a, "expected a finite number (NaN and infinities are not allowed)")),
            Err(_) => Err(self.invalid(e, a, "expected a number")),
        }
    }

    fn required_float(&self, e: &XmlElement, name: &str) -> Result<f32, SceneError> {
        match Self::attribute(e, name) {
            None => Err(self.missing(e, name)),
            Some(a) => self.parse_float(e, a),
        }
    }

    fn non_negative(&self, e: &XmlElement, name: &str, default: f32) -> Result<f32, SceneError> {
        self.float_where(e, name, default, |v| v >= 0.0, "expected a number ≥ 0")
    }

    fn integer(&self, e: &XmlElement, name: &str, default: u64, max: u64) -> Result<u64, SceneError> {
        let Some(a) = Self::attribute(e, name) else { return Ok(default) };
        let v = a.value.trim();
        match v.parse::<u64>() {
            Ok(x) if x <= max => Ok(x),
            Ok(_) => Err(self.invalid(e, a, &format!("expected an integer at most {max}"))),
            Err(error) if *error.kind() == std::num::IntErrorKind::PosOverflow => {
                Err(self.invalid(e, a, &format!("expected an integer at most {max}")))
            }
            Err(_) => {
                let what = if v.starts_with('-') { "expected a non-negative integer" } else { "expected an integer" };
                Err(self.invalid(e, a, what))
            }
        }
    }

    /// `width` or `height` of `<Render>`: 1 to [`MAX_IMAGE_SIDE`] pixels.
    fn image_side(&self, e: &XmlElement, name: &str, default: u32) -> Result<u32, SceneError> {
        let Some(a) = Self::attribute(e, name) else { return Ok(default) };
        let too_large = || self.invalid(e, a, &format!("at most {MAX_IMAGE_SIDE} pixels per side"));
        match a.value.trim().parse::<u64>() {
            Ok(0) => Err(self.invalid(e, a, "the image needs at least one pixel")),
            Ok(x) if x > u64::from(MAX_IMAGE_SIDE) => Err(too_large()),
            Ok(x) => Ok(x as u32),
            Err(error) if *error.kind() == std::num::IntErrorKind::PosOverflow => Err(too_large()),
            // Not an integer: the generic message.
            Err(_) => self.count(e, name, default),
        }
    }

    fn count(&self, e: &XmlElement, name: &str, default: u32) -> Result<u32, SceneError> {
        Ok(self.integer(e, name, u64::from(default), u64::from(u32::MAX))? as u32)
    }

    fn flag(&self, e: &XmlElement, name: &str, default: bool) -> Result<bool, SceneError> {
        match Self::attribute(e, name) {
            None => Ok(default),
            Some(a) => match a.value.trim() {
                "0" => Ok(false),
                "1" => Ok(true),
                _ => Err(self.invalid(e, a, "expected 0 or 1")),
            },
        }
    }

    fn string<'e>(&self, e: &'e XmlElement, name: &str) -> Result<&'e XmlAttribute, SceneError> {
        match Self::attribute(e, name) {
            Some(a) if !a.value.trim().is_empty() => Ok(a),
            Some(a) => Err(self.err(a.offset, format!("<{}> {name}=\"\": expected a non-empty value", e.name))),
            None => Err(self.missing(e, name)),
        }
    }

    fn color(&self, e: &XmlElement) -> Result<Vec3, SceneError> {
        self.attributes(e, COLOR)?;
        self.children(e, &[])?;
        self.rgb(e)
    }

    /// The `r g b` attributes of `e`, each 0 when absent (the caller checks the other
    /// attributes).
    fn rgb(&self, e: &XmlElement) -> Result<Vec3, SceneError> {
        Ok(Vec3::new(self.float(e, "r", 0.0)?, self.float(e, "g", 0.0)?, self.float(e, "b", 0.0)?))
    }

    fn vector(&self, e: &XmlElement, default: Vec3) -> Result<Vec3, SceneError> {
        self.attributes(e, XYZ)?;
        self.children(e, &[])?;
        Ok(Vec3::new(self.float(e, "x", default.x)?, self.float(e, "y", default.y)?, self.float(e, "z", default.z)?))
    }

    fn document(&self, root: &XmlElement, directory: PathBuf) -> Result<SceneDescription, SceneError> {
        if root.name != "TurboRAY" {
            return Err(self.err(root.offset, format!("the root element is <{}>; expected <TurboRAY>", root.name)));
        }
        self.attributes(root, &["unit"])?;
        let unit =
            self.float_where(root, "unit", SceneDescription::DEFAULT_UNIT, |u| u > 0.0, "expected metres per scene unit, a number > 0")?;
        self.children(root, &["Materials", "Scene", "Render"])?;
        let mut materials = Vec::new();
        if let Some(m) = self.single(root, "Materials")? {
            self.attributes(m, &[])?;
            for child in self.children(m, &["Material"])? {
                let material = self.material(child)?;
                if let Some(previous) = materials.iter().find(|p: &&MaterialDescription| p.name == material.name) {
                    let (line, column) = self.source.line_column(previous.offset);
                    return Err(self.err(
                        child.offset,
                        format!("a second material named \"{}\" (the first is at line {line}, column {column})", material.name),
                    ));
                }
                materials.push(material);
            }
        }
        let scene = self.single(root, "Scene")?.ok_or_else(|| self.err(root.offset, "<TurboRAY> needs a <Scene> element"))?;
        self.attributes(scene, &[])?;
        let mut objects = Vec::new();
        let mut lights = Vec::new();
        for child in self.children(scene, &["Triangle", "Sphere", "Model", "PointLight", "SphereLight", "RectangleLight"])? {
            match child.name.as_str() {
                "Triangle" | "Sphere" | "Model" => objects.push(self.object(child, &directory)?),
                _ => lights.push(self.light(child)?),
            }
        }
        for object in &objects {
            if !materials.iter().any(|m| m.name == object.material) {
                let known = if materials.is_empty() {
                    "the file defines no materials".to_owned()
                } else {
                    format!("known: {}", materials.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", "))
                };
                return Err(self.err(object.material_offset, format!("unknown material \"{}\" ({known})", object.material)));
            }
        }
        let render = match self.single(root, "Render")? {
            Some(r) => self.render(r)?,
            None => RenderDescription::default(),
        };
        Ok(SceneDescription { source: self.source.clone(), directory, unit, materials, objects, lights, render })
    }

    fn material(&self, e: &XmlElement) -> Result<MaterialDescription, SceneError> {
        self.attributes(e, &["name"])?;
        let name = self.string(e, "name")?.value.trim().to_owned();
        self.children(e, MATERIAL_CHILDREN)?;
        for &n in MATERIAL_CHILDREN {
            self.single(e, n)?;
        }
        let defaults = MaterialDescription::default();
        let ambient = self.single(e, "Ambient")?.map(|c| self.color(c)).transpose()?.unwrap_or(defaults.ambient);
        let diffuse = self.single(e, "Diffuse")?.map(|c| self.color(c)).transpose()?;
        let (specular, exponent) = match self.single(e, "Specular")? {
            Some(s) => {
                self.attributes(s, &["r", "g", "b", "exponent"])?;
                self.children(s, &[])?;
                (self.rgb(s)?, self.non_negative(s, "exponent", defaults.exponent)?)
            }
            None => (defaults.specular, defaults.exponent),
        };
        let bundle = |el: Option<&XmlElement>, extra: &[&str]| -> Result<BundleDescription, SceneError> {
            let absent = BundleDescription { offset: e.offset, ..BundleDescription::default() };
            let Some(b) = el else { return Ok(absent) };
            let mut allowed = vec!["r", "g", "b", "samples", "dispersion", "highlight"];
            allowed.extend_from_slice(extra);
            self.attributes(b, &allowed)?;
            self.children(b, &[])?;
            Ok(BundleDescription {
                color: self.rgb(b)?,
                samples: self.count(b, "samples", absent.samples)?,
                dispersion: self.non_negative(b, "dispersion", absent.dispersion)?,
                highlight: self.non_negative(b, "highlight", absent.highlight)?,
                offset: b.offset,
            })
        };
        let reflection = bundle(self.single(e, "Reflection")?, &[])?;
        let refraction_element = self.single(e, "Refraction")?;
        let refraction = bundle(refraction_element, &["index"])?;
        let index = match refraction_element {
            Some(r) => self.float_where(r, "index", defaults.index, |i| i > 0.0, "expected an index of refraction > 0")?,
            None => defaults.index,
        };
        let checker = self.single(e, "Checker")?;
        let bitmap = self.single(e, "Bitmap")?;
        if let (Some(_), Some(b)) = (checker, bitmap) {
            return Err(self.err(b.offset, "a material may hold only one texture (<Checker> or <Bitmap>)"));
        }
        let texture = if let Some(c) = checker {
            self.attributes(c, &["scale"])?;
            let colors = self.children(c, &["Color"])?;
            let scale = self.float_where(c, "scale", TextureDescription::DEFAULT_CHECKER_SCALE, |x| x > 0.0, "expected a cell edge > 0")?;
            if colors.len() != 2 {
                return Err(self.err(c.offset, format!("<Checker> needs exactly 2 <Color> elements, found {}", colors.len())));
            }
            Some(TextureDescription::Checker { scale, colors: [self.color(&colors[0])?, self.color(&colors[1])?] })
        } else if let Some(b) = bitmap {
            self.attributes(b, &["file"])?;
            self.children(b, &[])?;
            let file = self.string(b, "file")?;
            Some(TextureDescription::Bitmap { file: PathBuf::from(file.value.trim()), offset: file.offset })
        } else {
            None
        };
        Ok(MaterialDescription { name, offset: e.offset, ambient, diffuse, specular, exponent, reflection, refraction, index, texture })
    }

    fn transform(&self, e: &XmlElement) -> Result<RigidTransform, SceneError> {
        if e.name == "Translate" {
            return Ok(RigidTransform::translation(self.vector(e, Vec3::ZERO)?));
        }
        self.attributes(e, &["angle"])?;
        self.children(e, &[])?;
        let angle = self.float(e, "angle", 0.0)?;
        let axis = match e.name.as_str() {
            "RotateX" => 0,
            "RotateY" => 1,
            _ => 2,
        };
        Ok(RigidTransform::rotation_about_axis(axis, angle))
    }

    /// The placement of an object from its transform children (or its `<Motion>`); the
    /// other children are checked by the caller.
    fn placement(&self, e: &XmlElement) -> Result<Placement, SceneError> {
        let motion = self.single(e, "Motion")?;
        let transforms: Vec<&XmlElement> = e.children.iter().filter(|c| TRANSFORMS.contains(&c.name.as_str())).collect();
        if let Some(m) = motion {
            if let Some(t) = transforms.first() {
                return Err(
                    self.err(t.offset, format!("<{}> has a <Motion>: its transforms belong inside the motion's <Key> elements", e.name))
                );
            }
            self.attributes(m, &["start", "end"])?;
            let start = self.float(m, "start", 0.0)?;
            let end = self.float(m, "end", 0.0)?;
            if end < start {
                let (end, start) = (Self::shown(m, "end", end), Self::shown(m, "start", start));
                return Err(self.err(Self::location(m, "end"), format!("<Motion> end=\"{end}\" is before start=\"{start}\"")));
            }
            let mut keys = Vec::new();
            for key in self.children(m, &["Key"])? {
                self.attributes(key, &[])?;
                let mut placement = RigidTransform::IDENTITY;
                for t in self.children(key, TRANSFORMS)? {
                    placement = self.transform(t)?.after(&placement);
                }
                keys.push(placement);
            }
            if keys.is_empty() {
                return Err(self.err(m.offset, "<Motion> has no <Key>: expected at least one key"));
            }
            return Ok(Placement::Moving(MotionDescription { start, end, keys, offset: m.offset }));
        }
        let mut placement = RigidTransform::IDENTITY;
        for t in transforms {
            placement = self.transform(t)?.after(&placement);
        }
        Ok(Placement::Static(placement))
    }

    fn vertex(&self, e: &XmlElement, with_shading: bool) -> Result<VertexDescription, SceneError> {
        let allowed: &[&str] = if with_shading { &["x", "y", "z", "nx", "ny", "nz", "u", "v"] } else { XYZ };
        self.attributes(e, allowed)?;
        self.children(e, &[])?;
        let position = Vec3::new(self.float(e, "x", 0.0)?, self.float(e, "y", 0.0)?, self.float(e, "z", 0.0)?);
        let has = |n: &str| Self::attribute(e, n).is_some();
        let normal = if has("nx") || has("ny") || has("nz") {
            for n in ["nx", "ny", "nz"] {
                if !has(n) {
                    return Err(self.err(e.offset, format!("<Vertex> has a normal but no \"{n}\": give all of nx, ny, nz")));
                }
            }
            let n = Vec3::new(self.float(e, "nx", 0.0)?, self.float(e, "ny", 0.0)?, self.float(e, "nz", 0.0)?);
            if n.length_squared() == 0.0 {
                return Err(self.err(e.offset, "<Vertex> normal (0, 0, 0) has no direction"));
            }
            Some(n.normalize())
        } else {
            None
        };
        let uv = if has("u") || has("v") {
            for n in ["u", "v"] {
                if !has(n) {
                    return Err(self.err(e.offset, format!("<Vertex> has texture coordinates but no \"{n}\": give both u and v")));
                }
            }
            Some(Vec2::new(self.float(e, "u", 0.0)?, self.float(e, "v", 0.0)?))
        } else {
            None
        };
        Ok(VertexDescription { position, normal, uv })
    }

    fn object(&self, e: &XmlElement, directory: &Path) -> Result<ObjectDescription, SceneError> {
        let (shape, placement) = match e.name.as_str() {
            "Triangle" => {
                self.attributes(e, &["material"])?;
                let children = self.children(e, &["Vertex", "Motion"])?;
                let vertices: Vec<&XmlElement> = children.iter().filter(|c| c.name == "Vertex").collect();
                if vertices.len() != 3 {
                    return Err(self.err(e.offset, format!("<Triangle> needs exactly 3 <Vertex> elements, found {}", vertices.len())));
                }
                let v = [self.vertex(vertices[0], true)?, self.vertex(vertices[1], true)?, self.vertex(vertices[2], true)?];
                let normals = v.iter().filter(|x| x.normal.is_some()).count();
                if normals != 0 && normals != 3 {
                    return Err(self.err(e.offset, "<Triangle>: either all three vertices have normals (nx ny nz) or none"));
                }
                let uvs = v.iter().filter(|x| x.uv.is_some()).count();
                if uvs != 0 && uvs != 3 {
                    return Err(self.err(e.offset, "<Triangle>: either all three vertices have texture coordinates (u v) or none"));
                }
                (ShapeDescription::Triangle(v), self.placement(e)?)
            }
            "Sphere" => {
                self.attributes(e, &["radius", "material"])?;
                let mut allowed = TRANSFORMS.to_vec();
                allowed.push("Motion");
                self.children(e, &allowed)?;
                let radius = self.required_float(e, "radius")?;
                let radius = self.accept(e, "radius", radius, radius >= 0.0, "expected a radius ≥ 0")?;
                (ShapeDescription::Sphere { radius }, self.placement(e)?)
            }
            _ => {
                self.attributes(e, &["file", "material"])?;
                let mut allowed = TRANSFORMS.to_vec();
                allowed.push("Motion");
                self.children(e, &allowed)?;
                let file = self.string(e, "file")?;
                let path = PathBuf::from(file.value.trim());
                let path = if path.is_absolute() { path } else { directory.join(path) };
                (ShapeDescription::Model { file: path }, self.placement(e)?)
            }
        };
        let material = self.string(e, "material")?;
        Ok(ObjectDescription {
            shape,
            material: material.value.trim().to_owned(),
            material_offset: material.offset,
            placement,
            offset: e.offset,
        })
    }

    fn light(&self, e: &XmlElement) -> Result<LightDescription, SceneError> {
        let mut movable = TRANSFORMS.to_vec();
        movable.extend(["Motion", "Color"]);
        let (shape, placement) = match e.name.as_str() {
            "PointLight" => {
                self.attributes(e, &[])?;
                self.children(e, &movable)?;
                (LightShape::Point, self.placement(e)?)
            }
            "SphereLight" => {
                self.attributes(e, &["radius", "samples"])?;
                self.children(e, &movable)?;
                let radius = self.required_float(e, "radius")?;
                let radius = self.accept(e, "radius", radius, radius >= 0.0, "expected a radius ≥ 0")?;
                (LightShape::Sphere { radius, samples: self.count(e, "samples", LightShape::DEFAULT_SAMPLES)? }, self.placement(e)?)
            }
            _ => {
                self.attributes(e, &["samples"])?;
                let children = self.children(e, &["Vertex", "Color"])?;
                let vertices: Vec<&XmlElement> = children.iter().filter(|c| c.name == "Vertex").collect();
                if vertices.len() != 4 {
                    return Err(self
                        .err(e.offset, format!("<RectangleLight> needs exactly 4 <Vertex> elements (A B C D), found {}", vertices.len())));
                }
                let mut corners = [Vec3::ZERO; 4];
                for (corner, v) in corners.iter_mut().zip(&vertices) {
                    *corner = self.vertex(v, false)?.position;
                }
                // In f64: the products of f32 coordinates neither overflow nor lose the test.
                let [a, b, c, d] = corners.map(|v| v.as_dvec3());
                let scale = (b - a).length().max((d - a).length()).max((c - a).length());
                let parallelogram_error = (a + c - b - d).length();
                let plane_normal = (b - a).cross(d - a);
                let spans_area = scale > 0.0 && plane_normal.length() > 1e-6 * scale * scale;
                if !spans_area {
                    return Err(self.err(e.offset, "<RectangleLight>: the vertices A B C D span no area"));
                }
                if parallelogram_error > 1e-4 * scale {
                    return Err(self.err(
                        e.offset,
                        format!(
                            "<RectangleLight>: A B C D is not a planar parallelogram (A + C − B − D is {parallelogram_error:.4} long, more than 1e-4 of the light's size); give the vertices in order around the rectangle"
                        ),
                    ));
                }
                (
                    LightShape::Rectangle { samples: self.count(e, "samples", LightShape::DEFAULT_SAMPLES)?, corners },
                    Placement::Static(RigidTransform::IDENTITY),
                )
            }
        };
        let color = match self.single(e, "Color")? {
            Some(c) => self.color(c)?,
            None => return Err(self.err(e.offset, format!("<{}> needs a <Color> element", e.name))),
        };
        Ok(LightDescription { shape, color, placement, offset: e.offset })
    }

    fn render(&self, e: &XmlElement) -> Result<RenderDescription, SceneError> {
        self.attributes(e, &["width", "height", "aa", "raytrace5d", "samples", "sampler", "threads", "depth", "jitter", "seed"])?;
        self.children(e, RENDER_CHILDREN)?;
        for &n in RENDER_CHILDREN {
            self.single(e, n)?;
        }
        let mut r = RenderDescription { offset: e.offset, ..RenderDescription::default() };
        r.width = self.image_side(e, "width", r.width)?;
        r.height = self.image_side(e, "height", r.height)?;
        if u64::from(r.width) * u64::from(r.height) > MAX_IMAGE_PIXELS {
            return Err(self.err(
                e.offset,
                format!(
                    "<Render> {}×{} is {} pixels: at most {MAX_IMAGE_PIXELS} pixels fit in memory",
                    r.width,
                    r.height,
                    u64::from(r.width) * u64::from(r.height)
                ),
            ));
        }
        r.antialiasing = self.flag(e, "aa", r.antialiasing)?;
        r.raytrace5d = self.flag(e, "raytrace5d", r.raytrace5d)?;
        r.raytrace5d_offset = Self::location(e, "raytrace5d");
        r.samples = self.count(e, "samples", r.samples)?;
        if let Some(a) = Self::attribute(e, "sampler") {
            use crate::sampling::Sampler5d;
            r.sampler_5d = Sampler5d::from_name(a.value.trim()).ok_or_else(|| {
                let names = Sampler5d::ALL.iter().map(|s| s.name().to_owned()).collect();
                self.invalid(e, a, &format!("expected {}", crate::error::sentence(names)))
            })?;
        }
        let threads = self.integer(e, "threads", u64::from(r.threads), u64::MAX)?;
        r.threads = match u32::try_from(threads) {
            Ok(n) if n <= MAX_THREADS => n,
            _ => {
                let a = Self::attribute(e, "threads").expect("the default is within the bound");
                return Err(self.invalid(e, a, &format!("at most {MAX_THREADS} threads (0 = all cores)")));
            }
        };
        r.depth = self.count(e, "depth", r.depth)?;
        r.jitter = self.flag(e, "jitter", r.jitter)?;
        r.seed = self.integer(e, "seed", r.seed, u64::MAX)?;
        if let Some(c) = self.single(e, "Camera")? {
            r.camera = self.camera(c)?;
        }
        if let Some(b) = self.single(e, "Background")? {
            r.background = self.color(b)?;
        }
        if let Some(d) = self.single(e, "DepthOfField")? {
            self.attributes(d, &["distance", "samples", "fnumber"])?;
            self.children(d, &[])?;
            let distance = self.required_float(d, "distance")?;
            let distance = self.accept(d, "distance", distance, distance > 0.0, "expected a focus distance > 0")?;
            let fnumber =
                self.float_where(d, "fnumber", DepthOfFieldDescription::DEFAULT_FNUMBER, |n| n > 0.0, "expected an f-number > 0")?;
            let samples = self.count(d, "samples", DepthOfFieldDescription::DEFAULT_SAMPLES)?;
            r.depth_of_field = Some(DepthOfFieldDescription { distance, samples, fnumber, offset: d.offset });
        }
        if let Some(s) = self.single(e, "SoftShadows")? {
            self.attributes(s, &["samples", "size", "probes"])?;
            self.children(s, &[])?;
            let defaults = SoftShadowsDescription::default();
            let probes = self.non_negative(s, "probes", defaults.probes)?;
            let probes = self.accept(s, "probes", probes, probes <= 1.0, "expected a fraction in [0, 1]")?;
            r.soft_shadows = Some(SoftShadowsDescription {
                samples: self.count(s, "samples", defaults.samples)?,
                size: self.non_negative(s, "size", defaults.size)?,
                probes,
                offset: s.offset,
            });
        }
        if let Some(b) = self.single(e, "BlurryReflection")? {
            self.attributes(b, &["samples", "dispersion"])?;
            self.children(b, &[])?;
            let defaults = BlurryReflectionDescription::default();
            r.blurry_reflection = Some(BlurryReflectionDescription {
                samples: self.count(b, "samples", defaults.samples)?,
                dispersion: self.non_negative(b, "dispersion", defaults.dispersion)?,
                offset: b.offset,
            });
        }
        if let Some(m) = self.single(e, "MotionBlur")? {
            self.attributes(m, &["samples", "open", "time", "ramp", "mask"])?;
            self.children(m, &[])?;
            let defaults = MotionBlurDescription::default();
            let ramp = self.non_negative(m, "ramp", defaults.ramp)?;
            let ramp =
                self.accept(m, "ramp", ramp, ramp <= 0.5, "expected a fraction in [0, 0.5] (opening and closing take 2·ramp of the time)")?;
            r.motion_blur = Some(MotionBlurDescription {
                samples: self.count(m, "samples", defaults.samples)?,
                open: self.float(m, "open", defaults.open)?,
                time: self.non_negative(m, "time", defaults.time)?,
                ramp,
                mask: self.flag(m, "mask", defaults.mask)?,
                offset: m.offset,
            });
        }
        if let Some(a) = self.single(e, "Accelerator")? {
            self.attributes(a, &["type"])?;
            self.children(a, &[])?;
            r.accelerator = Some(match Self::attribute(a, "type") {
                None => RenderDescription::DEFAULT_ACCELERATOR,
                Some(t) => AcceleratorKind::from_name(t.value.trim())
                    .ok_or_else(|| self.invalid(a, t, &format!("expected {}", AcceleratorKind::names_sentence())))?,
            });
        }
        Ok(r)
    }

    fn camera(&self, e: &XmlElement) -> Result<CameraDescription, SceneError> {
        self.attributes(e, &[])?;
        self.children(e, CAMERA_CHILDREN)?;
        for &n in CAMERA_CHILDREN {
            self.single(e, n)?;
        }
        let mut c = CameraDescription { offset: e.offset, ..CameraDescription::default() };
        if let Some(p) = self.single(e, "Position")? {
            c.position = self.vector(p, c.position)?;
        }
        if let Some(p) = self.single(e, "LookAt")? {
            c.look_at = self.vector(p, c.look_at)?;
        }
        if let Some(p) = self.single(e, "Up")? {
            c.up = self.vector(p, c.up)?;
        }
        if let Some(l) = self.single(e, "Lens")? {
            self.attributes(l, &["fov", "focal"])?;
            self.children(l, &[])?;
            // `c.fov` is still the default camera's.
            let fov = self.float_where(
                l,
                "fov",
                c.fov,
                |f| f > 0.0 && f < 180.0,
                "expected a field of view greater than 0 and less than 180 degrees",
            )?;
            c.fov = fov;
            c.focal = self.float_where(l, "focal", focal_from_fov(fov), |f| f > 0.0, "expected a focal length > 0 (millimetres)")?;
            // A lens given only by its focal length frames like that lens on 36 mm film.
            if Self::attribute(l, "fov").is_none() && Self::attribute(l, "focal").is_some() {
                c.fov = fov_from_focal(c.focal);
            }
        }
        let forward = c.look_at - c.position;
        if forward.length_squared() == 0.0 {
            return Err(self.err(e.offset, "<Camera>: Position and LookAt are the same point, so the camera looks nowhere"));
        }
        if forward.cross(c.up).length_squared() <= 1e-12 * forward.length_squared() * c.up.length_squared() {
            return Err(self.err(e.offset, "<Camera>: Up is parallel to the viewing direction (or zero), so the image has no up"));
        }
        Ok(c)
    }
}
