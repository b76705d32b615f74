//! The report's figures, each after a figure of the paper, from one solved [`Study`]:
//! speed measured / P1 / P3 with Δv and the cumulative ΔT over distance (Fig. 9), g-g
//! diagrams per velocity class with the fitted half-ellipses (Fig. 7), the half-axes
//! against speed with every grip-limited sample (Fig. 8), the relaxations at the optimum
//! (Fig. 11), the energy management of P1 against P3 (Fig. 14), and the track map
//! coloured by Δv where x/y exist. Grip-limited regions of the measured lap are shaded.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::plot::{
    bands, padded, Draw, DrawResult, Panel, Series, FONT, GREEN, GREY, MEASURED, P1, P3, PURPLE,
    RED,
};
use crate::envelope::FitEvidence;
use crate::ocp::Solution;
use crate::study::{Optimal, Study};

const KMH: f64 = 3.6;

fn xy(s: &[f64], v: &[f64], f: f64) -> Vec<(f64, f64)> {
    s.iter().zip(v).map(|(a, b)| (*a, b * f)).collect()
}

/// The N+1 state positions s_0..s_N of a table.
fn states(study: &Study) -> Vec<f64> {
    let t = &study.table;
    (0..=t.n()).map(|k| k as f64 * t.ds).collect()
}

/// Fig. 9: speed, Δv and cumulative ΔT over distance.
pub struct SpeedFigure<'a> {
    pub study: &'a Study,
    pub opt: &'a Optimal,
}

impl Draw for SpeedFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let (t, d) = (&self.study.table, &self.study.deltas);
        let gl = bands(&t.grip_limited, &t.s_m, t.ds);
        let x = 0.0..t.lap_length_m;
        let (top, rest) = root.split_vertically(400);
        let (mid, bot) = rest.split_vertically(200);
        Panel {
            title: "Speed: measured, Problem 1 (envelope), Problem 3 (v_max = measured on grip-limited nodes)".into(),
            x_desc: "s [m]".into(),
            y_desc: "v [km/h]".into(),
            x: Some(x.clone()),
            bands: gl.clone(),
            band_label: "grip-limited (measured)".into(),
            series: vec![
                Series::line("measured", MEASURED, xy(&t.s_m, &t.v_mps, KMH)),
                Series::line("P1", P1, xy(&t.s_m, &self.opt.p1.v_mps, KMH)),
                Series::line("P3", P3, xy(&t.s_m, &self.opt.p3.v_mps, KMH)),
            ],
            legend: Some(SeriesLabelPosition::LowerLeft),
            ..Panel::default()
        }
        .draw(&top)?;
        let mut dv = Vec::new();
        let mut dt = Vec::new();
        let s_n = states(self.study);
        for (name, c, delta) in [("P1", P1, &d.p1), ("P3", P3, &d.p3)] {
            if let Some(delta) = delta {
                dv.push(Series::line(
                    &format!("Δv {name} − measured"),
                    c,
                    xy(&t.s_m, &delta.dv, KMH),
                ));
                dt.push(Series::line(
                    &format!("ΔT {name} − measured"),
                    c,
                    xy(&s_n, &delta.dt, 1.0),
                ));
            }
        }
        for (area, title, y_desc, series, legend) in [
            (
                &mid,
                "Δv = v_opt − v_measured",
                "Δv [km/h]",
                dv,
                SeriesLabelPosition::UpperLeft,
            ),
            (
                &bot,
                "Cumulative ΔT = t_opt(s) − t_measured(s)",
                "ΔT [s]",
                dt,
                SeriesLabelPosition::LowerLeft,
            ),
        ] {
            Panel {
                title: title.into(),
                x_desc: "s [m]".into(),
                y_desc: y_desc.into(),
                x: Some(x.clone()),
                bands: gl.clone(),
                series,
                legend: Some(legend),
                ..Panel::default()
            }
            .draw(area)?;
        }
        Ok(())
    }
}

/// Fig. 7: g-g diagram per velocity class with the fitted half-ellipses.
pub struct GgFigure<'a> {
    pub evidence: &'a FitEvidence,
}

impl Draw for GgFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let ev = self.evidence;
        let cols = 3;
        let rows = ev.classes.len().div_ceil(cols).max(1);
        let areas = root.split_evenly((rows, cols));
        // One scale for every class, so the diagrams compare.
        let xr = padded(
            ev.class_curves
                .iter()
                .map(|c| c.a_lat_mps2)
                .chain(ev.class_points.iter().map(|p| p.a_lat_mps2)),
        );
        let yr = padded(
            ev.class_curves
                .iter()
                .map(|c| c.a_p_mps2)
                .chain(ev.class_points.iter().map(|p| p.a_p_mps2)),
        );
        for (i, (c, area)) in ev.classes.iter().zip(&areas).enumerate() {
            let mut series = vec![Series::dots(
                if i == 0 { "grip-limited samples" } else { "" },
                GREY.mix(0.6),
                2,
                ev.class_points
                    .iter()
                    .filter(|p| p.class == c.class)
                    .map(|p| (p.a_lat_mps2, p.a_p_mps2))
                    .collect(),
            )];
            for (at, color) in [("lo", GREEN), ("mid", P1), ("hi", RED)] {
                for half in ["pos", "neg"] {
                    let pts: Vec<(f64, f64)> = ev
                        .class_curves
                        .iter()
                        .filter(|k| k.class == c.class && k.at == at && k.half == half)
                        .map(|k| (k.a_lat_mps2, k.a_p_mps2))
                        .collect();
                    let label = if i == 0 && half == "pos" {
                        format!("envelope at v = class {at}")
                    } else {
                        String::new()
                    };
                    series.push(Series::line(&label, color, pts));
                }
            }
            Panel {
                title: format!(
                    "{:.0}–{:.0} km/h ({} samples)",
                    c.v_lo_mps * KMH,
                    c.v_hi_mps * KMH,
                    c.n_points
                ),
                x_desc: "a_lat [m/s²]".into(),
                y_desc: "a_p [m/s²]".into(),
                x: Some(xr.clone()),
                y: Some(yr.clone()),
                series,
                legend: (i == 0).then_some(SeriesLabelPosition::LowerLeft),
                ..Panel::default()
            }
            .draw(area)?;
        }
        Ok(())
    }
}

/// Fig. 8: a_lat,max, r⁺·a_lat,max and −r⁻·a_lat,max against v with every sample.
pub struct LimitsFigure<'a> {
    pub evidence: &'a FitEvidence,
}

impl Draw for LimitsFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let ev = self.evidence;
        let curve = |f: fn(&crate::envelope::evidence::LimitRow) -> f64| {
            ev.limits
                .iter()
                .map(|r| (r.v_mps * KMH, f(r)))
                .collect::<Vec<_>>()
        };
        Panel {
            title: "Envelope half-axes against speed, with every grip-limited sample".into(),
            x_desc: "v [km/h]".into(),
            y_desc: "acceleration [m/s²]".into(),
            series: vec![
                Series::dots(
                    "|a_lat| of a sample",
                    GREY.mix(0.5),
                    2,
                    ev.samples
                        .iter()
                        .map(|s| (s.v_mps * KMH, s.a_lat_abs_mps2))
                        .collect(),
                ),
                Series::dots(
                    "a_p of a sample",
                    P1.mix(0.35),
                    2,
                    ev.samples
                        .iter()
                        .map(|s| (s.v_mps * KMH, s.a_p_mps2))
                        .collect(),
                ),
                Series::line("a_lat,max(v)", MEASURED, curve(|r| r.a_lat_max_mps2)),
                Series::line("r⁺·a_lat,max(v)", GREEN, curve(|r| r.a_p_pos_max_mps2)),
                Series::line("−r⁻·a_lat,max(v)", RED, curve(|r| r.a_p_neg_max_mps2)),
            ],
            legend: Some(SeriesLabelPosition::LowerLeft),
            ..Panel::default()
        }
        .draw(root)
    }
}

/// Fig. 11: the relaxations at the optimum: λ against 1/v, E against v²/2.
pub struct RelaxationFigure<'a> {
    pub opt: &'a Optimal,
}

impl Draw for RelaxationFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let areas = root.split_evenly((1, 2));
        let lam = |s: &Solution| {
            s.v_mps
                .iter()
                .zip(&s.lethargy_spm)
                .map(|(v, l)| (1.0 / v, *l))
                .collect::<Vec<_>>()
        };
        let ekin = |s: &Solution| {
            s.v_mps
                .iter()
                .zip(&s.e_kin_m2ps2)
                .map(|(v, e)| (0.5 * v * v, *e))
                .collect::<Vec<_>>()
        };
        let (p1, p3) = (&self.opt.p1, &self.opt.p3);
        let line = |pts: &[(f64, f64)], pts3: &[(f64, f64)]| {
            let r = padded(pts.iter().chain(pts3).map(|p| p.0));
            vec![(r.start, r.start), (r.end, r.end)]
        };
        let (l1, l3) = (lam(p1), lam(p3));
        let (e1, e3) = (ekin(p1), ekin(p3));
        for (area, title, x_desc, y_desc, a, b, diag) in [
            (
                &areas[0],
                "(5) λ·v ≥ 1, tight: λ = 1/v",
                "1/v [s/m]",
                "λ [s/m]",
                l1.clone(),
                l3.clone(),
                line(&l1, &l3),
            ),
            (
                &areas[1],
                "(13) E ≥ v²/2, tight: E = v²/2",
                "v²/2 [m²/s²]",
                "E [m²/s²]",
                e1.clone(),
                e3.clone(),
                line(&e1, &e3),
            ),
        ] {
            Panel {
                title: title.into(),
                x_desc: x_desc.into(),
                y_desc: y_desc.into(),
                series: vec![
                    Series::line("equality", GREY, diag),
                    Series::dots("P1 nodes", P1.to_rgba(), 3, a),
                    Series::dots("P3 nodes", P3.mix(0.7), 2, b),
                ],
                legend: Some(SeriesLabelPosition::UpperLeft),
                ..Panel::default()
            }
            .draw(area)?;
        }
        Ok(())
    }
}

/// Fig. 14: energy management of P1 against P3.
pub struct EnergyFigure<'a> {
    pub study: &'a Study,
    pub opt: &'a Optimal,
}

impl Draw for EnergyFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let t = &self.study.table;
        let gl = bands(&t.grip_limited, &t.s_m, t.ds);
        let (p1, p3) = (&self.opt.p1, &self.opt.p3);
        let s = &t.s_m;
        let s_n = states(self.study);
        let kw = 1e-3;
        let mut power = vec![
            Series::line("engine P1", P1, xy(s, &p1.engine_power_w, kw)),
            Series::line("engine P3", P3, xy(s, &p3.engine_power_w, kw)),
        ];
        let mut hybrid = Vec::new();
        let (mut battery, mut fuel) = (Vec::new(), Vec::new());
        for (name, sol, c, c2) in [("P1", p1, P1, PURPLE), ("P3", p3, P3, RED)] {
            if let Some(k) = &sol.mguk_power_w {
                hybrid.push(Series::line(&format!("MGU-K {name}"), c, xy(s, k, kw)));
            }
            if let Some(h) = &sol.mguh_power_w {
                hybrid.push(Series::line(&format!("MGU-H {name}"), c2, xy(s, h, kw)));
            }
            if let Some(b) = &sol.batt_energy_j {
                battery.push(Series::line(
                    &format!("battery {name}"),
                    c,
                    xy(&s_n, b, 1e-6),
                ));
            }
            if let Some(f) = &sol.fuel_energy_j {
                fuel.push(Series::line(
                    &format!("fuel used {name}"),
                    c,
                    xy(&s_n, f, 1e-6),
                ));
            }
        }
        if hybrid.is_empty() {
            power.push(Series::line(
                "friction brake P1",
                GREY,
                xy(s, &p1.brake_power_w, -kw),
            ));
        }
        let x = 0.0..t.lap_length_m;
        let rows: Vec<(&str, &str, Vec<Series>)> = [
            (
                "Engine power (consumption convention: > 0 drawn from fuel)",
                "P [kW]",
                power,
            ),
            (
                "MGU-K and MGU-H mechanical power (< 0: recovery)",
                "P [kW]",
                hybrid,
            ),
            ("Battery energy", "E_b [MJ]", battery),
            ("Fuel energy used since the line", "E_f [MJ]", fuel),
        ]
        .into_iter()
        .filter(|r| !r.2.is_empty())
        .collect();
        let areas = root.split_evenly((rows.len(), 1));
        for ((title, y_desc, series), area) in rows.into_iter().zip(&areas) {
            Panel {
                title: title.into(),
                x_desc: "s [m]".into(),
                y_desc: y_desc.into(),
                x: Some(x.clone()),
                bands: gl.clone(),
                band_label: "grip-limited (measured)".into(),
                series,
                legend: Some(if title.starts_with("Fuel") {
                    SeriesLabelPosition::UpperLeft
                } else {
                    SeriesLabelPosition::LowerRight
                }),
                ..Panel::default()
            }
            .draw(area)?;
        }
        Ok(())
    }
}

/// A diverging colour for `x` in [−1, 1]: blue (−1) – white – red (+1).
fn diverging(x: f64) -> RGBColor {
    let x = x.clamp(-1.0, 1.0);
    let mix = |a: f64, b: f64, f: f64| (a + (b - a) * f).round() as u8;
    if x < 0.0 {
        let f = -x;
        RGBColor(
            mix(245.0, 33.0, f),
            mix(245.0, 102.0, f),
            mix(245.0, 172.0, f),
        )
    } else {
        RGBColor(
            mix(245.0, 178.0, x),
            mix(245.0, 24.0, x),
            mix(245.0, 43.0, x),
        )
    }
}

/// The track map coloured by Δv = v_P1 − v_measured.
pub struct TrackFigure<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub dv: &'a [f64],
}

impl Draw for TrackFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let (map, bar) = root.split_horizontally(root.dim_in_pixel().0.saturating_sub(110));
        let scale = self.dv.iter().fold(0.0f64, |a, b| a.max(b.abs())).max(0.1) * KMH;
        // Equal axis scales: pad the shorter extent.
        let (xr, yr) = (
            padded(self.x.iter().copied()),
            padded(self.y.iter().copied()),
        );
        let (w, h) = map.dim_in_pixel();
        let k = ((xr.end - xr.start) / w.max(1) as f64).max((yr.end - yr.start) / h.max(1) as f64);
        let (cx, cy) = (0.5 * (xr.start + xr.end), 0.5 * (yr.start + yr.end));
        let (hx, hy) = (0.5 * k * w as f64, 0.5 * k * h as f64);
        let mut chart = ChartBuilder::on(&map)
            .caption("Track map coloured by Δv = v_P1 − v_measured", (FONT, 17))
            .margin(8)
            .x_label_area_size(42)
            .y_label_area_size(62)
            .build_cartesian_2d(cx - hx..cx + hx, cy - hy..cy + hy)?;
        chart
            .configure_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .light_line_style(RGBColor(240, 240, 240))
            .draw()?;
        let n = self.x.len().min(self.y.len()).min(self.dv.len());
        chart.draw_series((0..n).map(|i| {
            let j = (i + 1) % n;
            PathElement::new(
                vec![(self.x[i], self.y[i]), (self.x[j], self.y[j])],
                diverging(self.dv[i] * KMH / scale).stroke_width(5),
            )
        }))?;
        chart
            .draw_series(std::iter::once(Circle::new(
                (self.x[0], self.y[0]),
                6,
                MEASURED.filled(),
            )))?
            .label("start/finish line")
            .legend(|(px, py)| Circle::new((px + 9, py), 5, MEASURED.filled()));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font((FONT, 13))
            .background_style(WHITE.mix(0.85))
            .draw()?;
        // The colour bar.
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(40)
            .margin_bottom(50)
            .margin_right(45)
            .y_label_area_size(0)
            .right_y_label_area_size(40)
            .build_cartesian_2d(0.0..1.0, -scale..scale)?;
        cb.configure_mesh()
            .disable_x_mesh()
            .disable_y_mesh()
            .disable_x_axis()
            .y_desc("Δv [km/h]")
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 13))
            .draw()?;
        let steps = 60;
        cb.draw_series((0..steps).map(|i| {
            let a = -scale + 2.0 * scale * i as f64 / steps as f64;
            let b = a + 2.0 * scale / steps as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                diverging((a + b) / (2.0 * scale)).filled(),
            )
        }))?;
        Ok(())
    }
}
