//! Wavefront OBJ meshes through tobj: triangulated, with normals and texture coordinates
//! when the file has them.

use std::path::Path;

use glam::{Vec2, Vec3};

use crate::geometry::Mesh;

/// Loads every model of the OBJ file at `path` into one mesh in the file's coordinates.
/// Polygons are triangulated; vertex normals and texture coordinates are kept only when
/// every model of the file has them. Zero-area triangles are dropped; their count is
/// returned beside the mesh.
///
/// # Errors
/// A message (without location) when the file cannot be read or parsed, holds no
/// triangle, or has a NaN or infinite number.
pub fn load_obj(path: &Path) -> Result<(Mesh, usize), String> {
    let options = tobj::LoadOptions { triangulate: true, single_index: true, ignore_points: true, ignore_lines: true };
    let (models, _materials) = tobj::load_obj(path, &options).map_err(|e| {
        // tobj drops the I/O error of a file it cannot open: the file system says why.
        let reason = match (&e, std::fs::File::open(path)) {
            (tobj::LoadError::OpenFileFailed, Err(io)) => super::format::io_reason(&io),
            _ => describe(&e),
        };
        format!("cannot load OBJ file \"{}\": {reason}", path.display())
    })?;
    mesh_from_models(&models).map_err(|e| format!("OBJ file \"{}\": {e}", path.display()))
}

/// Parses OBJ text (no `mtllib` is followed): the same as [`load_obj`] for a file's contents.
///
/// # Errors
/// As [`load_obj`].
pub fn parse_obj(text: &str) -> Result<(Mesh, usize), String> {
    let options = tobj::LoadOptions { triangulate: true, single_index: true, ignore_points: true, ignore_lines: true };
    let mut reader = std::io::BufReader::new(text.as_bytes());
    let (models, _) = tobj::load_obj_buf(&mut reader, &options, |_| Err(tobj::LoadError::OpenFileFailed))
        .map_err(|e| format!("cannot parse OBJ: {}", describe(&e)))?;
    mesh_from_models(&models)
}

fn describe(e: &tobj::LoadError) -> String {
    match e {
        tobj::LoadError::OpenFileFailed => "the file cannot be opened".into(),
        tobj::LoadError::ReadError => "the file cannot be read".into(),
        tobj::LoadError::PositionParseError => "a vertex position (v) is not three numbers".into(),
        tobj::LoadError::NormalParseError => "a vertex normal (vn) is not three numbers".into(),
        tobj::LoadError::TexcoordParseError => "a texture coordinate (vt) is not two numbers".into(),
        tobj::LoadError::FaceParseError => "a face (f) is malformed".into(),
        tobj::LoadError::FaceVertexOutOfBounds => "a face refers to a vertex that does not exist".into(),
        tobj::LoadError::FaceTexCoordOutOfBounds => "a face refers to a texture coordinate that does not exist".into(),
        tobj::LoadError::FaceNormalOutOfBounds => "a face refers to a normal that does not exist".into(),
        other => other.to_string(),
    }
}

fn mesh_from_models(models: &[tobj::Model]) -> Result<(Mesh, usize), String> {
    let all_normals = models.iter().all(|m| !m.mesh.normals.is_empty());
    let all_uvs = models.iter().all(|m| !m.mesh.texcoords.is_empty());
    let mut mesh = Mesh::default();
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    let mut degenerate = 0usize;
    for model in models {
        let m = &model.mesh;
        if let Some(bad) = m.positions.iter().chain(&m.normals).chain(&m.texcoords).find(|x| !x.is_finite()) {
            return Err(format!("model \"{}\" has a non-finite number ({bad})", model.name));
        }
        let base = mesh.positions.len() as u32;
        mesh.positions.extend(m.positions.chunks_exact(3).map(|p| Vec3::new(p[0], p[1], p[2])));
        if all_normals {
            normals.extend(m.normals.chunks_exact(3).map(|n| Vec3::new(n[0], n[1], n[2])));
        }
        if all_uvs {
            uvs.extend(m.texcoords.chunks_exact(2).map(|t| Vec2::new(t[0], t[1])));
        }
        for face in m.indices.chunks_exact(3) {
            let triangle = [base + face[0], base + face[1], base + face[2]];
            let [a, b, c] = triangle.map(|i| mesh.positions[i as usize]);
            if (b - a).cross(c - a).length_squared() == 0.0 {
                degenerate += 1;
                continue;
            }
            mesh.triangles.push(triangle);
        }
    }
    if mesh.triangles.is_empty() {
        return Err(if degenerate > 0 { "every triangle has zero area".into() } else { "it holds no triangle".into() });
    }
    if all_normals && normals.len() == mesh.positions.len() {
        mesh.normals = Some(normals);
    }
    if all_uvs && uvs.len() == mesh.positions.len() {
        mesh.uvs = Some(uvs);
    }
    Ok((mesh, degenerate))
}
