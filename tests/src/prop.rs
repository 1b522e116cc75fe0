//! The proptest configuration of the property suites, with the depth and the seed taken from
//! the environment.
//!
//! A suite runs `default_cases` cases from its own fixed seed, so CI is deterministic; two
//! variables override that for a deeper or a different run:
//!
//! - `PROPTEST_CASES=n`: run `n` cases (proptest's own variable);
//! - `DRCC_PROPTEST_SEED=s`: seed the case generator with `s` (decimal, or hexadecimal with
//!   `0x`), or with a fresh random seed for `random`.
//!
//! Every run prints its suite, case count and seed to stderr (shown by `cargo test` when a test
//! fails, or always with `--nocapture`), as the line of variables that reproduces it: the cases
//! depend only on the seed, so rerunning with that seed and at least as many cases generates
//! the failing case again (and proptest shrinks it the same way).

use proptest::test_runner::{Config, RngSeed};

/// The variable that sets the seed (see the module docs).
pub const SEED_VAR: &str = "DRCC_PROPTEST_SEED";

/// The variable that sets the number of cases (proptest's own).
pub const CASES_VAR: &str = "PROPTEST_CASES";

/// Parses a seed: decimal, or hexadecimal with a `0x` prefix.
pub fn parse_seed(s: &str) -> Option<u64> {
    let s = s.trim();
    match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u64::from_str_radix(hex, 16).ok(),
        None => s.parse().ok(),
    }
}

/// A seed from the process's hash randomness and the clock, for `DRCC_PROPTEST_SEED=random`.
fn random_seed() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    if let Ok(t) = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH) {
        h.write_u128(t.as_nanos());
    }
    h.write_u32(std::process::id());
    h.finish()
}

/// The case count and seed of a run: `(cases, seed)` from [`CASES_VAR`] and [`SEED_VAR`], else
/// the defaults. Panics with the variable's name on a value that does not parse (a typo must not
/// silently run the default).
pub fn cases_and_seed(default_cases: u32, default_seed: u64) -> (u32, u64) {
    let cases = match std::env::var(CASES_VAR) {
        Ok(v) => v
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("{CASES_VAR}={v:?} is not a case count")),
        Err(_) => default_cases,
    };
    let seed = match std::env::var(SEED_VAR) {
        Ok(v) if v.trim() == "random" => random_seed(),
        Ok(v) => parse_seed(&v).unwrap_or_else(|| {
            panic!("{SEED_VAR}={v:?} is not a seed (decimal, 0x-hex or random)")
        }),
        Err(_) => default_seed,
    };
    (cases, seed)
}

/// The configuration of property suite `suite`: [`cases_and_seed`], no failure persistence
/// (the seed is the record), and a global reject limit of ten per case (at least proptest's
/// default 1024), so a deep run is not stopped by the `prop_assume!`s a shallow one tolerates.
/// Prints the reproducing line (see the module docs), naming the test by its thread (libtest
/// names each test's thread after the test).
pub fn config(suite: &str, default_cases: u32, default_seed: u64) -> Config {
    let (cases, seed) = cases_and_seed(default_cases, default_seed);
    let thread = std::thread::current();
    let test = thread.name().filter(|n| *n != "main").unwrap_or("");
    eprintln!(
        "{suite} {test}: {cases} cases, seed {seed:#x}; reproduce with \
         {CASES_VAR}={cases} {SEED_VAR}={seed:#x} cargo test -p drcc-tests --test {suite} {test}"
    );
    Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        max_global_rejects: cases.saturating_mul(10).max(1024),
        ..Config::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_parse_in_decimal_and_hex() {
        assert_eq!(parse_seed("23294"), Some(23294));
        assert_eq!(parse_seed("0x5afe"), Some(0x5afe));
        assert_eq!(parse_seed(" 0X5AFE "), Some(0x5afe));
        assert_eq!(parse_seed("random"), None);
        assert_eq!(parse_seed("0x"), None);
    }
}
