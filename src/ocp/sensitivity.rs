//! Lap-time sensitivities from the duals of the first (lap-time) stage, by the envelope
//! theorem on the Lagrangian L = qᵀx − zᵀ(b − A·x) of the scaled program
//! (objective mean(λ̂) = T·V0/S):
//! - a target row with right-hand side b: dobj/db = −z;
//! - grip κ multiplies every envelope cone head t (= r·κ·(2c1·E + c2·v + c3)), so
//!   dobj/dκ = −Σ z_t·∂s_t/∂κ = −Σ z_t·s_t/κ over the cone heads.
//!
//! Then dT/dθ = (S/V0)·dobj/dθ.

use super::build::{Model, Program};
use super::result::Sensitivity;
use super::scaling::V0;
use super::solve::Solved;

/// Sensitivities of the lap time at the stage-1 optimum `sol` of `prog`.
pub(crate) fn from_duals(model: &Model, prog: &Program, sol: &Solved, kappa: f64) -> Sensitivity {
    let to_t = model.lap_length / V0;
    // Fuel row: Ê_f,N − target/J0 ≤ 0, b = target [MJ].
    let fuel = prog.keys.fuel_target.map(|r| -sol.z[r] * to_t);
    // Battery row: (E_b,init + ΔE_b)/J0 − Ê_b,N ≤ 0, b = −(init + Δ) [MJ].
    let batt = prog.keys.batt_target.map(|r| sol.z[r] * to_t);
    let kap = (!prog.keys.envelope_heads.is_empty()).then(|| {
        let s: f64 = prog
            .keys
            .envelope_heads
            .iter()
            .map(|&r| sol.z[r] * sol.s[r])
            .sum();
        -s / kappa * to_t
    });
    Sensitivity {
        fuel_target_s_per_mj: fuel,
        battery_target_s_per_mj: batt,
        kappa_s: kap,
    }
}
