//! Any text is a scene file: parsing and building it must return an error, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let path = std::path::Path::new("fuzz.toml");
        if let Ok(scene) = tddob::scene::parse(path, text, &[]) {
            let _ = tddob::experiment::build(&scene);
        }
    }
});
