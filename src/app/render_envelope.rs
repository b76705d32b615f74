//! The text of the envelope stage and of the identified car, for people: the fit and
//! its setup (loss, bounds and the bounds that bind), the band-by-band check of an
//! envelope against its grip-limited samples, `lapmcap fit`, and the identification
//! (`lapmcap identify`, `ingest --identify-vehicle`).

use std::fmt::Write as _;
use std::path::Path;

use lapmcap::envelope::fit::TrimReport;
use lapmcap::envelope::{envelope_json, EnvelopeCheck, EnvelopeChoice, FitReport, Loss};
use lapmcap::study::IdentifyReport;
use lapmcap::vehicle::identify::Identified;

pub fn render_envelope(o: &mut String, c: &EnvelopeChoice) {
    let e = &c.envelope;
    let _ =
        writeln!(
        o,
        "envelope {}: c1 = {:.4e} 1/m, c2 = {:.4e} 1/s, c3 = {:.4} m/s², r+ = {:.4}, r- = {:.4}{}{}",
        c.source,
        e.c1,
        e.c2,
        e.c3,
        e.r_pos,
        e.r_neg,
        if e.is_paper_shape() { String::new() } else { format!(", ρ = {:.4} (box ∩ ellipse)", e.rho) },
        if c.kappa != 1.0 { format!(" (κ = {:.4})", c.kappa) } else { String::new() }
    );
    if let Some(f) = &c.fit {
        let _ = writeln!(
            o,
            "fit      {} points, Σδ = {:.4} m/s² (rms δ {:.4}), {} iterations, {}",
            f.n_points, f.objective, f.rms_distance, f.iterations, f.termination
        );
        render_fit_setup(o, f);
    }
    render_check(o, &c.check);
    if let Some(k) = &c.kappa_fit {
        let _ = writeln!(
            o,
            "kappa    κ = {:.4}: Σδ {:.4} (base {:.4})",
            k.kappa, k.objective, k.base_objective
        );
    }
}

/// " ± se" of an estimate (nothing for a fixed value).
fn pm(se: Option<f64>, digits: usize) -> String {
    match se {
        Some(e) if e > 0.0 => format!(" ± {e:.digits$}"),
        _ => String::new(),
    }
}

fn pm_e(se: Option<f64>) -> String {
    match se {
        Some(e) if e > 0.0 => format!(" ± {e:.1e}"),
        _ => String::new(),
    }
}

pub fn render_identified(o: &mut String, id: &Identified) {
    let _ = writeln!(
        o,
        "vehicle  identified: P/m = {:.2}{} W/kg at the wheels, c_d0/m = {:.4e}{} 1/m ({}), c_roll = {:.4}{} ({}); top speed {:.1} m/s at full power (the lap's {:.1} m/s); mass {} kg, {}",
        id.power_per_mass_wpkg,
        pm(id.power_per_mass_se, 2),
        id.drag_per_mass_1pm,
        pm_e(id.drag_per_mass_se),
        id.drag_source,
        id.roll_coeff,
        pm(id.roll_coeff_se, 4),
        id.roll_source,
        id.top_speed_mps,
        id.measured_top_speed_mps,
        id.mass_kg,
        id.mass_source
    );
    for (name, g) in [("full", &id.full_throttle), ("coasting", &id.coasting)] {
        if g.used == 0 {
            let _ = writeln!(o, "         {name:<8} {} samples, none used", g.samples);
            continue;
        }
        let _ = writeln!(
            o,
            "         {name:<8} {} samples, {} used, {:.1}–{:.1} m/s, residual RMS {:.3} m/s² (mean {:+.3})",
            g.samples, g.used, g.v_min_mps, g.v_max_mps, g.residual_rms_mps2, g.residual_mean_mps2
        );
    }
    for n in &id.notes {
        let _ = writeln!(o, "note     {n}");
    }
}

/// The text of `identify`.
pub fn identify_text(r: &IdentifyReport, output: Option<&Path>, toml: &str) -> String {
    let mut o = String::new();
    let laps: Vec<String> = r.laps.iter().map(|l| l.to_string()).collect();
    let _ = writeln!(
        o,
        "input    {} (map: {}), complete laps {}",
        r.input.display(),
        r.map,
        laps.join(", ")
    );
    for (l, a) in r.laps.iter().zip(&r.accel_long) {
        let _ = writeln!(o, "lap {l:<4} longitudinal: {} ({})", a.source, a.choice);
    }
    for w in &r.warnings {
        let _ = writeln!(o, "warning  {w}");
    }
    render_identified(&mut o, &r.identified);
    match output {
        Some(p) => {
            let _ = writeln!(o, "wrote    {}", p.display());
        }
        None => {
            o.push('\n');
            o.push_str(toml);
        }
    }
    o
}

/// What a trimmed or screened fit kept: "the K of N points not farther inside than σ × the
/// noise X m/s²".
fn kept(t: &TrimReport, n: usize, sigmas: f64) -> String {
    format!(
        "the {} of {n} points not farther inside than {sigmas} × the noise {:.3} m/s²",
        t.kept, t.noise_mps2
    )
}

fn render_fit_setup(o: &mut String, f: &FitReport) {
    let loss = match f.loss {
        Loss::Distance => "distance Σδ".to_string(),
        Loss::Asymmetric { inside_weight } => {
            format!("asymmetric (inside weight {inside_weight})")
        }
        Loss::Trimmed { sigmas } => match &f.trim {
            Some(t) => format!(
                "trimmed distance Σδ (the asymmetric fit, then the distance over {}, {} round(s))",
                kept(t, f.n_points, sigmas),
                t.rounds
            ),
            None => format!(
                "trimmed distance Σδ ({sigmas} noise σ; nothing left out: the asymmetric fit)"
            ),
        },
        Loss::Screened {
            sigmas,
            inside_weight,
        } => match &f.trim {
            Some(t) => format!(
                "screened asymmetric (inside weight {inside_weight}) over {} ({} round(s))",
                kept(t, f.n_points, sigmas),
                t.rounds
            ),
            None => format!(
                "screened asymmetric (inside weight {inside_weight}, {sigmas} noise σ; nothing left out: the asymmetric fit)"
            ),
        },
    };
    let b = &f.bounds;
    let bounds = match (b.non_decreasing, b.percentile_margin, b.exact) {
        (false, None, false) => "none".to_string(),
        (nd, m, exact) => {
            let mut parts = Vec::new();
            if nd {
                parts.push("a_lat,max non-decreasing".to_string());
            }
            if let Some(m) = m {
                parts.push(format!(
                    "a_lat,max and braking ≥ {:.0} % of each {} m/s band's 95th percentiles",
                    100.0 * (1.0 - m),
                    b.band_mps
                ));
                if b.combined {
                    parts.push(format!(
                        "each band's 95th-percentile normalised radius ≤ {:.3} (combined floor)",
                        1.0 / (1.0 - m)
                    ));
                }
            }
            if exact {
                parts.push("c2 ≥ 0 (Problem 1's SOCP exact)".to_string());
            }
            parts.join(", ")
        }
    };
    let _ = writeln!(
        o,
        "         loss {loss}; bounds: {bounds}; active: {}",
        if f.active_bounds.is_empty() {
            "none".to_string()
        } else {
            f.active_bounds.join("; ")
        }
    );
    let speed = match &f.speed_choice {
        Some(c) => format!(
            "{} a_lat,max, chosen by held-out loss (the constant unless the quadratic is lower by more than 1 %; {} stretches of the lap left out in turn), loss per held-out point in m/s² (excess over the best ± its standard error): {}",
            c.chosen.name(),
            c.folds,
            c.scores_text()
        ),
        None => format!("{} a_lat,max (given)", f.speed_model),
    };
    let _ = writeln!(o, "         speed {speed}");
    let shape = match &f.shape_choice {
        Some(c) => format!(
            "{}, {} by held-out loss (the half-ellipses unless the box ∩ ellipse lowers it by more than 1 % and moves the boundary by more than twice the points' noise; {} stretches left out in turn, ρ {} fitted without each): the box ∩ ellipse's held-out loss {:+.1} % against the half-ellipses'{}",
            f.envelope.shape_name(),
            match (c.chosen, f.envelope.is_paper_shape()) {
                (true, false) => "chosen",
                (false, false) => "asked for; not chosen",
                _ => "kept",
            },
            c.folds,
            c.folds_rho
                .iter()
                .map(|r| format!("{r:.3}"))
                .collect::<Vec<_>>()
                .join(" / "),
            -100.0 * c.held_out_gain,
            match c.shift_mps2 {
                Some(shift) => format!(
                    "; its boundary {shift:.3} m/s² out at the middle speed against the points' noise {:.3} m/s²",
                    c.noise_mps2
                ),
                None => String::new(),
            }
        ),
        None => format!("{} (given)", f.envelope.shape_name()),
    };
    let _ = writeln!(o, "         shape {shape}");
}

fn render_check(o: &mut String, c: &EnvelopeCheck) {
    for b in &c.bands {
        let _ = writeln!(
            o,
            "check    {:>3.0}–{:<3.0} m/s {:>5} points ({} cornering): a_lat,max {:6.2} = {:.2} × q95|a_lat| {:6.2}; braking limit {:6.2} = {} × q95 braking {}; {:4.1} % outside ({:.1} % by > {:.0} %)",
            b.stats.v_lo_mps,
            b.stats.v_hi_mps,
            b.stats.points,
            b.stats.cornering_points,
            b.a_lat_max_mps2,
            b.lateral_ratio,
            b.stats.a_lat_q95_mps2,
            b.braking_limit_mps2,
            b.braking_ratio
                .map(|r| format!("{r:.2}"))
                .unwrap_or_else(|| "  - ".into()),
            if b.braking_ratio.is_some() {
                format!("{:6.2}", b.stats.braking_q95_mps2)
            } else {
                "     -".into()
            },
            100.0 * b.outside_share,
            100.0 * b.well_outside_share,
            100.0 * c.options.outside_margin
        );
    }
    for w in &c.warnings {
        let _ = writeln!(o, "warning  {w}");
    }
}

/// The human-readable summary of a fit.
pub fn fit_text(csv: &Path, r: &FitReport, check: &EnvelopeCheck) -> String {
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
        "  c1 = {:.6e} 1/m   c2 = {:.6e} 1/s   c3 = {:.6} m/s²   r+ = {:.6}   r- = {:.6}{}",
        e.c1,
        e.c2,
        e.c3,
        e.r_pos,
        e.r_neg,
        if e.is_paper_shape() {
            String::new()
        } else {
            format!("   ρ = {:.6}", e.rho)
        }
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
        "  objective Σδ = {:.6} m/s² (at the start {:.6}); δ mean {:.4}, rms {:.4}, max {:.4} m/s²; {:.1} % of points outside",
        r.objective,
        r.initial_objective,
        r.mean_distance,
        r.rms_distance,
        r.max_distance,
        100.0 * r.fraction_outside
    );
    let _ = writeln!(
        s,
        "  Nelder–Mead from {}: {} runs, {} iterations, {} evaluations; {}",
        r.start,
        r.starts.len(),
        r.iterations,
        r.evaluations,
        r.termination
    );
    render_fit_setup(&mut s, r);
    render_check(&mut s, check);
    let _ = writeln!(s, "envelope JSON: {}", envelope_json(e));
    s
}
