//! Any bytes as an OBJ file: loading must return a mesh whose every index is in range and
//! every number finite, or an error; never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok((mesh, _degenerate)) = turboray::scene::obj::parse_obj(text) {
            assert!(!mesh.triangles.is_empty());
            for t in &mesh.triangles {
                assert!(t.iter().all(|&i| (i as usize) < mesh.positions.len()));
            }
            assert!(mesh.positions.iter().all(|p| p.is_finite()));
        }
    }
});
