//! Pedestrian datasets: the Trajectron++ split files and the original BIWI `obsmat.txt`.
//!
//! Both loaders return a [`Recording`]: rows `(step, id, x, y)` on the file's own time grid, in the
//! file's raw metric frame. [`Recording::tracks`] turns it into per-pedestrian [`Track`]s,
//! centred on a given origin (usually [`Recording::mean`], as Trajectron++ does).
//!
//! Malformed input is a [`DataError`] that names the file, the 1-based line and the 1-based
//! column (field number, counted over whitespace-separated tokens); nothing panics.

use std::fmt;
use std::path::{Path, PathBuf};

/// Why a data file could not be loaded.
#[derive(Clone, Debug, PartialEq)]
pub enum DataErrorKind {
    /// The file could not be read.
    Io(String),
    /// The file holds no data row.
    Empty,
    /// A row has the wrong number of fields.
    ColumnCount {
        /// Fields found.
        found: usize,
        /// Fields expected.
        expected: usize,
    },
    /// A field is not a finite number.
    BadNumber {
        /// The offending token.
        token: String,
    },
    /// A field that must hold an integer (frame, id) holds a non-integral or negative value.
    NotInteger {
        /// The offending token.
        token: String,
    },
    /// The same (frame, pedestrian) pair appears twice.
    Duplicate {
        /// The pedestrian id.
        id: u32,
    },
    /// A forecast step of 0 (steps count from 1: step `h` is `h·Δt_pred` after the forecast).
    StepZero,
    /// The same (timestep, pedestrian, sample, step) appears twice in a forecast file.
    DuplicateForecast {
        /// Timestep.
        timestep: i64,
        /// Pedestrian.
        id: u32,
        /// Sample.
        sample: usize,
        /// Step.
        step: usize,
        /// Line of the first copy.
        first_line: usize,
    },
    /// A forecast of a file misses (sample, step) entries: every sample `0 … M−1` must have every
    /// step `1 … H` (a cut-off file ends in one such forecast).
    IncompleteForecast {
        /// Timestep.
        timestep: i64,
        /// Pedestrian.
        id: u32,
        /// Samples `M` (the largest sample index + 1).
        samples: usize,
        /// Steps `H` (the largest step).
        steps: usize,
        /// Entries present, of `M·H`.
        present: usize,
        /// The first missing entry, `(sample, step)`.
        first_missing: (usize, usize),
    },
    /// A forecast with another sample count than the file's first forecast (every forecast of a
    /// file comes from one forecaster with one `M`; a cut-off file ends in a shorter one).
    SampleCount {
        /// Timestep.
        timestep: i64,
        /// Pedestrian.
        id: u32,
        /// Its samples.
        samples: usize,
        /// The first forecast's samples.
        expected: usize,
    },
    /// A CSV header other than the format's.
    Header {
        /// The header the format has.
        expected: String,
    },
    /// An integer field is larger than this format allows.
    TooLarge {
        /// The offending token.
        token: String,
        /// The largest value allowed.
        max: u64,
    },
}

/// A load error with its location: `path:line:column: message` (`path: message` for an error
/// of the whole file, such as I/O).
#[derive(Clone, Debug, PartialEq)]
pub struct DataError {
    /// The file.
    pub path: PathBuf,
    /// 1-based line number (0 when the error concerns the whole file, e.g. I/O).
    pub line: usize,
    /// 1-based column, i.e. field number (0 when not applicable).
    pub column: usize,
    /// What is wrong.
    pub kind: DataErrorKind,
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // `path:line:column:`, shortened where the error has no line (I/O) or no column.
        match (self.line, self.column) {
            (0, _) => write!(f, "{}: ", self.path.display())?,
            (line, 0) => write!(f, "{}:{line}: ", self.path.display())?,
            (line, column) => write!(f, "{}:{line}:{column}: ", self.path.display())?,
        }
        match &self.kind {
            DataErrorKind::Io(e) => write!(f, "cannot read file: {e}"),
            DataErrorKind::Empty => write!(f, "file holds no data rows"),
            DataErrorKind::ColumnCount { found, expected } => {
                write!(f, "expected {expected} fields, found {found}")
            }
            DataErrorKind::BadNumber { token } => {
                write!(f, "field {}: not a finite number: {token:?}", self.column)
            }
            DataErrorKind::NotInteger { token } => write!(
                f,
                "field {}: expected a non-negative integer value: {token:?}",
                self.column
            ),
            DataErrorKind::Duplicate { id } => {
                write!(f, "duplicate row for pedestrian {id} at this frame")
            }
            DataErrorKind::StepZero => write!(
                f,
                "field {}: step 0: steps count from 1 (step h is h·0.4 s after the forecast)",
                self.column
            ),
            DataErrorKind::DuplicateForecast {
                timestep,
                id,
                sample,
                step,
                first_line,
            } => write!(
                f,
                "duplicate row: timestep {timestep}, pedestrian {id}, sample {sample}, step {step} is already on line {first_line}"
            ),
            DataErrorKind::IncompleteForecast {
                timestep,
                id,
                samples,
                steps,
                present,
                first_missing,
            } => write!(
                f,
                "the forecast of timestep {timestep}, pedestrian {id} (first row here) has {present} of its {samples} samples × {steps} steps; sample {}, step {} is missing (is the file cut off?)",
                first_missing.0, first_missing.1
            ),
            DataErrorKind::SampleCount {
                timestep,
                id,
                samples,
                expected,
            } => write!(
                f,
                "the forecast of timestep {timestep}, pedestrian {id} (first row here) has {samples} samples, the file's first forecast {expected} (is the file cut off?)"
            ),
            DataErrorKind::Header { expected } => {
                write!(f, "expected the header {expected:?}")
            }
            DataErrorKind::TooLarge { token, max } => {
                write!(
                    f,
                    "field {}: {token:?} exceeds the maximum {max}",
                    self.column
                )
            }
        }
    }
}

impl std::error::Error for DataError {}

/// One annotation: pedestrian `id` at `pos` (m, raw file frame) at integer time `step` of the
/// file's grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// Time index on the file's grid, starting at 0 for the earliest row.
    pub step: i64,
    /// Raw frame number of the video.
    pub frame: i64,
    /// Pedestrian id.
    pub id: u32,
    /// Position (m), raw frame.
    pub pos: [f64; 2],
}

/// A loaded file.
#[derive(Clone, Debug)]
pub struct Recording {
    /// Where it came from.
    pub path: PathBuf,
    /// Rows in file order.
    pub rows: Vec<Row>,
    /// Video frames per grid step (10 for the Trajectron++ files).
    pub frames_per_step: i64,
    /// Smallest raw frame (grid step 0).
    pub first_frame: i64,
}

/// One pedestrian's contiguous track: `points[j]` is at grid step `first + j`.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Pedestrian id.
    pub id: u32,
    /// Grid step of the first point.
    pub first: i64,
    /// Positions (m), in the centred frame.
    pub points: Vec<[f64; 2]>,
}

impl Track {
    /// Grid step of the last point.
    pub fn last(&self) -> i64 {
        self.first + self.points.len() as i64 - 1
    }
}

/// The file's text, or a [`DataErrorKind::Io`] error naming it.
pub(crate) fn read(path: &Path) -> Result<String, DataError> {
    std::fs::read_to_string(path).map_err(|e| DataError {
        path: path.to_path_buf(),
        line: 0,
        column: 0,
        kind: DataErrorKind::Io(e.to_string()),
    })
}

struct RawRow {
    frame: i64,
    id: u32,
    pos: [f64; 2],
    line: usize,
}

/// `tok` as a finite number, or a [`DataErrorKind::BadNumber`] error at `path:line:column`.
pub(crate) fn parse_f64(
    tok: &str,
    path: &Path,
    line: usize,
    column: usize,
) -> Result<f64, DataError> {
    match tok.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(DataError {
            path: path.to_path_buf(),
            line,
            column,
            kind: DataErrorKind::BadNumber {
                token: tok.to_string(),
            },
        }),
    }
}

fn parse_int(tok: &str, path: &Path, line: usize, column: usize) -> Result<i64, DataError> {
    let v = parse_f64(tok, path, line, column)?;
    let r = v.round();
    if (v - r).abs() > 1e-6 || !(0.0..=1e12).contains(&r) {
        return Err(DataError {
            path: path.to_path_buf(),
            line,
            column,
            kind: DataErrorKind::NotInteger {
                token: tok.to_string(),
            },
        });
    }
    Ok(r as i64)
}

/// Parses whitespace-separated rows with `expected` fields; `cols` picks (frame, id, x, y).
fn parse_rows(
    text: &str,
    path: &Path,
    expected: usize,
    cols: [usize; 4],
) -> Result<Vec<RawRow>, DataError> {
    let mut out = Vec::new();
    for (i, raw_line) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw_line.trim_end_matches('\r');
        if l.trim().is_empty() {
            continue;
        }
        let toks: Vec<&str> = l.split_whitespace().collect();
        if toks.len() != expected {
            return Err(DataError {
                path: path.to_path_buf(),
                line,
                column: toks.len().min(expected) + 1,
                kind: DataErrorKind::ColumnCount {
                    found: toks.len(),
                    expected,
                },
            });
        }
        // Validate every field as a number, in order, so the first bad one is reported.
        for (c, t) in toks.iter().enumerate() {
            parse_f64(t, path, line, c + 1)?;
        }
        let frame = parse_int(toks[cols[0]], path, line, cols[0] + 1)?;
        let id = parse_int(toks[cols[1]], path, line, cols[1] + 1)?;
        let id = u32::try_from(id).map_err(|_| DataError {
            path: path.to_path_buf(),
            line,
            column: cols[1] + 1,
            kind: DataErrorKind::NotInteger {
                token: toks[cols[1]].to_string(),
            },
        })?;
        let x = parse_f64(toks[cols[2]], path, line, cols[2] + 1)?;
        let y = parse_f64(toks[cols[3]], path, line, cols[3] + 1)?;
        out.push(RawRow {
            frame,
            id,
            pos: [x, y],
            line,
        });
    }
    if out.is_empty() {
        return Err(DataError {
            path: path.to_path_buf(),
            line: 1,
            column: 1,
            kind: DataErrorKind::Empty,
        });
    }
    Ok(out)
}

fn check_duplicates(rows: &[Row], lines: &[usize], path: &Path) -> Result<(), DataError> {
    let mut idx: Vec<usize> = (0..rows.len()).collect();
    idx.sort_by_key(|&i| (rows[i].id, rows[i].step, lines[i]));
    for w in idx.windows(2) {
        let (a, b) = (&rows[w[0]], &rows[w[1]]);
        if a.id == b.id && a.step == b.step {
            return Err(DataError {
                path: path.to_path_buf(),
                line: lines[w[1]],
                column: 1,
                kind: DataErrorKind::Duplicate { id: b.id },
            });
        }
    }
    Ok(())
}

/// Loads a Trajectron++ split file: `frame ped_id x y` per line, tab or space separated,
/// frame and id possibly written as floats (`780.0`).
///
/// Time index = `frame // 10 − min(frame // 10)`, as Trajectron++'s `process_data.py` does.
pub fn load_trajectron(path: &Path) -> Result<Recording, DataError> {
    let text = read(path)?;
    let raw = parse_rows(&text, path, 4, [0, 1, 2, 3])?;
    let min = raw
        .iter()
        .map(|r| r.frame.div_euclid(10))
        .min()
        .unwrap_or(0);
    recording(&raw, path, 10, min * 10, |frame| frame.div_euclid(10) - min)
}

/// Loads an original BIWI `obsmat.txt`: 8 whitespace-separated columns
/// `frame ped_id pos_x pos_z pos_y v_x v_z v_y` (scientific notation, CRLF line ends).
///
/// The grid step is the most common frame difference between consecutive samples of a track
/// (6 frames for `seq_eth`, 10 for `seq_hotel`, both 0.4 s); time index =
/// `round((frame − min frame) / step)`.
pub fn load_obsmat(path: &Path) -> Result<Recording, DataError> {
    let text = read(path)?;
    // frame = col 0, id = col 1, x = col 2, y = col 4 (col 3 is pos_z).
    let raw = parse_rows(&text, path, 8, [0, 1, 2, 4])?;
    let min = raw.iter().map(|r| r.frame).min().unwrap_or(0);
    // Most common positive frame step within tracks.
    let mut by_id: Vec<(u32, i64)> = raw.iter().map(|r| (r.id, r.frame)).collect();
    by_id.sort_unstable();
    let mut counts: std::collections::BTreeMap<i64, usize> = std::collections::BTreeMap::new();
    for w in by_id.windows(2) {
        if w[0].0 == w[1].0 && w[1].1 > w[0].1 {
            *counts.entry(w[1].1 - w[0].1).or_default() += 1;
        }
    }
    let step = counts
        .iter()
        .max_by_key(|(k, c)| (**c, -**k))
        .map(|(k, _)| *k)
        .unwrap_or(1)
        .max(1);
    recording(&raw, path, step, min, |frame| {
        ((frame - min) as f64 / step as f64).round() as i64
    })
}

/// Builds a [`Recording`] from parsed rows, `step_of(frame)` giving each row's grid step;
/// rejects duplicate (step, pedestrian) rows with the line of the second one.
fn recording(
    raw: &[RawRow],
    path: &Path,
    frames_per_step: i64,
    first_frame: i64,
    step_of: impl Fn(i64) -> i64,
) -> Result<Recording, DataError> {
    let rows: Vec<Row> = raw
        .iter()
        .map(|r| Row {
            step: step_of(r.frame),
            frame: r.frame,
            id: r.id,
            pos: r.pos,
        })
        .collect();
    let lines: Vec<usize> = raw.iter().map(|r| r.line).collect();
    check_duplicates(&rows, &lines, path)?;
    Ok(Recording {
        path: path.to_path_buf(),
        rows,
        frames_per_step,
        first_frame,
    })
}

impl Recording {
    /// Mean `(x, y)` over all rows (Trajectron++ centres each file on it).
    pub fn mean(&self) -> [f64; 2] {
        let n = self.rows.len().max(1) as f64;
        let (sx, sy) = self
            .rows
            .iter()
            .fold((0.0, 0.0), |(a, b), r| (a + r.pos[0], b + r.pos[1]));
        [sx / n, sy / n]
    }

    /// Number of distinct pedestrian ids.
    pub fn pedestrian_count(&self) -> usize {
        let mut ids: Vec<u32> = self.rows.iter().map(|r| r.id).collect();
        ids.sort_unstable();
        ids.dedup();
        ids.len()
    }

    /// Largest grid step.
    pub fn last_step(&self) -> i64 {
        self.rows.iter().map(|r| r.step).max().unwrap_or(0)
    }

    /// Per-pedestrian tracks, positions minus `origin`, sorted by (id, first step). A track with a
    /// gap in time is split into contiguous pieces (the pedestrian is absent during the gap).
    pub fn tracks(&self, origin: [f64; 2]) -> Vec<Track> {
        let mut rows: Vec<&Row> = self.rows.iter().collect();
        rows.sort_by_key(|r| (r.id, r.step));
        let mut out: Vec<Track> = Vec::new();
        for r in rows {
            let p = [r.pos[0] - origin[0], r.pos[1] - origin[1]];
            match out.last_mut() {
                Some(t) if t.id == r.id && t.last() + 1 == r.step => t.points.push(p),
                _ => out.push(Track {
                    id: r.id,
                    first: r.step,
                    points: vec![p],
                }),
            }
        }
        out
    }
}

/// The five leave-one-out scenes of the ETH/UCY benchmark.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SceneName {
    /// ETH (`biwi_eth`).
    Eth,
    /// Hotel (`biwi_hotel`).
    Hotel,
    /// Univ (`students001`, `students003`).
    Univ,
    /// Zara1 (`crowds_zara01`).
    Zara1,
    /// Zara2 (`crowds_zara02`).
    Zara2,
}

/// All eight sequences of the Trajectron++ split.
pub const SEQUENCES: [&str; 8] = [
    "biwi_eth",
    "biwi_hotel",
    "crowds_zara01",
    "crowds_zara02",
    "crowds_zara03",
    "students001",
    "students003",
    "uni_examples",
];

impl SceneName {
    /// All scenes.
    pub const ALL: [SceneName; 5] = [Self::Eth, Self::Hotel, Self::Univ, Self::Zara1, Self::Zara2];

    /// Lower-case name (`eth`, `hotel`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Eth => "eth",
            Self::Hotel => "hotel",
            Self::Univ => "univ",
            Self::Zara1 => "zara1",
            Self::Zara2 => "zara2",
        }
    }

    /// Parses a lower-case name.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|n| n.as_str() == s.trim().to_ascii_lowercase())
    }

    /// The scene's test sequences (`all_data/<seq>.txt`).
    pub fn test_sequences(self) -> &'static [&'static str] {
        match self {
            Self::Eth => &["biwi_eth"],
            Self::Hotel => &["biwi_hotel"],
            Self::Univ => &["students001", "students003"],
            Self::Zara1 => &["crowds_zara01"],
            Self::Zara2 => &["crowds_zara02"],
        }
    }

    /// The entries of a model's training files `sources` (names or paths) that come from this
    /// scene's test recordings (`biwi_eth_train`, `…/students001.txt`): a model trained on
    /// them would forecast futures it has seen. The learned and neural forecasters refuse such
    /// a model.
    pub fn own_sources(self, sources: &[String]) -> Vec<&str> {
        sources
            .iter()
            .map(String::as_str)
            .filter(|s| {
                let name = s.rsplit(['/', '\\']).next().unwrap_or(s);
                self.test_sequences().iter().any(|seq| {
                    name.strip_prefix(seq)
                        .is_some_and(|rest| rest.is_empty() || rest.starts_with(['_', '.']))
                })
            })
            .collect()
    }

    /// The sequences whose `_train` parts form the scene's (leave-one-out) train split.
    pub fn train_sequences(self) -> Vec<&'static str> {
        let test = self.test_sequences();
        SEQUENCES
            .iter()
            .copied()
            .filter(|s| !test.contains(s))
            .collect()
    }

    /// The paper's start index on the 0.4 s grid (ETH 905, Hotel 401); `None` for the others.
    pub fn paper_start_index(self) -> Option<i64> {
        match self {
            Self::Eth => Some(905),
            Self::Hotel => Some(401),
            _ => None,
        }
    }
}

impl fmt::Display for SceneName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Paths inside the shared data directory.
#[derive(Clone, Debug)]
pub struct DataDir {
    /// The `shared/data` folder (holding `eth-ucy/` and `drcc-protocol/`).
    pub root: PathBuf,
}

impl DataDir {
    /// Wraps a root folder.
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// The data folder to use: `explicit` if given, else env `DRCC_DATA`, else `../shared/data`
    /// relative to the current directory, else `shared/data` next to the workspace
    /// (`CARGO_MANIFEST_DIR/../../shared/data`). `None` when none of them exists.
    pub fn locate(explicit: Option<&Path>) -> Option<Self> {
        if let Some(p) = explicit {
            return Some(Self::new(p));
        }
        if let Some(p) = std::env::var_os("DRCC_DATA") {
            return Some(Self::new(PathBuf::from(p)));
        }
        let candidates = [
            PathBuf::from("../shared/data"),
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"),
        ];
        candidates
            .into_iter()
            .find(|p| p.join("eth-ucy").is_dir())
            .map(Self::new)
    }

    /// `eth-ucy/trajectron_split/all_data/<seq>.txt`.
    pub fn all_data(&self, seq: &str) -> PathBuf {
        self.root
            .join("eth-ucy/trajectron_split/all_data")
            .join(format!("{seq}.txt"))
    }

    /// `eth-ucy/trajectron_split/train/<seq>_train.txt`.
    pub fn train(&self, seq: &str) -> PathBuf {
        self.root
            .join("eth-ucy/trajectron_split/train")
            .join(format!("{seq}_train.txt"))
    }

    /// `eth-ucy/trajectron_split/val/<seq>_val.txt`.
    pub fn val(&self, seq: &str) -> PathBuf {
        self.root
            .join("eth-ucy/trajectron_split/val")
            .join(format!("{seq}_val.txt"))
    }

    /// `eth-ucy/ewap/<seq>/obsmat.txt` (`seq_eth` or `seq_hotel`).
    pub fn obsmat(&self, seq: &str) -> PathBuf {
        self.root.join("eth-ucy/ewap").join(seq).join("obsmat.txt")
    }

    /// `paper/table1.csv`: the paper's Table I ([`crate::paper`]).
    pub fn paper_table(&self) -> PathBuf {
        self.root.join("paper/table1.csv")
    }

    /// `drcc-protocol/start_positions.csv`.
    pub fn start_positions(&self) -> PathBuf {
        self.root.join("drcc-protocol/start_positions.csv")
    }
}

/// Loads `start_positions.csv` (`index,x,y` with a header): element `i − 1` is run `i`'s start.
pub fn load_start_positions(path: &Path) -> Result<Vec<[f64; 2]>, DataError> {
    let text = read(path)?;
    let mut out = Vec::new();
    for (i, l) in text.lines().enumerate() {
        let line = i + 1;
        let l = l.trim_end_matches('\r');
        if l.trim().is_empty() || (i == 0 && l.starts_with("index")) {
            continue;
        }
        let toks: Vec<&str> = l.split(',').map(str::trim).collect();
        if toks.len() != 3 {
            return Err(DataError {
                path: path.to_path_buf(),
                line,
                column: toks.len().min(3) + 1,
                kind: DataErrorKind::ColumnCount {
                    found: toks.len(),
                    expected: 3,
                },
            });
        }
        let idx = parse_int(toks[0], path, line, 1)?;
        let x = parse_f64(toks[1], path, line, 2)?;
        let y = parse_f64(toks[2], path, line, 3)?;
        if idx as usize != out.len() + 1 {
            return Err(DataError {
                path: path.to_path_buf(),
                line,
                column: 1,
                kind: DataErrorKind::NotInteger {
                    token: toks[0].to_string(),
                },
            });
        }
        out.push([x, y]);
    }
    if out.is_empty() {
        return Err(DataError {
            path: path.to_path_buf(),
            line: 1,
            column: 1,
            kind: DataErrorKind::Empty,
        });
    }
    Ok(out)
}
