//! Seeds and hashes: every random stream of the host is seeded by a function of what it is for
//! (scene, run, ε, step, pedestrian), never by the clock, so that every run is reproducible
//! whatever the thread count. Utilities: no import from the crate.

use drcc_core::rng::splitmix64_mix;

/// Combines two words into one seed (order matters): `mix(a ⊕ rotl(mix(b), 17))` with `mix` the
/// SplitMix64 output function ([`drcc_core::rng::splitmix64_mix`]).
pub fn combine(a: u64, b: u64) -> u64 {
    splitmix64_mix(a ^ splitmix64_mix(b).rotate_left(17))
}

/// FNV-1a, 64 bit, of bytes (stable across platforms and releases): run seeds, model-file
/// checksums.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// FNV-1a of a string ([`fnv1a`] of its UTF-8 bytes).
pub fn hash_str(s: &str) -> u64 {
    fnv1a(s.as_bytes())
}

/// The run seed of DESIGN §4 runs: a function of (run index, scene, ε) only.
pub fn run_seed(scene: &str, run: usize, epsilon: f64) -> u64 {
    combine(combine(hash_str(scene), run as u64), epsilon.to_bits())
}
