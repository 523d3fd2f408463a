//! libFuzzer target: loading any bytes as a policy never panics, and whatever loads
//! round-trips byte for byte and evaluates.
//!
//! Run: `cargo install cargo-fuzz && cd fuzz && RUSTC_BOOTSTRAP=1 cargo fuzz run policy_load -- -max_total_time=300`
//! (seed corpus: `mkdir -p corpus/policy_load && cp ../examples/policies/*.json corpus/policy_load/`).
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(p) = efs_core::policy::parse_policy(text, Path::new("fuzz.json")) {
        let canonical = p.to_json();
        let again = efs_core::policy::parse_policy(&canonical, Path::new("again.json")).expect("reloads");
        assert_eq!(again.to_json(), canonical);
        let _ = p.act(&vec![0.0; p.n_obs()]);
        for id in p.live_nodes() {
            let _ = p.formula(*id);
        }
    }
});
