//! Closed-lap profiles on the distance grid of DESIGN.md, the input of the optimal-control
//! problems: the grid itself (N = round(S/Δs), Δs_eff = S/N), curvature γ(s), slope θ(s)
//! and an optional v_max(s); periodic resampling of a closed-lap profile onto the grid;
//! the curvature CSV of the `solve` command (`s_m, gamma_1pm[, slope_rad, v_max_mps]`, one
//! closed lap without a repeated closing row); and the profile of an x/y racing line.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::curvature::Polyline;
use crate::csvio::CsvTable;
use crate::error::{Error, Result};
use crate::numeric::interp;

/// Spacing of the smoothed racing line before it is resampled onto the grid [m].
const RACELINE_STEP_M: f64 = 1.0;

/// A closed lap sampled at N nodes s_k = k·Δs_eff, k = 0..N-1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridProfile {
    /// Δs_eff [m].
    pub ds: f64,
    /// s_k [m].
    pub s_m: Vec<f64>,
    /// γ_k [1/m], > 0 in left-hand corners.
    pub gamma: Vec<f64>,
    /// θ_k [rad], > 0 uphill.
    pub slope: Vec<f64>,
    /// v_max,k [m/s]; `f64::INFINITY` where unbounded.
    pub v_max: Vec<f64>,
}

/// The grid of DESIGN.md for a lap of length `lap_length` at nominal spacing `ds`:
/// returns (N, Δs_eff) with N = round(S/Δs) ≥ 3.
pub fn grid(lap_length: f64, ds: f64) -> (usize, f64) {
    let n = ((lap_length / ds).round() as usize).max(3);
    (n, lap_length / n as f64)
}

/// The finest grid spacing lapmcap builds [m]: below it no logged signal resolves
/// anything, and the node count (and memory) would follow a typo.
pub const MIN_DS_M: f64 = 0.1;
/// The longest lap lapmcap accepts [m] (the Nordschleife is 20.8 km): a longer one is a
/// unit or data error, refused before anything is allocated for it.
pub const MAX_LAP_M: f64 = 100_000.0;

/// A grid spacing a user asked for, checked: finite and at least [`MIN_DS_M`].
pub fn check_ds(ds: f64) -> Result<f64> {
    if ds.is_finite() && ds >= MIN_DS_M {
        Ok(ds)
    } else {
        Err(Error::Usage(format!(
            "--ds must be at least {MIN_DS_M} m, got {ds}"
        )))
    }
}

/// A lap or circuit length read from `path` (`field`), checked: finite, > 0 and at most
/// [`MAX_LAP_M`].
pub fn check_lap_length(path: &Path, field: &str, length_m: f64) -> Result<f64> {
    if length_m.is_finite() && length_m > 0.0 && length_m <= MAX_LAP_M {
        Ok(length_m)
    } else {
        Err(Error::input(
            path,
            field,
            format!(
                "a lap of {length_m} m: a circuit is longer than 0 and at most {} km",
                MAX_LAP_M / 1000.0
            ),
        ))
    }
}

impl GridProfile {
    /// Number of nodes N.
    pub fn n(&self) -> usize {
        self.s_m.len()
    }

    /// Lap length S = N·Δs_eff.
    pub fn lap_length(&self) -> f64 {
        self.ds * self.n() as f64
    }

    /// Resamples a closed-lap profile given at positions `s` (increasing, first row at
    /// `s[0]`, lap length `lap_length`) onto the grid with spacing ≈ `ds`, by periodic
    /// linear interpolation. `v_max` entries that are NaN or ≤ 0 mean unbounded.
    pub fn from_samples(
        s: &[f64],
        gamma: &[f64],
        slope: Option<&[f64]>,
        v_max: Option<&[f64]>,
        lap_length: f64,
        ds: f64,
    ) -> GridProfile {
        let (n, ds_eff) = grid(lap_length, ds);
        let s0 = s[0];
        let grid_s: Vec<f64> = (0..n).map(|k| k as f64 * ds_eff).collect();
        let rel: Vec<f64> = s.iter().map(|x| x - s0).collect();
        let at = |y: &[f64]| -> Vec<f64> {
            grid_s
                .iter()
                .map(|&q| interp::periodic(&rel, y, lap_length, q))
                .collect()
        };
        let gamma_g = at(gamma);
        let slope_g = slope.map(at).unwrap_or_else(|| vec![0.0; n]);
        let v_max_g = match v_max {
            None => vec![f64::INFINITY; n],
            Some(vm) => {
                // An unbounded neighbour keeps the node unbounded: bounded and unbounded
                // stretches are not blended.
                let clean: Vec<f64> = vm
                    .iter()
                    .map(|&x| {
                        if x.is_finite() && x > 0.0 {
                            x
                        } else {
                            f64::INFINITY
                        }
                    })
                    .collect();
                at(&clean)
                    .into_iter()
                    .map(|v| if v.is_nan() { f64::INFINITY } else { v })
                    .collect()
            }
        };
        GridProfile {
            ds: ds_eff,
            s_m: grid_s,
            gamma: gamma_g,
            slope: slope_g,
            v_max: v_max_g,
        }
    }

    /// The flat, unbounded grid profile of an x/y racing-line CSV (`x_m, y_m` columns, see
    /// [`Polyline::from_csv`]) at spacing ≈ `ds`: the x/y curvature method with Gaussian
    /// σ = `smoothing_m` (the OpenStreetMap lines are noisy), parametrised by the arc
    /// length of the smoothed line, as the simulator's tracks are.
    pub fn from_raceline(path: &Path, ds: f64, smoothing_m: f64) -> Result<GridProfile> {
        let c = Polyline::from_csv(path)?
            .curve(smoothing_m, RACELINE_STEP_M)
            .by_arc_length(RACELINE_STEP_M);
        Ok(GridProfile::from_samples(
            &c.s, &c.gamma, None, None, c.length_m, ds,
        ))
    }

    /// Reads a curvature CSV and puts it on the grid of spacing ≈ `ds`.
    pub fn read_csv(path: &Path, ds: f64) -> Result<GridProfile> {
        let table = CsvTable::read(path)?;
        GridProfile::from_csv(&table, ds)
    }

    /// The profile of a curvature CSV table. Rows exactly on the grid are taken as they
    /// are; other rows are resampled by periodic linear interpolation. An empty, NaN or
    /// non-positive v_max means unbounded.
    pub fn from_csv(table: &CsvTable, ds: f64) -> Result<GridProfile> {
        let ds = check_ds(ds)?;
        let path = table.path();
        let i_s = table.column("s_m")?;
        let i_g = table.column("gamma_1pm")?;
        let i_t = table.find("slope_rad");
        let i_v = table.find("v_max_mps");
        let (mut s, mut g, mut th, mut vm) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for row in table.rows() {
            s.push(row.number(i_s)?);
            g.push(row.number(i_g)?);
            th.push(match i_t {
                Some(i) => row.number(i)?,
                None => 0.0,
            });
            if let Some(i) = i_v {
                let raw = row.raw(i);
                let v = if raw.is_empty() {
                    f64::INFINITY
                } else {
                    let x: f64 = raw
                        .parse()
                        .map_err(|_| row.error(i, format!("not a number: {raw:?}")))?;
                    if x.is_finite() && x > 0.0 {
                        x
                    } else {
                        f64::INFINITY
                    }
                };
                vm.push(v);
            }
            if let [.., a, b] = s.as_slice() {
                if b <= a {
                    return Err(row.error(i_s, format!("must increase (got {b} after {a})")));
                }
            }
        }
        let m = s.len();
        if m < 3 {
            return Err(Error::input(
                path,
                "s_m",
                format!("need at least 3 rows, got {m}"),
            ));
        }
        let lap = check_lap_length(path, "s_m", s[m - 1] + (s[m - 1] - s[m - 2]) - s[0])?;
        let (n, ds_eff) = grid(lap, ds);
        let on_grid = m == n
            && s.iter()
                .enumerate()
                .all(|(i, &si)| (si - s[0] - i as f64 * ds_eff).abs() <= 1e-6 * ds_eff);
        let v_max = (i_v.is_some()).then_some(vm);
        if on_grid {
            return Ok(GridProfile {
                ds: ds_eff,
                s_m: (0..n).map(|k| k as f64 * ds_eff).collect(),
                gamma: g,
                slope: th,
                v_max: v_max.unwrap_or_else(|| vec![f64::INFINITY; n]),
            });
        }
        Ok(GridProfile::from_samples(
            &s,
            &g,
            Some(&th),
            v_max.as_deref(),
            lap,
            ds,
        ))
    }

    /// Writes the profile as a curvature CSV of the CLI contract (17 significant digits,
    /// so it reads back exactly), atomically.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let rows = (0..self.n()).map(|k| {
            let vm = self.v_max[k];
            vec![
                format!("{:.17e}", self.s_m[k]),
                format!("{:.17e}", self.gamma[k]),
                format!("{:.17e}", self.slope[k]),
                if vm.is_finite() {
                    format!("{vm:.17e}")
                } else {
                    String::new()
                },
            ]
        });
        let text =
            crate::csvio::to_csv_text(&["s_m", "gamma_1pm", "slope_rad", "v_max_mps"], rows)?;
        crate::atomic::write_bytes_atomic(path, text.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str, ds: f64) -> Result<GridProfile> {
        let t = CsvTable::parse(Path::new("c.csv"), text.as_bytes())?;
        GridProfile::from_csv(&t, ds)
    }

    #[test]
    fn grid_rounds_and_spreads() {
        let (n, ds) = grid(5891.0, 5.0);
        assert_eq!(n, 1178);
        assert!((ds * n as f64 - 5891.0).abs() < 1e-9);
    }

    #[test]
    fn resampling_keeps_unbounded_vmax() {
        let s = [0.0, 10.0, 20.0, 30.0];
        let g = [0.0; 4];
        let vm = [f64::NAN, 50.0, 50.0, 0.0];
        let p = GridProfile::from_samples(&s, &g, None, Some(&vm), 40.0, 5.0);
        assert_eq!(p.n(), 8);
        assert!(p.v_max[0].is_infinite());
        assert_eq!(p.v_max[2], 50.0);
        assert_eq!(p.v_max[3], 50.0);
        assert!(p.v_max[6].is_infinite());
    }

    #[test]
    fn on_grid_rows_are_kept_and_lap_closes() {
        let text = "s_m,gamma_1pm,v_max_mps\n0,0.01,\n5,0.02,40\n10,0.03,nan\n15,0.04,-1\n";
        let p = parse(text, 5.0).unwrap();
        assert_eq!(p.n(), 4);
        assert!((p.lap_length() - 20.0).abs() < 1e-12);
        assert_eq!(p.gamma, vec![0.01, 0.02, 0.03, 0.04]);
        assert!(p.v_max[0].is_infinite() && p.v_max[2].is_infinite() && p.v_max[3].is_infinite());
        assert_eq!(p.v_max[1], 40.0);
    }

    #[test]
    fn off_grid_rows_are_interpolated() {
        let text = "s_m,gamma_1pm\n100,0\n110,0.01\n120,0.02\n130,0.01\n";
        let p = parse(text, 5.0).unwrap();
        assert_eq!(p.n(), 8);
        assert!((p.gamma[1] - 0.005).abs() < 1e-12);
        assert!((p.gamma[7] - 0.005).abs() < 1e-12);
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = parse("s_m,gamma_1pm\n0,0\n5,x\n10,0\n", 5.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("c.csv") && e.contains("line 3") && e.contains("gamma_1pm"),
            "{e}"
        );
        let e = parse("s_m,gamma\n0,0\n", 5.0).unwrap_err().to_string();
        assert!(e.contains("gamma_1pm"), "{e}");
        let e = parse("s_m,gamma_1pm\n0,0\n5,0\n5,0\n", 5.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 4") && e.contains("s_m"), "{e}");
    }

    #[test]
    fn csv_round_trip_is_exact() {
        let p = GridProfile {
            ds: 5.0,
            s_m: vec![0.0, 5.0, 10.0],
            gamma: vec![0.1, -1.0 / 3.0, 2e-7],
            slope: vec![0.0, 0.01, -0.02],
            v_max: vec![f64::INFINITY, 40.5, 1.0 / 7.0],
        };
        let dir = std::env::temp_dir().join(format!("lapmcap-profile-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("c.csv");
        p.write_csv(&f).unwrap();
        let q = GridProfile::read_csv(&f, 5.0).unwrap();
        assert_eq!(p, q);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
