//! Files of the envelope stage: the grip-limited point table (CSV with columns
//! `a_lat_mps2, a_p_mps2, v_mps`, read and written through [`crate::csvio`]) and the
//! envelope JSON of DESIGN.md (`{"c1":…, "c2":…, "c3":…, "r_pos":…, "r_neg":…}`).

use std::path::Path;

use super::check::{check_envelope, CheckOptions, EnvelopeCheck};
use super::fit::{fit, FitOptions, FitReport};
use super::{Envelope, EnvelopeFault, GlPoint};
use crate::atomic::write_bytes_atomic;
use crate::csvio::{to_csv_text, CsvTable};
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
    gl_points(&CsvTable::read(path)?)
}

fn gl_points(table: &CsvTable) -> Result<Vec<GlPoint>> {
    let (ia, ip, iv) = (
        table.column(COL_A_LAT)?,
        table.column(COL_A_P)?,
        table.column(COL_V)?,
    );
    let mut points = Vec::with_capacity(table.len());
    for row in table.rows() {
        let p = GlPoint {
            a_lat: row.number(ia)?,
            a_p: row.number(ip)?,
            v: row.number(iv)?,
        };
        if p.v < 0.0 {
            return Err(row.error(iv, format!("negative speed {}", p.v)));
        }
        points.push(p);
    }
    if points.is_empty() {
        return Err(Error::input(
            table.path(),
            "rows",
            "no data rows after the header",
        ));
    }
    Ok(points)
}

/// `lapmcap fit`: the Problem 2 fit of a GL table with `opts`, and the check of the
/// fitted envelope against the table. Faults of the points (too few in a half, no
/// lateral acceleration) name the file.
pub fn fit_gl_file(path: &Path, opts: &FitOptions) -> Result<(FitReport, EnvelopeCheck)> {
    let points = read_gl_csv(path)?;
    let report = fit(&points, opts).map_err(|e| e.in_file(path))?;
    let check = check_envelope(&report.envelope, &points, &CheckOptions::default());
    Ok((report, check))
}

/// Write a GL table that [`read_gl_csv`] reads back exactly (shortest round-trip floats).
pub fn write_gl_csv(path: &Path, points: &[GlPoint]) -> Result<()> {
    let rows = points
        .iter()
        .map(|p| [p.a_lat, p.a_p, p.v].map(|x| format!("{x:?}")));
    let text = to_csv_text(&[COL_A_LAT, COL_A_P, COL_V], rows)?;
    write_bytes_atomic(path, text.as_bytes())
}

/// The envelope JSON of DESIGN.md, exactly `{"c1":…,"c2":…,"c3":…,"r_pos":…,"r_neg":…}`
/// for the paper's half-ellipses, with `,"rho":…` after them for a combined radius.
pub fn envelope_json(env: &Envelope) -> String {
    let rho = if env.is_paper_shape() {
        String::new()
    } else {
        format!(",\"rho\":{}", json_num(env.rho))
    };
    format!(
        "{{\"c1\":{},\"c2\":{},\"c3\":{},\"r_pos\":{},\"r_neg\":{}{rho}}}",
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

/// Read an envelope JSON file (exactly the five keys and optionally `rho`, finite numbers,
/// r± > 0, c2 ≥ 0, 1 ≤ ρ ≤ √2).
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
        Some(EnvelopeFault::RhoOutOfRange(x)) => Err(Error::input(
            path,
            "rho",
            format!("{x} {}", super::RHO_RANGE),
        )),
        Some(EnvelopeFault::NotExact(name, x)) => Err(Error::input(
            path,
            name,
            format!("{x} {}", super::EXACTNESS),
        )),
    }
}

/// Write an envelope JSON file (see [`envelope_json`]).
pub fn write_envelope_json(path: &Path, env: &Envelope) -> Result<()> {
    write_bytes_atomic(path, (envelope_json(env) + "\n").as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::synth::REFERENCE_ENVELOPE;

    fn p() -> &'static Path {
        Path::new("GL.csv")
    }

    fn parse_gl_csv(path: &Path, text: &str) -> Result<Vec<GlPoint>> {
        gl_points(&CsvTable::parse(path, text.as_bytes())?)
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
