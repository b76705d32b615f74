//! Lap-time sensitivities from the duals of the first stage, by the envelope theorem on
//! the Lagrangian L = qᵀx − zᵀ(b − A·x) of the scaled program, whose objective is
//! mean(λ̂) + ε·W (mean(λ̂) = T·V0/S, W the wasted energy in MJ):
//! - a target row with right-hand side b: d(objective)/db = −z;
//! - grip κ multiplies every envelope cone head t (= r·κ·(2c1·E + c2·v + c3)), so
//!   d(objective)/dκ = −Σ z_t·∂s_t/∂κ = −Σ z_t·s_t/κ over the cone heads.
//!
//! Then dT/dθ = (S/V0)·(d(objective)/dθ − ε·dW/dθ). W holds the fuel burnt, E_f,N,
//! which equals the fuel target where that binds: dW/db_fuel = 1 + (the change of the
//! brake and loss energies), and the 1 is taken out exactly; the rest, (S/V0)·ε times
//! the change of the other wasted energies per MJ, is left in. The battery target and κ
//! are left as the duals give them (their bias is (S/V0)·ε·dW/dθ likewise). Measured
//! against central finite differences: within 0.14 % (`tests/ocp_sensitivity.rs`).
//!
//! Where the fuel target does not bind, that bias is not small: charging the battery
//! then burns fuel, which the waste term prices at ε per MJ and which costs no lap time,
//! so the battery dual reads (S/V0)·ε·dW/dΔE_b ≈ 2 ms/MJ (dW/dΔE_b ≈ 1.9 on Silverstone)
//! where T* is flat, outside the subgradient of T*. There the battery and κ
//! sensitivities are taken from a second solve of the lap time alone (ε = 0, the same
//! program with q changed): the duals of a convex program lie in the subdifferential of
//! its optimal value in the right-hand side, so they bound T*'s own differences
//! ([`super::complete`]).

use super::model::{Built, Model};
use super::result::{NodeValues, Sensitivity};
use super::scaling::{J0, V0};
use super::solve::Solved;

/// Sensitivities of the lap time at the stage-1 optimum `sol` of `built`, whose
/// objective had waste weight `eps`; `nv` is that optimum evaluated.
pub(crate) fn from_duals(
    model: &Model,
    built: &Built,
    sol: &Solved,
    nv: &NodeValues,
    kappa: f64,
    eps: f64,
) -> Sensitivity {
    let to_t = model.lap_length / V0;
    let keys = &built.keys;
    // Fuel row: Ê_f,N − target/J0 ≤ 0, b = target [MJ].
    let binding = fuel_binds(model, nv);
    let fuel = keys.fuel_target.map(|r| {
        let z = sol.z[r] + if binding { eps } else { 0.0 };
        -z * to_t
    });
    // Battery row: (E_b,init + ΔE_b)/J0 − Ê_b,N ≤ 0, b = −(init + Δ) [MJ].
    let batt = keys.batt_target.map(|r| sol.z[r] * to_t);
    let kap = (!keys.envelope_heads.is_empty()).then(|| {
        let s: f64 = keys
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
        lap_time_alone: false,
    }
}

/// Whether the fuel target row binds at the optimum `nv` (E_f,N within 1e-6 of the
/// target); false without a hybrid power unit.
pub(crate) fn fuel_binds(model: &Model, nv: &NodeValues) -> bool {
    match (model.hybrid(), &nv.ef_j) {
        (Some(h), Some(ef)) => ef[model.lay.n] >= h.u.ef_target * J0 * (1.0 - 1e-6),
        _ => false,
    }
}
