//! The whole race as one SOCP (`lapmcap plan --check-monolithic`, issue 22) and the
//! least fuel a lap needs.
//!
//! Monolithic: each lap's Problem 1 is built as `solve` builds it (its mass and grip as
//! in the plan, its battery starting at the race's B0) and the L programs are stacked
//! block-diagonally. The per-lap fuel and battery target rows are dropped; the energy
//! couplings become rows across blocks: Σ_l E_f,N(l) ≤ F_total, and the battery, whose
//! lap-l states are relative to B0 in lap l's block, is shifted by what the earlier laps
//! left, off_l = Σ_{j<l} (E_b,N(j) − B0): every battery-bound row of lap l gets off_l's
//! terms, and the finish floor is B0 + Σ_l (E_b,N(l) − B0) ≥ B1. The loss cones see only
//! battery differences, so they need no shift. The objective is the sum of the laps'.
//!
//! Least fuel: the lap's program with the objective replaced by E_f,N (its fuel target
//! row relaxed), a lower bound of the fuel the lap needs (its relaxations may open, which
//! only gives a smaller minimum).

use clarabel::solver::SupportedConeT;

use super::lap::{vehicle_at, LapPoint};
use crate::envelope::Envelope;
use crate::error::{Error, Result};
use crate::lap::GridProfile;
use crate::ocp::assembly::Program;
use crate::ocp::model::{Family, Model, Objective};
use crate::ocp::result;
use crate::ocp::scaling::{J0, V0};
use crate::ocp::solve::{self, Verdict};
use crate::ocp::{run_options, Problem, SolveOptions, TIGHTNESS_TOL};
use crate::vehicle::Vehicle;

/// The monolithic race's outcome.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Monolithic {
    pub race_time_s: f64,
    pub lap_time_s: Vec<f64>,
    /// Fuel burnt per lap [MJ].
    pub fuel_mj: Vec<f64>,
    /// Battery state of charge at the end of each lap [MJ].
    pub battery_end_mj: Vec<f64>,
    pub status: String,
    pub iterations: u32,
    pub solve_time_s: f64,
    pub n_variables: usize,
    pub n_constraints: usize,
    /// Largest gap of (5) and (13) over every lap.
    pub max_gap_5_13: f64,
}

/// Stacks the laps (mass and κ of each in `laps`; their targets are replaced by the
/// race's couplings) and solves the race: total fuel `fuel_total_mj`, the battery from
/// `battery_start_mj` inside the car's bounds at every node and at least
/// `battery_end_min_mj` at the finish.
#[allow(clippy::too_many_arguments)]
pub fn monolithic(
    profile: &GridProfile,
    vehicle: &Vehicle,
    envelope: &Envelope,
    laps: &[LapPoint],
    fuel_total_mj: f64,
    battery_start_mj: f64,
    battery_end_min_mj: f64,
    opts: &SolveOptions,
) -> Result<Monolithic> {
    let n = profile.n();
    let problem = Problem::P1(*envelope);
    let eps = opts.waste_weight;
    let mut models = Vec::with_capacity(laps.len());
    let mut builts = Vec::with_capacity(laps.len());
    for p in laps {
        let q = LapPoint {
            battery_start_mj,
            ..*p
        };
        let m = Model::new(
            profile,
            &vehicle_at(vehicle, &q),
            &problem,
            &vec![p.kappa; n],
        )?;
        builts.push(m.build(Objective::LapTime { waste_weight: eps }));
        models.push(m);
    }
    let Some(first) = models.first() else {
        return Err(Error::model("race laps", "must be at least 1"));
    };
    let nv = first.n_var();
    let hyb = |m: &Model| {
        m.hybrid()
            .map(|h| h.u.idx)
            .ok_or_else(|| Error::model("vehicle powertrain", "needs the f1-hybrid power unit"))
    };
    let idx = hyb(first)?;
    let last = |l: usize, field: usize| l * nv + (n - 1) * first.lay.stride + field;
    let b0 = battery_start_mj * 1e6 / J0;
    // Nonnegative rows (triplets, b, tags), then the cone rows.
    let mut nn: Vec<(usize, usize, f64)> = Vec::new();
    let (mut nn_b, mut nn_tag) = (Vec::new(), Vec::new());
    let mut soc: Vec<(usize, usize, f64)> = Vec::new();
    let (mut soc_b, mut soc_tag) = (Vec::new(), Vec::new());
    for (l, built) in builts.iter().enumerate() {
        let prog = &built.prog;
        let drop = [built.keys.fuel_target, built.keys.batt_target];
        // Row map of this block: None for a dropped row.
        let mut map = vec![None; prog.b.len()];
        for (r, slot) in map.iter_mut().enumerate().take(prog.n_nonneg) {
            if !drop.contains(&Some(r)) {
                *slot = Some(nn_b.len());
                nn_b.push(prog.b[r]);
                nn_tag.push(prog.tags[r]);
            }
        }
        for (r, slot) in map.iter_mut().enumerate().skip(prog.n_nonneg) {
            *slot = Some(soc_b.len());
            soc_b.push(prog.b[r]);
            soc_tag.push(prog.tags[r]);
        }
        let a = &prog.a;
        for j in 0..a.n {
            for p in a.colptr[j]..a.colptr[j + 1] {
                let r = a.rowval[p];
                let Some(row) = map[r] else {
                    continue;
                };
                let v = a.nzval[p];
                let col = l * nv + j;
                if r < prog.n_nonneg {
                    nn.push((row, col, v));
                    // A battery bound on lap l's own state: shift it by off_l.
                    if prog.tags[r] == Family::BatteryBounds && j % first.lay.stride == idx.eb {
                        for k in 0..l {
                            nn.push((row, last(k, idx.eb), v));
                        }
                        nn_b[row] += v * (l as f64) * b0;
                    }
                } else {
                    soc.push((row, col, v));
                }
            }
        }
    }
    // Σ_l E_f,N(l) ≤ F_total.
    let r = nn_b.len();
    // Each lap's own terms: its units follow its mass.
    for (l, m) in models.iter().enumerate() {
        for (j, a) in m.hybrid().map(|h| h.fuel_terms()).unwrap_or_default() {
            nn.push((r, l * nv + j, a));
        }
    }
    nn_b.push(fuel_total_mj * 1e6 / J0);
    nn_tag.push(Family::FuelTarget);
    // B1 − B0 − Σ_l (E_b,N(l) − B0) ≤ 0.
    let r = nn_b.len();
    for l in 0..laps.len() {
        nn.push((r, last(l, idx.eb), -1.0));
    }
    nn_b.push(-(battery_end_min_mj * 1e6 / J0) + b0 - (laps.len() as f64) * b0);
    nn_tag.push(Family::BatteryTarget);
    let m_nn = nn_b.len();
    let n_var = nv * laps.len();
    let mut trip: Vec<(usize, usize, f64)> = nn;
    trip.extend(soc.into_iter().map(|(r, c, v)| (r + m_nn, c, v)));
    let mut b = nn_b;
    b.extend_from_slice(&soc_b);
    let mut tags = nn_tag;
    tags.extend_from_slice(&soc_tag);
    let mut q = Vec::with_capacity(n_var);
    for built in &builts {
        q.extend_from_slice(&built.prog.q);
    }
    let n_soc = soc_b.len() / 3;
    let mut cones = vec![SupportedConeT::NonnegativeConeT(m_nn)];
    cones.extend((0..n_soc).map(|_| SupportedConeT::SecondOrderConeT(3)));
    let prog = Program {
        a: csc(b.len(), n_var, trip),
        b,
        q,
        cones,
        tags,
        n_nonneg: m_nn,
    };
    let check = |x: &[f64]| {
        let worst = models
            .iter()
            .enumerate()
            .map(|(l, m)| {
                let g = result::evaluate(m, &x[l * nv..(l + 1) * nv]).gaps;
                g.lethargy.max(g.kinetic_energy)
            })
            .fold(0.0f64, f64::max);
        if worst > TIGHTNESS_TOL {
            Verdict::Reject(format!("relaxation (5)/(13) gap {worst:.2e}"))
        } else {
            Verdict::Accept
        }
    };
    let s = solve::run(&prog, run_options(opts), solve::LADDER_LEN, check)?;
    let mut out = Monolithic {
        race_time_s: 0.0,
        lap_time_s: Vec::new(),
        fuel_mj: Vec::new(),
        battery_end_mj: Vec::new(),
        status: format!("{:?}", s.status),
        iterations: s.iterations,
        solve_time_s: s.total_time_s,
        n_variables: n_var,
        n_constraints: prog.b.len(),
        max_gap_5_13: 0.0,
    };
    let mut soc_now = battery_start_mj;
    for (l, m) in models.iter().enumerate() {
        let x = &s.x[l * nv..(l + 1) * nv];
        let v = result::evaluate(m, x);
        out.max_gap_5_13 = out
            .max_gap_5_13
            .max(v.gaps.lethargy.max(v.gaps.kinetic_energy));
        let t = m.lap_objective(x) * m.lap_length / V0;
        out.lap_time_s.push(t);
        out.race_time_s += t;
        let burnt: f64 = m
            .hybrid()
            .map(|h| h.fuel_terms().iter().map(|&(j, a)| a * x[j]).sum())
            .unwrap_or(0.0);
        out.fuel_mj.push(burnt * J0 / 1e6);
        soc_now += (x[(n - 1) * m.lay.stride + idx.eb] - b0) * J0 / 1e6;
        out.battery_end_mj.push(soc_now);
    }
    Ok(out)
}

/// Column-compressed matrix from (row, column, value) triplets.
fn csc(m: usize, n: usize, mut t: Vec<(usize, usize, f64)>) -> clarabel::algebra::CscMatrix<f64> {
    t.sort_by_key(|a| (a.1, a.0));
    let mut colptr = vec![0usize; n + 1];
    let mut rowval = Vec::with_capacity(t.len());
    let mut nzval = Vec::with_capacity(t.len());
    let mut i = 0;
    while i < t.len() {
        // Duplicates (a row's own term and a shift on the same column) are summed.
        let (r, c, mut v) = t[i];
        i += 1;
        while i < t.len() && t[i].0 == r && t[i].1 == c {
            v += t[i].2;
            i += 1;
        }
        colptr[c + 1] += 1;
        rowval.push(r);
        nzval.push(v);
    }
    for j in 0..n {
        colptr[j + 1] += colptr[j];
    }
    clarabel::algebra::CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// The least fuel [MJ] lap `p` needs (its fuel target ignored), a lower bound: the
/// minimum of E_f,N over the lap's constraints.
pub fn least_fuel(
    profile: &GridProfile,
    vehicle: &Vehicle,
    envelope: &Envelope,
    p: &LapPoint,
    opts: &SolveOptions,
) -> Result<f64> {
    let n = profile.n();
    let q = LapPoint {
        fuel_mj: 1.0e4,
        ..*p
    };
    let m = Model::new(
        profile,
        &vehicle_at(vehicle, &q),
        &Problem::P1(*envelope),
        &vec![p.kappa; n],
    )?;
    let Some(fuel) = m.hybrid().map(|h| h.fuel_terms()) else {
        return Err(Error::model(
            "vehicle powertrain",
            "needs the f1-hybrid power unit",
        ));
    };
    let mut built = m.build(Objective::LapTime { waste_weight: 0.0 });
    built.prog.q.iter_mut().for_each(|v| *v = 0.0);
    for &(j, a) in &fuel {
        built.prog.q[j] = a;
    }
    let s = solve::run(&built.prog, run_options(opts), solve::LADDER_LEN, |_| {
        Verdict::Accept
    })?;
    Ok(fuel.iter().map(|&(j, a)| a * s.x[j]).sum::<f64>() * J0 / 1e6)
}
