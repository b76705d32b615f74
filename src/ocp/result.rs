//! The solution of a minimum-lap-time problem in SI units (serde, the body of the
//! `solve` JSON), and its evaluation from the scaled solver vector: per-node states and
//! powers, the grip-limited nodes, and the tightness gap of every relaxation
//! (paper Fig. 11) and a_p⁺·a_p⁻ on grip-limited nodes (Fig. 12).

use serde::{Deserialize, Serialize};

use super::model::Model;
use super::scaling::{A0, J0, V0};
use super::ProblemKind;
use crate::envelope::Envelope;
use crate::vehicle::PowertrainKind;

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
    /// The battery and κ sensitivities come from the duals of a second solve of the lap
    /// time alone (ε = 0), run where the fuel target does not bind: there the one
    /// solve's waste term prices the fuel that charging the battery burns, which costs
    /// no lap time (`ocp/sensitivity.rs`).
    #[serde(default)]
    pub lap_time_alone: bool,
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
    /// Largest relaxation gap of the reported solution (of (5), (13) and the loss cones,
    /// each per node, DESIGN.md "Tightness").
    pub max_relaxation_gap: f64,
    /// Lap total of the loss cones' slack energy Σ Δs·(slack of each loss cone) [J] of
    /// the reported solution (0 for the simple power unit).
    pub relaxation_slack_j: f64,
    /// How the reported solution was reached: [`PATH_ONE_SOLVE`] or [`PATH_FALLBACK`].
    pub path: String,
}

/// [`SolverSummary::path`]: one solve of lap time + ε·wasted energy was tight.
pub const PATH_ONE_SOLVE: &str = "one solve";
/// [`SolverSummary::path`]: a loss cone was still slack after the one solve, and the
/// lexicographic fallback stage (minimum wasted energy at that lap time) ran.
pub const PATH_FALLBACK: &str = "one solve + lexicographic fallback";

/// One stage of the lexicographic solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageReport {
    /// 1 = minimum lap time + ε·wasted energy, 2 = the fallback: minimum wasted energy
    /// at that lap time.
    pub stage: u8,
    pub objective: String,
    /// ε of stage 1's objective mean(λ̂) + ε·W [per MJ] (0 in stage 2).
    pub waste_weight: f64,
    pub status: String,
    pub iterations: u32,
    pub build_time_s: f64,
    /// Wall-clock time of the successful attempt [s].
    pub solve_time_s: f64,
    pub lap_time_s: f64,
    /// Σ Δs·[F_f + F_brk + losses] (hybrid) or Σ Δs·F_brk (simple) [J].
    pub wasted_energy_j: f64,
    /// Σ Δs·(slack of each loss cone) [J].
    pub relaxation_slack_j: f64,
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
    /// Serialised "p1" or "p3".
    pub problem: ProblemKind,
    pub vehicle: String,
    /// Serialised "simple" or "f1-hybrid".
    pub powertrain: PowertrainKind,
    /// Σ Δs_eff·λ_k [s].
    pub lap_time_s: f64,
    /// The envelope of Problem 1 (before κ).
    pub envelope: Option<Envelope>,
    /// Uniform grip scale κ.
    pub kappa: f64,
    pub solver: SolverSummary,
    pub stages: Vec<StageReport>,
    /// Why the lexicographic fallback stage ran (empty: it did not): which loss cone
    /// was still slack after the one solve, and by how much.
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
    /// Warnings of the solve. A solve that cannot meet the tightness rule is an error,
    /// not a warning, so this is empty; the field stays for the JSON contract.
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
    /// Σ Δs·(slack of each loss cone) [J].
    pub slack_j: f64,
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
    let hybrid = model.hybrid();
    let (mut a_pos, mut a_neg) = (Vec::new(), Vec::new());
    let (mut mk, mut mh, mut fw, mut bw) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut wasted, mut slack) = (0.0, 0.0);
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
        if let Some(envd) = &model.envelope {
            let t = envd.amax(model, k).eval(x);
            let p = envd.apos(model, k).eval(x);
            let m = ap - p;
            let env = &envd.env;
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
        if let Some(h) = &hybrid {
            let fe = h.fe(k).eval(x);
            let fk = h.fk(k).eval(x);
            let fh = h.fh(k).eval(x);
            let ff = h.ff(k).eval(x);
            let fi = h.fi(k).eval(x);
            out.engine_w.push(fe / lam * p0);
            mk.push(fk / lam * p0);
            mh.push(fh / lam * p0);
            fw.push(ff / lam * p0);
            bw.push(fi / lam * p0);
            // Per node, (P_y − α·P_x² − P_x)/P_rated = slack/λ in P0 units.
            let sl = h.loss_slacks(k, x);
            let rating = h.u.rating_w;
            for ((worst, s), r) in loss.iter_mut().zip(sl).zip(rating) {
                *worst = worst.max((s / lam * p0 / r).abs());
                slack += s.max(0.0) * u.f0 * model.ds;
            }
        } else {
            out.engine_w.push(fu / lam * p0);
        }
    }
    if model.envelope.is_some() {
        out.a_pos = Some(a_pos);
        out.a_neg = Some(a_neg);
    }
    if let Some(h) = &hybrid {
        gaps.mguk_loss = Some(loss[0]);
        gaps.mguh_loss = Some(loss[1]);
        gaps.battery_loss = Some(loss[2]);
        out.mguk_w = Some(mk);
        out.mguh_w = Some(mh);
        out.fuel_w = Some(fw);
        out.battery_w = Some(bw);
        out.eb_j = Some((0..=n).map(|j| h.eb(j).eval(x) * J0).collect());
        out.ef_j = Some(h.ef_values(x).into_iter().map(|e| e * J0).collect());
    }
    out.gaps = gaps;
    out.wasted_j = wasted;
    out.slack_j = slack;
    out
}

/// Largest loss-cone gap, relative to the component's rating, of a tight solution.
pub const LOSS_GAP_TOL: f64 = 1e-6;
/// Largest lap total of loss-cone slack energy of a tight solution, where the per-node
/// gaps exceed [`LOSS_GAP_TOL`] (the solver's accuracy on a fine grid) [J].
pub const SLACK_ENERGY_TOL_J: f64 = 1e3;

/// Why the loss cones of a solution are not tight by DESIGN.md's rule (every gap ≤
/// [`LOSS_GAP_TOL`] of its rating, or a lap total of slack energy ≤
/// [`SLACK_ENERGY_TOL_J`]); `None` when they are.
pub(crate) fn loss_cone_fault(nv: &NodeValues) -> Option<String> {
    let loss = nv.gaps.max_loss();
    (loss > LOSS_GAP_TOL && nv.slack_j > SLACK_ENERGY_TOL_J).then(|| {
        format!(
            "loss cone slack: largest gap {loss:.2e} of its rating (> {LOSS_GAP_TOL:.0e}) and {:.0} J of slack energy over the lap (> {SLACK_ENERGY_TOL_J:.0} J)",
            nv.slack_j
        )
    })
}
