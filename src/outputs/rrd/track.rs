//! The track map: the lap's centre line (x/y when logged, else integrated from γ)
//! coloured by Δv of Problem 1 (or by speed), start/finish and the largest Δv marked, and
//! the car at the time cursor.

use rerun::{Color, LineStrips2D, Points2D, Radius};

use super::style::*;
use super::{Axis, Writer};
use crate::error::Result;
use crate::lap::LapTable;
use crate::numeric::path::closed_path;

/// The track's centre line on the grid: x/y when logged, else integrated from γ (heading
/// θ = ∫γ ds, with the closure error spread linearly over the lap). Centred on its mean.
pub fn track_xy(t: &LapTable) -> Vec<[f64; 2]> {
    centre_line(t.ds, &t.gamma_1pm, t.x_m.as_deref(), t.y_m.as_deref())
}

/// [`track_xy`] from its parts: Δs, γ at the N nodes and the optional x/y.
fn centre_line(ds: f64, gamma: &[f64], x: Option<&[f64]>, y: Option<&[f64]>) -> Vec<[f64; 2]> {
    let n = gamma.len();
    let mut xy: Vec<[f64; 2]> = match (x, y) {
        (Some(x), Some(y)) if x.len() == n && y.len() == n => {
            x.iter().zip(y).map(|(x, y)| [*x, *y]).collect()
        }
        _ => {
            // Heading change over step k: the trapezoid of γ between nodes k and k+1.
            let dtheta: Vec<f64> = (0..n)
                .map(|k| 0.5 * ds * (gamma[k] + gamma[(k + 1) % n]))
                .collect();
            let (x, y) = closed_path(ds, &dtheta);
            x.into_iter().zip(y).map(|(x, y)| [x, y]).collect()
        }
    };
    let finite: Vec<&[f64; 2]> = xy
        .iter()
        .filter(|p| p[0].is_finite() && p[1].is_finite())
        .collect();
    if !finite.is_empty() {
        let m = finite.len() as f64;
        let cx = finite.iter().map(|p| p[0]).sum::<f64>() / m;
        let cy = finite.iter().map(|p| p[1]).sum::<f64>() / m;
        for p in &mut xy {
            p[0] -= cx;
            p[1] -= cy;
        }
    }
    xy
}

/// The colour-scale limit of Δv: the 95th percentile of |Δv|, at least 0.5 m/s.
pub(super) fn dv_limit(dv: &[f64]) -> f64 {
    let mut a: Vec<f64> = dv
        .iter()
        .map(|d| d.abs())
        .filter(|d| d.is_finite())
        .collect();
    if a.is_empty() {
        return 0.5;
    }
    a.sort_by(f64::total_cmp);
    let k = ((a.len() as f64 - 1.0) * 0.95).round() as usize;
    a[k.min(a.len() - 1)].max(0.5)
}

pub(super) fn log_track(
    w: &mut Writer<'_>,
    t: &LapTable,
    nodes: &Axis,
    dv: Option<&[f64]>,
) -> Result<()> {
    let xy = track_xy(t);
    let n = xy.len();
    let disp: Vec<[f32; 2]> = xy.iter().map(|p| [p[0] as f32, -p[1] as f32]).collect();
    let colors: Vec<Color> = match dv {
        Some(dv) => {
            let lim = dv_limit(dv);
            dv.iter().map(|d| rgb(diverging(*d, lim))).collect()
        }
        None => {
            let (lo, hi) = speed_range(t);
            t.v_mps
                .iter()
                .map(|v| rgb(turbo((v - lo) / (hi - lo))))
                .collect()
        }
    };
    // One segment per node, node k to node k+1 (closing the lap), in node k's colour.
    let segments: Vec<Vec<[f32; 2]>> = (0..n).map(|k| vec![disp[k], disp[(k + 1) % n]]).collect();
    let entity = if dv.is_some() {
        "track/dv_p1"
    } else {
        "track/speed"
    };
    w.log_static(
        entity,
        &LineStrips2D::new(segments)
            .with_colors(colors)
            .with_radii([Radius::new_ui_points(3.0)])
            .with_draw_order(10.0),
    )?;
    // Start/finish and the largest Δv of each sign; marks closer than ~60 m share a label.
    let mut marks: Vec<(usize, String)> = vec![(0, "start/finish".to_string())];
    if let Some(dv) = dv {
        let best = (0..dv.len()).max_by(|a, b| dv[*a].total_cmp(&dv[*b]));
        let worst = (0..dv.len()).min_by(|a, b| dv[*a].total_cmp(&dv[*b]));
        for k in [best, worst].into_iter().flatten() {
            let text = format!("Δv {:+.1} m/s at {:.0} m", dv[k], t.s_m[k]);
            let near = |j: usize| {
                let d = k.abs_diff(j);
                (d.min(n - d) as f64) * t.ds < 60.0
            };
            match marks.iter_mut().find(|(j, _)| near(*j)) {
                Some((_, label)) => *label = format!("{label}; {text}"),
                None => marks.push((k, text)),
            }
        }
    }
    let (idx, labels): (Vec<usize>, Vec<String>) = marks.into_iter().unzip();
    let marks: Vec<[f32; 2]> = idx.iter().map(|&k| disp[k]).collect();
    w.log_static(
        "track/marks",
        &Points2D::new(marks)
            .with_labels(labels)
            .with_show_labels(true)
            .with_colors([rgb(MEASURED)])
            .with_radii([Radius::new_ui_points(3.0)])
            .with_draw_order(20.0),
    )?;
    w.cursor("track/car", nodes, &disp, MEASURED, 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn centre_line_from_curvature_closes_a_circle() {
        // A circle of radius 100 m on 400 nodes: γ = 1/100, Δs = 2π·100/400.
        let n = 400;
        let ds = 2.0 * PI * 100.0 / n as f64;
        let xy = centre_line(ds, &vec![0.01; n], None, None);
        assert_eq!(xy.len(), n);
        for p in &xy {
            let r = p[0].hypot(p[1]);
            assert!((r - 100.0).abs() < 0.05, "radius {r}");
        }
        // Given x/y win, centred on their mean.
        let x = [10.0, 12.0, 14.0];
        let y = [1.0, 2.0, 3.0];
        let xy = centre_line(1.0, &[0.0; 3], Some(&x), Some(&y));
        assert_eq!(xy, vec![[-2.0, -1.0], [0.0, 0.0], [2.0, 1.0]]);
    }
}
