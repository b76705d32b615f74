//! Files of the envelope stage: the grip-limited point table (CSV with columns
//! `a_lat_mps2, a_p_mps2, v_mps`), the envelope JSON of DESIGN.md
//! (`{"c1":…, "c2":…, "c3":…, "r_pos":…, "r_neg":…}`), and [`run_fit_command`], the text
//! that `lapmcap fit GL.csv [--json]` prints.

use std::fmt::Write as _;
use std::path::Path;

use super::fit::{fit, FitOptions, FitReport};
use super::{Envelope, EnvelopeFault, GlPoint};
use crate::csvtext::{clean, header_columns};
use crate::{Error, Result};

/// Column names of the GL table.
pub const COL_A_LAT: &str = "a_lat_mps2";
pub const COL_A_P: &str = "a_p_mps2";
pub const COL_V: &str = "v_mps";

/// Read a GL table. The header names the columns (any order, extra columns ignored,
/// optional quotes and surrounding spaces); each further non-blank line is one point.
/// Errors name the file, the column and the line: a missing column, a missing, non-numeric
/// or non-finite value, a negative speed, or no data rows.
pub fn read_gl_csv(path: &Path) -> Result<Vec<GlPoint>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_gl_csv(path, &text)
}

fn parse_gl_csv(path: &Path, text: &str) -> Result<Vec<GlPoint>> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines
        .next()
        .ok_or_else(|| Error::input(path, "header", "empty file, expected a CSV header"))?;
    let names = header_columns(header);
    let col = |name: &str| {
        names.iter().position(|n| *n == name).ok_or_else(|| {
            Error::input(
                path,
                name,
                format!("column missing (header has: {})", names.join(", ")),
            )
        })
    };
    let cols = [
        (col(COL_A_LAT)?, COL_A_LAT),
        (col(COL_A_P)?, COL_A_P),
        (col(COL_V)?, COL_V),
    ];
    let mut points = Vec::new();
    for (i, line) in lines {
        let lineno = i + 1;
        let fields: Vec<&str> = line.split(',').collect();
        let mut vals = [0.0f64; 3];
        for (val, &(c, name)) in vals.iter_mut().zip(&cols) {
            let raw = fields.get(c).map(|f| clean(f)).unwrap_or("");
            if raw.is_empty() {
                return Err(Error::input(
                    path,
                    name,
                    format!("line {lineno}: missing value"),
                ));
            }
            let x: f64 = raw.parse().map_err(|_| {
                Error::input(path, name, format!("line {lineno}: not a number: {raw:?}"))
            })?;
            if !x.is_finite() {
                return Err(Error::input(
                    path,
                    name,
                    format!("line {lineno}: non-finite value {raw:?}"),
                ));
            }
            *val = x;
        }
        if vals[2] < 0.0 {
            return Err(Error::input(
                path,
                COL_V,
                format!("line {lineno}: negative speed {}", vals[2]),
            ));
        }
        points.push(GlPoint {
            a_lat: vals[0],
            a_p: vals[1],
            v: vals[2],
        });
    }
    if points.is_empty() {
        return Err(Error::input(path, "rows", "no data rows after the header"));
    }
    Ok(points)
}

/// Write a GL table that [`read_gl_csv`] reads back exactly (shortest round-trip floats).
pub fn write_gl_csv(path: &Path, points: &[GlPoint]) -> Result<()> {
    let mut s = format!("{COL_A_LAT},{COL_A_P},{COL_V}\n");
    for p in points {
        // Writing to a String cannot fail.
        let _ = writeln!(s, "{:?},{:?},{:?}", p.a_lat, p.a_p, p.v);
    }
    crate::output::write_bytes_atomic(path, s.as_bytes())
}

/// The envelope JSON of DESIGN.md, exactly `{"c1":…,"c2":…,"c3":…,"r_pos":…,"r_neg":…}`.
pub fn envelope_json(env: &Envelope) -> String {
    format!(
        "{{\"c1\":{},\"c2\":{},\"c3\":{},\"r_pos\":{},\"r_neg\":{}}}",
        json_num(env.c1),
        json_num(env.c2),
        json_num(env.c3),
        json_num(env.r_pos),
        json_num(env.r_neg)
    )
}

fn json_num(x: f64) -> String {
    serde_json::to_string(&x).unwrap_or_else(|_| "null".into())
}

/// Read an envelope JSON file (exactly the five keys, finite numbers, r± > 0).
pub fn read_envelope_json(path: &Path) -> Result<Envelope> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let env: Envelope = serde_json::from_str(&text)
        .map_err(|e| Error::input(path, "envelope", format!("not an envelope JSON: {e}")))?;
    match env.fault() {
        None => Ok(env),
        Some(EnvelopeFault::NotFinite(name)) => {
            Err(Error::input(path, name, "not a finite number"))
        }
        Some(EnvelopeFault::NotPositive(name, x)) => {
            Err(Error::input(path, name, format!("must be > 0, got {x}")))
        }
    }
}

/// Write an envelope JSON file (see [`envelope_json`]).
pub fn write_envelope_json(path: &Path, env: &Envelope) -> Result<()> {
    crate::output::write_bytes_atomic(path, (envelope_json(env) + "\n").as_bytes())
}

/// `lapmcap fit GL.csv [--json]`: read the table, fit with the default options and return
/// the text to print: the envelope JSON (one line) with `json`, otherwise a human summary
/// of the fit and its convergence that ends with the same JSON line.
pub fn run_fit_command(csv: &Path, json: bool) -> Result<String> {
    let points = read_gl_csv(csv)?;
    let report = fit(&points, &FitOptions::default()).map_err(|e| match e {
        Error::Usage(msg) => Error::input(csv, "rows", msg),
        other => other,
    })?;
    if json {
        return Ok(envelope_json(&report.envelope) + "\n");
    }
    Ok(human_report(csv, &report))
}

/// The human-readable summary of a fit.
pub fn human_report(csv: &Path, r: &FitReport) -> String {
    let e = &r.envelope;
    let mut s = String::new();
    let vm = 0.5 * (r.v_min + r.v_max);
    let _ = writeln!(
        s,
        "envelope fit of {}: {} points, v {:.1}..{:.1} m/s ({} a_lat,max)",
        csv.display(),
        r.n_points,
        r.v_min,
        r.v_max,
        r.speed_model
    );
    let _ = writeln!(
        s,
        "  c1 = {:.6e} 1/m   c2 = {:.6e} 1/s   c3 = {:.6} m/s²   r+ = {:.6}   r- = {:.6}",
        e.c1, e.c2, e.c3, e.r_pos, e.r_neg
    );
    let _ = writeln!(
        s,
        "  a_lat,max = {:.3} / {:.3} / {:.3} m/s² at {:.1} / {:.1} / {:.1} m/s",
        e.a_lat_max(r.v_min),
        e.a_lat_max(vm),
        e.a_lat_max(r.v_max),
        r.v_min,
        vm,
        r.v_max
    );
    let _ = writeln!(
        s,
        "  objective Σδ = {:.6} m/s² (initial guess {:.6}); δ mean {:.4}, rms {:.4}, max {:.4} m/s²; {:.1} % of points outside",
        r.objective,
        r.initial_objective,
        r.mean_distance,
        r.rms_distance,
        r.max_distance,
        100.0 * r.fraction_outside
    );
    let _ = writeln!(
        s,
        "  Nelder–Mead: {} runs, {} iterations, {} evaluations, last run: {}; {}",
        r.starts.len(),
        r.iterations,
        r.evaluations,
        r.termination,
        if r.converged {
            "converged"
        } else {
            "NOT converged (restarts still improving or iteration cap)"
        }
    );
    let _ = writeln!(s, "envelope JSON: {}", envelope_json(e));
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::synth::REFERENCE_ENVELOPE;

    fn p() -> &'static Path {
        Path::new("GL.csv")
    }

    #[test]
    fn parses_columns_in_any_order_with_quotes_and_crlf() {
        let t =
            "\u{feff}\"v_mps\", a_p_mps2 ,a_lat_mps2,extra\r\n30,1.5,-2,x\r\n\r\n40,-3,4e0,y\r\n";
        let pts = parse_gl_csv(p(), t).unwrap();
        assert_eq!(
            pts,
            vec![
                GlPoint {
                    a_lat: -2.0,
                    a_p: 1.5,
                    v: 30.0
                },
                GlPoint {
                    a_lat: 4.0,
                    a_p: -3.0,
                    v: 40.0
                },
            ]
        );
    }

    #[test]
    fn errors_name_file_column_and_line() {
        let e = parse_gl_csv(p(), "a_lat_mps2,v_mps\n1,2\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("GL.csv: a_p_mps2: column missing"), "{e}");
        let e = parse_gl_csv(p(), "a_lat_mps2,a_p_mps2,v_mps\n1,2,3\n1,NaN,3\n")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "GL.csv: a_p_mps2: line 3: non-finite value \"NaN\"");
        let e = parse_gl_csv(p(), "a_lat_mps2,a_p_mps2,v_mps\n1,2,abc\n")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "GL.csv: v_mps: line 2: not a number: \"abc\"");
        let e = parse_gl_csv(p(), "a_lat_mps2,a_p_mps2,v_mps\n1,,3\n")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "GL.csv: a_p_mps2: line 2: missing value");
        let e = parse_gl_csv(p(), "a_lat_mps2,a_p_mps2,v_mps\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("rows"), "{e}");
        let e = parse_gl_csv(p(), "").unwrap_err().to_string();
        assert!(e.contains("header"), "{e}");
        assert!(!e.contains('\n'));
    }

    #[test]
    fn envelope_json_is_exactly_the_contract() {
        let env = REFERENCE_ENVELOPE;
        let s = envelope_json(&env);
        assert_eq!(
            s,
            r#"{"c1":0.0012,"c2":0.02,"c3":12.0,"r_pos":0.55,"r_neg":1.05}"#
        );
        let back: Envelope = serde_json::from_str(&s).unwrap();
        assert_eq!(back, env);
    }
}
