//! Helpers shared by the fuzz targets: a byte decoder biased towards the floats that break
//! numerical code, a deterministic generator, and a per-process scratch file for the host
//! parsers (which only take paths).

use std::path::PathBuf;

/// Floats that a fuzzer would take long to build from random bits.
pub const SPECIAL: [f32; 24] = [
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    0.0,
    -0.0,
    f32::MIN_POSITIVE, // smallest normal
    1.0e-45,           // smallest subnormal
    -1.0e-45,
    1.0e-40, // a subnormal
    f32::MAX,
    f32::MIN,
    1.0e6,         // MAX_MAGNITUDE
    1.000_000_1e6, // just above it
    -1.0e6,
    1.0e-20,
    1.0,
    -1.0,
    0.5,
    2.0,
    0.4,
    0.05,
    1.0e-6,
    0.999_999_9,
    f32::EPSILON,
];

/// Reads values from the fuzzer's bytes; past the end every read gives zero bytes.
pub struct Src<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Src<'a> {
    /// A decoder over `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Self { data, pos: 0 }
    }

    /// One byte (0 past the end).
    pub fn u8(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }

    /// Little-endian `u32`.
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }

    /// Little-endian `u64`.
    pub fn u64(&mut self) -> u64 {
        u64::from(self.u32()) | (u64::from(self.u32()) << 32)
    }

    /// A boolean.
    pub fn bool(&mut self) -> bool {
        self.u8() & 1 == 1
    }

    /// Whether bytes remain.
    pub fn is_empty(&self) -> bool {
        self.pos >= self.data.len()
    }

    /// A float: a tag byte picks a special value (NaN, ±∞, subnormals, huge, the core's
    /// magnitude limit, ...), a "plausible" value (a signed byte / 16, or its square scaled),
    /// or raw bits.
    pub fn f32(&mut self) -> f32 {
        let tag = self.u8();
        match tag {
            0..=23 => SPECIAL[tag as usize],
            24..=159 => f32::from(self.u8() as i8) / 16.0,
            160..=199 => {
                let b = f32::from(self.u8());
                b * b * 1.0e-4
            }
            _ => f32::from_bits(self.u32()),
        }
    }

    /// A non-negative float in the plausible range more often than not (variances, weights).
    pub fn f32_pos(&mut self) -> f32 {
        let tag = self.u8();
        match tag {
            0..=23 => SPECIAL[tag as usize],
            24..=199 => f32::from(self.u8()) / 64.0,
            _ => f32::from_bits(self.u32()),
        }
    }
}

/// SplitMix64, the core's deterministic generator (as in `firmware/scenario`), for the
/// controller: `SplitMix64::new(seed)`.
pub use drcc_core::rng::SplitMix64;

/// A scratch file path unique to this process and `tag` (the host loaders take paths only), in
/// `$DRCC_FUZZ_TMP`, else `/dev/shm` (a disk-backed temp directory makes the parser targets
/// about 100 times slower), else the temp directory. The file is overwritten on every input.
pub fn scratch_path(tag: &str) -> PathBuf {
    let shm = std::path::Path::new("/dev/shm");
    let dir = std::env::var_os("DRCC_FUZZ_TMP")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            if shm.is_dir() {
                shm.to_path_buf()
            } else {
                std::env::temp_dir()
            }
        });
    dir.join(format!("drcc-fuzz-{}-{tag}.txt", std::process::id()))
}

/// Writes `data` to the scratch file for `tag` and returns its path.
pub fn write_scratch(tag: &str, data: &[u8]) -> PathBuf {
    let path = scratch_path(tag);
    std::fs::write(&path, data).expect("write fuzz scratch file");
    path
}

#[cfg(feature = "host")]
/// A pedestrian's history for the forecaster targets: 8 positions, newest first, 0.5 m apart
/// along `y = 2` (walking towards `+x`).
pub fn walking_history() -> Vec<[f64; 2]> {
    (0..8).map(|j| [1.0 - 0.5 * j as f64, 2.0]).collect()
}

#[cfg(feature = "host")]
/// Forecasts each of `queries` with `f` under `spec` (a generator seeded with 3) and checks the
/// samples: `spec.samples` of them, each of `spec.steps` positions, all finite. An error is
/// allowed only with `may_fail`, and must then name the query's pedestrian (`pedestrian ID`).
pub fn check_forecasts(
    f: &dyn drcc_host::predict::Predictor,
    spec: &drcc_host::predict::ForecastSpec,
    queries: &[drcc_host::predict::Query<'_>],
    may_fail: bool,
) {
    use rand_core::SeedableRng;
    for q in queries {
        match f.predict(q, spec, &mut rand_pcg::Pcg64Mcg::seed_from_u64(3)) {
            Ok(s) => {
                assert_eq!(s.len(), spec.samples);
                for x in &s {
                    assert_eq!(x.len(), spec.steps);
                    assert!(x.iter().all(|p| p[0].is_finite() && p[1].is_finite()));
                }
            }
            Err(e) if may_fail => {
                let id = format!("pedestrian {}", q.id);
                assert!(e.to_string().contains(&id), "{e}");
            }
            Err(e) => panic!("a valid model forecasts: {e}"),
        }
    }
}

#[cfg(feature = "host")]
/// Checks a host [`drcc_host::data::DataError`] for `data` loaded from `path`: it names the file
/// and a line within the text (1-based; the whole-file `Empty` error uses line 1) and a column
/// ≥ 1; only an I/O error may have line 0, and then only because the bytes are not UTF-8 (the
/// loaders read the file with `read_to_string`).
pub fn check_data_error(e: &drcc_host::data::DataError, data: &[u8], path: &std::path::Path) {
    use drcc_host::data::DataErrorKind;
    assert_eq!(e.path, path, "error names another file: {e}");
    let msg = e.to_string();
    // `path:line:column: …`, or `path: …` for a whole-file error (line 0).
    let head = match (e.line, e.column) {
        (0, _) => format!("{}: ", path.display()),
        (l, 0) => format!("{}:{l}: ", path.display()),
        (l, c) => format!("{}:{l}:{c}: ", path.display()),
    };
    assert!(msg.starts_with(&head), "message {msg:?}");
    if let DataErrorKind::Io(_) = e.kind {
        assert!(
            std::str::from_utf8(data).is_err(),
            "I/O error on a readable UTF-8 scratch file: {e}"
        );
        return;
    }
    let text = std::str::from_utf8(data).expect("a non-I/O error implies UTF-8 input");
    let lines = text.lines().count().max(1);
    assert!(
        e.line >= 1 && e.line <= lines,
        "line {} of {lines}: {e}",
        e.line
    );
    assert!(e.column >= 1, "column 0: {e}");
}

#[cfg(feature = "host")]
/// Checks a loaded [`drcc_host::data::Recording`] and exercises its post-processing.
pub fn check_recording(rec: &drcc_host::data::Recording) {
    assert!(!rec.rows.is_empty(), "Ok with no rows");
    assert!(
        rec.frames_per_step >= 1,
        "frames_per_step {}",
        rec.frames_per_step
    );
    for r in &rec.rows {
        assert!(r.pos[0].is_finite() && r.pos[1].is_finite(), "row {r:?}");
        assert!(r.step >= 0 && r.frame >= 0, "row {r:?}");
    }
    let mean = rec.mean();
    assert!(mean[0].is_finite() && mean[1].is_finite(), "mean {mean:?}");
    let tracks = rec.tracks(mean);
    let points: usize = tracks.iter().map(|t| t.points.len()).sum();
    assert_eq!(points, rec.rows.len(), "tracks lose or invent rows");
    let _ = (rec.pedestrian_count(), rec.last_step());
}
