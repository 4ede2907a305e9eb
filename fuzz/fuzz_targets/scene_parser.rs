//! Any bytes as a scene file: parsing and building must return Ok or a located error, never
//! panic. Files the scene names (OBJ models, bitmaps) resolve inside an empty directory, so
//! the file system is never read beyond it.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let path = std::path::Path::new("/nonexistent-turboray-fuzz/scene.ray");
        if let Err(e) = turboray::scene::Scene::from_text(text, path) {
            assert!(e.line >= 1 && e.column >= 1);
        }
    }
});
