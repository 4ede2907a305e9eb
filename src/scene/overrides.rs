//! Command-line overrides of a scene file: `--set KEY=VALUE`, like Mitsuba's `-D`.
//!
//! A key names an attribute of the render settings or of a named material:
//!
//! - `ELEMENT(.ELEMENT)*.attribute` for the render settings. The first element is `Render` or
//!   any element inside it (`Camera`, `Lens`, `SoftShadows`, …: each name occurs once in the
//!   `<Render>` tree, so `Lens.fov` means `Render.Camera.Lens.fov`); each further element is a
//!   child of the one before.
//! - `Material[NAME](.ELEMENT)*.attribute` for the `<Material name="NAME">` of `<Materials>`
//!   (`Material[felt].Reflection.dispersion`, `Material[felt].Checker.scale`).
//!
//! An override edits the parsed XML tree before [`super::format`] checks it, so its value is
//! checked, and everything it leaves out defaulted, exactly as if the file said it: an element
//! the file lacks is created (empty, where the format puts it), an attribute is added or its
//! value replaced. Overrides apply in order (a later one of the same key wins). The attribute's
//! name is checked by the parser too (`<Lens> has no attribute "fstop" (expected: fov,
//! focal)`); element names and material names are checked here, with the list of what is
//! expected. Errors name the argument (`--set KEY=VALUE: …`), not a line of the file.
//!
//! Not addressable: elements that may occur more than once (a `<Checker>`'s two `<Color>`s),
//! the scene's objects and lights, and `<TurboRAY unit>`.

use super::format::{CAMERA_CHILDREN, MATERIAL_CHILDREN, RENDER_CHILDREN};
use super::xml::{XmlAttribute, XmlElement};
use crate::error::{SceneError, SourceMap};

/// One `--set KEY=VALUE`, its key's syntax and element names checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Override {
    /// The argument as given: `KEY=VALUE`.
    argument: String,
    /// `None`: the render settings; `Some(name)`: the material `name`.
    material: Option<String>,
    /// The elements from `<Render>` or the `<Material>` (exclusive) to the one holding the
    /// attribute (inclusive).
    path: Vec<&'static str>,
    attribute: String,
    value: String,
}

/// The addressable children of an element of the render settings or of a material.
fn children_of(element: &str) -> &'static [&'static str] {
    match element {
        "Render" => RENDER_CHILDREN,
        "Camera" => CAMERA_CHILDREN,
        "Material" => MATERIAL_CHILDREN,
        _ => &[],
    }
}

/// The elements from `<Render>` (exclusive) to the element `name` (inclusive), if it is in
/// the `<Render>` tree.
fn path_in_render(name: &str) -> Option<Vec<&'static str>> {
    fn search(from: &'static str, name: &str, path: &mut Vec<&'static str>) -> bool {
        for &child in children_of(from) {
            path.push(child);
            if child == name || search(child, name, path) {
                return true;
            }
            path.pop();
        }
        false
    }
    let mut path = Vec::new();
    (name == "Render" || search("Render", name, &mut path)).then_some(path)
}

/// Every element a render-settings key may start with, `Render` first.
fn render_elements() -> Vec<&'static str> {
    fn walk(from: &'static str, out: &mut Vec<&'static str>) {
        for &child in children_of(from) {
            out.push(child);
            walk(child, out);
        }
    }
    let mut out = vec!["Render"];
    walk("Render", &mut out);
    out
}

impl Override {
    /// Checks the syntax of `argument` (`KEY=VALUE`) and the element names of its key.
    ///
    /// # Errors
    /// `--set ARGUMENT: reason` when there is no `=`, the key names no attribute, an element
    /// is not where the key puts it (with the list of what is expected there), or a material
    /// name is empty or unclosed.
    pub fn parse(argument: &str) -> Result<Self, String> {
        let fail = |reason: String| format!("--set {argument}: {reason}");
        let syntax = "a key is ELEMENT.attribute (e.g. Render.width, Lens.fov) or Material[NAME].ELEMENT.attribute";
        let Some((key, value)) = argument.split_once('=') else {
            return Err(fail(format!("expected KEY=VALUE ({syntax})")));
        };
        let key = key.trim();
        let (material, from, rest) = if let Some(after) = key.strip_prefix("Material[") {
            let Some((name, rest)) = after.split_once(']') else {
                return Err(fail("Material[ is not closed by ]".into()));
            };
            let name = name.trim();
            if name.is_empty() {
                return Err(fail("Material[] names no material".into()));
            }
            let rest = match rest.strip_prefix('.') {
                Some(rest) => rest,
                None if rest.is_empty() => return Err(fail(format!("Material[{name}] names no attribute ({syntax})"))),
                None => return Err(fail(format!("expected '.' after Material[{name}], found \"{rest}\""))),
            };
            (Some(name.to_owned()), "Material", rest.split('.').collect::<Vec<_>>())
        } else {
            (None, "Render", key.split('.').collect::<Vec<_>>())
        };
        let (attribute, elements) = rest.split_last().expect("split yields at least one part");
        if attribute.is_empty() {
            return Err(fail(format!("\"{key}\" names no attribute ({syntax})")));
        }
        let mut path = Vec::new();
        let mut steps = elements.iter();
        let mut at = from;
        if material.is_none() {
            let Some(first) = steps.next() else {
                return Err(fail(format!("\"{key}\" names no element ({syntax})")));
            };
            path = path_in_render(first).ok_or_else(|| {
                fail(format!("unknown element \"{first}\" (expected: {}, or Material[NAME])", render_elements().join(", ")))
            })?;
            at = path.last().copied().unwrap_or("Render");
        }
        for step in steps {
            let children = children_of(at);
            let Some(&child) = children.iter().find(|c| *c == step) else {
                let expected = if children.is_empty() {
                    "it has no child that --set can address".to_owned()
                } else {
                    format!("expected: {}", children.join(", "))
                };
                return Err(fail(format!("<{at}> has no element \"{step}\" ({expected})")));
            };
            path.push(child);
            at = child;
        }
        Ok(Self { argument: argument.to_owned(), material, path, attribute: (*attribute).to_owned(), value: value.to_owned() })
    }

    /// The argument as errors show it: `--set KEY=VALUE`.
    #[must_use]
    pub fn shown(&self) -> String {
        format!("--set {}", self.argument)
    }
}

/// The first child of `parent` named `name`, created (empty, at `offset`) when there is none.
fn child_or_create<'e>(parent: &'e mut XmlElement, name: &str, offset: usize) -> &'e mut XmlElement {
    let index = match parent.children.iter().position(|c| c.name == name) {
        Some(index) => index,
        None => {
            parent.children.push(XmlElement { name: name.to_owned(), offset, attributes: Vec::new(), children: Vec::new() });
            parent.children.len() - 1
        }
    };
    &mut parent.children[index]
}

/// Applies `overrides` to the document `root`, in order. Override `i` is located at
/// [`SourceMap::argument_offset`]`(i)`: what it creates or sets, and so every error the parser
/// finds in it, names it.
///
/// # Errors
/// When a `Material[NAME]` key names no material of the file (with the names it defines).
pub(super) fn apply(root: &mut XmlElement, overrides: &[Override], source: &SourceMap) -> Result<(), SceneError> {
    for (index, o) in overrides.iter().enumerate() {
        let offset = SourceMap::argument_offset(index);
        let mut element = match &o.material {
            None => child_or_create(root, "Render", offset),
            Some(name) => {
                let materials = root.children.iter_mut().find(|c| c.name == "Materials");
                let names = |m: &XmlElement| -> Vec<String> {
                    m.children
                        .iter()
                        .filter(|c| c.name == "Material")
                        .filter_map(|c| c.attributes.iter().find(|a| a.name == "name"))
                        .map(|a| format!("\"{}\"", a.value.trim()))
                        .collect()
                };
                let Some(materials) = materials else {
                    return Err(source.error(offset, format!("no material named \"{name}\": the file defines no materials")));
                };
                let found = materials
                    .children
                    .iter()
                    .position(|c| c.name == "Material" && c.attributes.iter().any(|a| a.name == "name" && a.value.trim() == name));
                match found {
                    Some(i) => &mut materials.children[i],
                    None => {
                        let known = names(materials);
                        let known = if known.is_empty() {
                            "the file defines no materials".to_owned()
                        } else {
                            format!("known: {}", known.join(", "))
                        };
                        return Err(source.error(offset, format!("no material named \"{name}\" ({known})")));
                    }
                }
            }
        };
        for step in &o.path {
            element = child_or_create(element, step, offset);
        }
        match element.attributes.iter_mut().find(|a| a.name == o.attribute) {
            Some(a) => {
                a.value.clone_from(&o.value);
                a.offset = offset;
            }
            None => element.attributes.push(XmlAttribute { name: o.attribute.clone(), value: o.value.clone(), offset }),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_element_name_means_its_place_in_the_render_tree() {
        let o = Override::parse("Lens.fov=30").unwrap();
        assert_eq!((o.material, o.path, o.attribute.as_str(), o.value.as_str()), (None, vec!["Camera", "Lens"], "fov", "30"));
        assert_eq!(Override::parse("Render.Camera.Lens.fov=30").unwrap().path, vec!["Camera", "Lens"]);
        assert_eq!(Override::parse("Render.width=8").unwrap().path, Vec::<&str>::new());
        let m = Override::parse("Material[ felt ].Reflection.dispersion=0.2").unwrap();
        assert_eq!((m.material.as_deref(), m.path), (Some("felt"), vec!["Reflection"]));
    }

    #[test]
    fn malformed_keys_are_refused_with_what_was_expected() {
        let error = |a: &str| Override::parse(a).unwrap_err();
        assert!(error("Render.width").starts_with("--set Render.width: expected KEY=VALUE"));
        assert!(error("width=8").contains("\"width\" names no element"));
        assert!(error("Render.=8").contains("\"Render.\" names no attribute"));
        assert_eq!(
            error("Foo.bar=1"),
            "--set Foo.bar=1: unknown element \"Foo\" (expected: Render, DepthOfField, Camera, Position, LookAt, Up, Lens, \
             Background, SoftShadows, BlurryReflection, MotionBlur, Accelerator, or Material[NAME])"
        );
        assert_eq!(
            error("Camera.Lens.Foo.x=1"),
            "--set Camera.Lens.Foo.x=1: <Lens> has no element \"Foo\" (it has no child that --set can address)"
        );
        assert!(error("Material[felt.Diffuse.r=1").contains("Material[ is not closed by ]"));
        assert!(error("Material[].Diffuse.r=1").contains("Material[] names no material"));
        assert!(error("Material[felt]=1").contains("Material[felt] names no attribute"));
        assert!(error("Material[felt].Foo.r=1").contains("<Material> has no element \"Foo\" (expected: Ambient, Diffuse,"));
    }
}
