//! The speed against the distance the car covered. Everything on the distance axis rests
//! on the two agreeing: a lap's grid is laid along a logged distance channel where the
//! file has one, and its measured lap time is Σ Δs/v over that grid. A speed that reads
//! 1 % low against the distance (a wheel-speed calibration, a tyre's rolling radius)
//! makes the measured lap 1 % slower than the logger's clock says, and every optimum is
//! then compared with the wrong lap.
//!
//! In windows of [`WINDOW_S`] driven without a stop or a reset, the logged distance's
//! advance is compared with ∫v dt (the median ratio over the windows: a logger's distance
//! that stalls or resets somewhere does not count there), and the GPS path's length
//! (between fixes at least [`PATH_STEP_S`] apart, so that the position noise adds no
//! length) tells which of the two is right:
//!
//! - they agree within [`TOLERANCE`]: nothing is done;
//! - the path agrees with the distance ([`PATH_TOLERANCE`]): the speed is the one off, and
//!   it is scaled to the distance (the repair is stated);
//! - the path agrees with the speed, or the file has no path to tell: the distance
//!   channel is the one off, or cannot be shown right, and is not used (the grid then
//!   follows ∫v dt, and the note says so).
//!
//! Without a distance channel, the GPS path is compared with ∫v dt the same way: a path
//! that runs a unit factor from the speed (1.609: mph labelled km/h) is that unit, and the
//! speed is scaled by it, stated ([`speed_against_path`]).
//!
//! Pure functions on aligned columns; the caller applies the result.

use std::collections::BTreeMap;

use super::map::Signal;

/// The speed and the distance agree within this share.
pub const TOLERANCE: f64 = 0.003;
/// The GPS path agrees with one of them within this share.
pub const PATH_TOLERANCE: f64 = 0.004;
/// The shortest time between the fixes the path's length is measured over [s].
pub const PATH_STEP_S: f64 = 0.25;
/// Samples slower than this do not count [m/s].
const MOVING_MPS: f64 = 5.0;
/// The length of the windows compared [s].
pub const WINDOW_S: f64 = 20.0;
/// A window shorter than this is not compared [m].
const MIN_WINDOW_M: f64 = 200.0;
/// Fewer windows than this are not enough to tell.
const MIN_WINDOWS: usize = 10;

/// What the comparison found and what to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Reconciled {
    /// Scale the speed by this factor.
    ScaleSpeed(f64, String),
    /// Do not use the distance channel.
    DropDistance(String),
    /// Nothing to repair, something to say.
    Note(String),
}

/// The comparison of the speed (`Signal::Speed`) with the distance channel
/// (`Signal::Distance`) over the moving samples at times `t` [s]; `None` when they
/// agree, when the file has no distance channel, or when there is too little distance
/// to tell.
pub fn speed_against_distance(t: &[f64], cols: &BTreeMap<Signal, Vec<f64>>) -> Option<Reconciled> {
    let v = cols.get(&Signal::Speed)?;
    let d = cols.get(&Signal::Distance)?;
    let windows = windows(t, v, Some(d.as_slice()), path_of(cols));
    if windows.len() < MIN_WINDOWS {
        return None;
    }
    let k = median(&windows, |w| w[0] / w[1])?;
    if (k - 1.0).abs() <= TOLERANCE {
        return None;
    }
    // The path against the speed, where it could be measured in enough windows.
    let g = median(&windows, |w| w[2] / w[1]);
    let said = format!(
        "the logged distance advances {:+.2} % against ∫v dt (the median of {} windows of {WINDOW_S} s driven without a stop or a reset)",
        100.0 * (k - 1.0),
        windows.len()
    );
    match g {
        Some(g) if (g / k - 1.0).abs() <= PATH_TOLERANCE => Some(Reconciled::ScaleSpeed(
            k,
            format!(
                "speed repaired from the data: scaled by {k:.4}: {said}, and the GPS path {:+.2} %: the speed reads {:.2} % low (a calibration, a wheel's rolling radius)",
                100.0 * (g - 1.0),
                100.0 * (1.0 - 1.0 / k)
            ),
        )),
        Some(g) if (g - 1.0).abs() <= PATH_TOLERANCE => Some(Reconciled::DropDistance(format!(
            "distance not used: {said}, and the GPS path {:+.2} %, with the speed: the grid follows ∫v dt",
            100.0 * (g - 1.0)
        ))),
        Some(g) => Some(Reconciled::DropDistance(format!(
            "distance not used: {said}, and the GPS path, {:+.2} %, agrees with neither: the grid follows ∫v dt",
            100.0 * (g - 1.0)
        ))),
        None => Some(Reconciled::DropDistance(format!(
            "distance not used: {said}, and the file has no GPS path to tell which is right: the grid follows ∫v dt, the speed's"
        ))),
    }
}

/// Speed units a logger's label can get wrong: (the factor the GPS path runs against
/// ∫v dt, the unit the speed is in, the unit it was read as).
const UNIT_SLIPS: [(f64, &str, &str); 8] = [
    (1.609_344, "mph", "km/h"),
    (1.0 / 1.609_344, "km/h", "mph"),
    (3.6, "m/s", "km/h"),
    (1.0 / 3.6, "km/h", "m/s"),
    (2.236_936, "m/s", "mph"),
    (1.0 / 2.236_936, "mph", "m/s"),
    (1.852, "knots", "km/h"),
    (1.0 / 1.852, "km/h", "knots"),
];
/// A path-to-speed ratio this close to a unit factor is that unit slip.
pub const UNIT_TOLERANCE: f64 = 0.03;
/// A path that runs further than this from ∫v dt, with no unit to explain it, is said.
pub const PATH_NOTE: f64 = 0.02;

/// The speed against the GPS path (after [`speed_against_distance`] found nothing): with
/// no logged distance, a speed whose ∫v dt the path runs a unit factor from (mph labelled
/// km/h) is scaled by that factor, the slip stated; a path more than [`PATH_NOTE`] off
/// for no unit (or with a logged distance that agrees with the speed) is said (a GPS that
/// updates slower than the rows, its positions joined by straight lines, cuts no corner
/// but makes none either). `None` when they agree, or without a path or a speed.
pub fn speed_against_path(t: &[f64], cols: &BTreeMap<Signal, Vec<f64>>) -> Option<Reconciled> {
    // A logged distance that agrees with the speed speaks for it: the path is then the
    // one off, and can only be said.
    let distance_agrees = cols.contains_key(&Signal::Distance);
    let v = cols.get(&Signal::Speed)?;
    let windows = windows(t, v, None, path_of(cols));
    let g = median(&windows, |w| w[2] / w[1])?;
    let said = format!(
        "the GPS path runs {g:.3} × ∫v dt (the median of {} windows of {WINDOW_S} s driven without a stop)",
        windows.len()
    );
    if let Some((f, is, read_as)) = UNIT_SLIPS
        .iter()
        .find(|(f, ..)| !distance_agrees && (g / f - 1.0).abs() <= UNIT_TOLERANCE)
    {
        return Some(Reconciled::ScaleSpeed(
            *f,
            format!("speed repaired from the data: {said}: the channel is in {is}, not {read_as} as labelled; scaled by {f:.4}"),
        ));
    }
    ((g - 1.0).abs() > PATH_NOTE).then(|| {
        Reconciled::Note(format!(
            "speed and GPS path disagree: {said}{}: a GPS that updates slower than the file's rows (its positions joined between fixes), or a speed channel off by its calibration; the lap's distance follows the speed, and a curvature from the path is suspect",
            if distance_agrees {
                ", and the logged distance agrees with the speed"
            } else {
                ", and no unit explains it"
            }
        ))
    })
}

/// The X and Y columns, when both are there.
fn path_of(cols: &BTreeMap<Signal, Vec<f64>>) -> Option<(&[f64], &[f64])> {
    Some((
        cols.get(&Signal::X)?.as_slice(),
        cols.get(&Signal::Y)?.as_slice(),
    ))
}

/// The median of `f` over the windows where it is finite; `None` over fewer than
/// [`MIN_WINDOWS`].
fn median(windows: &[[f64; 3]], f: impl Fn(&[f64; 3]) -> f64) -> Option<f64> {
    let r: Vec<f64> = windows.iter().map(f).filter(|r| r.is_finite()).collect();
    if r.len() < MIN_WINDOWS {
        return None;
    }
    crate::numeric::stats::median(r)
}

/// Whether a logged distance's step `dd` over a step of ∫v dt `trap` is an advance, not a
/// reset or a jump: what the lap segmentation takes from a distance channel
/// ([`crate::lap::segment::cumulative_distance`]) and what the windows here count.
pub fn plausible_advance(dd: f64, trap: f64) -> bool {
    dd >= 0.0 && dd <= 2.0 * trap + 1.0
}

/// Windows of [`WINDOW_S`] in which every step moves (and the distance `d`, when given,
/// advances plausibly: no reset, no stall), each as [the distance's advance (NaN
/// without one), ∫v dt, the path's length (NaN without one)].
fn windows(
    t: &[f64],
    v: &[f64],
    d: Option<&[f64]>,
    path: Option<(&[f64], &[f64])>,
) -> Vec<[f64; 3]> {
    let n = t.len().min(v.len()).min(d.map_or(usize::MAX, |d| d.len()));
    let mut out = Vec::new();
    let mut i = 1;
    while i < n {
        let t0 = t[i - 1];
        let (mut by_d, mut by_v) = (0.0, 0.0);
        let mut ok = true;
        let mut j = i;
        while j < n && t[j] - t0 <= WINDOW_S {
            let trap = 0.5 * (v[j].max(0.0) + v[j - 1].max(0.0)) * (t[j] - t[j - 1]);
            ok &= v[j] > MOVING_MPS && v[j - 1] > MOVING_MPS;
            if let Some(d) = d {
                let dd = d[j] - d[j - 1];
                ok &= plausible_advance(dd, trap);
                by_d += dd;
            }
            by_v += trap;
            j += 1;
        }
        if ok && by_v >= MIN_WINDOW_M {
            let by_p = path.map_or(f64::NAN, |(x, y)| path_length(t, x, y, i - 1, j));
            out.push([if d.is_some() { by_d } else { f64::NAN }, by_v, by_p]);
        }
        i = j.max(i + 1);
    }
    out
}

/// The GPS path's length over samples `lo..hi`, from fixes at least [`PATH_STEP_S`]
/// apart (a repeated position is not a new fix); NaN when the window has no finite path.
fn path_length(t: &[f64], x: &[f64], y: &[f64], lo: usize, hi: usize) -> f64 {
    let hi = hi.min(x.len()).min(y.len());
    let mut total = 0.0;
    let mut last: Option<(f64, f64, f64)> = None;
    let mut steps = 0usize;
    for i in lo..hi {
        if !(x[i].is_finite() && y[i].is_finite()) {
            return f64::NAN;
        }
        match last {
            None => last = Some((t[i], x[i], y[i])),
            Some((tl, xl, yl)) => {
                if t[i] - tl >= PATH_STEP_S && (x[i] != xl || y[i] != yl) {
                    total += (x[i] - xl).hypot(y[i] - yl);
                    steps += 1;
                    last = Some((t[i], x[i], y[i]));
                }
            }
        }
    }
    // The window's last stretch, shorter than a step.
    if let Some((_, xl, yl)) = last {
        let k = hi - 1;
        total += (x[k] - xl).hypot(y[k] - yl);
    }
    if steps >= 5 {
        total
    } else {
        f64::NAN
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A car on a 400 m circle at 30 m/s for 300 s, sampled at 10 Hz: the speed read as
    /// `speed_scale`·v, the distance as `dist_scale`·s, with or without the path.
    fn session(
        speed_scale: f64,
        dist_scale: f64,
        path: bool,
    ) -> (Vec<f64>, BTreeMap<Signal, Vec<f64>>) {
        let r = 400.0;
        let v = 30.0;
        let t: Vec<f64> = (0..3000).map(|i| i as f64 * 0.1).collect();
        let mut cols = BTreeMap::new();
        cols.insert(Signal::Speed, t.iter().map(|_| speed_scale * v).collect());
        cols.insert(
            Signal::Distance,
            t.iter().map(|ti| dist_scale * v * ti).collect(),
        );
        if path {
            cols.insert(
                Signal::X,
                t.iter().map(|ti| r * (v * ti / r).cos()).collect(),
            );
            cols.insert(
                Signal::Y,
                t.iter().map(|ti| r * (v * ti / r).sin()).collect(),
            );
        }
        (t, cols)
    }

    #[test]
    fn a_speed_that_reads_low_is_scaled_to_the_distance_and_the_path() {
        let (t, cols) = session(0.99, 1.0, true);
        match speed_against_distance(&t, &cols) {
            Some(Reconciled::ScaleSpeed(k, why)) => {
                assert!((k - 1.0 / 0.99).abs() < 1e-3, "{k}");
                assert!(why.contains("reads 1.00 % low"), "{why}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_distance_off_the_path_and_the_speed_is_not_used() {
        let (t, cols) = session(1.0, 1.02, true);
        assert!(
            matches!(speed_against_distance(&t, &cols), Some(Reconciled::DropDistance(w)) if w.contains("with the speed")),
        );
        // No path to tell: the speed (the required signal) is kept.
        let (t, cols) = session(0.99, 1.0, false);
        assert!(
            matches!(speed_against_distance(&t, &cols), Some(Reconciled::DropDistance(w)) if w.contains("no GPS path")),
        );
    }

    #[test]
    fn a_speed_in_mph_labelled_kmh_is_found_from_the_path() {
        // The speed read as km/h while the channel is mph: 1/1.609 of the truth.
        let (t, mut cols) = session(1.0 / 1.609_344, 1.0, true);
        cols.remove(&Signal::Distance);
        match speed_against_path(&t, &cols) {
            Some(Reconciled::ScaleSpeed(k, why)) => {
                assert!((k - 1.609_344).abs() < 1e-9, "{k}");
                assert!(why.contains("in mph, not km/h"), "{why}");
            }
            other => panic!("{other:?}"),
        }
        // 5 % off, no unit: said, not repaired; 0.5 % off: nothing.
        let (t, mut cols) = session(0.95, 1.0, true);
        cols.remove(&Signal::Distance);
        assert!(matches!(
            speed_against_path(&t, &cols),
            Some(Reconciled::Note(_))
        ));
        let (t, mut cols) = session(0.995, 1.0, true);
        cols.remove(&Signal::Distance);
        assert_eq!(speed_against_path(&t, &cols), None);
        // With a distance channel that agrees with the speed, the path is the one off.
        let (t, cols) = session(1.0 / 1.609_344, 1.0 / 1.609_344, true);
        assert!(
            matches!(speed_against_path(&t, &cols), Some(Reconciled::Note(w)) if w.contains("logged distance agrees")),
        );
    }

    #[test]
    fn agreeing_speed_and_distance_are_left_alone() {
        let (t, cols) = session(1.0, 1.002, true);
        assert_eq!(speed_against_distance(&t, &cols), None);
        let (t, mut cols) = session(0.9, 1.0, true);
        cols.remove(&Signal::Distance);
        assert_eq!(speed_against_distance(&t, &cols), None);
    }
}
