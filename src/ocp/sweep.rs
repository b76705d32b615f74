//! Problem 1 solved at every point of a grid of energy targets, grip and mass on one lap
//! grid (`lapmcap sweep`, issue 22): the lap time T*(E_f, ΔE_b, κ, m), its two target
//! duals (s/MJ, as `solve --json` reports them) and the tightness of every point.
//!
//! The points are shared out among workers on the rayon pool (one per core by default),
//! each keeping one persistent Clarabel solver ([`super::solve::Persistent`]): the
//! program is built once per worker, and from point to point only b changes (the fuel
//! and battery targets enter the right-hand sides alone) or, when κ or the mass changes,
//! the values of A, q and b with the same sparsity. Stage 1 runs on that solver (the
//! fast rung, then the first refined rung) under the validity check of
//! [`super::solve`](fn@super::solve) (relaxations (5) and (13) tight) and is completed as
//! `solve` completes it (the lexicographic fallback stage when a loss cone is still
//! slack, DESIGN.md "Tightness"); a point the persistent solver does not settle is solved
//! again by the full path (the whole settings ladder) from scratch.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::model::{Built, Model, Objective};
use super::result::{LOSS_GAP_TOL, SLACK_ENERGY_TOL_J};
use super::solve::{Change, Persistent};
use super::{complete, run_options, stage1_check, Problem, Solution, SolveOptions, TIGHTNESS_TOL};
use crate::envelope::Envelope;
use crate::error::{Error, Result};
use crate::lap::GridProfile;
use crate::vehicle::{Powertrain, Vehicle};

/// One point of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    /// Fuel energy target E_f,target [MJ].
    pub fuel_mj: f64,
    /// Battery delta target ΔE_b,target [MJ].
    pub battery_delta_mj: f64,
    /// Uniform grip scale κ (paper eq. 65).
    pub kappa: f64,
    /// Vehicle mass [kg].
    pub mass_kg: f64,
}

/// [`PointResult::path`]: the persistent solver's fast solve was accepted.
pub const SWEEP_PERSISTENT: &str = "persistent";
/// [`PointResult::path`]: the point went through the full solve path.
pub const SWEEP_FULL: &str = "full";
/// [`PointResult::path`]: no valid optimum (the error is in [`PointResult::error`]).
pub const SWEEP_FAILED: &str = "failed";

/// The outcome of one point (a row of the sweep's JSON, CSV and Parquet).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    pub fuel_mj: f64,
    pub battery_delta_mj: f64,
    pub kappa: f64,
    pub mass_kg: f64,
    /// Optimal lap time [s] (None when the point failed).
    pub lap_time_s: Option<f64>,
    /// dT/dE_f,target [s/MJ], from the duals.
    #[serde(rename = "dT_dfuel_s_per_mj")]
    pub dt_dfuel_s_per_mj: Option<f64>,
    /// dT/dΔE_b,target [s/MJ], from the duals.
    #[serde(rename = "dT_dbattery_s_per_mj")]
    pub dt_dbattery_s_per_mj: Option<f64>,
    /// Clarabel's status of the reported solution, or "infeasible"/"solver failure".
    pub status: String,
    /// Every relaxation tight by DESIGN.md's rule ((5), (13) within 1e-6; each loss cone
    /// within its tolerance or its slack energy negligible).
    pub tight: bool,
    /// Largest relaxation gap of the reported solution.
    pub max_relaxation_gap: Option<f64>,
    /// [`SWEEP_PERSISTENT`] (stage 1 on the worker's persistent solver), [`SWEEP_FULL`]
    /// (the whole solve from scratch) or [`SWEEP_FAILED`].
    pub path: String,
    /// The solve's own path ([`super::PATH_ONE_SOLVE`] or [`super::PATH_FALLBACK`]).
    pub solve_path: Option<String>,
    /// Clarabel iterations of the reported solve (its stages' accepted attempts).
    pub iterations: u32,
    /// Wall time of the point (data update or build, and every solve) [s].
    pub wall_s: f64,
    /// Why the point failed (exit code of the error in `error_exit_code`).
    pub error: Option<String>,
    pub error_exit_code: Option<i32>,
}

/// Options of [`sweep`].
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOptions {
    /// The options of every solve (κ is the point's; `kappa_profile` multiplies it).
    pub solve: SolveOptions,
    /// Keep one solver per worker and update its data (false: build the program and a
    /// fresh solver at every point, for comparison).
    pub persistent: bool,
    /// Number of workers; 0: one per thread of the rayon pool.
    pub workers: usize,
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            solve: SolveOptions::default(),
            persistent: true,
            workers: 0,
        }
    }
}

/// The product of the axes, mass outermost and fuel innermost (so that consecutive
/// points share κ and the mass, and a worker mostly updates b alone).
pub fn grid_points(fuel: &[f64], battery: &[f64], kappa: &[f64], mass: &[f64]) -> Vec<SweepPoint> {
    let mut out = Vec::with_capacity(fuel.len() * battery.len() * kappa.len() * mass.len());
    for &mass_kg in mass {
        for &k in kappa {
            for &b in battery {
                for &f in fuel {
                    out.push(SweepPoint {
                        fuel_mj: f,
                        battery_delta_mj: b,
                        kappa: k,
                        mass_kg,
                    });
                }
            }
        }
    }
    out
}

/// The car of a point: its targets and mass.
fn vehicle_at(base: &Vehicle, p: &SweepPoint) -> Vehicle {
    let mut v = base.clone();
    v.chassis.mass_kg = p.mass_kg;
    if let Some(t) = v.targets.as_mut() {
        t.fuel_energy_j = p.fuel_mj * 1e6;
        t.batt_delta_j = p.battery_delta_mj * 1e6;
    }
    v
}

/// One worker's program and solver, for the κ and mass it was built for.
struct Current {
    kappa: f64,
    mass_kg: f64,
    model: Model,
    built: Built,
    solver: Persistent,
}

/// A worker: solves the points it takes one after the other.
struct Worker<'a> {
    profile: &'a GridProfile,
    vehicle: &'a Vehicle,
    envelope: Envelope,
    opts: &'a SweepOptions,
    current: Option<Current>,
}

impl Worker<'_> {
    fn kappa_vec(&self, kappa: f64) -> Vec<f64> {
        match &self.opts.solve.kappa_profile {
            Some(p) => p.iter().map(|k| k * kappa).collect(),
            None => vec![kappa; self.profile.n()],
        }
    }

    /// Brings the worker's program and solver to point `p`.
    fn prepare(&mut self, p: &SweepPoint, veh: &Vehicle) -> Result<()> {
        let eps = self.opts.solve.waste_weight;
        let run = run_options(&self.opts.solve);
        let same = self
            .current
            .as_ref()
            .is_some_and(|c| c.kappa == p.kappa && c.mass_kg == p.mass_kg);
        if same && self.opts.persistent {
            if let Some(c) = self.current.as_mut() {
                c.model
                    .set_targets(&mut c.built, p.fuel_mj * 1e6, p.battery_delta_mj * 1e6);
                if c.solver.load(&c.built.prog, Change::B) {
                    return Ok(());
                }
                c.solver = Persistent::new(&c.built.prog, &run)?;
                return Ok(());
            }
        }
        let kappa = self.kappa_vec(p.kappa);
        let model = Model::new(self.profile, veh, &Problem::P1(self.envelope), &kappa)?;
        let built = model.build(Objective::LapTime { waste_weight: eps });
        let reused = match self.current.take() {
            Some(mut c) if self.opts.persistent => {
                c.solver.load(&built.prog, Change::All).then_some(c.solver)
            }
            _ => None,
        };
        let solver = match reused {
            Some(s) => s,
            None => Persistent::new(&built.prog, &run)?,
        };
        self.current = Some(Current {
            kappa: p.kappa,
            mass_kg: p.mass_kg,
            model,
            built,
            solver,
        });
        Ok(())
    }

    /// Solves one point: the persistent fast solve, else the full path.
    fn point(&mut self, p: &SweepPoint) -> PointResult {
        let t = Instant::now();
        let veh = vehicle_at(self.vehicle, p);
        let mut out = PointResult {
            fuel_mj: p.fuel_mj,
            battery_delta_mj: p.battery_delta_mj,
            kappa: p.kappa,
            mass_kg: p.mass_kg,
            lap_time_s: None,
            dt_dfuel_s_per_mj: None,
            dt_dbattery_s_per_mj: None,
            status: String::new(),
            tight: false,
            max_relaxation_gap: None,
            path: SWEEP_FAILED.to_string(),
            solve_path: None,
            iterations: 0,
            wall_s: 0.0,
            error: None,
            error_exit_code: None,
        };
        let fast = self
            .prepare(p, &veh)
            .and_then(|_| self.fast(p, &veh, &mut out));
        match fast {
            Ok(true) => {}
            Ok(false) => self.full(p, &veh, &mut out),
            Err(e) => {
                out.status = status_of(&e);
                out.error_exit_code = Some(e.exit_code());
                out.error = Some(e.to_string());
            }
        }
        out.wall_s = t.elapsed().as_secs_f64();
        out
    }

    /// Stage 1 on the persistent solver, completed as [`super::solve`](fn@super::solve)
    /// completes it (sensitivities, the lexicographic fallback when a loss cone is still
    /// slack); false when the persistent solver settled nothing valid.
    fn fast(&mut self, p: &SweepPoint, veh: &Vehicle, out: &mut PointResult) -> Result<bool> {
        let Some(c) = self.current.as_mut() else {
            return Ok(false);
        };
        let run = run_options(&self.opts.solve);
        let s = match c.solver.solve(&c.built.prog, run, stage1_check(&c.model)) {
            Ok(s) => s,
            Err(_) => return Ok(false),
        };
        let opts = SolveOptions {
            kappa: p.kappa,
            ..self.opts.solve.clone()
        };
        let problem = Problem::P1(self.envelope);
        match complete(
            self.profile,
            veh,
            problem,
            &opts,
            &c.model,
            &c.built,
            s,
            0.0,
        ) {
            Ok(sol) => {
                record(out, &sol, SWEEP_PERSISTENT);
                Ok(true)
            }
            Err(_) => Ok(false),
        }
    }

    /// The full path of [`super::solve`](fn@super::solve) from scratch.
    fn full(&mut self, p: &SweepPoint, veh: &Vehicle, out: &mut PointResult) {
        let opts = SolveOptions {
            kappa: p.kappa,
            ..self.opts.solve.clone()
        };
        match super::solve(self.profile, veh, Problem::P1(self.envelope), &opts) {
            Ok(sol) => record(out, &sol, SWEEP_FULL),
            Err(e) => {
                out.status = status_of(&e);
                out.error_exit_code = Some(e.exit_code());
                out.error = Some(e.to_string());
            }
        }
    }
}

/// A point's outcome from its solution.
fn record(out: &mut PointResult, sol: &Solution, path: &str) {
    let g = &sol.gaps;
    out.lap_time_s = Some(sol.lap_time_s);
    out.dt_dfuel_s_per_mj = sol.sensitivity.fuel_target_s_per_mj;
    out.dt_dbattery_s_per_mj = sol.sensitivity.battery_target_s_per_mj;
    out.status = sol.solver.status.clone();
    out.tight = g.lethargy.max(g.kinetic_energy) <= TIGHTNESS_TOL
        && (g.max_loss() <= LOSS_GAP_TOL || sol.solver.relaxation_slack_j <= SLACK_ENERGY_TOL_J);
    out.max_relaxation_gap = Some(g.max());
    out.path = path.to_string();
    out.solve_path = Some(sol.solver.path.clone());
    out.iterations += sol.solver.iterations;
}

fn status_of(e: &Error) -> String {
    match e {
        Error::Infeasible { .. } => "infeasible",
        Error::Solver(_) => "solver failure",
        _ => "bad model data",
    }
    .to_string()
}

/// Solves Problem 1 with `envelope` on `profile` at every point (results in the order
/// of `points`); `done` is called once per finished point, from the worker that
/// finished it. The car must have the hybrid power unit (its targets are swept).
/// A point that fails is reported as such (its error kept); bad data common to every
/// point (the grid, the envelope, the car) is an [`Error::Model`] before any solve.
pub fn sweep(
    profile: &GridProfile,
    vehicle: &Vehicle,
    envelope: &Envelope,
    points: &[SweepPoint],
    opts: &SweepOptions,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<PointResult>> {
    if vehicle.targets.is_none() || !matches!(vehicle.powertrain, Powertrain::F1Hybrid(_)) {
        return Err(Error::model(
            format!("vehicle {} powertrain", vehicle.name),
            "a sweep of energy targets needs the f1-hybrid power unit and its [targets]",
        ));
    }
    for p in points {
        for (name, x) in [
            ("fuel target [MJ]", p.fuel_mj),
            ("battery delta target [MJ]", p.battery_delta_mj),
        ] {
            if !x.is_finite() {
                return Err(Error::model(name, format!("must be finite, got {x}")));
            }
        }
        if !(p.kappa.is_finite() && p.kappa > 0.0) {
            return Err(Error::model(
                "grip scale kappa",
                format!("must be > 0, got {}", p.kappa),
            ));
        }
        if !(p.mass_kg.is_finite() && p.mass_kg > 0.0) {
            return Err(Error::model(
                "mass [kg]",
                format!("must be > 0, got {}", p.mass_kg),
            ));
        }
    }
    // The data every point shares, checked once before any solve.
    if let Some(p) = points.first() {
        let k = vec![p.kappa; profile.n()];
        Model::new(
            profile,
            &vehicle_at(vehicle, p),
            &Problem::P1(*envelope),
            &k,
        )?;
    }
    let workers = match opts.workers {
        0 => rayon::current_num_threads(),
        w => w,
    }
    .clamp(1, points.len().max(1));
    let next = AtomicUsize::new(0);
    let parts: Vec<Vec<(usize, PointResult)>> = (0..workers)
        .into_par_iter()
        .map(|_| {
            let mut w = Worker {
                profile,
                vehicle,
                envelope: *envelope,
                opts,
                current: None,
            };
            let mut mine = Vec::new();
            loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(p) = points.get(i) else {
                    break;
                };
                mine.push((i, w.point(p)));
                done();
            }
            mine
        })
        .collect();
    let mut all: Vec<(usize, PointResult)> = parts.into_iter().flatten().collect();
    all.sort_by_key(|(i, _)| *i);
    Ok(all.into_iter().map(|(_, r)| r).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::synth::REFERENCE_ENVELOPE;

    fn oval(ds: f64) -> GridProfile {
        let (l, r) = (300.0, 60.0);
        let arc = std::f64::consts::PI * r;
        let lap = 2.0 * (l + arc);
        let n = (lap / ds).round() as usize;
        let h = lap / n as f64;
        let s_m: Vec<f64> = (0..n).map(|k| k as f64 * h).collect();
        GridProfile {
            ds: h,
            gamma: s_m
                .iter()
                .map(|s| if s % (l + arc) < l { 0.0 } else { 1.0 / r })
                .collect(),
            slope: vec![0.0; n],
            v_max: vec![f64::INFINITY; n],
            s_m,
        }
    }

    #[test]
    fn grid_points_vary_fuel_fastest() {
        let p = grid_points(&[1.0, 2.0], &[0.0, -1.0], &[1.0], &[700.0, 800.0]);
        assert_eq!(p.len(), 8);
        assert_eq!((p[0].fuel_mj, p[1].fuel_mj), (1.0, 2.0));
        assert_eq!(p[2].battery_delta_mj, -1.0);
        assert_eq!((p[3].mass_kg, p[4].mass_kg), (700.0, 800.0));
    }

    /// The persistent solver (b, then A/q/b updates) gives the lap times and duals of
    /// fresh solves, point for point, with κ and mass changing mid-sweep.
    #[test]
    fn persistent_updates_match_fresh_solves() {
        let prof = oval(10.0);
        let veh = Vehicle::f1_hybrid();
        let pts = grid_points(&[6.0, 9.0], &[-0.2, 0.0], &[0.95, 1.0], &[780.0]);
        let opts = SweepOptions {
            workers: 1,
            ..SweepOptions::default()
        };
        let fast = sweep(&prof, &veh, &REFERENCE_ENVELOPE, &pts, &opts, &|| {}).unwrap();
        let fresh = SweepOptions {
            persistent: false,
            ..opts.clone()
        };
        let slow = sweep(&prof, &veh, &REFERENCE_ENVELOPE, &pts, &fresh, &|| {}).unwrap();
        for (a, b) in fast.iter().zip(&slow) {
            let (ta, tb) = (a.lap_time_s.unwrap(), b.lap_time_s.unwrap());
            assert!((ta - tb).abs() <= 1e-7 * tb, "{a:?} vs {b:?}");
            assert!(a.tight && b.tight);
            let (fa, fb) = (a.dt_dfuel_s_per_mj.unwrap(), b.dt_dfuel_s_per_mj.unwrap());
            assert!((fa - fb).abs() <= 1e-4 * fb.abs().max(1e-3), "{fa} vs {fb}");
        }
        // A full solve agrees too.
        let p = pts[3];
        let s = super::super::solve(
            &prof,
            &vehicle_at(&veh, &p),
            Problem::P1(REFERENCE_ENVELOPE),
            &SolveOptions {
                kappa: p.kappa,
                ..SolveOptions::default()
            },
        )
        .unwrap();
        let t = fast[3].lap_time_s.unwrap();
        assert!(
            (t - s.lap_time_s).abs() <= 1e-7 * t,
            "{t} vs {}",
            s.lap_time_s
        );
        // Less fuel is slower.
        assert!(fast[0].lap_time_s.unwrap() > fast[1].lap_time_s.unwrap());
    }

    #[test]
    fn a_simple_car_is_refused_before_any_solve() {
        let e = sweep(
            &oval(10.0),
            &Vehicle::simple_gt(),
            &REFERENCE_ENVELOPE,
            &grid_points(&[1.0], &[0.0], &[1.0], &[800.0]),
            &SweepOptions::default(),
            &|| {},
        )
        .unwrap_err();
        assert!(matches!(e, Error::Model { .. }), "{e}");
    }
}
