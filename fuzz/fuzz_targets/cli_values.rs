//! The host's parsers of command-line values (every one of them lives in `drcc_host::cli`) on
//! arbitrary strings.
//!
//! Invariants: no panic, no unbounded allocation; `--runs` gives a non-empty list of 1-based
//! indices; `--shard I/N` has `I < N`; risk levels lie in (0, 1), spread factors and the ETH clock
//! are positive and finite, `--at` times are control steps of the run, `--mean`-style lists have
//! the length asked for; names round-trip (`parse(name(parse(s))) == parse(s)`); a refusal names
//! its flag.
#![no_main]

use drcc_host::cli::{
    parse_allocation, parse_backend, parse_eps_list, parse_eth_clock, parse_floats,
    parse_forecaster, parse_interpolation, parse_method, parse_model, parse_runs, parse_scene,
    parse_shard, parse_split, parse_spread_scale, parse_times,
};
use drcc_host::planners::drcc::{allocation_name, model_name};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(s) = std::str::from_utf8(data) else {
        return;
    };
    // Regression (regressions/cli_values/runs-*): enormous ranges are errors.
    match parse_runs(s) {
        Ok(runs) => assert!(
            !runs.is_empty() && runs.iter().all(|&r| r >= 1),
            "{s:?} -> {runs:?}"
        ),
        Err(e) => assert!(e.to_string().starts_with("--runs: "), "{e}"),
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
    if let Ok(p) = parse_forecaster(s) {
        assert_eq!(parse_forecaster(&p.label()), Ok(p.clone()), "{s:?}");
    }
    if let Ok(m) = parse_method(s) {
        // SARL's `crowdnav:MODEL` names the method, not its model file: its name gives the
        // shipped model back.
        if !matches!(m, drcc_host::planners::Method::Sarl(_)) {
            assert_eq!(parse_method(m.name()).ok(), Some(m.clone()), "{s:?}");
        } else {
            assert!(m.name().starts_with("crowdnav"), "{s:?}");
        }
    }
    if let Ok(n) = parse_scene("scene", s) {
        assert_eq!(parse_scene("scene", n.as_str()), Ok(n), "{s:?}");
    }
    let _ = (parse_backend(s), parse_interpolation(s), parse_split(s));
    if let Ok(eps) = parse_eps_list(s) {
        assert!(eps.iter().all(|e| *e > 0.0 && *e < 1.0), "{s:?} -> {eps:?}");
    }
    if let Ok((a, b)) = parse_spread_scale("spread-scale", s) {
        assert!(
            a > 0.0 && a.is_finite() && b > 0.0 && b.is_finite(),
            "{s:?}"
        );
    }
    if let Ok(c) = parse_eth_clock(s) {
        assert!(c > 0.0 && c.is_finite(), "{s:?} -> {c}");
    }
    if let Ok(steps) = parse_times(s, 10.0, 0.1) {
        assert!(steps.iter().all(|&k| k <= 100), "{s:?} -> {steps:?}");
    }
    if let Ok(v) = parse_floats("mean", s, 2) {
        assert!(v.len() == 2 && v.iter().all(|x| x.is_finite()), "{s:?}");
    }
});
