//! Problem 1's g-g envelope (paper Problem 1, grip scale κ of (65)):
//! a_p⁺ + a_p⁻ = a_p with a_p⁺ ≥ 0 ≥ a_p⁻, and the two half-ellipse cones
//! ‖(a_p⁺, r⁺·a_lat)‖ ≤ r⁺·a_lat,max and ‖(a_p⁻, r⁻·a_lat)‖ ≤ r⁻·a_lat,max with
//! a_lat,max = κ_k·(2c1·E + c2·v + c3). a_p⁺ is a variable, a_p⁻ substituted.

use super::{Family, Model};
use crate::envelope::Envelope;
use crate::ocp::assembly::Assembly;
use crate::ocp::lin::Lin;
use crate::ocp::scaling::{A0, V0};

/// The envelope of Problem 1 with its per-node grip scale and the â_p⁺ field.
#[derive(Debug, Clone)]
pub(crate) struct EnvelopeData {
    pub env: Envelope,
    /// κ_k.
    pub kappa: Vec<f64>,
    /// Field offset of â_p⁺ within a node.
    pub apos: usize,
}

impl EnvelopeData {
    pub fn apos(&self, m: &Model, k: usize) -> Lin {
        m.at(k, self.apos)
    }

    /// â_p⁻ = â_p − â_p⁺.
    pub fn aneg(&self, m: &Model, k: usize) -> Lin {
        m.ap(k) - self.apos(m, k)
    }

    /// κ_k·(2c1·E + c2·v + c3) / A0.
    pub fn amax(&self, m: &Model, k: usize) -> Lin {
        let env = &self.env;
        (m.e(k) * (2.0 * env.c1 * V0 * V0) + m.v(k) * (env.c2 * V0) + env.c3) * (self.kappa[k] / A0)
    }

    /// Rows of node k; returns the local head rows of its two cones (the κ sensitivity
    /// reads their duals).
    pub(super) fn rows(&self, m: &Model, asm: &mut Assembly<Family>, k: usize) -> [usize; 2] {
        let (amax, apos, aneg, alat) =
            (self.amax(m, k), self.apos(m, k), self.aneg(m, k), m.alat(k));
        let env = &self.env;
        let hp = asm.soc3(Family::Envelope, amax * env.r_pos, apos, alat * env.r_pos);
        let hn = asm.soc3(Family::Envelope, amax * env.r_neg, aneg, alat * env.r_neg);
        asm.le0(Family::EnvelopeSplit, -apos);
        asm.le0(Family::EnvelopeSplit, aneg);
        [hp, hn]
    }
}
