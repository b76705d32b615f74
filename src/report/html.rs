//! The report's `index.html`: self-contained (inline CSS, the PNG figures inlined as data
//! URLs, links to the PNG and SVG files beside it), with the lap's facts, every figure
//! with its caption and the per-segment table of where the time went; and the section of
//! a sweep (`report --sweep`): its figures and the table of its points; and the section of
//! a plan (`report --plan`): the race, its figure, the table of its laps, the monolithic
//! check, the fuel-mass sensitivity and the convergence.

use std::fmt::Write as _;

use base64::Engine as _;

use std::path::Path;

use super::Made;
use crate::compare::junit::escape;
use crate::study::segments::SegmentPoints;
use crate::study::{PlanDocument, Study, SweepReport};

const STYLE: &str = "body{font-family:sans-serif;margin:24px;color:#222;max-width:1260px}
h1{font-size:22px}h2{font-size:18px;margin-top:32px}
figure{margin:18px 0;border:1px solid #ddd;padding:8px}figure img{max-width:100%;height:auto}
figcaption{font-size:14px;color:#444;margin-top:6px}
table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:3px 7px;text-align:right}
th{background:#f2f2f2}td.l{text-align:left}tr.loss td{background:#fff1e6}";

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or("–".to_string(), |x| format!("{x:.prec$}"))
}

fn points(p: Option<&SegmentPoints>) -> [String; 4] {
    [
        opt(p.map(|p| p.time_s), 3),
        opt(p.map(|p| p.v_min_mps * 3.6), 1),
        opt(p.and_then(|p| p.brake_point_m), 0),
        opt(p.and_then(|p| p.throttle_point_m), 0),
    ]
}

/// The page.
pub fn page(study: &Study, made: &[Made], skipped: &[String]) -> String {
    let mut o = String::new();
    let name = study
        .input
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let t = &study.table;
    let _ = writeln!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
    );
    let _ = writeln!(
        o,
        "<title>lapmcap report: {} lap {}</title><style>{STYLE}</style></head><body>",
        escape(&name),
        study.lap.number
    );
    let _ = writeln!(
        o,
        "<h1>lapmcap report: {} lap {}</h1>",
        escape(&name),
        study.lap.number
    );
    let _ = writeln!(
        o,
        "<p>Vehicle {}; lap length {:.1} m on a {:.3} m grid ({} nodes); curvature from {}.</p>",
        escape(&study.vehicle.name),
        t.lap_length_m,
        t.ds,
        t.n(),
        escape(&t.curvature.source.to_string())
    );
    if let Some(opt) = &study.optimal {
        let _ = writeln!(o, "<p>Lap time: measured {:.3} s (Euler sum on the grid; clock {:.3} s), Problem 1 {:.3} s ({:+.3} s), Problem 3 {:.3} s ({:+.3} s).</p>",
            t.euler_time_s, t.clock_time_s, opt.p1.lap_time_s, opt.p1.lap_time_s - t.euler_time_s, opt.p3.lap_time_s, opt.p3.lap_time_s - t.euler_time_s);
    }
    let e = &study.envelope.envelope;
    let _ = writeln!(o, "<p>Envelope ({}, κ = {}): c1 = {:.4e}, c2 = {:.4e}, c3 = {:.4}, r⁺ = {:.4}, r⁻ = {:.4}; shape: {}.</p>",
        escape(&study.envelope.source), study.envelope.kappa, e.c1, e.c2, e.c3, e.r_pos, e.r_neg, escape(&e.shape_name()));
    for m in made {
        let i = &m.info;
        let data = base64::engine::general_purpose::STANDARD.encode(&m.rendered.png);
        let _ = writeln!(o, "<h2>{}</h2>\n<figure id=\"{}\"><img src=\"data:image/png;base64,{data}\" width=\"{}\" height=\"{}\" alt=\"{}\">",
            escape(&i.title), escape(&i.name), i.width, i.height, escape(&i.title));
        let _ = writeln!(o, "<figcaption>{} Files: <a href=\"{n}.png\">{n}.png</a>, <a href=\"{n}.svg\">{n}.svg</a>.</figcaption></figure>",
            escape(&i.caption), n = escape(&i.name));
    }
    for s in skipped {
        let _ = writeln!(o, "<p>Not drawn: {}.</p>", escape(s));
    }
    let _ = writeln!(
        o,
        "<h2>Where the time went ({})</h2>",
        escape(&study.segments.source)
    );
    let _ = writeln!(o, "<p>Loss = measured − optimal segment time (Euler sums); the three largest losses against Problem 1 are highlighted. Braking point: where a_p = a_long + F_d/m first falls below −5 m/s² before the corner's minimum speed; throttle point: where the car accelerates again (a_long &gt; 1 m/s²) after it.</p>");
    let _ = writeln!(o, "<table id=\"segments\"><tr><th>segment</th><th>turn</th><th>s start [m]</th><th>s end [m]</th>\
<th>measured [s]</th><th>P1 [s]</th><th>P3 [s]</th><th>loss vs P1 [s]</th><th>loss vs P3 [s]</th>\
<th>v_min meas [km/h]</th><th>v_min P1 [km/h]</th><th>brake meas [m]</th><th>brake P1 [m]</th><th>throttle meas [m]</th><th>throttle P1 [m]</th></tr>");
    let top: Vec<&str> = study
        .segments
        .largest_losses(3)
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    for s in &study.segments.segments {
        let m = points(Some(&s.measured));
        let p1 = points(s.p1.as_ref());
        let p3 = points(s.p3.as_ref());
        let class = if top.contains(&s.name.as_str()) {
            " class=\"loss\""
        } else {
            ""
        };
        let _ = writeln!(o, "<tr{class}><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{:.0}</td><td>{:.0}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&s.name), escape(s.direction.as_deref().unwrap_or("")), s.s_start_m, s.s_end_m,
            m[0], p1[0], p3[0], opt(s.loss_p1_s, 3), opt(s.loss_p3_s, 3), m[1], p1[1], m[2], p1[2], m[3], p1[3]);
    }
    let _ = writeln!(o, "</table>\n</body></html>");
    o
}

/// One figure: its heading, the PNG inlined and links to its files.
fn figure_html(o: &mut String, m: &Made) {
    let i = &m.info;
    let data = base64::engine::general_purpose::STANDARD.encode(&m.rendered.png);
    let _ = writeln!(o, "<h2>{}</h2>\n<figure id=\"{}\"><img src=\"data:image/png;base64,{data}\" width=\"{}\" height=\"{}\" alt=\"{}\">",
        escape(&i.title), escape(&i.name), i.width, i.height, escape(&i.title));
    let _ = writeln!(o, "<figcaption>{} Files: <a href=\"{n}.png\">{n}.png</a>, <a href=\"{n}.svg\">{n}.svg</a>.</figcaption></figure>",
        escape(&i.caption), n = escape(&i.name));
}

fn axis(values: &[f64], prec: usize) -> String {
    match values {
        [x] => format!("{x:.prec$}"),
        [a, .., b] => format!("{a:.prec$} to {b:.prec$} ({} values)", values.len()),
        [] => "–".to_string(),
    }
}

/// The section of a sweep (`lapmcap report --sweep`): what was swept, its figures
/// (`made`) and the table of its points (`<table id="sweep-points">`, one row per point
/// in the document's order; failed points carry class `fail` and their error).
pub fn sweep_section(r: &SweepReport, made: &[Made]) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "<h2 id=\"sweep\">Energy sweep (Problem 1)</h2>");
    let e = &r.envelope;
    let _ = writeln!(o, "<p>{} points on {} ({} nodes, Δs = {:.3} m, lap {:.1} m), vehicle {}; envelope {}: c1 = {:.4e}, c2 = {:.4e}, c3 = {:.4}, r⁺ = {:.4}, r⁻ = {:.4}; shape: {}.</p>",
        r.points.len(), escape(&r.input), r.n_nodes, r.ds_m, r.lap_length_m, escape(&r.vehicle),
        escape(&r.envelope_source), e.c1, e.c2, e.c3, e.r_pos, e.r_neg, escape(&e.shape_name()));
    let _ = writeln!(o, "<p>Fuel energy target {} MJ; battery delta target {} MJ; κ {}; mass {} kg. Solved: {} by the persistent solver, {} by the full path, {} failed ({} workers, {:.2} s).</p>",
        axis(&r.fuel_mj, 2), axis(&r.battery_delta_mj, 2), axis(&r.kappa, 3), axis(&r.mass_kg, 1),
        r.paths.persistent, r.paths.full, r.paths.failed, r.workers, r.wall_s);
    if let Some((best, t)) = r
        .points
        .iter()
        .filter_map(|p| p.lap_time_s.map(|t| (p, t)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
    {
        let _ = writeln!(o, "<p>Fastest point: {t:.4} s at E_f = {:.2} MJ, ΔE_b = {:.2} MJ, κ = {:.3}, m = {:.1} kg. dT/dE_f ≤ 0 is the time one more MJ of fuel buys; dT/dΔE_b ≥ 0 the time one more MJ given back to the battery costs (both from the duals of the target rows).</p>",
            best.fuel_mj, best.battery_delta_mj, best.kappa, best.mass_kg);
    }
    for m in made {
        figure_html(&mut o, m);
    }
    let _ = writeln!(o, "<h2>Points of the sweep</h2>");
    let _ = writeln!(o, "<table id=\"sweep-points\"><tr><th>E_f [MJ]</th><th>ΔE_b [MJ]</th><th>κ</th><th>mass [kg]</th>\
<th>T* [s]</th><th>dT/dE_f [s/MJ]</th><th>dT/dΔE_b [s/MJ]</th><th>status</th><th>tight</th><th>path</th><th>error</th></tr>");
    for p in &r.points {
        let class = if p.lap_time_s.is_none() {
            " class=\"fail\""
        } else {
            ""
        };
        let _ = writeln!(o, "<tr{class}><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{:.1}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
            p.fuel_mj, p.battery_delta_mj, p.kappa, p.mass_kg, opt(p.lap_time_s, 4),
            opt(p.dt_dfuel_s_per_mj, 5), opt(p.dt_dbattery_s_per_mj, 5), escape(&p.status),
            if p.tight { "yes" } else { "no" }, escape(&p.path), escape(p.error.as_deref().unwrap_or("")));
    }
    let _ = writeln!(o, "</table>");
    o
}

/// The page of a sweep alone (`lapmcap report --sweep SWEEP.json` without a LAP).
pub fn sweep_page(r: &SweepReport, source: &Path, made: &[Made]) -> String {
    let name = source
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut o = String::new();
    let _ = writeln!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
    );
    let _ = writeln!(
        o,
        "<title>lapmcap report: sweep {}</title><style>{STYLE}{SWEEP_STYLE}</style></head><body>",
        escape(&name)
    );
    let _ = writeln!(o, "<h1>lapmcap report: sweep {}</h1>", escape(&name));
    o.push_str(&sweep_section(r, made));
    let _ = writeln!(o, "</body></html>");
    o
}

const SWEEP_STYLE: &str = "tr.fail td{background:#fde8e8}";

/// `page` with `section` added at its end (before `</body>`), and its style.
pub fn append_section(page: &mut String, section: &str) {
    let at = page.rfind("</body>").unwrap_or(page.len());
    page.insert_str(at, section);
    if let Some(at) = page.find("</style>") {
        page.insert_str(at, SWEEP_STYLE);
    }
}

const PLAN_STYLE: &str = "tr.bind td{background:#fff6d6}div.wide{overflow-x:auto}p.note{color:#444;font-size:14px;max-width:900px}";

/// The section of a plan (`lapmcap report --plan`): the race asked for, its times
/// (`<table id="plan-race">`: the plan, the equal split and the gain, the monolithic
/// check), its figures (`made`), the table of its laps (`<table id="plan-laps">`, one row
/// per lap with every per-lap key of the document; laps where a limit binds carry class
/// `bind`), the fuel-mass sensitivity with the tyre-load note and the convergence
/// (`<table id="plan-iterations">`).
pub fn plan_section(d: &PlanDocument, made: &[Made]) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "<h2 id=\"plan\">Race energy plan ({} laps)</h2>",
        d.race_laps
    );
    let e = &d.envelope;
    let _ = writeln!(o, "<p>{} laps on {} ({} nodes, Δs = {:.3} m, lap {:.1} m), vehicle {}; envelope {}: c1 = {:.4e}, c2 = {:.4e}, c3 = {:.4}, r⁺ = {:.4}, r⁻ = {:.4}; shape: {}.</p>",
        d.race_laps, escape(&d.input), d.n_nodes, d.ds_m, d.lap_length_m, escape(&d.vehicle),
        escape(&d.envelope_source), e.c1, e.c2, e.c3, e.r_pos, e.r_neg, escape(&e.shape_name()));
    let bounds = match (d.battery_min_mj, d.battery_max_mj) {
        (Some(lo), Some(hi)) => format!(" within the car's bounds {lo:.3} to {hi:.3} MJ"),
        _ => String::new(),
    };
    let caps = match (d.mguk_deploy_max_mj, d.mguk_recover_max_mj) {
        (Some(dp), Some(rc)) => {
            format!("; MGU-K caps per lap: deploy {dp:.3} MJ, recover {rc:.3} MJ")
        }
        _ => String::new(),
    };
    let mass = if d.fuel_mass {
        format!(
            "on (dry mass {:.1} kg, {:.1} MJ/kg from {})",
            d.dry_mass_kg,
            d.fuel_lhv_mj_per_kg,
            escape(&d.fuel_lhv_source)
        )
    } else {
        format!("off (mass {:.1} kg on every lap)", d.dry_mass_kg)
    };
    let _ = writeln!(o, "<p>Fuel total {:.3} MJ; battery {:.3} MJ at the start, at least {:.3} MJ at the finish{bounds}{caps}. Fuel mass {mass}; κ {:.4} on the first lap to {:.4} on the last; grip per kg of fuel {}.</p>",
        d.fuel_total_mj, d.battery_start_mj, d.battery_end_min_mj, d.kappa_first, d.kappa_last, d.grip_per_kg);
    let _ = writeln!(
        o,
        "<table id=\"plan-race\"><tr><th>the race</th><th>value</th></tr>"
    );
    let row = |o: &mut String, what: &str, v: String| {
        let _ = writeln!(o, "<tr><td class=\"l\">{what}</td><td>{v}</td></tr>");
    };
    row(
        &mut o,
        "race time of the plan [s]",
        format!("{:.4}", d.race_time_s),
    );
    row(
        &mut o,
        "race time of the equal split [s]",
        opt(d.equal_split_race_time_s, 4),
    );
    row(
        &mut o,
        "gain of the plan over the equal split [s]",
        opt(d.gain_over_equal_split_s, 4),
    );
    match &d.monolithic {
        Some(m) => {
            row(
                &mut o,
                "race time as one SOCP (monolithic) [s]",
                format!("{:.4}", m.race_time_s),
            );
            row(
                &mut o,
                "plan − monolithic [s]",
                format!("{:.3e}", m.difference_s),
            );
            row(
                &mut o,
                "plan − monolithic, of the race",
                format!("{:.3e}", m.difference_rel),
            );
            row(
                &mut o,
                "monolithic solve",
                format!(
                    "{}: {} variables, {} constraints, {:.2} s, largest gap of (5), (13) {:.1e}",
                    escape(&m.status),
                    m.n_variables,
                    m.n_constraints,
                    m.solve_time_s,
                    m.max_gap_5_13
                ),
            );
        }
        None => row(
            &mut o,
            "monolithic check",
            "not run (plan --check-monolithic)".into(),
        ),
    }
    let _ = writeln!(o, "</table>");
    for m in made {
        figure_html(&mut o, m);
    }
    let _ = writeln!(o, "<h2>Laps of the plan</h2>");
    let _ = writeln!(o, "<p>Targets per lap (fuel E_f, battery delta ΔE_b &gt; 0 charging), the charge, mass and grip of each lap, its optimal lap time and marginal values in s/MJ: the lap's own duals of its targets and its slope in its starting charge, and the race's values (fuel burnt in lap l is carried through laps 1..l, so its value adds its mass's cost on them; a lap's battery delta moves every later lap's starting charge). Laps where a limit binds are highlighted.</p>");
    let _ = writeln!(o, "<div class=\"wide\"><table id=\"plan-laps\"><tr><th>lap</th><th>E_f target [MJ]</th><th>fuel burnt [MJ]</th>\
<th>E_b start [MJ]</th><th>ΔE_b target [MJ]</th><th>E_b end [MJ]</th><th>mass [kg]</th><th>fuel on board [kg]</th><th>κ</th>\
<th>T [s]</th><th>dT/dE_f [s/MJ]</th><th>dT/dΔE_b [s/MJ]</th><th>dT/dE_b,start [s/MJ]</th><th>dT/dm [s/kg]</th>\
<th>fuel value [s/MJ]</th><th>battery value [s/MJ]</th><th>MGU-K deploy [MJ]</th><th>MGU-K recover [MJ]</th>\
<th>E_b low [MJ]</th><th>E_b high [MJ]</th><th>binding</th><th>status</th><th>tight</th><th>max gap</th></tr>");
    for l in &d.laps {
        let class = if l.binding.is_empty() {
            ""
        } else {
            " class=\"bind\""
        };
        let _ = writeln!(o, "<tr{class}><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{:.2}</td><td>{:.3}</td><td>{:.4}</td>\
<td>{:.4}</td><td>{:.5}</td><td>{:.5}</td><td>{:.5}</td><td>{:.6}</td><td>{:.5}</td><td>{:.5}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td>\
<td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{:.1e}</td></tr>",
            l.lap, l.fuel_mj, l.fuel_used_mj, l.battery_start_mj, l.battery_delta_mj, l.battery_end_mj, l.mass_kg,
            l.fuel_on_board_kg, l.kappa, l.lap_time_s, l.dt_dfuel_s_per_mj, l.dt_dbattery_s_per_mj,
            l.dt_dbattery_start_s_per_mj, l.dt_dmass_s_per_kg, l.fuel_value_s_per_mj, l.battery_value_s_per_mj,
            l.deploy_mj, l.recover_mj, l.battery_low_mj, l.battery_high_mj,
            escape(&if l.binding.is_empty() { "–".to_string() } else { l.binding.join(", ") }),
            escape(&l.status), if l.tight { "yes" } else { "no" }, l.max_relaxation_gap);
    }
    let _ = writeln!(o, "</table></div>");
    let _ = writeln!(o, "<h2>Fuel-mass sensitivity</h2>");
    let _ = writeln!(o, "<p id=\"plan-fuel-mass\">{:.5} s per kg per lap ({}); with the grip loss per kg: {:.5} s/kg/lap.</p>",
        d.fuel_mass_s_per_kg_lap, escape(&d.fuel_mass_method), d.fuel_mass_with_grip_s_per_kg_lap);
    let _ = writeln!(
        o,
        "<p class=\"note\" id=\"plan-tyre-load\">{}</p>",
        escape(&d.tyre_load_note)
    );
    let _ = writeln!(o, "<h2>Convergence</h2>");
    let _ = writeln!(o, "<p id=\"plan-convergence\">{} after {} outer iterations: {}. {} lap solves ({} on the persistent solvers), {} workers, {:.2} s.</p>",
        if d.converged { "Converged" } else { "Not converged" }, d.iterations.len(), escape(&d.stop),
        d.lap_solves, d.persistent_solves, d.workers, d.wall_s);
    let _ = writeln!(o, "<p class=\"note\">Method: {}.</p>", escape(&d.method));
    if !d.iterations.is_empty() {
        let _ = writeln!(o, "<table id=\"plan-iterations\"><tr><th>stage</th><th>iteration</th><th>race time [s]</th><th>LP predicted [s]</th><th>accepted</th><th>box fuel [MJ]</th><th>box battery [MJ]</th></tr>");
        for it in &d.iterations {
            let _ = writeln!(o, "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{:.4}</td><td class=\"l\">{}</td><td>{:.3}</td><td>{:.3}</td></tr>",
                escape(&it.stage), it.iteration, opt(it.race_time_s, 4), it.predicted_s, if it.accepted { "yes" } else { "no" }, it.box_fuel_mj, it.box_battery_mj);
        }
        let _ = writeln!(o, "</table>");
    }
    o
}

/// The page of a plan alone (`lapmcap report --plan PLAN.json` without a LAP).
pub fn plan_page(d: &PlanDocument, source: &Path, made: &[Made]) -> String {
    let name = source
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut o = String::new();
    let _ = writeln!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
    );
    let _ = writeln!(
        o,
        "<title>lapmcap report: plan {}</title><style>{STYLE}{PLAN_STYLE}</style></head><body>",
        escape(&name)
    );
    let _ = writeln!(o, "<h1>lapmcap report: plan {}</h1>", escape(&name));
    o.push_str(&plan_section(d, made));
    let _ = writeln!(o, "</body></html>");
    o
}

/// `page` with the section of a plan added at its end (before `</body>`), and its style.
pub fn append_plan_section(page: &mut String, section: &str) {
    let at = page.rfind("</body>").unwrap_or(page.len());
    page.insert_str(at, section);
    if let Some(at) = page.find("</style>") {
        page.insert_str(at, PLAN_STYLE);
    }
}
