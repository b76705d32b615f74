//! The simple power unit (40): P_min·λ ≤ F_u ≤ P_max·λ, F_u a variable of every node.

use super::{Family, Model};
use crate::ocp::assembly::Assembly;
use crate::ocp::scaling::Units;

/// The simple power unit in scaled units, with the offset of F̂_u within a node.
#[derive(Debug, Clone)]
pub(crate) struct SimpleUnit {
    pub pmax: f64,
    pub pmin: f64,
    /// Field offset of F̂_u.
    pub fu: usize,
}

impl SimpleUnit {
    pub fn new(power_max_w: f64, power_min_w: f64, units: &Units, fu: usize) -> SimpleUnit {
        SimpleUnit {
            pmax: power_max_w / units.p0,
            pmin: power_min_w / units.p0,
            fu,
        }
    }

    /// (40) at node k.
    pub(super) fn rows(&self, m: &Model, asm: &mut Assembly<Family>, k: usize) {
        let (fu, lam) = (m.at(k, self.fu), m.lam(k));
        asm.le0(Family::PowerLimit, fu - lam * self.pmax);
        asm.le0(Family::PowerLimit, lam * self.pmin - fu);
    }
}
