//! Units in which the conic program is posed (DESIGN.md, "Scaling"), so that Clarabel
//! sees O(1) data: v = 50·v̂, λ = λ̂/50, E = 50²·Ê, accelerations in 10 m/s², forces in
//! m·10 m/s², powers in m·10·50 W, storage energies in MJ, objective mean(λ̂).
//! With these units a force is power times lethargy in scaled units too: F̂ = P̂·λ̂.

/// Speed unit V0 [m/s].
pub(crate) const V0: f64 = 50.0;
/// Acceleration unit A0 [m/s²].
pub(crate) const A0: f64 = 10.0;
/// Storage-energy unit J0 [J].
pub(crate) const J0: f64 = 1.0e6;

/// Units that depend on the vehicle mass.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Units {
    /// Force unit F0 = m·A0 [N].
    pub f0: f64,
    /// Power unit P0 = m·A0·V0 [W].
    pub p0: f64,
}

impl Units {
    pub fn new(mass_kg: f64) -> Units {
        Units {
            f0: mass_kg * A0,
            p0: mass_kg * A0 * V0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_is_power_times_lethargy_in_scaled_units() {
        let u = Units::new(800.0);
        // P = 400 kW at λ = 1/80 s/m gives F = 5000 N.
        let (p, lam) = (400e3, 1.0 / 80.0);
        let f_hat = (p / u.p0) * (lam * V0);
        assert!((f_hat * u.f0 - p * lam).abs() < 1e-9);
    }
}
