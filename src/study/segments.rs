//! Where the time went: the lap split into corners and straights from the curvature γ(s)
//! (or into sectors given in a TOML file), and per segment the Euler time of the measured
//! lap, of Problem 1 and of Problem 3, the minimum speeds, the braking points and the
//! throttle-application points. One table for every output (summary JSON, `compare`, the
//! report).
//!
//! Definitions, all on the shared Δs grid:
//! - a corner is a run of nodes with |γ| ≥ `corner_gamma_1pm` (extended while |γ| stays
//!   above half of it), turning one way; runs of the same direction closer than
//!   `merge_gap_m` merge; shorter than `min_corner_m` they are dropped. A corner segment
//!   starts at the measured lap's braking point when the driver brakes before the turn-in
//!   (so the braking zone belongs to the corner it serves) and ends where |γ| falls.
//! - braking point: searching backward from the profile's minimum-speed node of the
//!   corner, the first node of the braking run: propulsive acceleration
//!   a_p = a_long + F_d/m below −`brake_mps2` (so aerodynamic drag on a lift does not
//!   count as braking). Measured: the table's a_p; optimal: the solution's a_p. Both are
//!   read at the nodes, so a point is resolved to Δs (measured: the first node past the
//!   onset; optimal: the Euler step that starts braking, which lands equally late).
//! - throttle-application point: the first node after the minimum-speed node where the
//!   car accelerates again, a_long = Δ(v²/2)/Δs above `throttle_accel_mps2`.
//! - loss: measured time − optimal time of the segment (> 0: the optimum is faster there).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::lap::LapTable;
use crate::study::Optimal;

/// How the lap is split.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentOptions {
    /// A node belongs to a corner when |γ| is at least this [1/m] (radius 1/γ).
    pub corner_gamma_1pm: f64,
    /// Same-direction corners closer than this merge [m].
    pub merge_gap_m: f64,
    /// Corners shorter than this are dropped [m].
    pub min_corner_m: f64,
    /// Braking: a_p below minus this [m/s²].
    pub brake_mps2: f64,
    /// Throttle application: a_long above this after the minimum speed [m/s²].
    pub throttle_accel_mps2: f64,
    /// Given sectors instead of the curvature split (and the file they came from).
    pub sectors: Option<(Vec<Sector>, String)>,
}

impl Default for SegmentOptions {
    fn default() -> Self {
        SegmentOptions {
            corner_gamma_1pm: 1.0 / 500.0,
            merge_gap_m: 40.0,
            min_corner_m: 20.0,
            brake_mps2: 5.0,
            throttle_accel_mps2: 1.0,
            sectors: None,
        }
    }
}

/// A given sector: it runs from `start_m` to the next sector's start (the last one to
/// the end of the lap).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sector {
    pub name: String,
    pub start_m: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SectorFile {
    version: u32,
    #[serde(rename = "sector")]
    sectors: Vec<Sector>,
}

/// The version of the sectors file this build reads.
pub const SECTORS_VERSION: u32 = 1;

/// Reads a sectors TOML file: `version = 1` and `[[sector]]` tables with `name` and
/// `start_m`, in increasing `start_m`.
pub fn read_sectors(path: &Path) -> Result<Vec<Sector>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let f: SectorFile =
        toml::from_str(&text).map_err(|e| Error::input(path, "sectors", e.message()))?;
    if f.version != SECTORS_VERSION {
        return Err(Error::input(
            path,
            "version",
            format!(
                "sectors file version {} is not the version {SECTORS_VERSION} this lapmcap reads",
                f.version
            ),
        ));
    }
    if f.sectors.is_empty() {
        return Err(Error::input(path, "sector", "no [[sector]] given"));
    }
    for (i, s) in f.sectors.iter().enumerate() {
        if s.name.trim().is_empty() {
            return Err(Error::input(path, format!("sector[{i}].name"), "empty"));
        }
        let prev = if i == 0 {
            -1.0
        } else {
            f.sectors[i - 1].start_m
        };
        if !(s.start_m.is_finite() && s.start_m >= 0.0 && s.start_m > prev) {
            return Err(Error::input(
                path,
                format!("sector[{i}].start_m"),
                format!(
                    "{} is not ≥ 0 and above the previous sector's start",
                    s.start_m
                ),
            ));
        }
    }
    Ok(f.sectors)
}

/// What a segment is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SegmentKind {
    Corner,
    Straight,
    /// A sector given by the user.
    Sector,
}

/// Braking point, minimum speed and throttle point of one speed profile in a segment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentPoints {
    /// Euler time Σ Δs/v over the segment's nodes [s].
    pub time_s: f64,
    /// Lowest speed in the segment [m/s] and where [m].
    pub v_min_mps: f64,
    pub v_min_at_m: f64,
    /// Where braking for the corner starts [m] (corners only, when the profile brakes).
    pub brake_point_m: Option<f64>,
    /// Where the car accelerates again after the minimum speed [m] (corners only).
    pub throttle_point_m: Option<f64>,
}

/// One segment of the lap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// "T1", "T2", … for corners, "S1", … for straights, the name of a given sector.
    pub name: String,
    pub kind: SegmentKind,
    /// "left" or "right" for a corner.
    pub direction: Option<String>,
    /// [s_start, s_end) along the lap [m].
    pub s_start_m: f64,
    pub s_end_m: f64,
    pub measured: SegmentPoints,
    pub p1: Option<SegmentPoints>,
    pub p3: Option<SegmentPoints>,
    /// Measured − Problem 1 time [s] (> 0: Problem 1 is faster here).
    pub loss_p1_s: Option<f64>,
    /// Measured − Problem 3 time [s].
    pub loss_p3_s: Option<f64>,
}

impl Segment {
    /// Measured − Problem 1 braking point [m] (< 0: the driver brakes earlier).
    pub fn brake_delta_p1_m(&self) -> Option<f64> {
        Some(self.measured.brake_point_m? - self.p1?.brake_point_m?)
    }
}

/// The segments of a lap, in lap order, covering [0, S).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentTable {
    /// "curvature" or the sectors file.
    pub source: String,
    pub segments: Vec<Segment>,
}

impl SegmentTable {
    /// The `n` segments with the largest loss against Problem 1, largest first.
    pub fn largest_losses(&self, n: usize) -> Vec<&Segment> {
        let mut v: Vec<&Segment> = self
            .segments
            .iter()
            .filter(|s| s.loss_p1_s.is_some())
            .collect();
        v.sort_by(|a, b| {
            b.loss_p1_s
                .unwrap_or(0.0)
                .total_cmp(&a.loss_p1_s.unwrap_or(0.0))
        });
        v.truncate(n);
        v
    }
}

/// Node ranges [a, b) of the segments, with kind and direction.
type Span = (usize, usize, SegmentKind, Option<String>, String);

/// A speed profile on the grid with its propulsive acceleration.
struct Profile<'a> {
    v: &'a [f64],
    a_p: &'a [f64],
}

impl Profile<'_> {
    fn a_long(&self, k: usize, ds: f64) -> f64 {
        let n = self.v.len();
        let next = self.v[(k + 1) % n];
        (next * next - self.v[k] * self.v[k]) / (2.0 * ds)
    }

    fn points(
        &self,
        a: usize,
        b: usize,
        window: (usize, usize),
        corner: bool,
        ds: f64,
        o: &SegmentOptions,
    ) -> SegmentPoints {
        let time_s = (a..b).map(|k| ds / self.v[k]).sum();
        let kmin = (a..b)
            .min_by(|&i, &j| self.v[i].total_cmp(&self.v[j]))
            .unwrap_or(a);
        let (mut brake, mut throttle) = (None, None);
        if corner {
            // Backward from the minimum: skip to the braking run, then to its first node.
            let lo = window.0;
            let mut k = kmin;
            while k > lo && self.a_p[k] >= -o.brake_mps2 {
                k -= 1;
            }
            if self.a_p[k] < -o.brake_mps2 {
                while k > lo && self.a_p[k - 1] < -o.brake_mps2 {
                    k -= 1;
                }
                brake = Some(k as f64 * ds);
            }
            throttle = (kmin..window.1.max(kmin + 1))
                .find(|&j| self.a_long(j, ds) > o.throttle_accel_mps2)
                .map(|j| j as f64 * ds);
        }
        SegmentPoints {
            time_s,
            v_min_mps: self.v[kmin],
            v_min_at_m: kmin as f64 * ds,
            brake_point_m: brake,
            throttle_point_m: throttle,
        }
    }
}

/// Corner runs [a, b] of nodes (inclusive) with their turning sign, from γ.
fn corner_runs(gamma: &[f64], ds: f64, o: &SegmentOptions) -> Vec<(usize, usize, f64)> {
    let n = gamma.len();
    let mut runs: Vec<(usize, usize, f64)> = Vec::new();
    let mut k = 0;
    while k < n {
        if gamma[k].abs() < o.corner_gamma_1pm {
            k += 1;
            continue;
        }
        let sign = gamma[k].signum();
        let mut b = k;
        while b + 1 < n && gamma[b + 1] * sign >= 0.5 * o.corner_gamma_1pm {
            b += 1;
        }
        let mut a = k;
        while a > 0 && gamma[a - 1] * sign >= 0.5 * o.corner_gamma_1pm {
            a -= 1;
        }
        if let Some(last) = runs.last_mut() {
            if last.2 == sign && (a as f64 - last.1 as f64) * ds <= o.merge_gap_m {
                last.1 = b;
                k = b + 1;
                continue;
            }
        }
        runs.push((a, b, sign));
        k = b + 1;
    }
    runs.retain(|r| (r.1 + 1 - r.0) as f64 * ds >= o.min_corner_m);
    runs
}

fn spans_from_curvature(t: &LapTable, o: &SegmentOptions) -> Vec<Span> {
    let (n, ds) = (t.n(), t.ds);
    let runs = corner_runs(&t.gamma_1pm, ds, o);
    let measured = Profile {
        v: &t.v_mps,
        a_p: &t.a_p_mps2,
    };
    let mut spans = Vec::new();
    let mut prev_end = 0usize;
    for (i, &(a, b, sign)) in runs.iter().enumerate() {
        // The corner starts at the measured braking point when it precedes the turn-in.
        let p = measured.points(a, b + 1, (prev_end, b + 1), true, ds, o);
        let start = p
            .brake_point_m
            .map(|s| ((s / ds).round() as usize).min(a))
            .unwrap_or(a)
            .max(prev_end);
        if start > prev_end {
            spans.push((prev_end, start, SegmentKind::Straight, None, String::new()));
        }
        let dir = if sign > 0.0 { "left" } else { "right" };
        spans.push((
            start,
            b + 1,
            SegmentKind::Corner,
            Some(dir.to_string()),
            format!("T{}", i + 1),
        ));
        prev_end = b + 1;
    }
    if prev_end < n {
        spans.push((prev_end, n, SegmentKind::Straight, None, String::new()));
    }
    let mut s = 0;
    for sp in spans.iter_mut().filter(|sp| sp.2 == SegmentKind::Straight) {
        s += 1;
        sp.4 = format!("S{s}");
    }
    spans
}

fn spans_from_sectors(t: &LapTable, sectors: &[Sector], file: &str) -> Result<Vec<Span>> {
    let (n, ds) = (t.n(), t.ds);
    let node = |s: f64| ((s / ds).round() as usize).min(n);
    let mut starts: Vec<(usize, String)> = sectors
        .iter()
        .map(|s| (node(s.start_m), s.name.clone()))
        .collect();
    if let Some(last) = sectors.last() {
        if last.start_m >= t.lap_length_m {
            return Err(Error::input(
                file,
                "sector.start_m",
                format!(
                    "sector {} starts at {} m, beyond the lap's {:.1} m",
                    last.name, last.start_m, t.lap_length_m
                ),
            ));
        }
    }
    if starts[0].0 > 0 {
        starts.insert(0, (0, "(start)".to_string()));
    }
    let mut spans = Vec::new();
    for (i, (a, name)) in starts.iter().enumerate() {
        let b = starts.get(i + 1).map_or(n, |x| x.0);
        if b <= *a {
            return Err(Error::input(
                file,
                "sector.start_m",
                format!("sector {name} is shorter than one grid step of {ds:.2} m"),
            ));
        }
        spans.push((*a, b, SegmentKind::Sector, None, name.clone()));
    }
    Ok(spans)
}

/// The segment table of a measured lap and its optima.
pub fn segment_table(
    t: &LapTable,
    optimal: Option<&Optimal>,
    o: &SegmentOptions,
) -> Result<SegmentTable> {
    let (spans, source) = match &o.sectors {
        Some((sectors, file)) => (spans_from_sectors(t, sectors, file)?, file.clone()),
        None => (spans_from_curvature(t, o), "curvature".to_string()),
    };
    let ds = t.ds;
    let measured = Profile {
        v: &t.v_mps,
        a_p: &t.a_p_mps2,
    };
    let opt = optimal.map(|o| {
        (
            Profile {
                v: &o.p1.v_mps,
                a_p: &o.p1.a_p_mps2,
            },
            Profile {
                v: &o.p3.v_mps,
                a_p: &o.p3.a_p_mps2,
            },
        )
    });
    let mut out = Vec::with_capacity(spans.len());
    for (i, (a, b, kind, direction, name)) in spans.iter().enumerate() {
        // Braking points are searched from the end of the previous corner on.
        let lo = spans[..i]
            .iter()
            .rev()
            .find(|s| s.2 == SegmentKind::Corner)
            .map_or(0, |s| s.1);
        let window = match kind {
            SegmentKind::Sector => (*a, *b),
            _ => (lo.min(*a), *b),
        };
        let corner = *kind != SegmentKind::Straight;
        let m = measured.points(*a, *b, window, corner, ds, o);
        let p = opt.as_ref().map(|(p1, p3)| {
            (
                p1.points(*a, *b, window, corner, ds, o),
                p3.points(*a, *b, window, corner, ds, o),
            )
        });
        out.push(Segment {
            name: name.clone(),
            kind: *kind,
            direction: direction.clone(),
            s_start_m: *a as f64 * ds,
            s_end_m: *b as f64 * ds,
            measured: m,
            p1: p.map(|x| x.0),
            p3: p.map(|x| x.1),
            loss_p1_s: p.map(|x| m.time_s - x.0.time_s),
            loss_p3_s: p.map(|x| m.time_s - x.1.time_s),
        });
    }
    Ok(SegmentTable {
        source,
        segments: out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_runs_merge_same_direction_and_drop_short_ones() {
        let ds = 5.0;
        let mut g = vec![0.0; 200];
        // A right-hander (40 m, with a 20 m gap in the middle: one corner), a 10 m kink
        // (dropped), a left-hander at |γ| = 1/100.
        g[20..24].fill(-0.01);
        g[28..32].fill(-0.01);
        g[60] = -0.01;
        g[61] = -0.01;
        g[100..130].fill(0.01);
        // Half the threshold extends a run.
        g[99] = 0.0012;
        let runs = corner_runs(&g, ds, &SegmentOptions::default());
        assert_eq!(runs, vec![(20, 31, -1.0), (99, 129, 1.0)]);
    }

    #[test]
    fn braking_point_is_the_first_node_of_the_braking_run() {
        let ds = 5.0;
        // Accelerate, brake hard from node 10 to 19, minimum speed at 20, then accelerate.
        let v: Vec<f64> = (0..40)
            .map(|k| match k {
                0..=9 => 60.0 + k as f64,
                10..=20 => 69.0 - 3.0 * (k - 9) as f64,
                _ => 36.0 + 2.0 * (k - 20) as f64,
            })
            .collect();
        let a_p: Vec<f64> = (0..40)
            .map(|k| match k {
                10..=19 => -25.0,
                8 | 9 => -2.0, // a lift: above the −5 m/s² braking threshold
                _ => 3.0,
            })
            .collect();
        let p = Profile { v: &v, a_p: &a_p };
        let pts = p.points(15, 30, (0, 30), true, ds, &SegmentOptions::default());
        assert_eq!(pts.v_min_at_m, 20.0 * ds);
        assert_eq!(pts.brake_point_m, Some(10.0 * ds));
        // a_long from v(s) after the minimum: (38² − 36²)/(2·5) = 14.8 m/s² at node 20.
        assert_eq!(pts.throttle_point_m, Some(20.0 * ds));
        let time: f64 = (15..30).map(|k| ds / v[k]).sum();
        assert!((pts.time_s - time).abs() < 1e-12);
    }

    #[test]
    fn sectors_file_is_versioned_and_ordered() {
        let dir = std::env::temp_dir().join(format!("lapmcap-sectors-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("s.toml");
        std::fs::write(&f, "version = 1\n[[sector]]\nname = \"A\"\nstart_m = 0\n[[sector]]\nname = \"B\"\nstart_m = 900\n").unwrap();
        assert_eq!(read_sectors(&f).unwrap().len(), 2);
        std::fs::write(&f, "version = 2\n[[sector]]\nname = \"A\"\nstart_m = 0\n").unwrap();
        assert!(read_sectors(&f)
            .unwrap_err()
            .to_string()
            .contains("version 2"));
        std::fs::write(&f, "version = 1\n[[sector]]\nname = \"A\"\nstart_m = 10\n[[sector]]\nname = \"B\"\nstart_m = 5\n").unwrap();
        assert!(read_sectors(&f)
            .unwrap_err()
            .to_string()
            .contains("sector[1].start_m"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
