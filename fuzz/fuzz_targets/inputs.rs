//! Fuzz target: the parsers behind the bounded reader (`cli::runner::read_text`), fed arbitrary
//! text: identify's CSV data, the sweep plan (TOML), the recorded gust history (CSV), the
//! speed lists and grids. None may panic, and an accepted input is sane (finite values).
//! Run with `cargo +nightly fuzz run inputs` from the repository root. Without nightly,
//! `tests/input_parsers_prop.rs` makes the same calls (it breaks when one of them changes).
#![no_main]

use flutterlab::cli::gust::{parse_gust, parse_gust_csv};
use flutterlab::cli::predict::parse_grid;
use flutterlab::session::identify::record_from_csv;
use flutterlab::session::sweep::{SweepPlan, parse_kicks, parse_speeds};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = record_from_csv(text, "fuzz.csv");
    if let Ok(plan) = SweepPlan::from_toml_str(text, "fuzz.toml") {
        let _ = plan.validate();
    }
    let _ = parse_gust_csv(text, "fuzz.csv");
    let _ = parse_gust(text);
    if let Ok(v) = parse_speeds(text) {
        assert!(v.iter().all(|u| u.is_finite()));
    }
    if let Ok(k) = parse_kicks(text) {
        assert!(k.iter().all(|k| k.size.is_finite()));
    }
    if let Ok(v) = parse_grid("--fuzz", text, "unit") {
        assert!(v.iter().all(|x| x.is_finite()));
    }
});
