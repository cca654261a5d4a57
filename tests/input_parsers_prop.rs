//! The parsers behind the bounded reader (issue 22), as `fuzz/fuzz_targets/inputs.rs` calls
//! them (that target needs a nightly toolchain; this test runs the same calls on stable, so a
//! renamed or removed function breaks the build here too): identify's CSV, the sweep plan,
//! the recorded gust history, the speed, kick and grid lists. Random bytes and near-valid
//! text: no panic, and an accepted list holds finite numbers only.

use flutterlab::cli::gust::{parse_gust, parse_gust_csv};
use flutterlab::cli::predict::parse_grid;
use flutterlab::session::identify::record_from_csv;
use flutterlab::session::sweep::{SweepPlan, parse_kicks, parse_speeds};
use proptest::prelude::*;

/// Every parser on `text`, as the fuzz target does.
fn feed(text: &str) {
    let _ = record_from_csv(text, "prop.csv");
    if let Ok(plan) = SweepPlan::from_toml_str(text, "prop.toml") {
        let _ = plan.validate();
    }
    let _ = parse_gust_csv(text, "prop.csv");
    let _ = parse_gust(text);
    if let Ok(v) = parse_speeds(text) {
        assert!(v.iter().all(|u| u.is_finite()), "{text:?}: {v:?}");
    }
    if let Ok(k) = parse_kicks(text) {
        assert!(k.iter().all(|k| k.size.is_finite()), "{text:?}: {k:?}");
    }
    if let Ok(v) = parse_grid("--prop", text, "unit") {
        assert!(v.iter().all(|x| x.is_finite()), "{text:?}: {v:?}");
    }
}

/// Text made of the pieces these formats are built from (numbers, extremes, separators,
/// keys), so that the parsers get past their first line.
fn near_valid() -> impl Strategy<Value = String> {
    let piece = prop_oneof![
        Just("t_s,h_m,alpha_rad\n".to_string()),
        Just("t_s,alpha_g_rad\n".to_string()),
        Just("speeds = [".to_string()),
        Just("kicks = [".to_string()),
        Just("]\n".to_string()),
        Just("[decision]\n".to_string()),
        Just("time_limit_s = ".to_string()),
        Just("csv:".to_string()),
        Just("sine:".to_string()),
        Just("1-cos:".to_string()),
        Just(",".to_string()),
        Just(":".to_string()),
        Just("\n".to_string()),
        Just("\u{feff}".to_string()),
        Just("#".to_string()),
        Just("p".to_string()),
        Just("a".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("1e-320".to_string()),
        Just("0".to_string()),
        Just("-0".to_string()),
        Just("18446744073709551616".to_string()),
        any::<f64>().prop_map(|v| v.to_string()),
        (-50.0f64..50.0).prop_map(|v| format!("{v:.3}")),
        "[ -~]{0,8}",
    ];
    prop::collection::vec(piece, 0..40).prop_map(|v| v.concat())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// Arbitrary bytes, taken as UTF-8 where they are (the reader refuses the rest).
    #[test]
    fn random_bytes_never_panic_a_parser(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        feed(&String::from_utf8_lossy(&bytes));
    }

    /// Text close to each format: every parser gets far into its input.
    #[test]
    fn near_valid_text_never_panics_a_parser(text in near_valid()) {
        feed(&text);
    }
}

/// Inputs that once reached a check late, or are extreme: no panic, the error said.
#[test]
fn extreme_lists_are_refused_or_finite() {
    for t in [
        "",
        ",",
        ":",
        "::",
        "1:2:0",
        "1:2:-1",
        "1e308:1e309:1",
        "0:1e308:1e-308",
        "nan",
        "inf",
        "-inf:inf:1",
        "9:15:0.25,",
        "p0.004,a",
        "a0.01",
        "1,,2",
        "\u{feff}9",
    ] {
        feed(t);
    }
    // A huge grid is refused, not allocated.
    assert!(parse_grid("--prop", "0:1e308:1e-308", "unit").is_err());
    assert!(parse_speeds("0:1e308:1e-308").is_err());
}
