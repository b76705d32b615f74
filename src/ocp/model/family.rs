//! The constraint families of the model: the label of every row, the name reports and
//! infeasibility diagnoses use, and the paper equation each encodes.

/// The constraint families, as named in reports and infeasibility diagnoses, each with
/// the paper equation it encodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub(crate) enum Family {
    /// E_f,N ≤ E_f,target (hybrid storage, (41)–(62)).
    FuelTarget,
    /// E_b,N ≥ E_b,init + ΔE_b,target ((41)–(62)).
    BatteryTarget,
    /// Σ Δs·F_k⁺ ≤ E_k,deploy,max ((41)–(62)).
    MgukDeploy,
    /// Σ Δs·F_k⁻ ≤ E_k,recover,max ((41)–(62)).
    MgukRecover,
    /// E_b,min ≤ E_b,k ≤ E_b,max ((41)–(62)).
    BatteryBounds,
    /// Problem 3: E_k ≤ v_max,k²/2.
    VMax,
    /// 0 ≤ F_f ≤ H_lhv·ṁ_f,max·λ ((41)–(62)).
    FuelFlow,
    /// |F_k| ≤ P_k,max·λ ((41)–(62)).
    MgukPower,
    /// (40): P_min·λ ≤ F_u ≤ P_max·λ.
    PowerLimit,
    /// Problem 1's half-ellipse cones, κ of (65).
    Envelope,
    /// Problem 1: a_p⁺ ≥ 0 ≥ a_p⁻.
    EnvelopeSplit,
    /// F_brk ≥ 0 with (10).
    Braking,
    /// F_k⁺, F_k⁻ ≥ 0 ((41)–(62)).
    MgukSplit,
    /// −η_h·F_f ≤ F_h ≤ 0 ((41)–(62), the wastegate bound).
    MguhWastegate,
    /// (58), MGU-K: F_kdc ≥ α_k·F_k²/λ + F_k.
    LossMguk,
    /// (58), MGU-H: F_hdc ≥ α_h·F_h²/λ + F_h.
    LossMguh,
    /// (58), battery: F_i ≥ α_b·F_b²/λ + F_b.
    LossBattery,
    /// (5): λ·v ≥ 1.
    Lethargy,
    /// (13): E ≥ v²/2.
    KineticEnergy,
    /// The fallback stage's mean(λ̂) ≤ bound.
    LapTime,
}

impl Family {
    pub fn name(self) -> &'static str {
        match self {
            Family::FuelTarget => "fuel energy target",
            Family::BatteryTarget => "battery energy target",
            Family::MgukDeploy => "MGU-K deploy limit",
            Family::MgukRecover => "MGU-K recover limit",
            Family::BatteryBounds => "battery energy bounds",
            Family::VMax => "v_max profile",
            Family::FuelFlow => "fuel flow limit",
            Family::MgukPower => "MGU-K power limit",
            Family::PowerLimit => "power-unit power limits",
            Family::Envelope => "g-g envelope",
            Family::EnvelopeSplit => "envelope split (a_p+ >= 0 >= a_p-)",
            Family::Braking => "brake force >= 0 (longitudinal dynamics)",
            Family::MgukSplit => "MGU-K deploy/recover split",
            Family::MguhWastegate => "MGU-H recovery bound",
            Family::LossMguk => "MGU-K loss cone",
            Family::LossMguh => "MGU-H loss cone",
            Family::LossBattery => "battery loss cone",
            Family::Lethargy => "lethargy cone (5)",
            Family::KineticEnergy => "kinetic-energy cone (13)",
            Family::LapTime => "lap-time bound (second stage)",
        }
    }

    /// Families that state a limit or a target a user sets (as opposed to the physics
    /// every lap obeys); an infeasibility is blamed on these first.
    pub fn is_limit(self) -> bool {
        matches!(
            self,
            Family::FuelTarget
                | Family::BatteryTarget
                | Family::MgukDeploy
                | Family::MgukRecover
                | Family::BatteryBounds
                | Family::VMax
                | Family::FuelFlow
                | Family::MgukPower
                | Family::PowerLimit
                | Family::Envelope
                | Family::LapTime
        )
    }
}
