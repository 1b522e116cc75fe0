//! The learned forecaster's model: the stored training windows ([`Model::fit`]) and the model
//! file that holds them (format in the module docs of [`crate::learned`]), read back with every
//! field checked ([`Model::from_bytes`], errors as [`ModelError`]).

use std::fmt;
use std::path::Path;

use crate::data::{SceneName, Track};
use crate::predict::{Cov, CvNoise, HISTORY};
use crate::seeds::fnv1a;

use rand_core::Rng;
use rand_pcg::Pcg64Mcg;

use super::features::{frame_states, heading, neighbours_at, social_feature, speed_of, to_local};
use super::{Config, DT, HORIZON, LearnedError, MAX_WINDOWS, PAST, SOCIAL};

const MAGIC: &[u8; 8] = b"DRCCFCM1";
const VERSION: u32 = 3;

/// The fitted model: the windows and the hyperparameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Hyperparameters.
    pub config: Config,
    /// Names of the training files.
    pub sources: Vec<String>,
    /// Observed positions of each window (1 … [`HISTORY`]).
    pub hist_len: Vec<u8>,
    /// Local past positions, `PAST × 2` per window.
    pub past: Vec<f32>,
    /// Local future positions, `HORIZON × 2` per window.
    pub future: Vec<f32>,
    /// Speed at the forecast time (m/s).
    pub speed: Vec<f32>,
    /// The nearest neighbour's features of eq. F5, [`SOCIAL`] per window (empty in files
    /// before version 3; then `config.social_weight` is 0).
    pub social: Vec<f32>,
    /// The constant-velocity component of eq. F4, fitted on the same tracks (`None` in
    /// version 1 files; then `config.cv_weight` is 0).
    pub cv: Option<CvNoise>,
}

impl Model {
    /// Fits the model on tracks sampled every [`DT`]: one window per track point with
    /// [`HORIZON`] recorded positions after it (and its mirror image if `config.mirror`), stored
    /// in an order shuffled by `seed` (so that neighbours at equal distance are a random, not
    /// the first file's, subset), and the CV component of eq. F4 on the same tracks. `progress`
    /// is called once per track set.
    pub fn fit(
        track_sets: &[(String, Vec<Track>)],
        config: Config,
        seed: u64,
        mut progress: impl FnMut(usize),
    ) -> Result<Self, LearnedError> {
        config.validate()?;
        let mut m = Model {
            config,
            sources: track_sets.iter().map(|(n, _)| n.clone()).collect(),
            hist_len: Vec::new(),
            past: Vec::new(),
            future: Vec::new(),
            speed: Vec::new(),
            social: Vec::new(),
            cv: None,
        };
        let mut history = Vec::with_capacity(HISTORY);
        for (set, (_, tracks)) in track_sets.iter().enumerate() {
            let states = frame_states(tracks);
            for tr in tracks {
                let pts = &tr.points;
                for i in 0..pts.len().saturating_sub(HORIZON) {
                    history.clear();
                    history.extend((0..HISTORY).map_while(|j| i.checked_sub(j).map(|k| pts[k])));
                    let u = heading(&history);
                    let p0 = pts[i];
                    let n = social_feature(
                        u,
                        &history,
                        &neighbours_at(&states, tr.first + i as i64, tr.id),
                    );
                    let copies: &[f64] = if config.mirror { &[1.0, -1.0] } else { &[1.0] };
                    for &s in copies {
                        // Mirroring flips the lateral position and velocity.
                        m.social
                            .extend([n[0], s * n[1], n[2], s * n[3]].map(|x| x as f32));
                        m.hist_len.push(history.len() as u8);
                        for j in 1..HISTORY {
                            let l = history.get(j).map_or([0.0; 2], |&q| to_local(u, p0, q));
                            m.past.extend([l[0] as f32, (s * l[1]) as f32]);
                        }
                        for h in 1..=HORIZON {
                            let l = to_local(u, p0, pts[i + h]);
                            m.future.extend([l[0] as f32, (s * l[1]) as f32]);
                        }
                        m.speed.push(speed_of(&history) as f32);
                    }
                }
            }
            progress(set);
        }
        if m.hist_len.is_empty() {
            return Err(LearnedError::NoWindow);
        }
        if m.hist_len.len() > MAX_WINDOWS {
            return Err(LearnedError::TooManyWindows {
                windows: m.hist_len.len(),
            });
        }
        m.shuffle(seed);
        m.cv = Some(CvNoise::fit_named(track_sets, DT, HORIZON));
        Ok(m)
    }

    /// Fisher–Yates shuffle of the windows with a PCG stream seeded by `seed`.
    fn shuffle(&mut self, seed: u64) {
        use rand_core::SeedableRng;
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let n = self.windows();
        for i in (1..n).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            if i == j {
                continue;
            }
            self.hist_len.swap(i, j);
            self.speed.swap(i, j);
            for c in 0..SOCIAL {
                self.social.swap(i * SOCIAL + c, j * SOCIAL + c);
            }
            for c in 0..2 * PAST {
                self.past.swap(i * 2 * PAST + c, j * 2 * PAST + c);
            }
            for c in 0..2 * HORIZON {
                self.future.swap(i * 2 * HORIZON + c, j * 2 * HORIZON + c);
            }
        }
    }

    /// The training sources recorded in `scene`'s own sequences ([`SceneName::test_sequences`],
    /// e.g. `biwi_hotel_train.txt` for Hotel). A closed loop on `scene` with such a model
    /// forecasts pedestrians whose recorded futures it holds: not leave-one-scene-out.
    pub fn sources_from(&self, scene: SceneName) -> Vec<&str> {
        scene.own_sources(&self.sources)
    }

    /// Number of windows.
    pub fn windows(&self) -> usize {
        self.hist_len.len()
    }

    /// Whether forecasts compare the nearest neighbour (eq. F5): a weight above 0 and the
    /// features stored.
    pub fn uses_neighbours(&self) -> bool {
        self.config.social_weight > 0.0 && self.social.len() == SOCIAL * self.windows()
    }

    /// The model file bytes (format in the module docs).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(
            64 + self.windows() * (1 + 4 * (2 * PAST + 2 * HORIZON + 1 + SOCIAL)),
        );
        b.extend_from_slice(MAGIC);
        let flags = u32::from(self.config.mirror)
            | (u32::from(self.config.speed_correct) << 1)
            | (u32::from(self.config.normalize) << 2)
            | (u32::from(self.cv.is_some()) << 3)
            | (u32::from(!self.social.is_empty()) << 4);
        for v in [
            VERSION,
            self.config.k as u32,
            HISTORY as u32,
            HORIZON as u32,
            flags,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [
            self.config.gamma,
            self.config.jitter,
            self.config.bandwidth,
            self.config.speed_weight,
            DT as f32,
            self.config.cv_weight,
            self.config.social_weight,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&(self.sources.len() as u32).to_le_bytes());
        for s in &self.sources {
            b.extend_from_slice(&(s.len() as u32).to_le_bytes());
            b.extend_from_slice(s.as_bytes());
        }
        b.extend_from_slice(&(self.windows() as u32).to_le_bytes());
        b.extend_from_slice(&self.hist_len);
        for v in self
            .past
            .iter()
            .chain(&self.future)
            .chain(&self.speed)
            .chain(&self.social)
        {
            b.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(cv) = &self.cv {
            b.extend_from_slice(&cv.speed_threshold.to_le_bytes());
            b.extend_from_slice(&(HORIZON as u32).to_le_bytes());
            for set in [&cv.moving, &cv.slow, &cv.fresh] {
                for h in 0..HORIZON {
                    let c = set.get(h).copied().unwrap_or([0.0; 3]);
                    for v in c {
                        b.extend_from_slice(&v.to_le_bytes());
                    }
                }
            }
            for n in cv.counts {
                b.extend_from_slice(&(n as u64).to_le_bytes());
            }
        }
        let sum = fnv1a(&b);
        b.extend_from_slice(&sum.to_le_bytes());
        b
    }

    /// Parses model file bytes; `what` names the source in errors.
    pub fn from_bytes(bytes: &[u8], what: &str) -> Result<Self, ModelError> {
        let err = |msg: String| ModelError {
            path: what.to_string(),
            message: msg,
        };
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(err("not a DRCC forecaster model (bad magic)".into()));
        }
        if bytes.len() < MAGIC.len() + 8 {
            return Err(err("truncated".into()));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        let mut sum = [0u8; 8];
        sum.copy_from_slice(tail);
        let mut r = Reader {
            b: body,
            at: MAGIC.len(),
        };
        let version = r.u32().map_err(err)?;
        if !(1..=VERSION).contains(&version) {
            return Err(err(format!(
                "version {version} (this build reads versions 1 to {VERSION})"
            )));
        }
        if u64::from_le_bytes(sum) != fnv1a(body) {
            return Err(err(
                "checksum mismatch: the file is corrupt or truncated".into()
            ));
        }
        let k = r.u32().map_err(err)? as usize;
        let (history, horizon) = (r.u32().map_err(err)?, r.u32().map_err(err)?);
        if history as usize != HISTORY || horizon as usize != HORIZON {
            return Err(err(format!(
                "history {history} / horizon {horizon} (expected {HISTORY} / {HORIZON})"
            )));
        }
        let flags = r.u32().map_err(err)?;
        if flags > [7, 15, 31][version as usize - 1] {
            return Err(err(format!("unknown flags {flags:#x}")));
        }
        let gamma = r.f32().map_err(err)?;
        let jitter = r.f32().map_err(err)?;
        let bandwidth = r.f32().map_err(err)?;
        let speed_weight = r.f32().map_err(err)?;
        let dt = r.f32().map_err(err)?;
        if (f64::from(dt) - DT).abs() > 1e-6 {
            return Err(err(format!("dt = {dt} s (expected {DT})")));
        }
        let cv_weight = if version == 1 {
            0.0
        } else {
            r.f32().map_err(err)?
        };
        let social_weight = if version < 3 {
            0.0
        } else {
            r.f32().map_err(err)?
        };
        let has_cv = flags & 8 != 0;
        let has_social = flags & 16 != 0;
        let config = Config {
            k,
            gamma,
            jitter,
            bandwidth,
            speed_weight,
            mirror: flags & 1 != 0,
            speed_correct: flags & 2 != 0,
            normalize: flags & 4 != 0,
            cv_weight,
            social_weight,
        };
        config.validate().map_err(|e| err(e.to_string()))?;
        if cv_weight > 0.0 && !has_cv {
            return Err(err(format!(
                "cv weight {cv_weight} without the constant-velocity block"
            )));
        }
        if social_weight > 0.0 && !has_social {
            return Err(err(format!(
                "social weight {social_weight} without the neighbour features"
            )));
        }
        let n_src = r.u32().map_err(err)? as usize;
        if n_src > 1024 {
            return Err(err(format!("{n_src} sources (at most 1024)")));
        }
        let mut sources = Vec::with_capacity(n_src);
        for _ in 0..n_src {
            let len = r.u32().map_err(err)? as usize;
            if len > 4096 {
                return Err(err(format!("source name of {len} bytes (at most 4096)")));
            }
            let s = std::str::from_utf8(r.take(len).map_err(err)?)
                .map_err(|_| err("source name is not UTF-8".into()))?;
            sources.push(s.to_string());
        }
        let n = r.u32().map_err(err)? as usize;
        if n == 0 || n > MAX_WINDOWS {
            return Err(err(format!("{n} windows (1 ..= {MAX_WINDOWS})")));
        }
        let per_window = 1 + 4 * (2 * PAST + 2 * HORIZON + 1 + if has_social { SOCIAL } else { 0 });
        let need = n * per_window + if has_cv { CV_BLOCK } else { 0 };
        if r.b.len() - r.at != need {
            return Err(err(format!(
                "{} bytes of window data for {n} windows (expected {need})",
                r.b.len() - r.at
            )));
        }
        let hist_len = r.take(n).map_err(err)?.to_vec();
        if let Some(i) = hist_len
            .iter()
            .position(|&h| h == 0 || h as usize > HISTORY)
        {
            return Err(err(format!(
                "window {i}: history length {} outside 1..={HISTORY}",
                hist_len[i]
            )));
        }
        let mut floats = |count: usize, name: &str| -> Result<Vec<f32>, ModelError> {
            let raw = r.take(count * 4).map_err(err)?;
            let v: Vec<f32> = raw
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            match v.iter().position(|x| !x.is_finite() || x.abs() > 1e6) {
                Some(i) => Err(err(format!(
                    "{name} value {i} is {} (not finite or > 1e6)",
                    v[i]
                ))),
                None => Ok(v),
            }
        };
        let past = floats(n * PAST * 2, "past")?;
        let future = floats(n * HORIZON * 2, "future")?;
        let speed = floats(n, "speed")?;
        let social = if has_social {
            floats(n * SOCIAL, "neighbour feature")?
        } else {
            Vec::new()
        };
        let cv = if has_cv {
            Some(read_cv(&mut r).map_err(err)?)
        } else {
            None
        };
        Ok(Model {
            config,
            sources,
            hist_len,
            past,
            future,
            speed,
            social,
            cv,
        })
    }

    /// Writes the model file atomically (a temporary file renamed into place).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        crate::output::write_atomic(path, &self.to_bytes()).map_err(|e| ModelError {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let bytes = std::fs::read(path).map_err(|e| ModelError {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_bytes(&bytes, &path.display().to_string())
    }
}

/// Bytes of the CV block: threshold, steps, 3 × HORIZON covariances, 3 counts.
const CV_BLOCK: usize = 8 + 4 + 3 * HORIZON * 3 * 8 + 3 * 8;

/// Reads and checks the CV block (format in the module docs).
fn read_cv(r: &mut Reader<'_>) -> Result<CvNoise, String> {
    let threshold = r.f64()?;
    if !(threshold.is_finite() && (0.0..=10.0).contains(&threshold)) {
        return Err(format!("CV speed threshold {threshold} outside 0..=10 m/s"));
    }
    let steps = r.u32()?;
    if steps as usize != HORIZON {
        return Err(format!("CV block of {steps} steps (expected {HORIZON})"));
    }
    let mut sets: [Vec<Cov>; 3] = Default::default();
    for (set, name) in sets.iter_mut().zip(["moving", "slow", "fresh"]) {
        for h in 0..HORIZON {
            let c = [r.f64()?, r.f64()?, r.f64()?];
            let psd = c.iter().all(|v| v.is_finite() && v.abs() <= 1e6)
                && c[0] >= 0.0
                && c[2] >= 0.0
                && c[1] * c[1] <= c[0] * c[2] * (1.0 + 1e-9) + 1e-300;
            if !psd {
                return Err(format!(
                    "CV {name} covariance at step {} is not a covariance: {c:?}",
                    h + 1
                ));
            }
            set.push(c);
        }
    }
    let mut counts = [0usize; 3];
    for c in &mut counts {
        *c = usize::try_from(r.u64()?).map_err(|_| "CV count too large".to_string())?;
    }
    let [moving, slow, fresh] = sets;
    Ok(CvNoise {
        moving,
        slow,
        fresh,
        speed_threshold: threshold,
        counts,
    })
}

/// A model file that cannot be used: the file and the reason.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelError {
    /// The file (or source) named.
    pub path: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path, self.message)
    }
}

impl std::error::Error for ModelError {}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len());
        match end {
            Some(e) => {
                let s = &self.b[self.at..e];
                self.at = e;
                Ok(s)
            }
            None => Err(format!("truncated at byte {}", self.at)),
        }
    }
    fn u32(&mut self) -> Result<u32, String> {
        let s = self.take(4)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn f32(&mut self) -> Result<f32, String> {
        Ok(f32::from_bits(self.u32()?))
    }
    fn u64(&mut self) -> Result<u64, String> {
        let s = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(u64::from_le_bytes(a))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_bits(self.u64()?))
    }
}

/// The `q` quantile (nearest rank below, `0 ≤ q ≤ 1`) of the speeds of the windows that moved
/// (speed > 0; one-position windows have none); +∞ when there are none.
pub fn speed_quantile(model: &Model, q: f64) -> f64 {
    let mut sp: Vec<f32> = model.speed.iter().copied().filter(|&x| x > 0.0).collect();
    sp.sort_by(f32::total_cmp);
    let i = ((q.clamp(0.0, 1.0) * sp.len() as f64) as usize).min(sp.len().saturating_sub(1));
    sp.get(i).map_or(f64::INFINITY, |&v| f64::from(v))
}
