//! Any text is a URDF: loading it must return an error, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let path = std::path::Path::new("fuzz.urdf");
        if let Ok(model) = tddob_model::parse(text, path, &Default::default()) {
            let _ = tddob_sim::Arm::new(model, Default::default());
        }
    }
});
