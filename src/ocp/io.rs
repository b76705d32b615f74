//! File edges of the `solve` command (DESIGN.md, CLI contract): the curvature CSV
//! (`s_m, gamma_1pm`, optional `slope_rad, v_max_mps`; one closed lap without a repeated
//! closing row), the envelope JSON, and the JSON the command prints.

use std::path::{Path, PathBuf};

pub use super::ProblemKind;
use super::{solve, Problem, SolveOptions};
use crate::error::{Error, Result};
use crate::track::{grid, GridProfile};
use crate::vehicle::Vehicle;

/// Arguments of `lapmcap solve`.
#[derive(Debug, Clone, PartialEq)]
pub struct SolveCommand {
    pub curvature: PathBuf,
    pub ds: f64,
    /// None: the built-in F1 hybrid car.
    pub vehicle: Option<PathBuf>,
    pub envelope: PathBuf,
    pub problem: ProblemKind,
    pub kappa: f64,
    /// Where to write the JSON as well.
    pub json: Option<PathBuf>,
}

/// Runs `lapmcap solve` and returns its JSON (also written to `cmd.json` if given).
pub fn run_solve_command(cmd: &SolveCommand) -> Result<String> {
    if !(cmd.ds.is_finite() && cmd.ds > 0.0) {
        return Err(Error::Usage(format!("--ds must be > 0, got {}", cmd.ds)));
    }
    if !(cmd.kappa.is_finite() && cmd.kappa > 0.0) {
        return Err(Error::Usage(format!(
            "--kappa must be > 0, got {}",
            cmd.kappa
        )));
    }
    let profile = read_curvature_csv(&cmd.curvature, cmd.ds)?;
    let vehicle = match &cmd.vehicle {
        Some(p) => Vehicle::from_file(p)?,
        None => Vehicle::f1_hybrid(),
    };
    let envelope = crate::envelope::read_envelope_json(&cmd.envelope)?;
    let problem = match cmd.problem {
        ProblemKind::P1 => Problem::P1(envelope),
        ProblemKind::P3 => Problem::P3,
    };
    let opts = SolveOptions {
        kappa: cmd.kappa,
        ..SolveOptions::default()
    };
    let mut sol = solve(&profile, &vehicle, problem, &opts)?;
    // The contract reports the envelope given, also for Problem 3 (which does not use it).
    sol.envelope = Some(envelope);
    let text = serde_json::to_string_pretty(&sol)
        .map_err(|e| Error::Solver(format!("cannot encode the solution as JSON: {e}")))?;
    if let Some(out) = &cmd.json {
        crate::output::write_bytes_atomic(out, format!("{text}\n").as_bytes())?;
    }
    Ok(text)
}

/// Reads a curvature CSV and puts it on the grid of spacing ≈ `ds`.
pub fn read_curvature_csv(path: &Path, ds: f64) -> Result<GridProfile> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_curvature_csv(&text, path, ds)
}

/// Parses curvature CSV text; `path` names it in errors. Rows exactly on the grid are
/// taken as they are; other rows are resampled by periodic linear interpolation.
pub fn parse_curvature_csv(text: &str, path: &Path, ds: f64) -> Result<GridProfile> {
    if !(ds.is_finite() && ds > 0.0) {
        return Err(Error::Usage(format!("grid spacing must be > 0, got {ds}")));
    }
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    let (_, header) = lines
        .next()
        .ok_or_else(|| Error::input(path, "header", "empty file"))?;
    let cols = crate::csvtext::header_columns(header);
    let find = |name: &str| cols.iter().position(|c| c == name);
    let i_s = find("s_m").ok_or_else(|| Error::input(path, "header", "missing column s_m"))?;
    let i_g = find("gamma_1pm")
        .ok_or_else(|| Error::input(path, "header", "missing column gamma_1pm"))?;
    let i_t = find("slope_rad");
    let i_v = find("v_max_mps");
    let (mut s, mut g, mut th, mut vm) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (line, l) in lines {
        if l.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        let field = |i: usize, name: &str| -> Result<f64> {
            let raw = f.get(i).ok_or_else(|| {
                Error::input(path, format!("row {line}, column {name}"), "missing value")
            })?;
            let x: f64 = raw.parse().map_err(|_| {
                Error::input(
                    path,
                    format!("row {line}, column {name}"),
                    format!("not a number: '{raw}'"),
                )
            })?;
            if !x.is_finite() {
                return Err(Error::input(
                    path,
                    format!("row {line}, column {name}"),
                    "must be finite",
                ));
            }
            Ok(x)
        };
        s.push(field(i_s, "s_m")?);
        g.push(field(i_g, "gamma_1pm")?);
        th.push(match i_t {
            Some(i) => field(i, "slope_rad")?,
            None => 0.0,
        });
        if let Some(i) = i_v {
            let raw = f.get(i).copied().unwrap_or("");
            let v = if raw.is_empty() {
                f64::INFINITY
            } else {
                let x: f64 = raw.parse().map_err(|_| {
                    Error::input(
                        path,
                        format!("row {line}, column v_max_mps"),
                        format!("not a number: '{raw}'"),
                    )
                })?;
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
                return Err(Error::input(
                    path,
                    format!("row {line}, column s_m"),
                    format!("must increase (got {b} after {a})"),
                ));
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
    let lap = s[m - 1] + (s[m - 1] - s[m - 2]) - s[0];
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

/// Writes a grid profile as a curvature CSV of the CLI contract (for tests, benches and
/// the reference script).
pub fn write_curvature_csv(path: &Path, profile: &GridProfile) -> Result<()> {
    let mut out = String::from("s_m,gamma_1pm,slope_rad,v_max_mps\n");
    for k in 0..profile.n() {
        let vm = profile.v_max[k];
        let vm = if vm.is_finite() {
            format!("{vm:.17e}")
        } else {
            String::new()
        };
        out.push_str(&format!(
            "{:.17e},{:.17e},{:.17e},{vm}\n",
            profile.s_m[k], profile.gamma[k], profile.slope[k]
        ));
    }
    crate::output::write_bytes_atomic(path, out.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_grid_rows_are_kept_and_lap_closes() {
        let text = "s_m,gamma_1pm,v_max_mps\n0,0.01,\n5,0.02,40\n10,0.03,nan\n15,0.04,-1\n";
        let p = parse_curvature_csv(text, Path::new("c.csv"), 5.0).unwrap();
        assert_eq!(p.n(), 4);
        assert!((p.lap_length() - 20.0).abs() < 1e-12);
        assert_eq!(p.gamma, vec![0.01, 0.02, 0.03, 0.04]);
        assert!(p.v_max[0].is_infinite() && p.v_max[2].is_infinite() && p.v_max[3].is_infinite());
        assert_eq!(p.v_max[1], 40.0);
    }

    #[test]
    fn off_grid_rows_are_interpolated() {
        let text = "s_m,gamma_1pm\n100,0\n110,0.01\n120,0.02\n130,0.01\n";
        let p = parse_curvature_csv(text, Path::new("c.csv"), 5.0).unwrap();
        assert_eq!(p.n(), 8);
        assert!((p.gamma[1] - 0.005).abs() < 1e-12);
        assert!((p.gamma[7] - 0.005).abs() < 1e-12);
    }

    #[test]
    fn errors_name_row_and_column() {
        let e = parse_curvature_csv("s_m,gamma_1pm\n0,0\n5,x\n10,0\n", Path::new("c.csv"), 5.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("c.csv") && e.contains("row 3") && e.contains("gamma_1pm"),
            "{e}"
        );
        let e = parse_curvature_csv("s_m,gamma\n0,0\n", Path::new("c.csv"), 5.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("gamma_1pm"), "{e}");
        let e = parse_curvature_csv("s_m,gamma_1pm\n0,0\n5,0\n5,0\n", Path::new("c.csv"), 5.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("row 4") && e.contains("s_m"), "{e}");
    }
}
