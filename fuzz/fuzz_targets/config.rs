//! Regulation profiles and pipeline configuration files: the input is read
//! as a profile (`Profile::from_toml`, which parses and validates) and as a
//! user configuration file laid over `config/default.toml`
//! (`PipelineConfig::load`). An accepted profile must pass its own
//! validation again; an accepted configuration must survive a round trip
//! through the `config.toml` a run writes (written, read back, written
//! again: the same text). Any panic, a non-2 exit code or an error that does
//! not name the file is a failure.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;
use umbral::config::{PipelineConfig, Profile};

fuzz_target!(|data: &[u8]| {
    let path = umbral_fuzz::write_scratch("config.toml", data);
    if let Ok(text) = std::str::from_utf8(data) {
        let origin = Path::new("fuzz-profile.toml");
        match Profile::from_toml(text, origin) {
            Ok(p) => {
                p.validate(origin)
                    .expect("an accepted profile fails validation");
                assert!(p.max_level_m() <= p.step.max_height_m);
                for r in &p.ramp {
                    let _ = r.describe();
                }
            }
            Err(e) => umbral_fuzz::check_error(&e, origin),
        }
    }
    match PipelineConfig::load(Some(&path)) {
        Ok(c) => {
            let written = c
                .to_toml()
                .expect("an accepted configuration cannot be written");
            let back = umbral_fuzz::write_scratch("config-back.toml", written.as_bytes());
            let again = PipelineConfig::load(Some(&back))
                .unwrap_or_else(|e| panic!("the written configuration is refused: {e}\n{written}"));
            let rewritten = again.to_toml().expect("second write");
            assert_eq!(written, rewritten, "config.toml does not round-trip");
        }
        Err(e) => umbral_fuzz::check_error(&e, &path),
    }
});
