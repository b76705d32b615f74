//! Longitudinal dynamics shared by both problems and both power units:
//! - (5) the lethargy cone λ·v ≥ 1 as ‖(2, λ − v)‖ ≤ λ + v (DESIGN.md: the printed (5)
//!   lacks the constant);
//! - (13) the kinetic-energy cone E ≥ v²/2 as ‖(2v, 2E − 1)‖ ≤ 2E + 1 (scaled);
//! - (10) the Euler step E_{k+1} = E_k + Δs·(F_p − F_d)/m with E_N = E_0 (11), written
//!   as the substitution a_p,k = (E_{k+1} − E_k)/Δs + F_d,k/m, drag
//!   F_d = (c_d0 + c_d1·|γ|)·2E + m·g·sin θ + c_roll·m·g·cos θ;
//! - F_brk = c_s·F_u − m·a_p ≥ 0.

use super::{Family, Model};
use crate::ocp::assembly::Assembly;
use crate::ocp::lin::Lin;
use crate::ocp::scaling::{A0, V0};

impl Model {
    /// â_p,k from the Euler step (10) of the kinetic energy: (E_{k+1} − E_k)/Δs + F_d,k/m.
    pub fn ap(&self, k: usize) -> Lin {
        let diff = V0 * V0 / (A0 * self.ds);
        (self.e(k + 1) - self.e(k)) * diff
            + self.e(k) * (self.d1[k] * V0 * V0 / A0)
            + self.d0[k] / A0
    }

    /// â_lat = 2·E·γ / A0.
    pub fn alat(&self, k: usize) -> Lin {
        self.e(k) * (2.0 * self.gamma[k] * V0 * V0 / A0)
    }

    /// F̂_brk = c_s·F̂_u − â_p (F0 = m·A0).
    pub fn fbrk(&self, k: usize) -> Lin {
        self.fu(k) * self.c_s - self.ap(k)
    }

    /// Rows of node k: cones (5) and (13), F_brk ≥ 0.
    pub(super) fn dynamics_rows(&self, asm: &mut Assembly<Family>, k: usize) {
        let (lam, v, e) = (self.lam(k), self.v(k), self.e(k));
        asm.soc3(Family::Lethargy, lam + v, Lin::cst(2.0), lam - v);
        asm.soc3(Family::KineticEnergy, e * 2.0 + 1.0, v * 2.0, e * 2.0 - 1.0);
        asm.le0(Family::Braking, -self.fbrk(k));
    }
}

#[cfg(test)]
mod tests {
    use super::super::{tests::profile, Model, EKIN};
    use crate::ocp::scaling::{A0, V0};
    use crate::ocp::Problem;
    use crate::vehicle::Vehicle;

    #[test]
    fn euler_step_recovers_acceleration() {
        // E_k = 1, E_{k+1} = 1.02 (scaled) on a straight flat grid: â_p = Δ·V0²/(A0·Δs) + drag.
        let mut p = profile(4);
        p.gamma = vec![0.0; 4];
        let k = vec![1.0; 4];
        let veh = Vehicle::simple_gt();
        let m = Model::new(&p, &veh, &Problem::P3, &k).unwrap();
        let mut x = vec![0.0; m.n_var()];
        x[EKIN] = 1.0;
        x[m.lay.stride + EKIN] = 1.02;
        let a = m.ap(0).eval(&x) * A0;
        let e = 1.0 * V0 * V0;
        let drag = veh.drag_force((2.0 * e).sqrt(), 0.0, 0.0) / veh.chassis.mass_kg;
        assert!((a - (0.02 * V0 * V0 / 5.0 + drag)).abs() < 1e-9, "{a}");
    }
}
