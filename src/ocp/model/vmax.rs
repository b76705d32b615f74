//! Problem 3 (paper Section IV-D): E_k ≤ v_max,k²/2 on the nodes where a v_max is given
//! (the grip-limited nodes of a measured lap); the other nodes are unbounded.

use super::{Family, Model};
use crate::ocp::assembly::Assembly;

impl Model {
    /// The v_max row of node k, if it has one.
    pub(super) fn vmax_rows(&self, asm: &mut Assembly<Family>, k: usize) {
        if let Some(em) = self.e_max[k] {
            asm.le0(Family::VMax, self.e(k) - em);
        }
    }
}
