//! The minimum-lap-time SOCP of the paper as a model over a lean, node-major variable
//! layout (DESIGN.md, "Physics ... and its discretization"), in the scaled units of
//! `scaling.rs`. This file holds the data checks, the layout, the expressions shared by
//! every constraint family and the objective; each family's rows live
//! in the file named after its paper equations:
//! - `dynamics.rs`: (5) lethargy cone, (13) kinetic-energy cone, (10)/(11) the Euler
//!   step of E over a periodic lap with drag, F_brk ≥ 0;
//! - `envelope.rs`: Problem 1's g-g envelope (two half-ellipse cones, a_p⁺/a_p⁻ split,
//!   grip scale κ of (65));
//! - `vmax.rs`: Problem 3's E_k ≤ v_max,k²/2;
//! - `simple.rs`: the simple power unit (40);
//! - `hybrid.rs`: the F1 hybrid power unit (41)–(62);
//! - `family.rs`: the row labels (constraint families) and their equation numbers.
//!
//! Variables at node k (k = 0..N-1): λ̂, v̂, Ê_k (E_N ≡ E_0, the periodic lap (11)),
//! then Problem 1's â_p⁺, then the power unit's own (see `simple.rs`, `hybrid.rs`).
//! Every quantity an equality defines is substituted (a_p from the Euler step, a_p⁻ =
//! a_p − a_p⁺, F_brk = c_s·F_u − m·a_p, ...): no equality rows remain.

mod dynamics;
mod envelope;
mod family;
mod hybrid;
mod simple;
mod vmax;

pub(crate) use envelope::EnvelopeData;
pub(crate) use family::Family;
pub(crate) use hybrid::{Hybrid, HybridUnit};
pub(crate) use simple::SimpleUnit;

use super::assembly::{Assembly, Program};
use super::lin::Lin;
use super::scaling::{Units, J0, V0};
use super::Problem;
use crate::envelope::EnvelopeFault;
use crate::error::{Error, Result};
use crate::lap::GridProfile;
use crate::vehicle::{Powertrain, Vehicle, G};

/// Rows whose duals the sensitivities read (final row indices).
#[derive(Debug, Clone, Default)]
pub(crate) struct KeyRows {
    pub fuel_target: Option<usize>,
    pub batt_target: Option<usize>,
    /// Head rows (t) of every envelope cone.
    pub envelope_heads: Vec<usize>,
}

/// The assembled program with its labelled rows.
pub(crate) struct Built {
    pub prog: Program<Family>,
    pub keys: KeyRows,
}

/// Node-major variable layout: x[k·stride + field].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    pub n: usize,
    pub stride: usize,
}

/// Fields every node has.
pub(crate) const LAM: usize = 0;
pub(crate) const VEL: usize = 1;
pub(crate) const EKIN: usize = 2;

/// The power unit in scaled units, with the offsets of its own variables: the
/// powertrain is encoded once, here.
#[derive(Debug, Clone)]
pub(crate) enum Pu {
    /// (40).
    Simple(SimpleUnit),
    /// (41)–(62).
    Hybrid(HybridUnit),
}

/// Everything the assembly and the evaluation of a solution need.
#[derive(Debug, Clone)]
pub(crate) struct Model {
    pub lay: Layout,
    pub units: Units,
    pub ds: f64,
    pub lap_length: f64,
    pub gamma: Vec<f64>,
    /// Drag per mass, affine in E: F_d/m = d1·E + d0.
    pub d1: Vec<f64>,
    pub d0: Vec<f64>,
    pub c_s: f64,
    pub pu: Pu,
    /// Problem 1's envelope, grip scale and â_p⁺ field.
    pub envelope: Option<EnvelopeData>,
    /// Problem 3's bound on Ê per node (None where unbounded).
    pub e_max: Vec<Option<f64>>,
}

/// What the program minimises.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Objective {
    /// mean(λ̂) + ε·W, W the wasted energy in MJ (DESIGN.md, "Tightness"); ε = 0 is the
    /// plain lap time.
    LapTime { waste_weight: f64 },
    /// The lexicographic fallback: the wasted energy, with mean(λ̂) ≤ bound.
    Waste { lap_objective_max: f64 },
}

fn positive(item: &str, x: f64) -> Result<()> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(Error::model(item, format!("must be > 0, got {x}")))
    }
}

impl Model {
    /// Checks the inputs and precomputes the scaled data. `kappa` is the per-node grip
    /// scale of Problem 1 (ignored by Problem 3). Data faults are [`Error::Model`].
    pub fn new(
        profile: &GridProfile,
        vehicle: &Vehicle,
        problem: &Problem,
        kappa: &[f64],
    ) -> Result<Model> {
        let n = profile.n();
        if n < 3 {
            return Err(Error::model(
                "grid",
                format!("needs at least 3 nodes, got {n}"),
            ));
        }
        positive("grid spacing", profile.ds)?;
        for (name, v) in [
            ("gamma", &profile.gamma),
            ("slope", &profile.slope),
            ("v_max", &profile.v_max),
        ] {
            if v.len() != n {
                return Err(Error::model(
                    format!("profile {name}"),
                    format!("has {} entries, expected {n}", v.len()),
                ));
            }
        }
        if let Some(k) = profile.gamma.iter().position(|g| !g.is_finite()) {
            return Err(Error::model(
                format!("curvature at node {k}"),
                format!("is not finite ({})", profile.gamma[k]),
            ));
        }
        if let Some(k) = profile.slope.iter().position(|g| !g.is_finite()) {
            return Err(Error::model(
                format!("slope at node {k}"),
                format!("is not finite ({})", profile.slope[k]),
            ));
        }
        if kappa.len() != n {
            return Err(Error::model(
                "grip profile",
                format!("has {} entries, expected {n}", kappa.len()),
            ));
        }
        if let Some(k) = kappa.iter().position(|g| !(g.is_finite() && *g > 0.0)) {
            return Err(Error::model(
                format!("grip scale kappa at node {k}"),
                format!("must be > 0, got {}", kappa[k]),
            ));
        }
        let c = &vehicle.chassis;
        let units = Units::new(c.mass_kg);
        let m = c.mass_kg;
        let d1 = profile
            .gamma
            .iter()
            .map(|g| 2.0 * (c.drag_c0_ns2pm2 + c.drag_c1_ns2pm * g.abs()) / m)
            .collect();
        let d0 = profile
            .slope
            .iter()
            .map(|t| G * t.sin() + c.roll_coeff * G * t.cos())
            .collect();
        // Fields after λ̂, v̂, Ê: â_p⁺ (Problem 1), then the power unit's.
        let mut stride = EKIN + 1;
        let mut field = || {
            stride += 1;
            stride - 1
        };
        let (envelope, e_max) = match problem {
            Problem::P1(env) => {
                match env.fault() {
                    None => {}
                    Some(EnvelopeFault::NotFinite(name)) => {
                        return Err(Error::model(format!("envelope {name}"), "is not finite"));
                    }
                    Some(EnvelopeFault::NotPositive(..)) => {
                        return Err(Error::model("envelope r_pos and r_neg", "must be > 0"));
                    }
                    Some(EnvelopeFault::RhoOutOfRange(x)) => {
                        return Err(Error::model(
                            format!("envelope rho = {x}"),
                            crate::envelope::RHO_RANGE,
                        ));
                    }
                    Some(EnvelopeFault::NotExact(name, x)) => {
                        return Err(Error::model(
                            format!("envelope {name} = {x}"),
                            crate::envelope::EXACTNESS,
                        ));
                    }
                }
                let data = EnvelopeData {
                    env: *env,
                    kappa: kappa.to_vec(),
                    apos: field(),
                };
                (Some(data), vec![None; n])
            }
            Problem::P3 => (
                None,
                profile
                    .v_max
                    .iter()
                    .map(|&vm| (vm.is_finite() && vm > 0.0).then(|| 0.5 * vm * vm / (V0 * V0)))
                    .collect(),
            ),
        };
        let pu = match &vehicle.powertrain {
            Powertrain::Simple {
                power_max_w,
                power_min_w,
            } => Pu::Simple(SimpleUnit::new(*power_max_w, *power_min_w, &units, field())),
            Powertrain::F1Hybrid(p) => {
                let t = vehicle.targets.as_ref().ok_or_else(|| {
                    Error::model(
                        format!("vehicle {} targets", vehicle.name),
                        "the f1-hybrid power unit needs [targets]",
                    )
                })?;
                if !(p.batt_energy_min_j <= p.batt_energy_init_j
                    && p.batt_energy_init_j <= p.batt_energy_max_j)
                {
                    return Err(Error::model(
                        format!("vehicle {} batt_energy_init_j", vehicle.name),
                        format!(
                            "{} J at the start lies outside [{}, {}] J",
                            p.batt_energy_init_j, p.batt_energy_min_j, p.batt_energy_max_j
                        ),
                    ));
                }
                let acc = if n <= hybrid::INCREMENT_MAX_NODES {
                    hybrid::Accounting::Increments
                } else {
                    hybrid::Accounting::Cumulative
                };
                Pu::Hybrid(HybridUnit::new(p, t, &units, acc, &mut field))
            }
        };
        Ok(Model {
            lay: Layout { n, stride },
            units,
            ds: profile.ds,
            lap_length: profile.lap_length(),
            gamma: profile.gamma.clone(),
            d1,
            d0,
            c_s: c.wheel_slip_coeff,
            pu,
            envelope,
            e_max,
        })
    }

    pub fn n_var(&self) -> usize {
        self.lay.n * self.lay.stride
    }

    /// Variable `field` of node k.
    pub(crate) fn at(&self, k: usize, field: usize) -> Lin {
        Lin::var(k * self.lay.stride + field)
    }

    pub fn lam(&self, k: usize) -> Lin {
        self.at(k, LAM)
    }

    pub fn v(&self, k: usize) -> Lin {
        self.at(k, VEL)
    }

    /// Ê at state k (k = N is state 0: the periodic lap (11)).
    pub fn e(&self, k: usize) -> Lin {
        self.at(k % self.lay.n, EKIN)
    }

    /// The hybrid power unit's expressions, if the car has one.
    pub fn hybrid(&self) -> Option<Hybrid<'_>> {
        match &self.pu {
            Pu::Hybrid(u) => Some(Hybrid { m: self, u }),
            Pu::Simple(_) => None,
        }
    }

    /// F̂_u, the power-unit force at the wheels before c_s.
    pub fn fu(&self, k: usize) -> Lin {
        match &self.pu {
            Pu::Simple(s) => self.at(k, s.fu),
            Pu::Hybrid(u) => Hybrid { m: self, u }.fu(k),
        }
    }

    /// Energy per Δs in MJ as a force in F0 units (storage Euler steps).
    pub(crate) fn flow_coef(&self) -> f64 {
        J0 / (self.ds * self.units.f0)
    }

    /// The wasted energy of node k as a force (F0 units): DESIGN.md's W summand, fuel,
    /// brakes and the three losses (hybrid) or the brakes (simple).
    pub fn waste(&self, k: usize) -> Lin {
        match self.hybrid() {
            None => self.fbrk(k),
            Some(h) => {
                h.ff(k)
                    + self.fbrk(k)
                    + (h.fkdc(k) - h.fk(k))
                    + (h.fhdc(k) - h.fh(k))
                    + (h.fi(k) - h.fb(k))
            }
        }
    }

    /// Assembles the conic program.
    pub fn build(&self, objective: Objective) -> Built {
        let n = self.lay.n;
        let n_var = self.n_var();
        let per_node_soc = 2
            + self.envelope.as_ref().map_or(0, |e| e.cones_per_node())
            + if self.hybrid().is_some() { 3 } else { 0 };
        let mut asm = Assembly::new(n_var, 14 * n, per_node_soc * n);
        let mut keys = KeyRows::default();
        let mut env_heads = Vec::new();
        for k in 0..n {
            self.dynamics_rows(&mut asm, k);
            if let Some(env) = &self.envelope {
                env_heads.extend(env.rows(self, &mut asm, k));
            }
            self.vmax_rows(&mut asm, k);
            match &self.pu {
                Pu::Simple(s) => s.rows(self, &mut asm, k),
                Pu::Hybrid(u) => Hybrid { m: self, u }.node_rows(&mut asm, k),
            }
        }
        if let Some(h) = self.hybrid() {
            let (fuel, batt) = h.lap_rows(&mut asm);
            keys.fuel_target = Some(fuel);
            keys.batt_target = Some(batt);
        }
        let mut q = vec![0.0; n_var];
        let inv_n = 1.0 / n as f64;
        let st = self.lay.stride;
        match objective {
            Objective::LapTime { waste_weight } => {
                for k in 0..n {
                    q[k * st + LAM] = inv_n;
                }
                if waste_weight > 0.0 {
                    // W [MJ] = Σ Δs·F0·waste_k / J0.
                    let w = waste_weight / self.flow_coef();
                    for k in 0..n {
                        for (j, a) in self.waste(k).terms() {
                            q[j] += a * w;
                        }
                    }
                }
            }
            Objective::Waste { lap_objective_max } => {
                asm.le0_terms(
                    Family::LapTime,
                    (0..n).map(|k| (k * st + LAM, inv_n)),
                    -lap_objective_max,
                );
                for k in 0..n {
                    for (j, a) in self.waste(k).terms() {
                        q[j] += a * inv_n;
                    }
                }
            }
        }
        let prog = asm.finish(q);
        keys.envelope_heads = env_heads.into_iter().map(|r| prog.soc_row(r)).collect();
        Built { prog, keys }
    }

    /// Sets the hybrid unit's fuel target and battery delta target [J] and rewrites the
    /// right-hand sides of the two rows of `built` they enter (nothing else depends on
    /// them). False for a car without the hybrid unit.
    pub fn set_targets(&mut self, built: &mut Built, fuel_j: f64, batt_delta_j: f64) -> bool {
        let Pu::Hybrid(u) = &mut self.pu else {
            return false;
        };
        let (Some(fr), Some(br)) = (built.keys.fuel_target, built.keys.batt_target) else {
            return false;
        };
        u.ef_target = fuel_j / J0;
        u.eb_delta = batt_delta_j / J0;
        // The rows of `Hybrid::lap_rows`: Ê_f,N − target ≤ 0 and (init + Δ) − Ê_b,N ≤ 0,
        // b = −(constant).
        built.prog.b[fr] = u.ef_target;
        built.prog.b[br] = -(u.eb_init + u.eb_delta);
        true
    }

    /// mean(λ̂) of a solution vector: the lap-time part of the objective.
    pub fn lap_objective(&self, x: &[f64]) -> f64 {
        (0..self.lay.n).map(|k| self.lam(k).eval(x)).sum::<f64>() / self.lay.n as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::synth::REFERENCE_ENVELOPE;
    use clarabel::solver::SupportedConeT;

    const P1: Problem = Problem::P1(REFERENCE_ENVELOPE);

    pub(super) fn profile(n: usize) -> GridProfile {
        GridProfile {
            ds: 5.0,
            s_m: (0..n).map(|k| 5.0 * k as f64).collect(),
            gamma: (0..n).map(|k| 0.01 * (k as f64).sin()).collect(),
            slope: vec![0.0; n],
            v_max: vec![f64::INFINITY; n],
        }
    }

    #[test]
    fn layout_is_lean() {
        let p = profile(10);
        let k = vec![1.0; 10];
        let m = Model::new(&p, &Vehicle::simple_gt(), &P1, &k).unwrap();
        assert_eq!(m.lay.stride, 5);
        let b = m.build(Objective::LapTime { waste_weight: 0.0 });
        // 4 SOCs and 5 nonnegative rows per node.
        assert_eq!(b.prog.b.len(), 10 * (4 * 3 + 5));
        let m = Model::new(&p, &Vehicle::f1_hybrid(), &P1, &k).unwrap();
        assert_eq!(m.lay.stride, 11);
        let m = Model::new(&p, &Vehicle::f1_hybrid(), &Problem::P3, &k).unwrap();
        assert_eq!(m.lay.stride, 10);
    }

    #[test]
    fn csc_columns_are_sorted_and_consistent() {
        let p = profile(7);
        let k = vec![1.0; 7];
        let m = Model::new(&p, &Vehicle::f1_hybrid(), &P1, &k).unwrap();
        let prog = m
            .build(Objective::Waste {
                lap_objective_max: 1.0,
            })
            .prog;
        let a = &prog.a;
        assert_eq!(a.colptr.len(), a.n + 1);
        for j in 0..a.n {
            let rows = &a.rowval[a.colptr[j]..a.colptr[j + 1]];
            assert!(rows.windows(2).all(|w| w[0] < w[1]), "column {j} unsorted");
            assert!(rows.iter().all(|&r| r < a.m));
        }
        assert_eq!(prog.tags.len(), a.m);
        assert_eq!(prog.b.len(), a.m);
        let dims: usize = prog
            .cones
            .iter()
            .map(|c| match c {
                SupportedConeT::NonnegativeConeT(d) | SupportedConeT::SecondOrderConeT(d) => *d,
                _ => 0,
            })
            .sum();
        assert_eq!(dims, a.m);
    }

    #[test]
    fn waste_weight_adds_the_wasted_energy_in_mj_to_the_objective() {
        let p = profile(6);
        let k = vec![1.0; 6];
        let m = Model::new(&p, &Vehicle::f1_hybrid(), &P1, &k).unwrap();
        let q0 = m.build(Objective::LapTime { waste_weight: 0.0 }).prog.q;
        let q1 = m.build(Objective::LapTime { waste_weight: 1e-5 }).prog.q;
        // At any point the objective grows by ε·W, W = Σ Δs·F0·waste_k in MJ.
        let x: Vec<f64> = (0..m.n_var()).map(|j| 0.01 * (j % 7) as f64).collect();
        let w_mj: f64 = (0..6)
            .map(|k| m.waste(k).eval(&x) - m.waste(k).c)
            .sum::<f64>()
            / m.flow_coef();
        let dot = |q: &[f64]| q.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>();
        assert!(
            (dot(&q1) - dot(&q0) - 1e-5 * w_mj).abs() <= 1e-9 * (1e-5 * w_mj).abs(),
            "{w_mj}"
        );
        assert!(w_mj.abs() > 1e-3);
    }

    #[test]
    fn set_targets_rewrites_only_the_two_target_rows_as_a_fresh_build_would() {
        let p = profile(8);
        let k = vec![1.0; 8];
        let obj = Objective::LapTime { waste_weight: 1e-5 };
        let mut m = Model::new(&p, &Vehicle::f1_hybrid(), &P1, &k).unwrap();
        let mut built = m.build(obj);
        let before = built.prog.b.clone();
        assert!(m.set_targets(&mut built, 61.5e6, -0.7e6));
        let mut veh = Vehicle::f1_hybrid();
        let t = veh.targets.as_mut().unwrap();
        t.fuel_energy_j = 61.5e6;
        t.batt_delta_j = -0.7e6;
        let fresh = Model::new(&p, &veh, &P1, &k).unwrap().build(obj);
        assert_eq!(built.prog.b, fresh.prog.b);
        assert_eq!(built.prog.a.nzval, fresh.prog.a.nzval);
        assert_eq!(built.prog.q, fresh.prog.q);
        let changed: Vec<usize> = (0..before.len())
            .filter(|&i| before[i] != built.prog.b[i])
            .collect();
        assert_eq!(changed.len(), 2, "{changed:?}");
        let mut simple = Model::new(&p, &Vehicle::simple_gt(), &P1, &k).unwrap();
        let mut b2 = simple.build(obj);
        assert!(!simple.set_targets(&mut b2, 1.0, 0.0));
    }

    #[test]
    fn data_faults_are_model_errors_naming_the_item() {
        let mut p = profile(5);
        p.gamma[3] = f64::NAN;
        let k = vec![1.0; 5];
        let e = Model::new(&p, &Vehicle::simple_gt(), &P1, &k).unwrap_err();
        assert!(
            matches!(&e, Error::Model { item, .. } if item == "curvature at node 3"),
            "{e}"
        );
        assert_eq!(e.exit_code(), 2);
        let p = profile(5);
        let e = Model::new(&p, &Vehicle::simple_gt(), &P1, &[1.0, 1.0, 0.0, 1.0, 1.0]).unwrap_err();
        assert!(
            matches!(&e, Error::Model { item, .. } if item.contains("kappa at node 2")),
            "{e}"
        );
        let mut veh = Vehicle::f1_hybrid();
        veh.targets = None;
        let e = Model::new(&p, &veh, &P1, &[1.0; 5]).unwrap_err();
        assert!(matches!(e, Error::Model { .. }), "{e}");
        let mut veh = Vehicle::f1_hybrid();
        if let Powertrain::F1Hybrid(h) = &mut veh.powertrain {
            h.batt_energy_init_j = h.batt_energy_max_j + 1.0;
        }
        let e = Model::new(&p, &veh, &P1, &[1.0; 5]).unwrap_err();
        assert!(
            matches!(&e, Error::Model { msg, .. } if msg.contains("outside")),
            "{e}"
        );
        let mut bad = REFERENCE_ENVELOPE;
        bad.r_neg = -1.0;
        let e = Model::new(&p, &Vehicle::simple_gt(), &Problem::P1(bad), &[1.0; 5]).unwrap_err();
        assert!(matches!(e, Error::Model { .. }), "{e}");
    }
}
