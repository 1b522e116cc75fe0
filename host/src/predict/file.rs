//! Forecasts read from a CSV file ([`FileForecasts`]): any offline forecaster (e.g.
//! Trajectron++) plugged into the closed loop. The file is checked whole on loading: every
//! field, every (sample, step) of every forecast present exactly once.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use rand_pcg::Pcg64Mcg;

use super::{ForecastSpec, PredictError, Predictor, Query, Samples};

/// Largest sample index + 1 a forecast file may hold per (timestep, pedestrian).
pub const MAX_SAMPLES: usize = 10_000;
/// Largest forecast step a forecast file may hold.
pub const MAX_STEPS: usize = 1_000;
/// Largest timestep a forecast file may name.
pub const MAX_TIMESTEP: u64 = 1 << 40;

/// Forecast samples read from a file.
///
/// CSV with the header `timestep,ped_id,sample,step,x,y`: `timestep` is the index on the scene
/// file's 0.4 s grid at which the forecast is made (the same index as the protocol's start index,
/// e.g. ETH 905), `ped_id` the dataset id, `sample` `0..M`, `step` `1..=H` (position at
/// `timestep + step`), `x, y` in metres in the **mean-centred** frame of the scene file.
/// Pedestrians are non-reactive, so one file serves every run. A forecast missing from the file
/// is an error when it is asked for. Works with the paper's clock only (forecast times must
/// fall on the grid).
#[derive(Clone, Debug)]
pub struct FileForecasts {
    path: PathBuf,
    table: HashMap<(i64, u32), Samples>,
}

impl FileForecasts {
    /// Loads the CSV described above. Errors name the file, line and column.
    pub fn load(path: &Path) -> Result<Self, crate::data::DataError> {
        use crate::data::{DataError, DataErrorKind};
        let text = std::fs::read_to_string(path).map_err(|e| DataError {
            path: path.to_path_buf(),
            line: 0,
            column: 0,
            kind: DataErrorKind::Io(e.to_string()),
        })?;
        let err = |line: usize, column: usize, kind: DataErrorKind| DataError {
            path: path.to_path_buf(),
            line,
            column,
            kind,
        };
        // (sample, step, position, line)
        type Entry = (usize, usize, [f64; 2], usize);
        let mut raw: HashMap<(i64, u32), Vec<Entry>> = HashMap::new();
        let mut seen = false;
        for (i, l) in text.lines().enumerate() {
            let line = i + 1;
            let l = l.trim_end_matches('\r');
            if l.trim().is_empty() || (i == 0 && l.starts_with("timestep")) {
                continue;
            }
            let toks: Vec<&str> = l.split(',').map(str::trim).collect();
            if toks.len() != 6 {
                return Err(err(
                    line,
                    toks.len().min(6) + 1,
                    DataErrorKind::ColumnCount {
                        found: toks.len(),
                        expected: 6,
                    },
                ));
            }
            let mut v = [0.0f64; 6];
            for (c, t) in toks.iter().enumerate() {
                v[c] = match t.parse::<f64>() {
                    Ok(x) if x.is_finite() => x,
                    _ => {
                        return Err(err(
                            line,
                            c + 1,
                            DataErrorKind::BadNumber {
                                token: t.to_string(),
                            },
                        ));
                    }
                };
            }
            for c in 0..4 {
                if v[c].fract() != 0.0 || v[c] < 0.0 {
                    return Err(err(
                        line,
                        c + 1,
                        DataErrorKind::NotInteger {
                            token: toks[c].to_string(),
                        },
                    ));
                }
            }
            if v[3] < 1.0 {
                return Err(err(line, 4, DataErrorKind::StepZero));
            }
            // The table is dense in (sample, step): bound both, and the ids, so a typo
            // cannot ask for gigabytes (fuzz/regressions/forecast_file_parser).
            for (c, max) in [
                (0, MAX_TIMESTEP),
                (1, u64::from(u32::MAX)),
                (2, MAX_SAMPLES as u64 - 1),
                (3, MAX_STEPS as u64),
            ] {
                if v[c] > max as f64 {
                    return Err(err(
                        line,
                        c + 1,
                        DataErrorKind::TooLarge {
                            token: toks[c].to_string(),
                            max,
                        },
                    ));
                }
            }
            raw.entry((v[0] as i64, v[1] as u32)).or_default().push((
                v[2] as usize,
                v[3] as usize,
                [v[4], v[5]],
                line,
            ));
            seen = true;
        }
        if !seen {
            return Err(err(1, 1, DataErrorKind::Empty));
        }
        let mut table = HashMap::new();
        // In file order, so that the first bad forecast is the one reported.
        let mut keys: Vec<(i64, u32)> = raw.keys().copied().collect();
        keys.sort_by_key(|k| raw[k][0].3);
        let mut samples_per_forecast = None;
        for key in keys {
            let rows = &raw[&key];
            let m = rows.iter().map(|r| r.0).max().unwrap_or(0) + 1;
            let expected = *samples_per_forecast.get_or_insert(m);
            if m != expected {
                return Err(err(
                    rows[0].3,
                    1,
                    DataErrorKind::SampleCount {
                        timestep: key.0,
                        id: key.1,
                        samples: m,
                        expected,
                    },
                ));
            }
            let h = rows.iter().map(|r| r.1).max().unwrap_or(1);
            // Where each (sample, step) was read; every one must be there exactly once.
            let mut at = vec![vec![0usize; h]; m];
            let mut s = vec![vec![[0.0; 2]; h]; m];
            for &(si, st, p, line) in rows {
                let first_line = at[si][st - 1];
                if first_line != 0 {
                    return Err(err(
                        line,
                        1,
                        DataErrorKind::DuplicateForecast {
                            timestep: key.0,
                            id: key.1,
                            sample: si,
                            step: st,
                            first_line,
                        },
                    ));
                }
                at[si][st - 1] = line;
                s[si][st - 1] = p;
            }
            let present = rows.len();
            if present != m * h {
                let first_missing = (0..m)
                    .flat_map(|si| (1..=h).map(move |st| (si, st)))
                    .find(|&(si, st)| at[si][st - 1] == 0)
                    .unwrap_or((0, 1));
                return Err(err(
                    rows[0].3,
                    1,
                    DataErrorKind::IncompleteForecast {
                        timestep: key.0,
                        id: key.1,
                        samples: m,
                        steps: h,
                        present,
                        first_missing,
                    },
                ));
            }
            table.insert(key, s);
        }
        Ok(Self {
            path: path.to_path_buf(),
            table,
        })
    }

    /// Number of (timestep, pedestrian) forecasts held.
    pub fn len(&self) -> usize {
        self.table.len()
    }

    /// `true` when no forecast is held.
    pub fn is_empty(&self) -> bool {
        self.table.is_empty()
    }
}

impl Predictor for FileForecasts {
    fn name(&self) -> String {
        format!("file:{}", self.path.display())
    }

    fn predict(
        &self,
        query: &Query<'_>,
        spec: &ForecastSpec,
        _rng: &mut Pcg64Mcg,
    ) -> Result<Samples, PredictError> {
        let ts = query.grid.round();
        if (query.grid - ts).abs() > 1e-6 {
            return Err(PredictError(format!(
                "{}: forecast time {} s is not on the 0.4 s grid (use the paper's clock)",
                self.path.display(),
                query.time
            )));
        }
        let s = self.table.get(&(ts as i64, query.id)).ok_or_else(|| {
            PredictError(format!(
                "{}: no forecast for timestep {} pedestrian {}",
                self.path.display(),
                ts,
                query.id
            ))
        })?;
        if s.len() < 2 {
            return Err(PredictError(format!(
                "{}: timestep {ts} pedestrian {}: fewer than 2 samples",
                self.path.display(),
                query.id
            )));
        }
        // Every (sample, step) is there: `load` refuses a forecast with one missing.
        let h = spec.steps.min(s[0].len());
        Ok(s.iter().map(|sample| sample[..h].to_vec()).collect())
    }
}
