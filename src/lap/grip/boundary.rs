//! The limit-proximity criterion of the combined grip-limited rule: in each speed band,
//! only the samples near the outer boundary of that band's g-g cloud stay.
//!
//! A band's candidates are normalised by its own scales (the 95th percentiles of |a_lat|,
//! of a_p > 0 and of −a_p for a_p < 0), so that the cloud's boundary is roughly the unit
//! circle whatever the car; the normalised plane is cut into [`SECTORS`] directions from
//! pure braking through cornering to pure traction, and a sample stays when its radius
//! is at least (1 − margin) of the [`OUTER_QUANTILE`] of the radii in its direction (of
//! the whole band where a direction holds fewer than [`MIN_CELL`] samples). This is a
//! hull that ignores the odd outlier: lift-and-coast, light braking and corners driven
//! well below the limit fall inside it. Bands with fewer than [`MIN_BAND`] candidates
//! are merged with their faster neighbour.

use serde::Serialize;

use super::{GripInput, GripOptions};
use crate::numeric::stats::quantile;

/// Directions of the normalised g-g plane (9 sectors of 20°).
pub const SECTORS: usize = 9;
/// The radius quantile taken as a direction's outer boundary.
pub const OUTER_QUANTILE: f64 = 0.9;
/// Fewest samples of a direction that define its own boundary.
pub const MIN_CELL: usize = 8;
/// Fewest candidates of a speed band (smaller bands merge with the next).
pub const MIN_BAND: usize = 30;
/// Smallest scale of a normalising axis [m/s²].
const MIN_SCALE: f64 = 0.5;

/// One speed band of the criterion.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BandCount {
    pub v_lo_mps: f64,
    pub v_hi_mps: f64,
    /// Candidates (throttle rule, transients dropped).
    pub candidates: usize,
    /// Kept near the boundary.
    pub kept: usize,
    /// The band's normalising scales: 95th percentiles of |a_lat|, a_p > 0, −a_p < 0.
    pub a_lat_scale_mps2: f64,
    pub a_pos_scale_mps2: f64,
    pub a_neg_scale_mps2: f64,
}

/// Clears `keep` for the candidates inside their band's boundary; the bands in speed
/// order.
pub fn keep_outer(inp: &GripInput, keep: &mut [bool], opts: &GripOptions) -> Vec<BandCount> {
    let mut idx: Vec<usize> = (0..keep.len()).filter(|&i| keep[i]).collect();
    idx.sort_by(|&a, &b| inp.v[a].total_cmp(&inp.v[b]));
    // Fixed-width bands, merged upwards until each holds MIN_BAND candidates.
    let mut bands: Vec<Vec<usize>> = Vec::new();
    let mut cur: Vec<usize> = Vec::new();
    let mut edge = f64::NEG_INFINITY;
    for &i in &idx {
        if inp.v[i] >= edge && cur.len() >= MIN_BAND {
            bands.push(std::mem::take(&mut cur));
        }
        if inp.v[i] >= edge {
            edge = ((inp.v[i] / opts.band_mps).floor() + 1.0) * opts.band_mps;
        }
        cur.push(i);
    }
    if !cur.is_empty() {
        match bands.last_mut() {
            Some(last) if cur.len() < MIN_BAND => last.extend(cur),
            _ => bands.push(cur),
        }
    }
    bands.iter().map(|b| band(inp, keep, b, opts)).collect()
}

fn band(inp: &GripInput, keep: &mut [bool], members: &[usize], opts: &GripOptions) -> BandCount {
    let scale = |it: Vec<f64>, fallback: f64| {
        if it.len() < MIN_CELL {
            return fallback;
        }
        quantile(it, 0.95).unwrap_or(fallback).max(MIN_SCALE)
    };
    let a_scale = scale(members.iter().map(|&i| inp.a_lat[i].abs()).collect(), 1.0);
    let pos = scale(
        members
            .iter()
            .filter(|&&i| inp.a_p[i] >= 0.0)
            .map(|&i| inp.a_p[i])
            .collect(),
        a_scale,
    );
    let neg = scale(
        members
            .iter()
            .filter(|&&i| inp.a_p[i] < 0.0)
            .map(|&i| -inp.a_p[i])
            .collect(),
        a_scale,
    );
    // Normalised radius and direction sector of each member.
    let polar: Vec<(f64, usize)> = members
        .iter()
        .map(|&i| {
            let x = inp.a_lat[i].abs() / a_scale;
            let y = inp.a_p[i] / if inp.a_p[i] >= 0.0 { pos } else { neg };
            let phi = y.atan2(x) + std::f64::consts::FRAC_PI_2;
            let k = ((phi / std::f64::consts::PI * SECTORS as f64) as usize).min(SECTORS - 1);
            (x.hypot(y), k)
        })
        .collect();
    let band_outer = quantile(polar.iter().map(|p| p.0), OUTER_QUANTILE).unwrap_or(0.0);
    let outer: Vec<f64> = (0..SECTORS)
        .map(|k| {
            let r: Vec<f64> = polar.iter().filter(|p| p.1 == k).map(|p| p.0).collect();
            if r.len() >= MIN_CELL {
                quantile(r, OUTER_QUANTILE).unwrap_or(band_outer)
            } else {
                band_outer
            }
        })
        .collect();
    let mut kept = 0;
    for (&i, &(r, k)) in members.iter().zip(&polar) {
        if r >= (1.0 - opts.boundary_margin) * outer[k] {
            kept += 1;
        } else {
            keep[i] = false;
        }
    }
    let v = |j: usize| inp.v[members[j]];
    BandCount {
        v_lo_mps: v(0),
        v_hi_mps: v(members.len() - 1),
        candidates: members.len(),
        kept,
        a_lat_scale_mps2: a_scale,
        a_pos_scale_mps2: pos,
        a_neg_scale_mps2: neg,
    }
}

#[cfg(test)]
mod tests {
    use super::super::GripRule;
    use super::*;

    #[test]
    fn inner_points_go_and_boundary_points_stay() {
        // One band: 200 points on the unit ellipse (a_lat 10, braking 10, traction 5)
        // and 100 well inside it.
        let mut a_lat = Vec::new();
        let mut a_p = Vec::new();
        for i in 0..300 {
            let th = std::f64::consts::PI * (i as f64 / 300.0 * 7.0).fract() - 1.5;
            let r = if i % 3 == 0 { 0.5 } else { 1.0 };
            a_lat.push(10.0 * r * th.cos());
            a_p.push(if th >= 0.0 { 5.0 } else { 10.0 } * r * th.sin());
        }
        let v = vec![40.0; 300];
        let t: Vec<f64> = (0..300).map(|i| i as f64 * 0.01).collect();
        let th = vec![0.5; 300];
        let inp = GripInput {
            t: &t,
            v: &v,
            a_lat: &a_lat,
            a_p: &a_p,
            throttle: &th,
        };
        let mut keep = vec![true; 300];
        let opts = GripOptions {
            rule: GripRule::Combined,
            ..GripOptions::default()
        };
        let bands = keep_outer(&inp, &mut keep, &opts);
        assert_eq!(bands.len(), 1);
        for (i, k) in keep.iter().enumerate() {
            assert_eq!(*k, i % 3 != 0, "point {i}");
        }
        assert_eq!(bands[0].kept, 200);
    }
}
