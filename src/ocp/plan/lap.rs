//! One lap of a race plan solved at its planned targets (`lapmcap plan`, issue 22): the
//! lap's Problem 1 at its mass and grip, started at its battery state of charge, with its
//! fuel and battery delta targets, on a persistent Clarabel solver kept by the worker
//! (as the sweep keeps one, [`crate::ocp::sweep`]); the full settings ladder when the
//! persistent solver settles nothing valid. Besides the lap time and the two target
//! duals of `solve`, it returns dT/dE_b,start, the slope in the lap's starting state of
//! charge (which enters only right-hand sides b, so it is −zᵀ·∂b/∂E_b,init by the
//! envelope theorem, ∂b taken exactly as the difference of two builds).

use crate::envelope::Envelope;
use crate::error::{Error, Result};
use crate::lap::GridProfile;
use crate::ocp::model::{Model, Objective, Pu};
use crate::ocp::scaling::{J0, V0};
use crate::ocp::solve::{self, Change, Persistent};
use crate::ocp::{complete, run_options, stage1_check, Problem, Solution, SolveOptions};
use crate::vehicle::{Powertrain, Vehicle};

/// Where a lap is solved: its car and grip, and its energy targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LapPoint {
    /// Mass of the car over the lap [kg].
    pub mass_kg: f64,
    /// Uniform grip scale κ of the lap.
    pub kappa: f64,
    /// Battery state of charge at the start of the lap [MJ].
    pub battery_start_mj: f64,
    /// Fuel energy target E_f,target [MJ].
    pub fuel_mj: f64,
    /// Battery delta target ΔE_b,target [MJ].
    pub battery_delta_mj: f64,
}

/// A lap solved at a [`LapPoint`].
#[derive(Debug, Clone)]
pub struct LapValue {
    pub point: LapPoint,
    /// Optimal lap time [s].
    pub lap_time_s: f64,
    /// dT/dE_f,target [s/MJ].
    pub dt_dfuel: f64,
    /// dT/dΔE_b,target [s/MJ].
    pub dt_dbattery: f64,
    /// dT/dE_b,start [s/MJ].
    pub dt_dstart: f64,
    /// dT/dκ [s].
    pub dt_dkappa: f64,
    /// Fuel burnt over the lap [MJ].
    pub fuel_used_mj: f64,
    /// Every relaxation tight by DESIGN.md's rule.
    pub tight: bool,
    pub status: String,
    /// Largest relaxation gap.
    pub max_relaxation_gap: f64,
    /// Whether the persistent solver settled it (false: the full ladder).
    pub persistent: bool,
    /// MGU-K energy deployed and recovered over the lap [MJ].
    pub deploy_mj: f64,
    pub recover_mj: f64,
    /// Lowest and highest battery state of charge over the lap's states [MJ].
    pub battery_low_mj: f64,
    pub battery_high_mj: f64,
}

/// The car of a lap point: mass, starting charge and targets set.
pub(crate) fn vehicle_at(base: &Vehicle, p: &LapPoint) -> Vehicle {
    let mut v = base.clone();
    v.chassis.mass_kg = p.mass_kg;
    if let Powertrain::F1Hybrid(h) = &mut v.powertrain {
        h.batt_energy_init_j = p.battery_start_mj * 1e6;
    }
    if let Some(t) = v.targets.as_mut() {
        t.fuel_energy_j = p.fuel_mj * 1e6;
        t.batt_delta_j = p.battery_delta_mj * 1e6;
    }
    v
}

/// A worker's lap solver: one persistent Clarabel solver reused from lap to lap (every
/// lap of a race has the same grid, so the same sparsity; mass, grip and the starting
/// charge change values of A, q and b only).
pub(crate) struct LapSolver<'a> {
    pub profile: &'a GridProfile,
    pub vehicle: &'a Vehicle,
    pub envelope: Envelope,
    pub opts: &'a SolveOptions,
    solver: Option<Persistent>,
}

impl<'a> LapSolver<'a> {
    pub fn new(
        profile: &'a GridProfile,
        vehicle: &'a Vehicle,
        envelope: Envelope,
        opts: &'a SolveOptions,
    ) -> LapSolver<'a> {
        LapSolver {
            profile,
            vehicle,
            envelope,
            opts,
            solver: None,
        }
    }

    /// Solves the lap at `p`. Errors as [`crate::ocp::solve`](fn@crate::ocp::solve):
    /// [`Error::Infeasible`] when the targets cannot be met, [`Error::Solver`] when no
    /// attempt is valid.
    pub fn solve(&mut self, p: &LapPoint) -> Result<LapValue> {
        let veh = vehicle_at(self.vehicle, p);
        let n = self.profile.n();
        let kappa = vec![p.kappa; n];
        let problem = Problem::P1(self.envelope);
        let model = Model::new(self.profile, &veh, &problem, &kappa)?;
        let eps = self.opts.waste_weight;
        let built = model.build(Objective::LapTime { waste_weight: eps });
        let run = run_options(self.opts);
        let mut persistent = true;
        let loaded = self
            .solver
            .as_mut()
            .is_some_and(|s| s.load(&built.prog, Change::All));
        if !loaded {
            self.solver = Persistent::new(&built.prog, &run).ok();
        }
        let fast = self
            .solver
            .as_mut()
            .and_then(|s| s.solve(&built.prog, run, stage1_check(&model)).ok());
        let s1 = match fast {
            Some(s) => s,
            None => {
                persistent = false;
                solve::run(&built.prog, run, solve::LADDER_LEN, stage1_check(&model))?
            }
        };
        // ∂b/∂E_b,init: b is affine in the starting charge (1 MJ = one scaled unit).
        let mut shifted = model.clone();
        if let Pu::Hybrid(u) = &mut shifted.pu {
            u.eb_init += 1.0e6 / J0;
        }
        let b1 = shifted
            .build(Objective::LapTime { waste_weight: eps })
            .prog
            .b;
        let dobj: f64 = -s1
            .z
            .iter()
            .zip(b1.iter().zip(&built.prog.b))
            .map(|(z, (b1, b0))| z * (b1 - b0))
            .sum::<f64>();
        let dt_dstart = dobj * model.lap_length / V0;
        let opts = SolveOptions {
            kappa: p.kappa,
            ..self.opts.clone()
        };
        let sol = complete(self.profile, &veh, problem, &opts, &model, &built, s1, 0.0)?;
        Ok(value_of(p, &sol, dt_dstart, persistent))
    }
}

fn value_of(p: &LapPoint, sol: &Solution, dt_dstart: f64, persistent: bool) -> LapValue {
    let g = &sol.gaps;
    use crate::ocp::{LOSS_GAP_TOL, SLACK_ENERGY_TOL_J, TIGHTNESS_TOL};
    let tight = g.lethargy.max(g.kinetic_energy) <= TIGHTNESS_TOL
        && (g.max_loss() <= LOSS_GAP_TOL || sol.solver.relaxation_slack_j <= SLACK_ENERGY_TOL_J);
    let fuel_used_mj = sol
        .fuel_energy_j
        .as_ref()
        .and_then(|f| f.last().copied())
        .unwrap_or(0.0)
        / 1e6;
    let (mut deploy, mut recover) = (0.0, 0.0);
    if let Some(pk) = &sol.mguk_power_w {
        for (pw, lam) in pk.iter().zip(&sol.lethargy_spm) {
            let e = pw * lam * sol.ds_m / 1e6;
            if e > 0.0 {
                deploy += e;
            } else {
                recover -= e;
            }
        }
    }
    let eb = sol.batt_energy_j.as_deref().unwrap_or(&[]);
    let low = eb.iter().copied().fold(f64::INFINITY, f64::min) / 1e6;
    let high = eb.iter().copied().fold(f64::NEG_INFINITY, f64::max) / 1e6;
    LapValue {
        point: *p,
        deploy_mj: deploy,
        recover_mj: recover,
        battery_low_mj: low,
        battery_high_mj: high,
        lap_time_s: sol.lap_time_s,
        dt_dfuel: sol.sensitivity.fuel_target_s_per_mj.unwrap_or(0.0),
        dt_dbattery: sol.sensitivity.battery_target_s_per_mj.unwrap_or(0.0),
        dt_dstart,
        dt_dkappa: sol.sensitivity.kappa_s.unwrap_or(0.0),
        fuel_used_mj,
        tight,
        status: sol.solver.status.clone(),
        max_relaxation_gap: g.max(),
        persistent,
    }
}

/// Checks that the car can be planned: the hybrid power unit with its targets.
pub(crate) fn check_vehicle(vehicle: &Vehicle) -> Result<()> {
    if vehicle.targets.is_none() || !matches!(vehicle.powertrain, Powertrain::F1Hybrid(_)) {
        return Err(Error::model(
            format!("vehicle {} powertrain", vehicle.name),
            "a race energy plan needs the f1-hybrid power unit and its [targets]",
        ));
    }
    Ok(())
}
