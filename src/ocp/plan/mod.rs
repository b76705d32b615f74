//! A race energy plan across laps (`lapmcap plan`, issue 22): fuel and battery energy
//! allocated per lap to minimise the race time under the race's fuel total, the battery
//! state of charge inside its bounds at every lap's end and above a floor at the finish,
//! and each lap's own limits (its Problem 1 keeps the per-lap MGU-K deploy and recover
//! caps and the battery bounds at every node).
//!
//! Method: Kelley's cutting planes with a trust region. Each lap's value function
//! T_l(E_f, ΔE_b, E_b,start) is convex (the three enter only right-hand sides), and a
//! solve at a point gives its value and its slopes (the target duals, and the starting
//! charge's slope from [`lap`]). Every solve adds the cut
//! θ_l ≥ T_i + g_i·(x_l − x_i) + σ_l·(m_l(x) − m_i), where the last term carries the
//! fuel mass: with `fuel_mass`, lap l's mass is the dry mass plus the fuel still on
//! board at its start (the whole total at the start of the race), m_l = m_dry +
//! (F_total − Σ_{j<l} F_j)/H_lhv, and σ_l is dT/dm of the lap (a central difference
//! in mass, at the first, middle and last laps, linear in between; with a grip loss per
//! kg G, σ_l also holds −G·dT/dκ). The outer problem, min Σ θ_l over the cuts, the
//! couplings and a box around the incumbent, is an LP solved by Clarabel (with a
//! proximal term, `PlanOptions::proximal`: the middle lap's curvature in fuel and battery
//! delta, from its duals one step away, as the metric, so that a lap with one cut takes a
//! Newton step; its weight doubles on a rejected step); its plan is
//! solved lap by lap (in parallel, one persistent solver per worker), its cuts added,
//! and the step accepted when the race time fell by at least a tenth of the LP's
//! prediction (the box then grows if the step reached it), else rejected (the box
//! shrinks). The box also bounds how far each lap's end charge moves (`SOC_BOX` times
//! the battery delta's half-width): every earlier lap's delta moves a lap's starting
//! charge, which the cuts see only through a slope, and a lap that starts near a bound
//! bends away from it. The plan stops when the LP predicts less than `tol_rel` of the
//! race time from the incumbent, or the box is below `min_step_mj`; masses follow the
//! plan at every solve, and σ is measured again at the final plan (another round when it
//! moved by more than 1 %).
//!
//! A long race (more than 3 × `PlanOptions::blocks` laps) is planned in two stages.
//! First in blocks of consecutive laps that share their targets, each block solved at
//! its middle lap (its mass, grip and starting charge; the block's time is its length
//! times that lap's, whose error is second order in the drift across the block): the
//! same method on a few LP laps, each weighted by its length. Then lap by lap from the
//! blocks' plan spread over the laps (the fuel linear between the blocks' middle laps,
//! the deltas the blocks'), with the equal split's cuts kept, a box an eighth of the
//! first stage's that does not grow, and one more stop: an accepted step that gains less
//! than `tol_rel` of the race. Each iteration of the first stage solves a few laps
//! instead of all of them; at 50 laps at Silverstone the plan takes about half the lap
//! solves and is no slower (`scripts/bench-plan`).
//!
//! [`race::monolithic`] solves the same race as one stacked SOCP (masses fixed), the
//! check of the decomposition; [`race::least_fuel`] the least fuel a lap needs.

pub mod lap;
pub mod race;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus};
use rayon::prelude::*;
use serde::Serialize;

pub use lap::{LapPoint, LapValue};
pub use race::{least_fuel, monolithic, Monolithic};

use super::assembly::Assembly;
use super::SolveOptions;
use crate::envelope::Envelope;
use crate::error::{Error, Result};
use crate::lap::GridProfile;
use crate::vehicle::{Powertrain, Vehicle};
use lap::LapSolver;

/// The race to plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Race {
    /// Number of laps L ≥ 1.
    pub laps: usize,
    /// Fuel energy for the whole race [MJ].
    pub fuel_total_mj: f64,
    /// Battery state of charge at the start [MJ].
    pub battery_start_mj: f64,
    /// Least state of charge at the finish [MJ].
    pub battery_end_min_mj: f64,
    /// Each lap's mass includes the fuel on board at its start.
    pub fuel_mass: bool,
    /// Grip scale κ of the first and the last lap (linear in between).
    pub kappa_first: f64,
    pub kappa_last: f64,
    /// κ falls by this per kg of fuel on board (a tyre-load-sensitivity figure) [1/kg].
    pub grip_per_kg: f64,
}

/// Fuel mass [kg] per MJ of fuel energy.
pub fn kg_per_mj(vehicle: &Vehicle) -> f64 {
    match &vehicle.powertrain {
        Powertrain::F1Hybrid(h) if h.fuel_lhv_jpkg > 0.0 => 1e6 / h.fuel_lhv_jpkg,
        _ => 1e6 / DEFAULT_FUEL_LHV_JPKG,
    }
}

/// The lower heating value used when the car gives none (petrol-type fuel) [J/kg].
pub const DEFAULT_FUEL_LHV_JPKG: f64 = 43.0e6;

impl Race {
    /// κ of lap l before the fuel load's share (0-based).
    pub fn kappa_base(&self, l: usize) -> f64 {
        if self.laps <= 1 {
            return self.kappa_first;
        }
        self.kappa_first + (self.kappa_last - self.kappa_first) * l as f64 / (self.laps - 1) as f64
    }

    /// Fuel on board at the start of lap l [kg] for the allocation `fuel` [MJ] (0
    /// without `fuel_mass`).
    pub fn fuel_on_board_kg(&self, vehicle: &Vehicle, fuel: &[f64], l: usize) -> f64 {
        if !self.fuel_mass {
            return 0.0;
        }
        (self.fuel_total_mj - fuel[..l].iter().sum::<f64>()).max(0.0) * kg_per_mj(vehicle)
    }

    /// The laps' points for an allocation of fuel and battery deltas [MJ].
    pub fn points(&self, vehicle: &Vehicle, fuel: &[f64], delta: &[f64]) -> Vec<LapPoint> {
        let dry = vehicle.chassis.mass_kg;
        let mut soc = self.battery_start_mj;
        (0..self.laps)
            .map(|l| {
                let on_board = self.fuel_on_board_kg(vehicle, fuel, l);
                let p = LapPoint {
                    mass_kg: dry + on_board,
                    kappa: self.kappa_base(l) - self.grip_per_kg * on_board,
                    battery_start_mj: soc,
                    fuel_mj: fuel[l],
                    battery_delta_mj: delta[l],
                };
                soc += delta[l];
                p
            })
            .collect()
    }

    /// The same totals split equally: F_total/L each, the battery drained (or charged)
    /// evenly from B0 to the finish floor.
    pub fn equal_split(&self) -> (Vec<f64>, Vec<f64>) {
        let l = self.laps as f64;
        (
            vec![self.fuel_total_mj / l; self.laps],
            vec![(self.battery_end_min_mj - self.battery_start_mj) / l; self.laps],
        )
    }

    /// Checks the race against the car: [`Error::Model`] naming the item.
    pub fn check(&self, vehicle: &Vehicle) -> Result<()> {
        lap::check_vehicle(vehicle)?;
        if self.laps == 0 {
            return Err(Error::model("race laps", "must be at least 1"));
        }
        if !(self.fuel_total_mj.is_finite() && self.fuel_total_mj > 0.0) {
            return Err(Error::model(
                "race fuel total [MJ]",
                format!("must be > 0, got {}", self.fuel_total_mj),
            ));
        }
        let (lo, hi) = battery_bounds(vehicle);
        for (name, x) in [
            ("battery start [MJ]", self.battery_start_mj),
            ("battery end floor [MJ]", self.battery_end_min_mj),
        ] {
            if !(x.is_finite() && x >= lo - 1e-12 && x <= hi + 1e-12) {
                return Err(Error::model(
                    name,
                    format!("{x} lies outside the battery's bounds [{lo}, {hi}] MJ"),
                ));
            }
        }
        for (name, k) in [
            ("grip kappa of the first lap", self.kappa_first),
            ("grip kappa of the last lap", self.kappa_last),
        ] {
            if !(k.is_finite() && k > 0.0) {
                return Err(Error::model(name, format!("must be > 0, got {k}")));
            }
        }
        if !(self.grip_per_kg.is_finite() && self.grip_per_kg >= 0.0) {
            return Err(Error::model(
                "grip loss per kg",
                format!("must be finite and >= 0, got {}", self.grip_per_kg),
            ));
        }
        let full = self.fuel_total_mj * kg_per_mj(vehicle) * self.grip_per_kg;
        if self.fuel_mass && self.kappa_first.min(self.kappa_last) - full <= 0.0 {
            return Err(Error::model(
                "grip loss per kg",
                format!("takes kappa below 0 with the full fuel load ({full:.3})"),
            ));
        }
        Ok(())
    }
}

/// The car's battery bounds [MJ].
pub fn battery_bounds(vehicle: &Vehicle) -> (f64, f64) {
    match &vehicle.powertrain {
        Powertrain::F1Hybrid(h) => (h.batt_energy_min_j / 1e6, h.batt_energy_max_j / 1e6),
        _ => (0.0, 0.0),
    }
}

/// Options of [`plan`].
#[derive(Debug, Clone, PartialEq)]
pub struct PlanOptions {
    /// The options of every lap solve.
    pub solve: SolveOptions,
    /// Number of workers; 0: one per thread of the rayon pool.
    pub workers: usize,
    /// Most outer iterations (each solves every lap once).
    pub max_iter: usize,
    /// Stop when the LP predicts less than this share of the race time.
    pub tol_rel: f64,
    /// Stop when the trust region's fuel half-width is below this [MJ].
    pub min_step_mj: f64,
    /// Half-step of the central difference in mass [kg].
    pub mass_step_kg: f64,
    /// Add a proximal term to the outer LP, the curvature of the middle lap's value
    /// function (from its duals one step away) as the metric (a proximal bundle step:
    /// Newton's with one cut per lap); false: the cuts and the trust region alone.
    pub proximal: bool,
    /// A race of more than 3× this many laps is planned first as this many blocks of
    /// consecutive laps sharing their targets (each solved at its middle lap), then lap
    /// by lap from that plan; 0: lap by lap from the start.
    pub blocks: usize,
    /// The blocks' stage stops when its LP predicts less than this share of the race
    /// time (or `tol_rel`, if larger); the laps' stage then refines to `tol_rel`.
    pub block_tol_rel: f64,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            solve: SolveOptions::default(),
            workers: 0,
            max_iter: 40,
            tol_rel: 2e-7,
            min_step_mj: 1e-3,
            mass_step_kg: 2.5,
            proximal: true,
            blocks: 6,
            block_tol_rel: 2e-7,
        }
    }
}

/// One lap of the plan as solved.
#[derive(Debug, Clone, Serialize)]
pub struct LapPlan {
    /// Lap number, 1-based.
    pub lap: usize,
    pub fuel_mj: f64,
    /// Fuel the lap burns at its optimum [MJ] (≤ `fuel_mj`).
    pub fuel_used_mj: f64,
    pub battery_start_mj: f64,
    pub battery_delta_mj: f64,
    pub battery_end_mj: f64,
    pub mass_kg: f64,
    pub fuel_on_board_kg: f64,
    pub kappa: f64,
    pub lap_time_s: f64,
    #[serde(rename = "dT_dfuel_s_per_mj")]
    pub dt_dfuel_s_per_mj: f64,
    #[serde(rename = "dT_dbattery_s_per_mj")]
    pub dt_dbattery_s_per_mj: f64,
    /// dT/dE_b at the lap's start [s/MJ].
    #[serde(rename = "dT_dbattery_start_s_per_mj")]
    pub dt_dbattery_start_s_per_mj: f64,
    /// dT/dm used for this lap (inertial, plus −G·dT/dκ) [s/kg].
    #[serde(rename = "dT_dmass_s_per_kg")]
    pub dt_dmass_s_per_kg: f64,
    /// The race's marginal value of fuel burnt in this lap [s/MJ]: the lap's dual plus
    /// its mass's cost on laps 1..l (it is carried through them).
    pub fuel_value_s_per_mj: f64,
    /// The race's marginal value of this lap's battery delta [s/MJ]: the lap's dual plus
    /// the later laps' slopes in their starting charge.
    pub battery_value_s_per_mj: f64,
    /// MGU-K energy deployed and recovered [MJ], the lowest and highest charge.
    pub deploy_mj: f64,
    pub recover_mj: f64,
    pub battery_low_mj: f64,
    pub battery_high_mj: f64,
    /// The limits that bind in this lap: "mguk_deploy", "mguk_recover", "battery_min",
    /// "battery_max" (within 1e-3 MJ).
    pub binding: Vec<String>,
    pub status: String,
    pub tight: bool,
    pub max_relaxation_gap: f64,
}

/// One outer iteration.
#[derive(Debug, Clone, Serialize)]
pub struct Iteration {
    /// 1-based within its stage.
    pub iteration: usize,
    /// "blocks" (the first stage of a long race: blocks of laps sharing their targets)
    /// or "laps" (every lap its own).
    pub stage: &'static str,
    /// Race time of the candidate plan [s] (None when a lap failed).
    pub race_time_s: Option<f64>,
    /// The LP's predicted race time [s].
    pub predicted_s: f64,
    pub accepted: bool,
    /// Trust-region half-widths (fuel, battery) [MJ] for the step.
    pub box_fuel_mj: f64,
    pub box_battery_mj: f64,
}

/// The plan's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    pub race_time_s: f64,
    pub laps: Vec<LapPlan>,
    /// Race time of the same totals split equally, each lap solved (None when the equal
    /// split is infeasible).
    pub equal_split_race_time_s: Option<f64>,
    pub equal_split_lap_time_s: Option<Vec<f64>>,
    /// dT/dm of the plan's middle lap [s/kg/lap], by a central difference in mass of
    /// ±`mass_step_kg` at its planned targets, grip and starting charge.
    pub fuel_mass_s_per_kg_lap: f64,
    /// The same with the grip loss per kg included (−G·dT/dκ added).
    pub fuel_mass_with_grip_s_per_kg_lap: f64,
    pub iterations: Vec<Iteration>,
    /// Blocks of the first stage (0: the laps were planned one by one from the start).
    pub blocks: usize,
    pub converged: bool,
    /// Why the plan stopped.
    pub stop: String,
    /// Lap solves in all (cuts, mass differences, the equal split).
    pub lap_solves: usize,
    /// Lap solves the persistent solvers settled.
    pub persistent_solves: usize,
    pub workers: usize,
}

/// A lap's cut: value and slopes at a point.
#[derive(Debug, Clone)]
struct Cut {
    v: LapValue,
}

/// The workers' lap solvers, kept across the iterations.
struct Pool<'a> {
    solvers: Vec<Mutex<LapSolver<'a>>>,
    solves: AtomicUsize,
    persistent: AtomicUsize,
}

impl<'a> Pool<'a> {
    fn new(
        profile: &'a GridProfile,
        vehicle: &'a Vehicle,
        envelope: &Envelope,
        opts: &'a PlanOptions,
        jobs: usize,
    ) -> Pool<'a> {
        let w = match opts.workers {
            0 => rayon::current_num_threads(),
            w => w,
        }
        .clamp(1, jobs.max(1));
        Pool {
            solvers: (0..w)
                .map(|_| Mutex::new(LapSolver::new(profile, vehicle, *envelope, &opts.solve)))
                .collect(),
            solves: AtomicUsize::new(0),
            persistent: AtomicUsize::new(0),
        }
    }

    /// Solves every point, in order; `tick` after each.
    fn solve(&self, pts: &[LapPoint], tick: &(dyn Fn() + Sync)) -> Vec<Result<LapValue>> {
        let next = AtomicUsize::new(0);
        let parts: Vec<Vec<(usize, Result<LapValue>)>> = self
            .solvers
            .par_iter()
            .map(|s| {
                let mut mine = Vec::new();
                let Ok(mut s) = s.lock() else {
                    return mine;
                };
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(p) = pts.get(i) else {
                        break;
                    };
                    let r = s.solve(p);
                    if let Ok(v) = &r {
                        if v.persistent {
                            self.persistent.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    self.solves.fetch_add(1, Ordering::Relaxed);
                    mine.push((i, r));
                    tick();
                }
                mine
            })
            .collect();
        let mut all: Vec<(usize, Result<LapValue>)> = parts.into_iter().flatten().collect();
        all.sort_by_key(|(i, _)| *i);
        let mut out: Vec<Result<LapValue>> = all.into_iter().map(|(_, r)| r).collect();
        // A poisoned lock (a panicking worker) leaves points unsolved.
        while out.len() < pts.len() {
            out.push(Err(Error::Solver("a worker stopped".into())));
        }
        out
    }

    fn solve_all(&self, pts: &[LapPoint], tick: &(dyn Fn() + Sync)) -> Result<Vec<LapValue>> {
        self.solve(pts, tick).into_iter().collect()
    }
}

/// Solves every lap of the allocation (`fuel`, `delta` [MJ] per lap) at the masses and
/// grip it implies: the race time of a given plan (the equal split, a perturbed plan).
pub fn evaluate(
    profile: &GridProfile,
    vehicle: &Vehicle,
    envelope: &Envelope,
    race: &Race,
    fuel: &[f64],
    delta: &[f64],
    opts: &PlanOptions,
) -> Result<Vec<LapValue>> {
    race.check(vehicle)?;
    let pool = Pool::new(profile, vehicle, envelope, opts, race.laps);
    pool.solve_all(&race.points(vehicle, fuel, delta), &|| {})
}

/// Solves each lap point (in order, on the rayon pool with one persistent solver per
/// worker): the laps of a plan, or some of them.
pub fn solve_points(
    profile: &GridProfile,
    vehicle: &Vehicle,
    envelope: &Envelope,
    points: &[LapPoint],
    opts: &PlanOptions,
) -> Result<Vec<LapValue>> {
    lap::check_vehicle(vehicle)?;
    let pool = Pool::new(profile, vehicle, envelope, opts, points.len());
    pool.solve_all(points, &|| {})
}

/// The LP's laps: the race's laps one by one, or blocks of consecutive laps that share
/// their targets (the first stage of a long race), each block represented by its middle
/// lap (its mass, grip and starting charge): the block's time is its length times that
/// lap's, the midpoint rule, whose error is second order in the laps' drift across it.
#[derive(Debug, Clone, PartialEq)]
struct Layout {
    /// First lap of each LP lap (0-based).
    start: Vec<usize>,
    /// Number of race laps of each LP lap.
    len: Vec<usize>,
    /// Race laps in all.
    laps: usize,
}

impl Layout {
    /// Every lap its own.
    fn laps(n: usize) -> Layout {
        Layout {
            start: (0..n).collect(),
            len: vec![1; n],
            laps: n,
        }
    }

    /// `k` blocks of consecutive laps, as equal in length as they can be.
    fn blocks(n: usize, k: usize) -> Layout {
        let k = k.clamp(1, n);
        let start: Vec<usize> = (0..k).map(|b| b * n / k).collect();
        let len = (0..k)
            .map(|b| if b + 1 < k { start[b + 1] } else { n } - start[b])
            .collect();
        Layout {
            start,
            len,
            laps: n,
        }
    }

    fn n(&self) -> usize {
        self.start.len()
    }

    /// Race laps the LP lap k stands for.
    fn w(&self, k: usize) -> f64 {
        self.len[k] as f64
    }

    /// Laps of block k before its representative.
    fn before(&self, k: usize) -> usize {
        (self.len[k] - 1) / 2
    }

    /// The race lap that represents LP lap k.
    fn rep(&self, k: usize) -> usize {
        self.start[k] + self.before(k)
    }

    /// Per-lap targets of the LP's (each block's laps share their block's).
    fn expand(&self, x: &[f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.laps);
        for (k, &n) in self.len.iter().enumerate() {
            out.extend(std::iter::repeat_n(x[k], n));
        }
        out
    }

    /// Each block's mean of per-lap targets (the value itself where its laps agree).
    fn mean(&self, x: &[f64]) -> Vec<f64> {
        (0..self.n())
            .map(|k| {
                let part = &x[self.start[k]..self.start[k] + self.len[k]];
                if part.iter().all(|v| *v == part[0]) {
                    part[0]
                } else {
                    part.iter().sum::<f64>() / part.len() as f64
                }
            })
            .collect()
    }

    /// The LP laps' points for the LP's targets (the representatives' masses, grip and
    /// starting charges with every lap of a block at its block's targets).
    fn points(&self, race: &Race, vehicle: &Vehicle, f: &[f64], d: &[f64]) -> Vec<LapPoint> {
        let all = race.points(vehicle, &self.expand(f), &self.expand(d));
        (0..self.n()).map(|k| all[self.rep(k)]).collect()
    }
}

/// The LP's variables: F_l, then D_l, then θ_l, for each LP lap l of its layout.
struct Lp<'a> {
    race: &'a Race,
    layout: &'a Layout,
    l: usize,
    kg_per_mj: f64,
    m0: f64,
    bounds: (f64, f64),
}

impl Lp<'_> {
    fn f(&self, l: usize) -> usize {
        l
    }
    fn d(&self, l: usize) -> usize {
        self.l + l
    }
    fn th(&self, l: usize) -> usize {
        2 * self.l + l
    }

    /// The plan minimising Σ w_l·θ_l (w_l the laps LP lap l stands for) over the cuts
    /// inside the box around the incumbent (f0, d0), whose LP laps take `t0` [s], and
    /// the LP's value. LP lap l's mass and starting charge follow from the laps before its
    /// representative: the whole earlier LP laps and the first laps of its own block.
    /// A cut above the incumbent's
    /// lap time there (the fuel mass is linearised with slopes that are measured again,
    /// and dT/dm is not exactly constant) is shifted down to it, so that the model never
    /// overestimates the incumbent and the LP's prediction is a decrease.
    #[allow(clippy::too_many_arguments)]
    fn solve(
        &self,
        cuts: &[Vec<Cut>],
        sigma: &[f64],
        f0: &[f64],
        d0: &[f64],
        t0: &[f64],
        rho: (f64, f64),
        prox: Option<[f64; 3]>,
    ) -> Result<(Vec<f64>, Vec<f64>, f64)> {
        let (l_n, race) = (self.l, self.race);
        let nv = 3 * l_n;
        let mut asm: Assembly<()> = Assembly::new(nv, 8 * l_n, 0);
        let c = if race.fuel_mass { self.kg_per_mj } else { 0.0 };
        let mut x0 = vec![0.0; nv];
        for l in 0..l_n {
            x0[self.f(l)] = f0[l];
            x0[self.d(l)] = d0[l];
        }
        for (l, lc) in cuts.iter().enumerate() {
            for cut in lc {
                let v = &cut.v;
                let p = &v.point;
                let own = self.layout.before(l) as f64;
                let mut terms = vec![
                    (self.f(l), v.dt_dfuel - sigma[l] * c * own),
                    (self.d(l), v.dt_dbattery + v.dt_dstart * own),
                    (self.th(l), -1.0),
                ];
                for j in 0..l {
                    let w = self.layout.w(j);
                    terms.push((self.d(j), v.dt_dstart * w));
                    terms.push((self.f(j), -sigma[l] * c * w));
                }
                let mut cst =
                    v.lap_time_s - v.dt_dfuel * p.fuel_mj - v.dt_dbattery * p.battery_delta_mj
                        + v.dt_dstart * (race.battery_start_mj - p.battery_start_mj)
                        + sigma[l] * (self.m0 - p.mass_kg);
                // The cut at the incumbent, θ_l excluded: above its lap time, shift down.
                let at0: f64 = terms
                    .iter()
                    .filter(|(j, _)| *j != self.th(l))
                    .map(|(j, a)| a * x0[*j])
                    .sum::<f64>()
                    + cst;
                if at0 > t0[l] {
                    cst -= at0 - t0[l];
                }
                asm.le0_terms((), terms.into_iter(), cst);
            }
        }
        let w = |l: usize| self.layout.w(l);
        asm.le0_terms((), (0..l_n).map(|l| (self.f(l), w(l))), -race.fuel_total_mj);
        let (lo, hi) = self.bounds;
        for l in 0..l_n {
            asm.le0_terms((), std::iter::once((self.f(l), -1.0)), 0.0);
            // The charge at the LP lap's end (within a block it moves linearly, so the
            // ends bound it).
            let soc = (0..=l).map(|j| (self.d(j), w(j)));
            asm.le0_terms((), soc.clone(), race.battery_start_mj - hi);
            let soc = soc.collect::<Vec<_>>().into_iter();
            let floor = if l + 1 == l_n {
                lo.max(race.battery_end_min_mj)
            } else {
                lo
            };
            asm.le0_terms(
                (),
                soc.clone().map(|(j, a)| (j, -a)),
                floor - race.battery_start_mj,
            );
            for (col, x0, r) in [(self.f(l), f0[l], rho.0), (self.d(l), d0[l], rho.1)] {
                asm.le0_terms((), std::iter::once((col, 1.0)), -x0 - r);
                asm.le0_terms((), std::iter::once((col, -1.0)), x0 - r);
            }
            // The charge at the LP lap's end moves by at most SOC_BOX·ρ_battery: the laps
            // see their starting charge through a linear slope, and every earlier lap's
            // delta moves it (their boxes alone would let it move L times as far, into
            // the bend of a lap that starts near a bound).
            let soc0: f64 = (0..=l).map(|j| w(j) * d0[j]).sum();
            let r = SOC_BOX * rho.1;
            asm.le0_terms((), soc.clone(), -soc0 - r);
            asm.le0_terms((), soc.map(|(j, a)| (j, -a)), soc0 - r);
        }
        let mut q = vec![0.0; nv];
        for l in 0..l_n {
            q[self.th(l)] = w(l);
        }
        // The proximal term ½·w_l·(x_l − x̂_l)ᵀ·H·(x_l − x̂_l) per LP lap (F_l, D_l), H
        // the curvature estimate: with one cut per lap the step is Newton's.
        let mut colptr = vec![0usize; nv + 1];
        let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
        if let Some([h00, h01, h11]) = prox {
            for l in 0..l_n {
                let (fl, dl) = (self.f(l), self.d(l));
                q[fl] -= w(l) * (h00 * f0[l] + h01 * d0[l]);
                q[dl] -= w(l) * (h01 * f0[l] + h11 * d0[l]);
            }
            for j in 0..nv {
                if j < l_n {
                    rowval.push(j);
                    nzval.push(h00 * w(j));
                } else if j < 2 * l_n {
                    rowval.extend([j - l_n, j]);
                    nzval.extend([h01 * w(j - l_n), h11 * w(j - l_n)]);
                }
                colptr[j + 1] = rowval.len();
            }
        }
        let prog = asm.finish(q);
        let p = CscMatrix::new(nv, nv, colptr, rowval, nzval);
        let set = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(500)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .build()
            .map_err(|e| Error::Solver(format!("plan LP settings: {e:?}")))?;
        let mut s = DefaultSolver::new(&p, &prog.q, &prog.a, &prog.b, &prog.cones, set)
            .map_err(|e| Error::Solver(format!("Clarabel rejected the plan LP: {e}")))?;
        s.solve();
        match s.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return Err(Error::Infeasible {
                    family: "race battery bounds".into(),
                    msg: "no allocation keeps the battery inside its bounds lap by lap and \
                          above the finish floor"
                        .into(),
                })
            }
            st => return Err(Error::Solver(format!("the plan LP ended {st:?}"))),
        }
        let x = &s.solution.x;
        let f = (0..l_n).map(|l| x[self.f(l)].max(0.0)).collect();
        let d = (0..l_n).map(|l| x[self.d(l)]).collect();
        let val = (0..l_n).map(|l| w(l) * x[self.th(l)]).sum();
        Ok((f, d, val))
    }
}

/// The laps' stage after blocks starts with the trust region this much smaller than the
/// first stage's.
const LAPS_BOX_SHRINK: f64 = 8.0;

/// The trust region's half-width on each LP lap's end charge, in battery deltas' half-widths.
const SOC_BOX: f64 = 4.0;

/// Least eigenvalue of the proximal metric [s/MJ²].
const PROX_FLOOR: f64 = 1e-3;

/// The symmetric 2×2 matrix [[a, b], [b, c]] with its eigenvalues raised to `floor`.
fn psd([a, b, c]: [f64; 3], floor: f64) -> [f64; 3] {
    let (m, d) = (0.5 * (a + c), (0.25 * (a - c) * (a - c) + b * b).sqrt());
    let (l1, l2) = ((m + d).max(floor), (m - d).max(floor));
    // Eigenvector of l1: (b, l1 − a) or (1, 0) when b = 0.
    let (mut x, mut y) = if b.abs() > 1e-15 {
        (b, m + d - a)
    } else if a >= c {
        (1.0, 0.0)
    } else {
        (0.0, 1.0)
    };
    let n = (x * x + y * y).sqrt();
    x /= n;
    y /= n;
    [
        l1 * x * x + l2 * y * y,
        (l1 - l2) * x * y,
        l1 * y * y + l2 * x * x,
    ]
}

/// The per-lap dT/dm [s/kg] (inertial) at the laps of `pts`: central differences at
/// the first, middle and last lap, linear in lap number between them.
fn mass_slopes(
    pool: &Pool,
    pts: &[LapPoint],
    h: f64,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<f64>> {
    let l_n = pts.len();
    let mut at: Vec<usize> = vec![0, l_n / 2, l_n - 1];
    at.dedup();
    let mut probes = Vec::new();
    for &l in &at {
        for s in [1.0, -1.0] {
            probes.push(LapPoint {
                mass_kg: pts[l].mass_kg + s * h,
                ..pts[l]
            });
        }
    }
    let v = pool.solve_all(&probes, tick)?;
    let slope: Vec<f64> = v
        .chunks(2)
        .map(|c| (c[0].lap_time_s - c[1].lap_time_s) / (2.0 * h))
        .collect();
    let at: Vec<f64> = at.iter().map(|&l| l as f64).collect();
    let laps: Vec<f64> = (0..l_n).map(|l| l as f64).collect();
    Ok(crate::numeric::interp::linear(&at, &slope, &laps))
}

/// The race's total lap-time slope σ_l per kg on board: inertial, plus the grip loss.
fn sigma_of(race: &Race, inertial: &[f64], vals: &[LapValue]) -> Vec<f64> {
    inertial
        .iter()
        .zip(vals)
        .map(|(s, v)| s - race.grip_per_kg * v.dt_dkappa)
        .collect()
}

/// The state of a descent: the incumbent, its LP laps' values, the cuts and the slopes.
struct Descent {
    f_hat: Vec<f64>,
    d_hat: Vec<f64>,
    v_hat: Vec<LapValue>,
    /// Σ w_l·T_l of the incumbent [s].
    r_hat: f64,
    cuts: Vec<Vec<Cut>>,
    /// dT/dm (inertial) of each LP lap [s/kg].
    inertial: Vec<f64>,
    sigma: Vec<f64>,
    /// The mass slopes were measured at the incumbent.
    fresh: bool,
    weight: f64,
    rho: (f64, f64),
}

/// What every descent shares.
struct Ctx<'a> {
    pool: &'a Pool<'a>,
    race: &'a Race,
    vehicle: &'a Vehicle,
    opts: &'a PlanOptions,
    kg_per_mj: f64,
    m0: f64,
    tick: &'a (dyn Fn() + Sync),
}

impl Ctx<'_> {
    fn lp<'b>(&'b self, layout: &'b Layout) -> Lp<'b> {
        Lp {
            race: self.race,
            layout,
            l: layout.n(),
            kg_per_mj: self.kg_per_mj,
            m0: self.m0,
            bounds: battery_bounds(self.vehicle),
        }
    }

    /// Σ w_l·T_l.
    fn race_time(layout: &Layout, vals: &[LapValue]) -> f64 {
        vals.iter()
            .enumerate()
            .map(|(l, v)| layout.w(l) * v.lap_time_s)
            .sum()
    }

    /// Kelley's cutting planes with a trust region from `st` (see the module docs) until
    /// the LP predicts less than `tol_rel` of the race time, the box is below
    /// `min_step_mj` or `max_iter`; iterations are appended to `log` with `stage`.
    /// With `polish` (the laps' stage after blocks, which starts near the optimum), an
    /// accepted step that gains less than `tol_rel` of the race also ends it: the LP's
    /// prediction there is mostly the cuts' optimism; and its box does not grow.
    /// Returns whether it converged and why it stopped.
    #[allow(clippy::too_many_arguments)]
    fn descend(
        &self,
        layout: &Layout,
        st: &mut Descent,
        metric: Option<[f64; 3]>,
        tol_rel: f64,
        remeasure: bool,
        polish: bool,
        stage: &'static str,
        log: &mut Vec<Iteration>,
    ) -> Result<(bool, String)> {
        let (race, vehicle, opts, tk) = (self.race, self.vehicle, self.opts, self.tick);
        let lp = self.lp(layout);
        let h = opts.mass_step_kg;
        let per_lap = race.fuel_total_mj / race.laps as f64;
        let mut rounds = 0;
        let first = log.len();
        for _ in 0..opts.max_iter {
            let it = log.len() - first + 1;
            let t_hat: Vec<f64> = st.v_hat.iter().map(|v| v.lap_time_s).collect();
            let prox = metric.map(|m| m.map(|x| x * st.weight));
            let (f, d, pred) = lp.solve(
                &st.cuts, &st.sigma, &st.f_hat, &st.d_hat, &t_hat, st.rho, prox,
            )?;
            let predicted = st.r_hat - pred;
            if predicted <= tol_rel * st.r_hat {
                // Converged for these mass slopes: measure them again at the plan.
                let again = if race.fuel_mass && remeasure {
                    let pts = layout.points(race, vehicle, &st.f_hat, &st.d_hat);
                    let s = mass_slopes(self.pool, &pts, h, tk)?;
                    let moved = s
                        .iter()
                        .zip(&st.inertial)
                        .any(|(a, b)| (a - b).abs() > 0.01 * b.abs().max(1e-9));
                    st.inertial = s;
                    st.sigma = sigma_of(race, &st.inertial, &st.v_hat);
                    st.fresh = true;
                    moved
                } else {
                    false
                };
                rounds += 1;
                if !again || rounds >= 3 {
                    return Ok((
                        true,
                        format!(
                            "the LP predicts {predicted:.2e} s from the plan (tolerance {tol_rel:.1e} of the race)"
                        ),
                    ));
                }
                continue;
            }
            let pts = layout.points(race, vehicle, &f, &d);
            let res = self.pool.solve(&pts, tk);
            let ok = res.iter().all(|r| r.is_ok());
            let mut rec = Iteration {
                iteration: it,
                stage,
                race_time_s: None,
                predicted_s: pred,
                accepted: false,
                box_fuel_mj: st.rho.0,
                box_battery_mj: st.rho.1,
            };
            if ok {
                let vals: Vec<LapValue> = res.into_iter().flatten().collect();
                let r_new = Self::race_time(layout, &vals);
                rec.race_time_s = Some(r_new);
                for (l, v) in vals.iter().enumerate() {
                    st.cuts[l].push(Cut { v: v.clone() });
                }
                let on_edge = f
                    .iter()
                    .zip(&st.f_hat)
                    .any(|(a, b)| (a - b).abs() >= 0.99 * st.rho.0)
                    || d.iter()
                        .zip(&st.d_hat)
                        .any(|(a, b)| (a - b).abs() >= 0.99 * st.rho.1)
                    || soc_path(layout, &d)
                        .iter()
                        .zip(soc_path(layout, &st.d_hat))
                        .any(|(a, b)| (a - b).abs() >= 0.99 * SOC_BOX * st.rho.1);
                let gain = st.r_hat - r_new;
                if gain >= 0.1 * predicted {
                    rec.accepted = true;
                    st.fresh = false;
                    st.f_hat = f;
                    st.d_hat = d;
                    st.v_hat = vals;
                    st.r_hat = r_new;
                    if on_edge && !polish {
                        st.rho = ((st.rho.0 * 2.0).min(per_lap), (st.rho.1 * 2.0).min(2.0));
                    }
                    st.weight = (st.weight * 0.5f64).max(1.0);
                    if polish && gain < tol_rel * st.r_hat {
                        log.push(rec);
                        return Ok((
                            true,
                            format!(
                                "a step gained {gain:.2e} s, less than the tolerance ({tol_rel:.1e} of the race)"
                            ),
                        ));
                    }
                } else {
                    st.rho = (st.rho.0 * 0.5, st.rho.1 * 0.5);
                    st.weight *= 2.0;
                }
            } else {
                // A lap cannot meet its candidate targets (a charge it cannot recover,
                // say): step shorter.
                st.rho = (st.rho.0 * 0.5, st.rho.1 * 0.5);
            }
            log.push(rec);
            if st.rho.0 < opts.min_step_mj {
                return Ok((
                    true,
                    format!(
                        "the trust region fell below {:.0e} MJ of fuel",
                        opts.min_step_mj
                    ),
                ));
            }
        }
        Ok((false, format!("the iteration limit ({})", opts.max_iter)))
    }
}

/// The charge moved by the end of each LP lap, Σ_{j≤l} w_j·d_j [MJ].
fn soc_path(layout: &Layout, d: &[f64]) -> Vec<f64> {
    let mut acc = 0.0;
    d.iter()
        .enumerate()
        .map(|(l, x)| {
            acc += layout.w(l) * x;
            acc
        })
        .collect()
}

/// The first stage's plan of blocks spread over the laps: the fuel linear in lap number
/// between the blocks' middle laps (shifted to the blocks' total), the battery deltas
/// as the blocks' (so every lap's end charge stays inside the bounds the blocks kept).
fn spread(layout: &Layout, f: &[f64], d: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = layout.laps;
    let mut fe = along_laps(layout, f);
    let total: f64 = (0..layout.n()).map(|k| layout.w(k) * f[k]).sum();
    let shift = (total - fe.iter().sum::<f64>()) / n as f64;
    fe.iter_mut().for_each(|x| *x += shift);
    if fe.iter().any(|x| *x < 0.0) {
        fe = layout.expand(f);
    }
    (fe, layout.expand(d))
}

/// Per-lap values from the LP laps' (linear in lap number between their representative
/// laps, held beyond the first and the last): the blocks' inertial dT/dm, say.
fn along_laps(layout: &Layout, y: &[f64]) -> Vec<f64> {
    let reps: Vec<f64> = (0..layout.n()).map(|k| layout.rep(k) as f64).collect();
    let laps: Vec<f64> = (0..layout.laps).map(|l| l as f64).collect();
    crate::numeric::interp::linear(&reps, y, &laps)
}

/// Plans the race (see the module docs). `tick(stage, done, total)` reports progress:
/// stage "plan", one unit per lap solve, `total` the most it can take.
pub fn plan(
    profile: &GridProfile,
    vehicle: &Vehicle,
    envelope: &Envelope,
    race: &Race,
    opts: &PlanOptions,
    tick: &(dyn Fn(u64, u64) + Sync),
) -> Result<Plan> {
    race.check(vehicle)?;
    let l_n = race.laps;
    let pool = Pool::new(profile, vehicle, envelope, opts, l_n);
    let blocked = opts.blocks > 0 && l_n > 3 * opts.blocks;
    let k_n = if blocked { opts.blocks } else { 0 };
    let total = ((l_n + k_n) * (opts.max_iter + 2) + l_n + 12) as u64;
    let done = std::sync::atomic::AtomicU64::new(0);
    let tk = || {
        let d = done.fetch_add(1, Ordering::Relaxed) + 1;
        tick(d.min(total), total);
    };
    let kgmj = kg_per_mj(vehicle);
    let ctx = Ctx {
        pool: &pool,
        race,
        vehicle,
        opts,
        kg_per_mj: kgmj,
        m0: vehicle.chassis.mass_kg
            + if race.fuel_mass {
                race.fuel_total_mj * kgmj
            } else {
                0.0
            },
        tick: &tk,
    };
    // The equal split: the reference and the first incumbent.
    let (mut f_hat, d_hat) = race.equal_split();
    let eq_pts = race.points(vehicle, &f_hat, &d_hat);
    let eq = pool.solve(&eq_pts, &tk);
    let (equal_split, v_hat) = if eq.iter().all(|r| r.is_ok()) {
        let v: Vec<LapValue> = eq.into_iter().flatten().collect();
        (
            Some(v.iter().map(|x| x.lap_time_s).collect::<Vec<f64>>()),
            v,
        )
    } else {
        // Not enough fuel for every lap's share, or a share the laps cannot meet: the
        // least fuel per lap says which.
        let least: Vec<f64> = eq_pts
            .par_iter()
            .map(|p| least_fuel(profile, vehicle, envelope, p, &opts.solve))
            .collect::<Result<Vec<f64>>>()?;
        let need: f64 = least.iter().sum();
        if race.fuel_total_mj < need * (1.0 + 1e-6) {
            return Err(Error::Infeasible {
                family: "race fuel total".into(),
                msg: format!(
                    "{:.3} MJ for {} laps is too little: the race needs at least {:.3} MJ \
                     ({:.3} MJ per lap at the least)",
                    race.fuel_total_mj,
                    l_n,
                    need,
                    least.iter().cloned().fold(f64::INFINITY, f64::min)
                ),
            });
        }
        let spare = (race.fuel_total_mj - need) / l_n as f64;
        f_hat = least.iter().map(|x| x + spare).collect();
        let start = race.points(vehicle, &f_hat, &d_hat);
        // The first failing lap says why.
        (None, pool.solve_all(&start, &tk)?)
    };
    let h = opts.mass_step_kg;
    let mass_matters = race.fuel_mass || race.grip_per_kg > 0.0;
    let laps = Layout::laps(l_n);
    // The first stage's layout: blocks of laps for a long race, else the laps.
    let first = if blocked {
        Layout::blocks(l_n, opts.blocks)
    } else {
        laps.clone()
    };
    let (f0, d0) = (first.mean(&f_hat), first.mean(&d_hat));
    let v0: Vec<LapValue> = {
        let pts = first.points(race, vehicle, &f0, &d0);
        let reps: Vec<usize> = (0..first.n()).map(|k| first.rep(k)).collect();
        if reps.iter().zip(&pts).all(|(&r, p)| v_hat[r].point == *p) {
            reps.iter().map(|&r| v_hat[r].clone()).collect()
        } else {
            pool.solve_all(&pts, &tk)?
        }
    };
    let pts0 = first.points(race, vehicle, &f0, &d0);
    let inertial = if mass_matters {
        mass_slopes(&pool, &pts0, h, &tk)?
    } else {
        vec![0.0; first.n()]
    };
    let sigma = if race.fuel_mass {
        sigma_of(race, &inertial, &v0)
    } else {
        vec![0.0; first.n()]
    };
    // The curvature of the middle LP lap's value function in (fuel, battery delta), from
    // its duals one step away in each: the proximal metric.
    let metric = if opts.proximal {
        let mid = first.n() / 2;
        let p0 = pts0[mid];
        let (hf, hd) = (1.0, 0.1);
        let probes = [
            LapPoint {
                fuel_mj: p0.fuel_mj + hf,
                ..p0
            },
            LapPoint {
                battery_delta_mj: p0.battery_delta_mj + hd,
                ..p0
            },
        ];
        match pool.solve_all(&probes, &tk) {
            Ok(v) => {
                let g = &v0[mid];
                let h00 = (v[0].dt_dfuel - g.dt_dfuel) / hf;
                let h11 = (v[1].dt_dbattery - g.dt_dbattery) / hd;
                let h01 = 0.5
                    * ((v[1].dt_dfuel - g.dt_dfuel) / hd + (v[0].dt_dbattery - g.dt_dbattery) / hf);
                Some(psd([h00, h01, h11], PROX_FLOOR))
            }
            Err(_) => None,
        }
    } else {
        None
    };
    let per_lap = race.fuel_total_mj / l_n as f64;
    let rho0 = ((0.004 * per_lap).max(0.1), 0.05);
    let mut st = Descent {
        f_hat: f0,
        d_hat: d0,
        r_hat: Ctx::race_time(&first, &v0),
        cuts: v0.iter().map(|v| vec![Cut { v: v.clone() }]).collect(),
        v_hat: v0,
        inertial,
        sigma,
        fresh: mass_matters,
        weight: 1.0,
        rho: rho0,
    };
    let mut iterations = Vec::new();
    let (mut converged, mut stop) = ctx.descend(
        &first,
        &mut st,
        metric,
        if blocked {
            opts.tol_rel.max(opts.block_tol_rel)
        } else {
            opts.tol_rel
        },
        !blocked,
        false,
        if blocked { "blocks" } else { "laps" },
        &mut iterations,
    )?;
    if blocked {
        // The second stage: every lap its own, from the blocks' plan spread over the
        // laps, with the equal split's cuts kept.
        // The spread plan; where a lap cannot meet it (its block's middle lap could), the
        // blocks' targets lap by lap; else the stage starts from the first incumbent.
        let (fs, ds) = spread(&first, &st.f_hat, &st.d_hat);
        let tried = pool
            .solve_all(&race.points(vehicle, &fs, &ds), &tk)
            .map(|v| (fs, ds, v))
            .or_else(|_| {
                let (fe, de) = (first.expand(&st.f_hat), first.expand(&st.d_hat));
                pool.solve_all(&race.points(vehicle, &fe, &de), &tk)
                    .map(|v| (fe, de, v))
            })
            .ok();
        let r_eq: f64 = v_hat.iter().map(|v| v.lap_time_s).sum();
        let mut cuts: Vec<Vec<Cut>> = v_hat.iter().map(|v| vec![Cut { v: v.clone() }]).collect();
        let inertial = along_laps(&first, &st.inertial);
        let (f_hat, d_hat, v_hat, r_hat) = match tried {
            Some((fs, ds, vs)) => {
                for (c, v) in cuts.iter_mut().zip(&vs) {
                    c.push(Cut { v: v.clone() });
                }
                let rs: f64 = vs.iter().map(|v| v.lap_time_s).sum();
                if rs <= r_eq {
                    (fs, ds, vs, rs)
                } else {
                    (f_hat, d_hat, v_hat, r_eq)
                }
            }
            None => (f_hat, d_hat, v_hat, r_eq),
        };
        st = Descent {
            sigma: if race.fuel_mass {
                sigma_of(race, &inertial, &v_hat)
            } else {
                vec![0.0; l_n]
            },
            f_hat,
            d_hat,
            v_hat,
            r_hat,
            cuts,
            inertial,
            fresh: false,
            weight: 1.0,
            // Near the blocks' optimum already: steps within the blocks' spread.
            rho: (rho0.0 / LAPS_BOX_SHRINK, rho0.1 / LAPS_BOX_SHRINK),
        };
        (converged, stop) = ctx.descend(
            &laps,
            &mut st,
            metric,
            opts.tol_rel,
            true,
            true,
            "laps",
            &mut iterations,
        )?;
    }
    let Descent {
        f_hat,
        d_hat,
        v_hat,
        r_hat,
        mut inertial,
        fresh,
        ..
    } = st;
    // The middle lap's dT/dm at the final plan (measured there when the mass slopes
    // were; else now).
    let pts = race.points(vehicle, &f_hat, &d_hat);
    if !fresh {
        inertial = mass_slopes(&pool, &pts, h, &tk)?;
    }
    let mid = l_n / 2;
    let sig_all = sigma_of(race, &inertial, &v_hat);
    let sig_used = if race.fuel_mass {
        sig_all.clone()
    } else {
        vec![0.0; l_n]
    };
    let mut laps = Vec::with_capacity(l_n);
    let (lo, hi) = battery_bounds(vehicle);
    let (deploy_cap, recover_cap) = match &vehicle.powertrain {
        Powertrain::F1Hybrid(h) => (h.mguk_deploy_max_j / 1e6, h.mguk_recover_max_j / 1e6),
        _ => (f64::INFINITY, f64::INFINITY),
    };
    for (l, v) in v_hat.iter().enumerate() {
        let p = &pts[l];
        let carried: f64 = sig_used[..=l].iter().sum::<f64>() * kgmj;
        let later: f64 = v_hat[l + 1..].iter().map(|x| x.dt_dstart).sum();
        let mut binding = Vec::new();
        for (name, hit) in [
            ("mguk_deploy", v.deploy_mj >= deploy_cap - 1e-3),
            ("mguk_recover", v.recover_mj >= recover_cap - 1e-3),
            ("battery_min", v.battery_low_mj <= lo + 1e-3),
            ("battery_max", v.battery_high_mj >= hi - 1e-3),
        ] {
            if hit {
                binding.push(name.to_string());
            }
        }
        laps.push(LapPlan {
            lap: l + 1,
            fuel_mj: p.fuel_mj,
            fuel_used_mj: v.fuel_used_mj,
            battery_start_mj: p.battery_start_mj,
            battery_delta_mj: p.battery_delta_mj,
            battery_end_mj: p.battery_start_mj + p.battery_delta_mj,
            mass_kg: p.mass_kg,
            fuel_on_board_kg: p.mass_kg - vehicle.chassis.mass_kg,
            kappa: p.kappa,
            lap_time_s: v.lap_time_s,
            dt_dfuel_s_per_mj: v.dt_dfuel,
            dt_dbattery_s_per_mj: v.dt_dbattery,
            dt_dbattery_start_s_per_mj: v.dt_dstart,
            dt_dmass_s_per_kg: sig_all[l],
            fuel_value_s_per_mj: v.dt_dfuel + carried,
            battery_value_s_per_mj: v.dt_dbattery + later,
            deploy_mj: v.deploy_mj,
            recover_mj: v.recover_mj,
            battery_low_mj: v.battery_low_mj,
            battery_high_mj: v.battery_high_mj,
            binding,
            status: v.status.clone(),
            tight: v.tight,
            max_relaxation_gap: v.max_relaxation_gap,
        });
    }
    Ok(Plan {
        race_time_s: r_hat,
        laps,
        equal_split_race_time_s: equal_split.as_ref().map(|t| t.iter().sum()),
        equal_split_lap_time_s: equal_split,
        fuel_mass_s_per_kg_lap: inertial[mid],
        fuel_mass_with_grip_s_per_kg_lap: sig_all[mid],
        iterations,
        blocks: k_n,
        converged,
        stop,
        lap_solves: pool.solves.load(Ordering::Relaxed),
        persistent_solves: pool.persistent.load(Ordering::Relaxed),
        workers: pool.solvers.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn race() -> Race {
        Race {
            laps: 3,
            fuel_total_mj: 215.0,
            battery_start_mj: 2.0,
            battery_end_min_mj: 1.0,
            fuel_mass: true,
            kappa_first: 1.0,
            kappa_last: 0.98,
            grip_per_kg: 0.0,
        }
    }

    #[test]
    fn the_proximal_metric_keeps_its_eigenvectors_and_floors_its_eigenvalues() {
        let [a, b, c] = psd([2.0, 0.0, -1.0], 0.1);
        assert_eq!((a, b, c), (2.0, 0.0, 0.1));
        // [[2, 1], [1, 2]]: eigenvalues 3 and 1, unchanged.
        let h = psd([2.0, 1.0, 2.0], 0.1);
        assert!(
            h.iter()
                .zip([2.0, 1.0, 2.0])
                .all(|(x, y)| (x - y).abs() < 1e-12),
            "{h:?}"
        );
        // [[1, 2], [2, 1]]: eigenvalues 3 and −1 → 3 and 0.1 on (1, 1)/√2 and (1, −1)/√2.
        let h = psd([1.0, 2.0, 1.0], 0.1);
        let want = [1.55, 1.45, 1.55];
        assert!(
            h.iter().zip(want).all(|(x, y)| (x - y).abs() < 1e-12),
            "{h:?}"
        );
    }

    #[test]
    fn laps_carry_the_fuel_still_on_board_and_grip_falls_linearly() {
        let veh = Vehicle::f1_hybrid();
        let r = race();
        let kg = kg_per_mj(&veh);
        assert!((kg - 1.0 / 43.0).abs() < 1e-12);
        let pts = r.points(&veh, &[70.0, 72.0, 73.0], &[-0.5, 0.2, -0.7]);
        let dry = veh.chassis.mass_kg;
        assert!((pts[0].mass_kg - (dry + 215.0 / 43.0)).abs() < 1e-9);
        assert!((pts[1].mass_kg - (dry + 145.0 / 43.0)).abs() < 1e-9);
        assert!((pts[2].mass_kg - (dry + 73.0 / 43.0)).abs() < 1e-9);
        assert_eq!(
            pts.iter().map(|p| p.kappa).collect::<Vec<_>>(),
            vec![1.0, 0.99, 0.98]
        );
        assert!((pts[1].battery_start_mj - 1.5).abs() < 1e-12);
        assert!((pts[2].battery_start_mj - 1.7).abs() < 1e-12);
        // Grip falling by G per kg on board; no fuel mass: the dry car on every lap.
        let g = Race {
            grip_per_kg: 1e-3,
            ..race()
        };
        let p = g.points(&veh, &[70.0, 72.0, 73.0], &[0.0; 3]);
        assert!((p[0].kappa - (1.0 - 1e-3 * 215.0 / 43.0)).abs() < 1e-12);
        let off = Race {
            fuel_mass: false,
            ..race()
        };
        assert!(off
            .points(&veh, &[70.0, 72.0, 73.0], &[0.0; 3])
            .iter()
            .all(|p| p.mass_kg == dry));
        let (f, d) = r.equal_split();
        assert_eq!(f, vec![215.0 / 3.0; 3]);
        assert!(d.iter().all(|x| (x + 1.0 / 3.0).abs() < 1e-12));
    }

    #[test]
    fn races_the_car_cannot_run_are_refused_naming_the_item() {
        let veh = Vehicle::f1_hybrid();
        for (bad, item) in [
            (Race { laps: 0, ..race() }, "race laps"),
            (
                Race {
                    battery_start_mj: 9.0,
                    ..race()
                },
                "battery start",
            ),
            (
                Race {
                    battery_end_min_mj: -1.0,
                    ..race()
                },
                "battery end floor",
            ),
            (
                Race {
                    grip_per_kg: 0.5,
                    ..race()
                },
                "grip loss per kg",
            ),
        ] {
            let e = bad.check(&veh).unwrap_err();
            assert!(
                matches!(&e, Error::Model { item: i, .. } if i.contains(item)),
                "{e}"
            );
        }
        assert!(race().check(&Vehicle::simple_gt()).is_err());
        race().check(&veh).unwrap();
    }
}
