//! `lapmcap plan` (issue 22): a race energy plan across laps, from a curvature profile
//! and an envelope or a logged lap (as `lapmcap sweep` takes them): the request (the
//! race: laps, fuel total, battery start and finish floor, fuel mass, grip per lap and
//! per kg), the report (its JSON has `schema_version`,
//! `schemas/lapmcap.plan.schema.json`) and the optional monolithic check. The planning
//! itself is [`crate::ocp::plan`].

use std::time::Instant;

use serde::Serialize;

use super::sweep::lap_input;
use crate::envelope::Envelope;
use crate::error::Result;
use crate::ocp::plan::{self as op, LapPlan, LapPoint, Monolithic, PlanOptions, Race};
use crate::study::{Progress, SweepInput};
use crate::vehicle::{Powertrain, Vehicle};

/// The version of the plan document (semver): the major version changes when a key is
/// removed or changes meaning, the minor when keys are added.
pub const PLAN_SCHEMA_VERSION: &str = "1.1.0";

/// What the report says of tyre load sensitivity (the physics check).
pub const TYRE_LOAD_NOTE: &str = "The envelope is in accelerations, so it leaves tyre load \
sensitivity out: a heavier car is slower only by its inertia and drag, and this fuel-mass \
cost is lower than the ~0.03 s/kg/lap teams quote for real cars, whose grip falls with the \
load. --grip-per-kg G models that (kappa falls by G per kg of fuel on board) where the figure \
is known.";

/// κ from the first to the last lap (`K1:KL`, both > 0; a single value is constant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KappaPerLap {
    pub first: f64,
    pub last: f64,
}

impl std::str::FromStr for KappaPerLap {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<KappaPerLap, String> {
        let num = |t: &str| {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x > 0.0)
                .ok_or_else(|| format!("'{t}' is not a number > 0 (expected K1:KL)"))
        };
        match s.split(':').collect::<Vec<_>>().as_slice() {
            [k] => {
                let k = num(k)?;
                Ok(KappaPerLap { first: k, last: k })
            }
            [a, b] => Ok(KappaPerLap {
                first: num(a)?,
                last: num(b)?,
            }),
            _ => Err(format!("'{s}' is not K1:KL")),
        }
    }
}

/// What `lapmcap plan` is asked to do.
#[derive(Debug, Clone)]
pub struct PlanRequest {
    pub input: SweepInput,
    /// Grid spacing [m] (with a LAP: the study's table spacing).
    pub ds: f64,
    /// The car (with a LAP: the study's); with `fuel_mass` its mass is the dry mass.
    pub vehicle: Vehicle,
    pub race_laps: usize,
    pub fuel_total_mj: f64,
    /// Default: the car's initial charge.
    pub battery_start_mj: Option<f64>,
    /// Default: the start charge (charge-sustaining over the race).
    pub battery_end_min_mj: Option<f64>,
    pub fuel_mass: bool,
    /// Default: 1 on every lap.
    pub kappa_per_lap: Option<KappaPerLap>,
    pub grip_per_kg: f64,
    pub check_monolithic: bool,
    pub options: PlanOptions,
}

/// The monolithic check in the report.
#[derive(Debug, Clone, Serialize)]
pub struct MonolithicCheck {
    pub race_time_s: f64,
    /// Plan minus monolithic [s] and relative to the monolithic race.
    pub difference_s: f64,
    pub difference_rel: f64,
    pub solution: Monolithic,
}

/// The plan's outcome (the JSON of `plan --json`).
#[derive(Debug, Clone, Serialize)]
pub struct PlanReport {
    /// [`PLAN_SCHEMA_VERSION`].
    pub schema_version: String,
    pub input: String,
    pub vehicle: String,
    pub envelope: Envelope,
    pub envelope_source: String,
    pub ds_m: f64,
    pub n_nodes: usize,
    pub lap_length_m: f64,
    pub race_laps: usize,
    pub fuel_total_mj: f64,
    pub battery_start_mj: f64,
    pub battery_end_min_mj: f64,
    /// The car's battery bounds [MJ] (schema 1.1; 0 and 0 for a car without a battery).
    pub battery_min_mj: f64,
    pub battery_max_mj: f64,
    /// The car's per-lap MGU-K deploy and recover caps [MJ] (schema 1.1; 0 without one).
    pub mguk_deploy_max_mj: f64,
    pub mguk_recover_max_mj: f64,
    pub fuel_mass: bool,
    /// The car's mass without fuel [kg].
    pub dry_mass_kg: f64,
    /// Fuel mass from energy: the lower heating value [MJ/kg] and where it came from.
    pub fuel_lhv_mj_per_kg: f64,
    pub fuel_lhv_source: String,
    pub kappa_first: f64,
    pub kappa_last: f64,
    pub grip_per_kg: f64,
    pub race_time_s: f64,
    pub equal_split_race_time_s: Option<f64>,
    /// Equal split minus plan [s].
    pub gain_over_equal_split_s: Option<f64>,
    pub monolithic_race_time_s: Option<f64>,
    pub monolithic: Option<MonolithicCheck>,
    /// The lap model's dT/dm at the plan's middle lap [s/kg/lap].
    pub fuel_mass_s_per_kg_lap: f64,
    /// The same with the grip loss per kg (−G·dT/dκ) included.
    pub fuel_mass_with_grip_s_per_kg_lap: f64,
    /// How `fuel_mass_s_per_kg_lap` was computed.
    pub fuel_mass_method: String,
    /// [`TYRE_LOAD_NOTE`].
    pub tyre_load_note: String,
    pub method: String,
    /// Blocks of laps of the plan's first stage (0: planned lap by lap from the start).
    pub blocks: usize,
    pub converged: bool,
    pub stop: String,
    pub iterations: Vec<op::Iteration>,
    pub lap_solves: usize,
    pub persistent_solves: usize,
    pub workers: usize,
    /// Wall time of the plan (and the monolithic check) [s].
    pub wall_s: f64,
    pub laps: Vec<LapPlan>,
}

/// Runs the plan: reads the lap, plans the race (progress stage "plan"), checks it
/// against the monolithic race when asked (stage "monolithic").
pub fn run_plan(req: &PlanRequest, progress: &dyn Progress) -> Result<PlanReport> {
    let (input, profile, envelope, envelope_source, vehicle) =
        lap_input(&req.input, req.ds, &req.vehicle, progress)?;
    let init = match &vehicle.powertrain {
        Powertrain::F1Hybrid(h) => h.batt_energy_init_j / 1e6,
        _ => 0.0,
    };
    let b0 = req.battery_start_mj.unwrap_or(init);
    let kappa = req.kappa_per_lap.unwrap_or(KappaPerLap {
        first: 1.0,
        last: 1.0,
    });
    let race = Race {
        laps: req.race_laps,
        fuel_total_mj: req.fuel_total_mj,
        battery_start_mj: b0,
        battery_end_min_mj: req.battery_end_min_mj.unwrap_or(b0),
        fuel_mass: req.fuel_mass,
        kappa_first: kappa.first,
        kappa_last: kappa.last,
        grip_per_kg: req.grip_per_kg,
    };
    race.check(&vehicle)?;
    let t = Instant::now();
    progress.update("plan", 0, 1);
    let tick = |d: u64, n: u64| progress.update("plan", d, n);
    let plan = op::plan(&profile, &vehicle, &envelope, &race, &req.options, &tick)?;
    progress.finish("plan");
    let monolithic = if req.check_monolithic {
        progress.update("monolithic", 0, 1);
        let pts: Vec<LapPoint> = plan
            .laps
            .iter()
            .map(|l| LapPoint {
                mass_kg: l.mass_kg,
                kappa: l.kappa,
                battery_start_mj: l.battery_start_mj,
                fuel_mj: l.fuel_mj,
                battery_delta_mj: l.battery_delta_mj,
            })
            .collect();
        let m = op::monolithic(
            &profile,
            &vehicle,
            &envelope,
            &pts,
            race.fuel_total_mj,
            race.battery_start_mj,
            race.battery_end_min_mj,
            &req.options.solve,
        )?;
        progress.update("monolithic", 1, 1);
        progress.finish("monolithic");
        let d = plan.race_time_s - m.race_time_s;
        Some(MonolithicCheck {
            race_time_s: m.race_time_s,
            difference_s: d,
            difference_rel: d / m.race_time_s,
            solution: m,
        })
    } else {
        None
    };
    let wall_s = t.elapsed().as_secs_f64();
    let lhv = 1.0 / op::kg_per_mj(&vehicle);
    let lhv_source = match &vehicle.powertrain {
        Powertrain::F1Hybrid(h) if h.fuel_lhv_jpkg > 0.0 => {
            format!("vehicle {} fuel_lhv_jpkg", vehicle.name)
        }
        _ => format!(
            "the petrol-type constant {} MJ/kg",
            op::DEFAULT_FUEL_LHV_JPKG / 1e6
        ),
    };
    let mid = req.race_laps / 2 + 1;
    let (battery_min_mj, battery_max_mj) = op::battery_bounds(&vehicle);
    let (mguk_deploy_max_mj, mguk_recover_max_mj) = match &vehicle.powertrain {
        Powertrain::F1Hybrid(h) => (h.mguk_deploy_max_j / 1e6, h.mguk_recover_max_j / 1e6),
        _ => (0.0, 0.0),
    };
    Ok(PlanReport {
        schema_version: PLAN_SCHEMA_VERSION.to_string(),
        input,
        vehicle: vehicle.name.clone(),
        envelope,
        envelope_source,
        ds_m: profile.ds,
        n_nodes: profile.n(),
        lap_length_m: profile.lap_length(),
        race_laps: race.laps,
        fuel_total_mj: race.fuel_total_mj,
        battery_start_mj: race.battery_start_mj,
        battery_end_min_mj: race.battery_end_min_mj,
        battery_min_mj,
        battery_max_mj,
        mguk_deploy_max_mj,
        mguk_recover_max_mj,
        fuel_mass: race.fuel_mass,
        dry_mass_kg: vehicle.chassis.mass_kg,
        fuel_lhv_mj_per_kg: lhv,
        fuel_lhv_source: lhv_source,
        kappa_first: race.kappa_first,
        kappa_last: race.kappa_last,
        grip_per_kg: race.grip_per_kg,
        race_time_s: plan.race_time_s,
        equal_split_race_time_s: plan.equal_split_race_time_s,
        gain_over_equal_split_s: plan.equal_split_race_time_s.map(|e| e - plan.race_time_s),
        monolithic_race_time_s: monolithic.as_ref().map(|m| m.race_time_s),
        monolithic,
        fuel_mass_s_per_kg_lap: plan.fuel_mass_s_per_kg_lap,
        fuel_mass_with_grip_s_per_kg_lap: plan.fuel_mass_with_grip_s_per_kg_lap,
        fuel_mass_method: format!(
            "central difference in mass of +/-{} kg at lap {mid} (its planned targets, grip \
             and starting charge)",
            req.options.mass_step_kg
        ),
        tyre_load_note: TYRE_LOAD_NOTE.to_string(),
        method: format!(
            "Kelley cutting planes on the laps' value functions (values and dual slopes \
             in fuel, battery delta and starting charge, the fuel mass linearised), the \
             outer LP in Clarabel inside a trust region{}",
            if plan.blocks > 0 {
                format!(
                    "; first in {} blocks of laps sharing their targets (each solved at its \
                     middle lap), then lap by lap from their plan",
                    plan.blocks
                )
            } else {
                String::new()
            }
        ),
        blocks: plan.blocks,
        converged: plan.converged,
        stop: plan.stop,
        iterations: plan.iterations,
        lap_solves: plan.lap_solves,
        persistent_solves: plan.persistent_solves,
        workers: plan.workers,
        wall_s,
        laps: plan.laps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kappa_per_lap_parses_and_refuses_what_is_not_k1_kl() {
        let k: KappaPerLap = "1:0.99".parse().unwrap();
        assert_eq!((k.first, k.last), (1.0, 0.99));
        let k: KappaPerLap = "0.98".parse().unwrap();
        assert_eq!((k.first, k.last), (0.98, 0.98));
        for bad in ["1:0", "1:-0.5", "a:1", "1:2:3", "1:nan"] {
            assert!(bad.parse::<KappaPerLap>().is_err(), "{bad}");
        }
    }
}
