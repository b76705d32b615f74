//! The g-g diagram: the grip-limited samples coloured by speed, the fitted half-ellipses
//! at a few speeds, axes with ticks, and markers that follow the time cursor (measured,
//! P1, P3) with the envelope at the measured speed there. Screen y is −a_p.

use std::f64::consts::PI;

use rerun::{Color, LineStrips2D, Points2D, Radius};

use super::style::*;
use super::{Axis, Writer};
use crate::error::Result;
use crate::study::Study;

/// The envelope at speed v as one closed curve in display coordinates (a_lat, −a_p): the
/// upper half with r⁺, the lower with r⁻ (half-ellipses, or the box ∩ ellipse of a
/// combined radius).
fn ellipse(env: &crate::envelope::Envelope, v: f64, n: usize) -> Vec<[f32; 2]> {
    let amax = env.a_lat_max(v).max(0.0);
    (0..=n)
        .map(|i| {
            let phi = 2.0 * PI * (i % n) as f64 / n as f64; // closes exactly
            let (s, c) = phi.sin_cos();
            let r = if s >= 0.0 { env.r_pos } else { env.r_neg };
            // On the shape's boundary in the direction (c, s) of the normalised plane.
            let g = env.gauge(c, s);
            [(amax * c / g) as f32, (-(r * amax * s / g)) as f32]
        })
        .collect()
}

/// A few round speeds spanning [lo, hi] for the fitted half-ellipses.
fn envelope_speeds(lo: f64, hi: f64) -> Vec<f64> {
    let k = 5;
    let mut out: Vec<f64> = (0..k)
        .map(|i| {
            let v = lo + (hi - lo) * (i as f64 + 0.5) / k as f64;
            (v / 5.0).round() * 5.0
        })
        .filter(|v| *v > 0.0)
        .collect();
    out.dedup();
    out
}

pub(super) fn log_envelope(w: &mut Writer<'_>, study: &Study, nodes: &Axis) -> Result<()> {
    let t = &study.table;
    let env = &study.envelope.envelope;
    let (vlo, vhi) = speed_range(t);
    let scale = |v: f64| turbo((v - vlo) / (vhi - vlo));

    // The grip-limited samples, coloured by speed.
    let pts: Vec<[f32; 2]> = t
        .gl_samples
        .iter()
        .map(|p| [p.a_lat as f32, -p.a_p as f32])
        .collect();
    let cols: Vec<Color> = t.gl_samples.iter().map(|p| rgb(scale(p.v))).collect();
    w.log_static(
        "envelope/samples",
        &Points2D::new(pts)
            .with_colors(cols)
            .with_radii([Radius::new_ui_points(1.5)])
            .with_draw_order(10.0),
    )?;

    // The fitted half-ellipses at a few speeds, labelled at their tops.
    let gl_lo = t
        .gl_samples
        .iter()
        .map(|p| p.v)
        .fold(f64::INFINITY, f64::min);
    let gl_hi = t.gl_samples.iter().map(|p| p.v).fold(0.0, f64::max);
    let (slo, shi) = if gl_lo.is_finite() && gl_hi > gl_lo {
        (gl_lo, gl_hi)
    } else {
        (vlo, vhi)
    };
    let speeds = envelope_speeds(slo, shi);
    let strips: Vec<Vec<[f32; 2]>> = speeds.iter().map(|&v| ellipse(env, v, 144)).collect();
    let labels: Vec<String> = speeds.iter().map(|v| format!("{v:.0} m/s")).collect();
    let colors: Vec<Color> = speeds.iter().map(|&v| rgb(scale(v))).collect();
    // Labels on the braking side at 45°, where the curves are furthest apart.
    let (sin45, cos45) = (PI / 4.0).sin_cos();
    let tops: Vec<[f32; 2]> = speeds
        .iter()
        .map(|&v| {
            let amax = env.a_lat_max(v).max(0.0) / env.gauge(cos45, sin45);
            [(amax * cos45) as f32, (env.r_neg * amax * sin45) as f32]
        })
        .collect();
    w.log_static(
        "envelope/fit",
        &LineStrips2D::new(strips)
            .with_colors(colors.clone())
            .with_radii([Radius::new_ui_points(1.5)])
            .with_draw_order(20.0),
    )?;
    w.log_static(
        "envelope/fit/labels",
        &Points2D::new(tops)
            .with_colors(colors)
            .with_labels(labels)
            .with_show_labels(true)
            .with_radii([Radius::new_ui_points(2.5)])
            .with_draw_order(21.0),
    )?;

    // Axes with ticks every 10 m/s².
    let extent = speeds
        .iter()
        .map(|&v| env.a_lat_max(v))
        .chain(t.gl_samples.iter().map(|p| p.a_lat.abs().max(p.a_p.abs())))
        .filter(|a| a.is_finite())
        .fold(10.0, f64::max);
    let lim = ((extent / 10.0).ceil() * 10.0).min(1000.0);
    let l = lim as f32;
    w.log_static(
        "envelope/axes",
        &LineStrips2D::new([vec![[-l, 0.0], [l, 0.0]], vec![[0.0, -l], [0.0, l]]])
            .with_colors([rgb(GRID)])
            .with_radii([Radius::new_ui_points(0.5)])
            .with_draw_order(0.0),
    )?;
    let mut ticks = Vec::new();
    let mut tick_labels = Vec::new();
    let steps = (lim / 10.0) as i32 - 1;
    for i in (-steps..=steps).filter(|i| *i != 0) {
        let a = 10.0 * i as f32;
        ticks.push([a, 0.0]);
        tick_labels.push(format!("{a:.0}"));
        ticks.push([0.0, -a]);
        tick_labels.push(format!("{a:.0}"));
    }
    ticks.push([l, 0.0]);
    tick_labels.push("a_lat [m/s²] →".to_string());
    ticks.push([0.0, -l]);
    tick_labels.push("↑ a_p [m/s²]".to_string());
    w.log_static(
        "envelope/axes/ticks",
        &Points2D::new(ticks)
            .with_labels(tick_labels)
            .with_show_labels(true)
            .with_colors([rgb(GRID)])
            .with_radii([Radius::new_ui_points(1.0)])
            .with_draw_order(1.0),
    )?;

    // What the car uses at the time cursor, and the envelope at the measured speed there.
    let meas: Vec<[f32; 2]> = t
        .a_lat_mps2
        .iter()
        .zip(&t.a_p_mps2)
        .map(|(x, y)| [*x as f32, -*y as f32])
        .collect();
    w.cursor("envelope/now/measured", nodes, &meas, MEASURED, 5.0)?;
    if let Some(opt) = &study.optimal {
        for (key, sol) in [("p1", &opt.p1), ("p3", &opt.p3)] {
            let (_, color) = problem_style(key);
            let xy: Vec<[f32; 2]> = sol
                .a_lat_mps2
                .iter()
                .zip(&sol.a_p_mps2)
                .map(|(x, y)| [*x as f32, -*y as f32])
                .collect();
            w.cursor(&format!("envelope/now/{key}"), nodes, &xy, color, 4.0)?;
        }
    }
    w.log_static(
        "envelope/now/limit",
        &LineStrips2D::update_fields()
            .with_colors([rgb(shade(MEASURED, 0.8))])
            .with_radii([Radius::new_ui_points(1.0)])
            .with_draw_order(30.0),
    )?;
    let limits: Vec<Vec<[f32; 2]>> = t.v_mps.iter().map(|&v| ellipse(env, v, 72)).collect();
    let cols = LineStrips2D::new(limits)
        .columns_of_unit_batches()
        .map_err(|e| w.fail(e))?;
    w.send("envelope/now/limit", nodes, cols)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ellipse_has_the_half_axes_of_the_envelope() {
        let env = crate::envelope::Envelope {
            c1: 0.0,
            c2: 0.0,
            c3: 20.0,
            r_pos: 0.5,
            r_neg: 1.0,
            rho: 1.0,
        };
        let e = ellipse(&env, 50.0, 144);
        let (xmin, xmax) = e
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p[0]), b.max(p[0])));
        let (ymin, ymax) = e
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
        assert!((xmax - 20.0).abs() < 1e-4 && (xmin + 20.0).abs() < 1e-4);
        // Screen y = −a_p: acceleration (r⁺ = 0.5) up to −10, braking (r⁻ = 1) down to +20.
        assert!((ymin + 10.0).abs() < 1e-3 && (ymax - 20.0).abs() < 1e-3);
        assert_eq!(e.first(), e.last());
    }

    #[test]
    fn speeds_for_the_envelope_are_round_and_inside() {
        let v = envelope_speeds(22.0, 88.0);
        assert_eq!(v.len(), 5);
        assert!(v
            .iter()
            .all(|v| *v % 5.0 == 0.0 && *v >= 20.0 && *v <= 90.0));
        assert!(v.windows(2).all(|w| w[0] < w[1]));
    }
}
