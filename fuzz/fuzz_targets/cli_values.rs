//! The host's string parsers for command-line values (`drcc_host::eval::{parse_runs,
//! parse_shard, parse_model, parse_allocation, PredictorChoice::parse}`,
//! `drcc_host::data::SceneName::parse`) on arbitrary strings. (The clap `Cli` and the helpers
//! `floats`, `parse_eps_list`, `parse_scenes`, `eth_scale`, `interp` are private to
//! `host/src/main.rs`, so they cannot be reached from here.)
//!
//! Invariants: no panic, no unbounded allocation; `--runs` gives a non-empty list of 1-based
//! indices; `--shard I/N` has `I < N`; names round-trip (`parse(name(parse(s))) == parse(s)`).
#![no_main]

use drcc_host::data::SceneName;
use drcc_host::eval::{
    PredictorChoice, allocation_name, model_name, parse_allocation, parse_model, parse_runs,
    parse_shard,
};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(s) = std::str::from_utf8(data) else {
        return;
    };
    // Regression (regressions/cli_values/runs-*): enormous ranges are errors.
    if let Ok(runs) = parse_runs(s) {
        assert!(
            !runs.is_empty() && runs.iter().all(|&r| r >= 1),
            "{s:?} -> {runs:?}"
        );
    }
    if let Ok((i, n)) = parse_shard(s) {
        assert!(i < n, "{s:?} -> {i}/{n}");
    }
    if let Ok(m) = parse_model(s) {
        assert_eq!(parse_model(model_name(m)), Ok(m), "{s:?}");
    }
    if let Ok(a) = parse_allocation(s) {
        assert_eq!(parse_allocation(allocation_name(a)), Ok(a), "{s:?}");
    }
    if let Ok(p) = PredictorChoice::parse(s) {
        assert_eq!(PredictorChoice::parse(&p.label()), Ok(p.clone()), "{s:?}");
    }
    if let Some(n) = SceneName::parse(s) {
        assert_eq!(SceneName::parse(n.as_str()), Some(n), "{s:?}");
    }
});
