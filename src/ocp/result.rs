//! The solution of a minimum-lap-time problem in SI units (serde, the body of the
//! `solve` JSON), and its evaluation from the scaled solver vector: per-node states and
//! powers, the grip-limited nodes, and the tightness gap of every relaxation
//! (paper Fig. 11) and a_p⁺·a_p⁻ on grip-limited nodes (Fig. 12).

use serde::{Deserialize, Serialize};

use super::build::{Model, Pu};
use super::scaling::{A0, J0, V0};
use crate::envelope::Envelope;

/// A node is grip-limited when an envelope cone (Problem 1) or the v_max bound
/// (Problem 3) has a relative slack below this.
pub(crate) const GRIP_LIMITED_TOL: f64 = 1e-5;

/// Largest gap of each relaxation over the nodes (DESIGN.md, "Tightness").
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RelaxationGaps {
    /// (5): max |λ·v − 1|.
    pub lethargy: f64,
    /// (13): max |E − v²/2| / E.
    pub kinetic_energy: f64,
    /// MGU-K loss cone: max (P_kdc − α_k·P_k² − P_k)/P_k,max.
    pub mguk_loss: Option<f64>,
    /// MGU-H loss cone, relative to η_h·H_lhv·ṁ_f,max.
    pub mguh_loss: Option<f64>,
    /// Battery loss cone, relative to the sum of the ratings plus P_aux.
    pub battery_loss: Option<f64>,
}

impl RelaxationGaps {
    /// Largest of all gaps.
    pub fn max(&self) -> f64 {
        [self.mguk_loss, self.mguh_loss, self.battery_loss]
            .iter()
            .flatten()
            .fold(self.lethargy.max(self.kinetic_energy), |a, b| a.max(*b))
    }

    /// Largest gap of the loss cones (0 for the simple power unit).
    pub fn max_loss(&self) -> f64 {
        [self.mguk_loss, self.mguh_loss, self.battery_loss]
            .iter()
            .flatten()
            .fold(0.0, |a, b| a.max(*b))
    }
}

/// Lap-time sensitivities from the duals of the first (lap-time) stage.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Sensitivity {
    /// dT/dE_f,target [s/MJ] (≤ 0; 0 when the fuel target does not bind).
    pub fuel_target_s_per_mj: Option<f64>,
    /// dT/dΔE_b,target [s/MJ] (≥ 0: asking for more charge costs time).
    pub battery_target_s_per_mj: Option<f64>,
    /// dT/dκ [s per unit κ] of a uniform grip scale (Problem 1).
    pub kappa_s: Option<f64>,
}

/// Solver outcome of the reported solution (CLI contract `solver`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolverSummary {
    /// Clarabel status of the stage whose solution is reported.
    pub status: String,
    /// Iterations of all stages.
    pub iterations: u32,
    /// Wall-clock solver time of all stages and attempts [s].
    pub solve_time_s: f64,
    /// Assembly time of all stages [s].
    pub build_time_s: f64,
    /// Largest relaxation gap of the reported solution.
    pub max_relaxation_gap: f64,
}

/// One stage of the lexicographic solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageReport {
    /// 1 = minimum lap time, 2 = minimum wasted energy at that lap time.
    pub stage: u8,
    pub objective: String,
    pub status: String,
    pub iterations: u32,
    pub build_time_s: f64,
    /// Wall-clock time of the successful attempt [s].
    pub solve_time_s: f64,
    pub lap_time_s: f64,
    /// Σ Δs·[F_f + F_brk + losses] (hybrid) or Σ Δs·F_brk (simple) [J].
    pub wasted_energy_j: f64,
    pub gaps: RelaxationGaps,
    /// KKT system: dimension, nonzeros, nonzeros of the LDLᵀ factor.
    pub kkt_dim: usize,
    pub kkt_nnz: usize,
    pub ldl_nnz: usize,
    /// Settings tried and their outcome.
    pub attempts: Vec<String>,
}

/// The solution of Problem 1 or 3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// "p1" or "p3".
    pub problem: String,
    pub vehicle: String,
    /// "simple" or "f1-hybrid".
    pub powertrain: String,
    /// Σ Δs_eff·λ_k [s].
    pub lap_time_s: f64,
    /// The envelope of Problem 1 (before κ).
    pub envelope: Option<Envelope>,
    /// Uniform grip scale κ.
    pub kappa: f64,
    pub solver: SolverSummary,
    pub stages: Vec<StageReport>,
    /// Why the second stage ran (empty: it did not).
    pub second_stage_trigger: Vec<String>,
    /// Gaps of the reported solution.
    pub gaps: RelaxationGaps,
    pub sensitivity: Sensitivity,
    pub n_nodes: usize,
    pub ds_m: f64,
    pub lap_length_m: f64,
    pub n_variables: usize,
    pub n_constraints: usize,
    pub grip_limited_count: usize,
    /// max |a_p⁺·a_p⁻| over grip-limited nodes [m²/s⁴] (Problem 1).
    pub ap_product_max_mps4: Option<f64>,
    pub warnings: Vec<String>,
    /// Node positions s_k [m], k = 0..N-1.
    pub s_m: Vec<f64>,
    pub v_mps: Vec<f64>,
    pub e_kin_m2ps2: Vec<f64>,
    pub lethargy_spm: Vec<f64>,
    pub a_lat_mps2: Vec<f64>,
    pub a_p_mps2: Vec<f64>,
    pub a_p_pos_mps2: Option<Vec<f64>>,
    pub a_p_neg_mps2: Option<Vec<f64>>,
    pub grip_limited: Vec<bool>,
    /// a_p⁺·a_p⁻ on grip-limited nodes, 0 elsewhere [m²/s⁴].
    pub ap_product_mps4: Option<Vec<f64>>,
    /// Engine power (simple unit: the power unit's power) [W].
    pub engine_power_w: Vec<f64>,
    /// Friction-brake power (dissipated, ≥ 0) [W].
    pub brake_power_w: Vec<f64>,
    pub mguk_power_w: Option<Vec<f64>>,
    pub mguh_power_w: Option<Vec<f64>>,
    pub fuel_power_w: Option<Vec<f64>>,
    /// Internal battery power (discharge > 0) [W].
    pub battery_power_w: Option<Vec<f64>>,
    /// Battery energy at the N+1 states s_0..s_N [J].
    pub batt_energy_j: Option<Vec<f64>>,
    /// Fuel energy used up to the N+1 states [J].
    pub fuel_energy_j: Option<Vec<f64>>,
}

/// Per-node values of a solution vector, in SI units.
#[derive(Debug, Clone, Default)]
pub(crate) struct NodeValues {
    pub v: Vec<f64>,
    pub e: Vec<f64>,
    pub lam: Vec<f64>,
    pub a_lat: Vec<f64>,
    pub a_p: Vec<f64>,
    pub a_pos: Option<Vec<f64>>,
    pub a_neg: Option<Vec<f64>>,
    pub grip_limited: Vec<bool>,
    pub pu_force: Vec<f64>,
    pub engine_w: Vec<f64>,
    pub brake_w: Vec<f64>,
    pub brake_force: Vec<f64>,
    pub mguk_w: Option<Vec<f64>>,
    pub mguh_w: Option<Vec<f64>>,
    pub fuel_w: Option<Vec<f64>>,
    pub battery_w: Option<Vec<f64>>,
    pub eb_j: Option<Vec<f64>>,
    pub ef_j: Option<Vec<f64>>,
    pub gaps: RelaxationGaps,
    pub wasted_j: f64,
}

fn soc_rel_slack(t: f64, x1: f64, x2: f64) -> f64 {
    (t - x1.hypot(x2)) / t.abs().max(1e-12)
}

/// Evaluates a scaled solution vector.
pub(crate) fn evaluate(model: &Model, x: &[f64]) -> NodeValues {
    let n = model.lay.n;
    let u = model.units;
    let p0 = u.p0;
    let mut out = NodeValues::default();
    let mut gaps = RelaxationGaps::default();
    let mut loss = [0.0f64; 3];
    let hybrid = matches!(model.pu, Pu::Hybrid(_));
    let (mut a_pos, mut a_neg) = (Vec::new(), Vec::new());
    let (mut mk, mut mh, mut fw, mut bw) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut wasted = 0.0;
    for k in 0..n {
        let lam = model.lam(k).eval(x);
        let v = model.v(k).eval(x);
        let e = model.e(k).eval(x);
        gaps.lethargy = gaps.lethargy.max((lam * v - 1.0).abs());
        gaps.kinetic_energy = gaps
            .kinetic_energy
            .max(((e - 0.5 * v * v) / e.abs().max(1e-12)).abs());
        out.v.push(v * V0);
        out.e.push(e * V0 * V0);
        out.lam.push(lam / V0);
        let alat = model.alat(k).eval(x);
        out.a_lat.push(alat * A0);
        let ap = model.ap(k).eval(x);
        out.a_p.push(ap * A0);
        let mut gl = false;
        if let (Some((env, _)), Some(amax), Some(apos)) =
            (&model.envelope, model.amax(k), model.apos(k))
        {
            let t = amax.eval(x);
            let p = apos.eval(x);
            let m = ap - p;
            let s_pos = soc_rel_slack(env.r_pos * t, p, env.r_pos * alat);
            let s_neg = soc_rel_slack(env.r_neg * t, m, env.r_neg * alat);
            gl = s_pos.min(s_neg) < GRIP_LIMITED_TOL;
            a_pos.push(p * A0);
            a_neg.push(m * A0);
        }
        if let Some(em) = model.e_max[k] {
            gl |= (em - e) / em < GRIP_LIMITED_TOL;
        }
        out.grip_limited.push(gl);
        let fu = model.fu(k).eval(x);
        let fbrk = model.fbrk(k).eval(x);
        out.pu_force.push(fu * u.f0);
        out.brake_force.push(fbrk * u.f0);
        out.brake_w.push(fbrk / lam * p0);
        wasted += model.waste(k).eval(x) * u.f0 * model.ds;
        if let Pu::Hybrid(h) = &model.pu {
            let fe = model.fe(k).eval(x);
            let fk = model.fk(k).eval(x);
            let fh = model.fh(k).eval(x);
            let ff = model.ff(k).eval(x);
            let fi = model.fi(k).eval(x);
            let fb = model.fb(k).eval(x);
            let fkdc = model.fkdc(k).eval(x);
            let fhdc = model.fhdc(k).eval(x);
            out.engine_w.push(fe / lam * p0);
            mk.push(fk / lam * p0);
            mh.push(fh / lam * p0);
            fw.push(ff / lam * p0);
            bw.push(fi / lam * p0);
            let g =
                |py: f64, px: f64, alpha: f64, rating: f64| (py - alpha * px * px) * p0 / rating;
            loss[0] = loss[0].max(g((fkdc - fk) / lam, fk / lam, h.alpha_k, h.rating_w[0]).abs());
            loss[1] = loss[1].max(g((fhdc - fh) / lam, fh / lam, h.alpha_h, h.rating_w[1]).abs());
            loss[2] = loss[2].max(g((fi - fb) / lam, fb / lam, h.alpha_b, h.rating_w[2]).abs());
        } else {
            out.engine_w.push(fu / lam * p0);
        }
    }
    if model.envelope.is_some() {
        out.a_pos = Some(a_pos);
        out.a_neg = Some(a_neg);
    }
    if hybrid {
        gaps.mguk_loss = Some(loss[0]);
        gaps.mguh_loss = Some(loss[1]);
        gaps.battery_loss = Some(loss[2]);
        out.mguk_w = Some(mk);
        out.mguh_w = Some(mh);
        out.fuel_w = Some(fw);
        out.battery_w = Some(bw);
        out.eb_j = Some((0..=n).map(|j| model.eb(j).eval(x) * J0).collect());
        out.ef_j = Some((0..=n).map(|j| model.ef(j).eval(x) * J0).collect());
    }
    out.gaps = gaps;
    out.wasted_j = wasted;
    out
}

/// Why a first-stage solution needs the lexicographic second stage (empty: it does not).
pub(crate) fn second_stage_triggers(model: &Model, nv: &NodeValues) -> Vec<String> {
    let mut why = Vec::new();
    // Force threshold: 1e-5 of the force unit m·10 m/s².
    let tol_f = 1e-5 * model.units.f0;
    let loss = nv.gaps.max_loss();
    if loss > 1e-6 {
        why.push(format!("slack loss cones (largest gap {loss:.2e})"));
    }
    let both = (0..model.lay.n)
        .filter(|&k| nv.brake_force[k] > tol_f && model.c_s * nv.pu_force[k] > tol_f)
        .count();
    if both > 0 {
        why.push(format!(
            "friction braking while the power unit drives at {both} nodes"
        ));
    }
    if let (Pu::Hybrid(h), Some(ef)) = (&model.pu, &nv.ef_j) {
        let used = ef[model.lay.n];
        let target = h.ef_target * J0;
        if used < target * (1.0 - 1e-6) {
            why.push(format!(
                "fuel budget not binding ({:.3} MJ of {:.3} MJ): surplus fuel may be burnt for nothing",
                used / J0,
                target / J0
            ));
        }
    }
    why
}
