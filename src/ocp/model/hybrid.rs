//! The F1 hybrid power unit (paper eqs. (41)–(62), DESIGN.md), all as forces (power ·
//! lethargy) in scaled units:
//! - fuel 0 ≤ F_f ≤ H_lhv·ṁ_f,max·λ; engine F_e = η_e·F_f − P_e0·λ; F_u = F_e + F_k;
//! - MGU-K |F_k| ≤ P_k,max·λ, F_k = F_k⁺ − F_k⁻ with F_k± ≥ 0;
//! - MGU-H −η_h·F_f ≤ F_h ≤ 0 (the paper's equality as a wastegate bound);
//! - the loss cones (58): F_kdc ≥ α_k·F_k²/λ + F_k, F_hdc ≥ α_h·F_h²/λ + F_h,
//!   F_i ≥ α_b·F_b²/λ + F_b with F_b = F_kdc + F_hdc + P_aux·λ (rotated cones);
//! - storage: E_b,k+1 = E_b,k − Δs·F_i,k, E_f,k+1 = E_f,k + Δs·F_f,k, E_f,0 = 0,
//!   E_b,0 = E_b,init, E_b,min ≤ E_b,k ≤ E_b,max, and per lap E_f,N ≤ E_f,target,
//!   E_b,N ≥ E_b,init + ΔE_b,target, Σ Δs·F_k⁺ ≤ E_deploy, Σ Δs·F_k⁻ ≤ E_recover.
//!
//! Variables per node: the battery energy after the node (Ê_b,k+1, a state: it is
//! bounded at every node), F̂_h, F̂_kdc, F̂_hdc, and the fuel and the MGU-K's deploy
//! and recovery in one of two forms ([`Accounting`]):
//! - per-node increments, the forces F̂_f, F̂_k⁺, F̂_k⁻ at the node, with the lap's fuel
//!   target and the MGU-K's per-lap limits one lap-wide row each (Σ Δs·F ≤ E): a node's
//!   rows touch only its own variables;
//! - cumulative states, the energies after the node (Ê_f,k+1, D̂_k+1, R̂_k+1; zero at
//!   the start), the forces their Euler steps and the limits bounds on the last state:
//!   every node is chained to the next.
//!
//! Increments take the LDL factor down by a quarter (Silverstone, 261 006 → 196 069
//! nonzeros at 5 m, 1 305 556 → 980 347 at 1 m) and the factorisations and solves by
//! 13–18 %. But Clarabel orders the KKT system with AMD and treats a row as dense only
//! above 15·√(KKT dimension) entries; below that a lap-wide row of n entries is ordered
//! like any other, which costs more than the factor saves once n reaches a few thousand
//! (a whole solve at 1 m: 2.8 → 3.7 s). So grids of up to [`INCREMENT_MAX_NODES`]
//! nodes use increments, finer ones the cumulative states (`cargo bench --bench ocp`
//! side by side: 10 and 5 m 10–12 % faster, 2 and 1 m unchanged).

use super::{Family, Model};
use crate::ocp::assembly::Assembly;
use crate::ocp::lin::Lin;
use crate::ocp::scaling::{Units, J0};
use crate::vehicle::{F1Hybrid, Targets};

/// Grids of up to this many nodes account fuel and MGU-K energy by per-node increments,
/// finer ones by cumulative states (see the module docs).
pub(crate) const INCREMENT_MAX_NODES: usize = 2000;

/// How the fuel and the MGU-K's deploy and recovery are carried over the lap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Accounting {
    /// The forces at each node; the lap's totals are lap-wide rows.
    Increments,
    /// The energies after each node; the forces are their Euler steps.
    Cumulative,
}

/// Field offsets of the hybrid power unit's variables within a node.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HybridIdx {
    pub eb: usize,
    /// Fuel: the force F̂_f at the node, or the energy Ê_f after it.
    pub ff: usize,
    /// MGU-K deploy: the force F̂_k⁺ at the node, or the energy D̂ after it.
    pub fkp: usize,
    /// MGU-K recovery: the force F̂_k⁻ at the node, or the energy R̂ after it.
    pub fkm: usize,
    pub fh: usize,
    pub fkdc: usize,
    pub fhdc: usize,
}

/// The hybrid power unit in scaled units (powers / P0, energies / J0) with the offsets
/// of its variables.
#[derive(Debug, Clone)]
pub(crate) struct HybridUnit {
    pub eta_e: f64,
    pub pe0: f64,
    pub pf_max: f64,
    pub eta_h: f64,
    pub pk_max: f64,
    pub alpha_k: f64,
    pub alpha_h: f64,
    pub alpha_b: f64,
    pub paux: f64,
    pub deploy: f64,
    pub recover: f64,
    pub eb_init: f64,
    pub eb_min: f64,
    pub eb_max: f64,
    pub ef_target: f64,
    pub eb_delta: f64,
    /// Ratings of the loss cones [W]: MGU-K, MGU-H, battery.
    pub rating_w: [f64; 3],
    pub accounting: Accounting,
    pub idx: HybridIdx,
}

impl HybridUnit {
    /// Scales the parameters; `field` hands out the node's next variable offset.
    pub fn new(
        p: &F1Hybrid,
        t: &Targets,
        units: &Units,
        accounting: Accounting,
        field: &mut impl FnMut() -> usize,
    ) -> HybridUnit {
        let pf = p.fuel_lhv_jpkg * p.fuel_flow_max_kgps;
        let rating_h = p.mguh_eff * pf;
        HybridUnit {
            eta_e: p.willans_eff,
            pe0: p.engine_drag_w / units.p0,
            pf_max: pf / units.p0,
            eta_h: p.mguh_eff,
            pk_max: p.mguk_power_max_w / units.p0,
            alpha_k: p.mguk_loss_coeff_pw * units.p0,
            alpha_h: p.mguh_loss_coeff_pw * units.p0,
            alpha_b: p.batt_loss_coeff_pw * units.p0,
            paux: p.aux_power_w / units.p0,
            deploy: p.mguk_deploy_max_j / J0,
            recover: p.mguk_recover_max_j / J0,
            eb_init: p.batt_energy_init_j / J0,
            eb_min: p.batt_energy_min_j / J0,
            eb_max: p.batt_energy_max_j / J0,
            ef_target: t.fuel_energy_j / J0,
            eb_delta: t.batt_delta_j / J0,
            rating_w: [
                p.mguk_power_max_w,
                rating_h.max(1.0),
                p.mguk_power_max_w + rating_h + p.aux_power_w,
            ],
            accounting,
            idx: HybridIdx {
                eb: field(),
                ff: field(),
                fkp: field(),
                fkm: field(),
                fh: field(),
                fkdc: field(),
                fhdc: field(),
            },
        }
    }
}

/// The hybrid unit's expressions over a model's variables.
#[derive(Clone, Copy)]
pub(crate) struct Hybrid<'a> {
    pub m: &'a Model,
    pub u: &'a HybridUnit,
}

impl Hybrid<'_> {
    /// Cumulative state j of a field whose state 0 is `at0`.
    fn state(&self, j: usize, field: usize, at0: f64) -> Lin {
        if j == 0 {
            Lin::cst(at0)
        } else {
            self.m.at(j - 1, field)
        }
    }

    fn increments(&self) -> bool {
        self.u.accounting == Accounting::Increments
    }

    /// A lap total Σ_k Δs·F̂_k (E_N) of a field as terms (column, coefficient) over the
    /// model's variables: the nodes' increments, or the last cumulative state.
    fn total_terms(&self, field: usize) -> Vec<(usize, f64)> {
        let (n, stride) = (self.m.lay.n, self.m.lay.stride);
        if self.increments() {
            let per = 1.0 / self.m.flow_coef();
            (0..n).map(|k| (k * stride + field, per)).collect()
        } else {
            vec![((n - 1) * stride + field, 1.0)]
        }
    }

    /// The lap's fuel energy Ê_f,N as terms (column, coefficient).
    pub fn fuel_terms(&self) -> Vec<(usize, f64)> {
        self.total_terms(self.u.idx.ff)
    }

    /// Fuel energy Ê_f at every state j = 0..=N (E_f,0 = 0), at x.
    pub fn ef_values(&self, x: &[f64]) -> Vec<f64> {
        let per = 1.0 / self.m.flow_coef();
        let mut acc = 0.0;
        std::iter::once(0.0)
            .chain((0..self.m.lay.n).map(|k| {
                acc += self.ff(k).eval(x) * per;
                acc
            }))
            .collect()
    }

    /// A force at node k: the field itself, or its cumulative state's Euler step.
    fn flow(&self, k: usize, field: usize) -> Lin {
        if self.increments() {
            self.m.at(k, field)
        } else {
            (self.state(k + 1, field, 0.0) - self.state(k, field, 0.0)) * self.m.flow_coef()
        }
    }

    /// Battery energy Ê_b at state j (E_b,0 = E_b,init).
    pub fn eb(&self, j: usize) -> Lin {
        self.state(j, self.u.idx.eb, self.u.eb_init)
    }

    /// F̂_f at node k.
    pub fn ff(&self, k: usize) -> Lin {
        self.flow(k, self.u.idx.ff)
    }

    /// F̂_i (battery internal) from the battery Euler step.
    pub fn fi(&self, k: usize) -> Lin {
        (self.eb(k) - self.eb(k + 1)) * self.m.flow_coef()
    }

    /// F̂_e = η_e·F̂_f − P̂_e0·λ̂.
    pub fn fe(&self, k: usize) -> Lin {
        self.ff(k) * self.u.eta_e - self.m.lam(k) * self.u.pe0
    }

    pub fn fkp(&self, k: usize) -> Lin {
        self.flow(k, self.u.idx.fkp)
    }

    pub fn fkm(&self, k: usize) -> Lin {
        self.flow(k, self.u.idx.fkm)
    }

    /// F̂_k = F̂_k⁺ − F̂_k⁻.
    pub fn fk(&self, k: usize) -> Lin {
        self.fkp(k) - self.fkm(k)
    }

    pub fn fh(&self, k: usize) -> Lin {
        self.m.at(k, self.u.idx.fh)
    }

    pub fn fkdc(&self, k: usize) -> Lin {
        self.m.at(k, self.u.idx.fkdc)
    }

    pub fn fhdc(&self, k: usize) -> Lin {
        self.m.at(k, self.u.idx.fhdc)
    }

    /// F̂_b = F̂_kdc + F̂_hdc + P̂_aux·λ̂.
    pub fn fb(&self, k: usize) -> Lin {
        self.fkdc(k) + self.fhdc(k) + self.m.lam(k) * self.u.paux
    }

    /// F̂_u = F̂_e + F̂_k.
    pub fn fu(&self, k: usize) -> Lin {
        self.fe(k) + self.fk(k)
    }

    /// The slacks of the three loss cones at node k, in F0 units: (F_y − F_x) − α·F_x²/λ
    /// for MGU-K, MGU-H and the battery, evaluated at x.
    pub fn loss_slacks(&self, k: usize, x: &[f64]) -> [f64; 3] {
        let u = self.u;
        let lam = self.m.lam(k).eval(x);
        let (fk, fh, fb) = (self.fk(k).eval(x), self.fh(k).eval(x), self.fb(k).eval(x));
        let (fkdc, fhdc, fi) = (
            self.fkdc(k).eval(x),
            self.fhdc(k).eval(x),
            self.fi(k).eval(x),
        );
        [
            (fkdc - fk) - u.alpha_k * fk * fk / lam,
            (fhdc - fh) - u.alpha_h * fh * fh / lam,
            (fi - fb) - u.alpha_b * fb * fb / lam,
        ]
    }

    /// Rows of node k.
    pub(super) fn node_rows(&self, asm: &mut Assembly<Family>, k: usize) {
        let u = self.u;
        let lam = self.m.lam(k);
        let (ff, fk, fh) = (self.ff(k), self.fk(k), self.fh(k));
        asm.le0(Family::FuelFlow, -ff);
        asm.le0(Family::FuelFlow, ff - lam * u.pf_max);
        asm.le0(Family::MgukSplit, -self.fkp(k));
        asm.le0(Family::MgukSplit, -self.fkm(k));
        asm.le0(Family::MgukPower, fk - lam * u.pk_max);
        asm.le0(Family::MgukPower, -fk - lam * u.pk_max);
        asm.le0(Family::MguhWastegate, fh);
        asm.le0(Family::MguhWastegate, -fh - ff * u.eta_h);
        let eb = self.eb(k + 1);
        asm.le0(Family::BatteryBounds, eb - u.eb_max);
        asm.le0(Family::BatteryBounds, -eb + u.eb_min);
        // (58): α·F² ≤ (F_dc − F)·λ, i.e. P_loss ≥ α·P² per node.
        let fb = self.fb(k);
        asm.rotated_soc3(
            Family::LossMguk,
            fk * u.alpha_k.sqrt(),
            self.fkdc(k) - fk,
            lam,
        );
        asm.rotated_soc3(
            Family::LossMguh,
            fh * u.alpha_h.sqrt(),
            self.fhdc(k) - fh,
            lam,
        );
        asm.rotated_soc3(
            Family::LossBattery,
            fb * u.alpha_b.sqrt(),
            self.fi(k) - fb,
            lam,
        );
    }

    /// The per-lap rows: the fuel and battery targets (their row indices are returned
    /// for the sensitivities) and the MGU-K energy limits.
    pub(super) fn lap_rows(&self, asm: &mut Assembly<Family>) -> (usize, usize) {
        let (u, n) = (self.u, self.m.lay.n);
        let fuel = asm.le0_terms(
            Family::FuelTarget,
            self.fuel_terms().into_iter(),
            -u.ef_target,
        );
        let batt = asm.le0(
            Family::BatteryTarget,
            -self.eb(n) + (u.eb_init + u.eb_delta),
        );
        asm.le0_terms(
            Family::MgukDeploy,
            self.total_terms(u.idx.fkp).into_iter(),
            -u.deploy,
        );
        asm.le0_terms(
            Family::MgukRecover,
            self.total_terms(u.idx.fkm).into_iter(),
            -u.recover,
        );
        (fuel, batt)
    }
}
