//! Problem 1's g-g envelope (paper Problem 1, grip scale κ of (65)):
//! a_p⁺ + a_p⁻ = a_p with a_p⁺ ≥ 0 ≥ a_p⁻, and the two half-ellipse cones
//! ‖(a_p⁺, r⁺·a_lat)‖ ≤ r⁺·a_lat,max and ‖(a_p⁻, r⁻·a_lat)‖ ≤ r⁻·a_lat,max with
//! a_lat,max = κ_k·(2c1·E + c2·v + c3). a_p⁺ is a variable, a_p⁻ substituted.
//!
//! With a combined radius ρ > 1 (the box ∩ ellipse of [`crate::envelope`]) the cones'
//! heads are ρ·r±·a_lat,max and the box of the pure limits is added: |a_lat| ≤ a_lat,max,
//! a_p⁺ ≤ r⁺·a_lat,max, −a_p⁻ ≤ r⁻·a_lat,max. Those are written as cones with a zero
//! second component, ‖(x, 0)‖ ≤ t, so that every row in which κ enters is a cone head
//! proportional to κ and the κ sensitivity reads them all alike.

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

    /// Cones per node: the two halves, and the box's three with a combined radius.
    pub fn cones_per_node(&self) -> usize {
        if self.env.is_paper_shape() {
            2
        } else {
            5
        }
    }

    /// Rows of node k; returns the local head rows of its cones (the κ sensitivity reads
    /// their duals).
    pub(super) fn rows(&self, m: &Model, asm: &mut Assembly<Family>, k: usize) -> Vec<usize> {
        let (amax, apos, aneg, alat) =
            (self.amax(m, k), self.apos(m, k), self.aneg(m, k), m.alat(k));
        let env = &self.env;
        let rho = env.rho;
        let mut heads = vec![
            asm.soc3(
                Family::Envelope,
                amax * (rho * env.r_pos),
                apos,
                alat * env.r_pos,
            ),
            asm.soc3(
                Family::Envelope,
                amax * (rho * env.r_neg),
                aneg,
                alat * env.r_neg,
            ),
        ];
        if !env.is_paper_shape() {
            let zero = Lin::cst(0.0);
            heads.push(asm.soc3(Family::Envelope, amax * env.r_pos, apos, zero));
            heads.push(asm.soc3(Family::Envelope, amax * env.r_neg, aneg, zero));
            heads.push(asm.soc3(Family::Envelope, amax, alat, zero));
        }
        asm.le0(Family::EnvelopeSplit, -apos);
        asm.le0(Family::EnvelopeSplit, aneg);
        heads
    }
}
