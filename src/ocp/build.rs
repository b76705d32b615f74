//! Assembly of the minimum-lap-time SOCP (DESIGN.md, "Physics ... and its
//! discretization") as sparse Clarabel data: the variable layout (node-major, lean:
//! every quantity an equality defines is substituted), the model's expressions in the
//! scaled units of `scaling.rs`, and the constraint rows tagged by family.
//!
//! Variables at node k (k = 0..N-1): λ̂, v̂, Ê_k (E_N ≡ E_0, the periodic lap), then
//! Problem 1's â_p⁺ and the power unit's own: the simple unit's F̂_u; the hybrid's
//! battery and fuel energy after the node (Ê_b,k+1, Ê_f,k+1; E_b,0 and E_f,0 are data),
//! the MGU-K energy deployed and recovered up to the node's end (D̂_k+1, R̂_k+1; D_0 =
//! R_0 = 0), F̂_h, F̂_kdc, F̂_hdc. Substituted: a_p from the kinetic-energy Euler step,
//! a_p⁻ = a_p − a_p⁺, F_brk = c_s·F_u − m·a_p, fuel and battery flows from the storage
//! Euler steps, F_k⁺ and F_k⁻ from the cumulative MGU-K energies (so the per-lap limits
//! Σ Δs·F_k± ≤ E are bounds on D_N, R_N, not dense rows), F_e, F_u, F_k = F_k⁺ − F_k⁻
//! and F_b. No equality rows remain.

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;

use super::lin::Lin;
use super::scaling::{Units, A0, J0, V0};
use super::Problem;
use crate::envelope::EnvelopeFault;
use crate::error::{Error, Result};
use crate::lap::GridProfile;
use crate::vehicle::{Powertrain, Vehicle, G};

/// The constraint families, as named in reports and infeasibility diagnoses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub(crate) enum Family {
    FuelTarget,
    BatteryTarget,
    MgukDeploy,
    MgukRecover,
    BatteryBounds,
    VMax,
    FuelFlow,
    MgukPower,
    PowerLimit,
    Envelope,
    EnvelopeSplit,
    Braking,
    MgukSplit,
    MguhWastegate,
    LossMguk,
    LossMguh,
    LossBattery,
    Lethargy,
    KineticEnergy,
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

/// A conic program for Clarabel: min qᵀx s.t. A·x + s = b, s ∈ K (rows: all
/// nonnegative rows first, then 3-dimensional second-order cones).
pub(crate) struct Program {
    pub a: CscMatrix<f64>,
    pub b: Vec<f64>,
    pub q: Vec<f64>,
    pub cones: Vec<SupportedConeT<f64>>,
    /// Family of every row.
    pub family: Vec<Family>,
    /// Rows of special meaning (final row indices).
    pub keys: KeyRows,
}

/// Rows whose duals the sensitivities read.
#[derive(Debug, Clone, Default)]
pub(crate) struct KeyRows {
    pub fuel_target: Option<usize>,
    pub batt_target: Option<usize>,
    /// Head rows (t) of every envelope cone.
    pub envelope_heads: Vec<usize>,
}

type Triplet = (u32, u32, f64);

/// Row-by-row collection of the constraint data.
struct Assembly {
    n_var: usize,
    nn: Vec<Triplet>,
    nn_b: Vec<f64>,
    nn_fam: Vec<Family>,
    soc: Vec<Triplet>,
    soc_b: Vec<f64>,
    soc_fam: Vec<Family>,
    /// Envelope head rows, local to the SOC block.
    env_heads: Vec<usize>,
}

impl Assembly {
    fn new(n_var: usize, n_nn: usize, n_soc: usize) -> Assembly {
        Assembly {
            n_var,
            nn: Vec::with_capacity(n_nn * 4),
            nn_b: Vec::with_capacity(n_nn),
            nn_fam: Vec::with_capacity(n_nn),
            soc: Vec::with_capacity(n_soc * 3 * 3),
            soc_b: Vec::with_capacity(n_soc * 3),
            soc_fam: Vec::with_capacity(n_soc * 3),
            env_heads: Vec::new(),
        }
    }

    /// e(x) ≤ 0 as a nonnegative row: s = −c − aᵀx ≥ 0. Returns the row index.
    fn le0(&mut self, fam: Family, e: Lin) -> usize {
        let r = self.nn_b.len();
        for (j, a) in e.terms() {
            self.nn.push((r as u32, j as u32, a));
        }
        self.nn_b.push(-e.c);
        self.nn_fam.push(fam);
        r
    }

    /// Σ a_j·x_j + c ≤ 0 with many terms.
    fn le0_dense(
        &mut self,
        fam: Family,
        terms: impl Iterator<Item = (usize, f64)>,
        c: f64,
    ) -> usize {
        let r = self.nn_b.len();
        for (j, a) in terms {
            self.nn.push((r as u32, j as u32, a));
        }
        self.nn_b.push(-c);
        self.nn_fam.push(fam);
        r
    }

    /// ‖(x1, x2)‖ ≤ t: s = (t, x1, x2) = b − A·x. Returns the local row of t.
    fn soc3(&mut self, fam: Family, t: Lin, x1: Lin, x2: Lin) -> usize {
        let r0 = self.soc_b.len();
        for (i, e) in [t, x1, x2].iter().enumerate() {
            let r = (r0 + i) as u32;
            for (j, a) in e.terms() {
                self.soc.push((r, j as u32, -a));
            }
            self.soc_b.push(e.c);
            self.soc_fam.push(fam);
        }
        r0
    }

    /// The rotated cone x² ≤ y·z (y, z ≥ 0) as ‖(2x, y − z)‖ ≤ y + z.
    fn rotated_soc3(&mut self, fam: Family, x: Lin, y: Lin, z: Lin) -> usize {
        self.soc3(fam, y + z, x * 2.0, y - z)
    }

    fn finish(self, q: Vec<f64>, mut keys: KeyRows) -> Program {
        let m_nn = self.nn_b.len();
        let m = m_nn + self.soc_b.len();
        let n = self.n_var;
        let nnz = self.nn.len() + self.soc.len();
        let all = || {
            self.nn
                .iter()
                .copied()
                .chain(self.soc.iter().map(|&(r, j, a)| (r + m_nn as u32, j, a)))
        };
        // Counting sort by column; rows were pushed in increasing order, so each
        // column's rows come out sorted.
        let mut colptr = vec![0usize; n + 1];
        for (_, j, _) in all() {
            colptr[j as usize + 1] += 1;
        }
        for j in 0..n {
            colptr[j + 1] += colptr[j];
        }
        let mut next = colptr.clone();
        let mut rowval = vec![0usize; nnz];
        let mut nzval = vec![0.0; nnz];
        for (r, j, a) in all() {
            let p = next[j as usize];
            rowval[p] = r as usize;
            nzval[p] = a;
            next[j as usize] += 1;
        }
        let mut b = self.nn_b;
        b.extend_from_slice(&self.soc_b);
        let mut family = self.nn_fam;
        family.extend_from_slice(&self.soc_fam);
        let mut cones = Vec::with_capacity(1 + self.soc_b.len() / 3);
        if m_nn > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(m_nn));
        }
        cones.extend((0..self.soc_b.len() / 3).map(|_| SupportedConeT::SecondOrderConeT(3)));
        keys.envelope_heads = self.env_heads.iter().map(|r| r + m_nn).collect();
        Program {
            a: CscMatrix::new(m, n, colptr, rowval, nzval),
            b,
            q,
            cones,
            family,
            keys,
        }
    }
}

/// Field offsets of the hybrid power unit's variables within a node.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HybridIdx {
    pub eb: usize,
    pub ef: usize,
    /// Cumulative MGU-K deploy energy after the node.
    pub dk: usize,
    /// Cumulative MGU-K recovered energy after the node.
    pub rk: usize,
    pub fh: usize,
    pub fkdc: usize,
    pub fhdc: usize,
}

/// Node-major variable layout: x[k·stride + field].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    pub n: usize,
    pub stride: usize,
    pub apos: Option<usize>,
    pub fu: Option<usize>,
    pub hy: Option<HybridIdx>,
}

const LAM: usize = 0;
const VEL: usize = 1;
const EKIN: usize = 2;

/// The hybrid power unit in scaled units (powers / P0, energies / J0).
#[derive(Debug, Clone)]
pub(crate) struct HybridData {
    pub eta_e: f64,
    pub pe0: f64,
    pub pf_max: f64,
    pub eta_h: f64,
    pub pk_max: f64,
    pub sqrt_alpha_k: f64,
    pub sqrt_alpha_h: f64,
    pub sqrt_alpha_b: f64,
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
}

/// The power unit in scaled units.
#[derive(Debug, Clone)]
pub(crate) enum Pu {
    Simple { pmax: f64, pmin: f64 },
    Hybrid(HybridData),
}

/// Everything the assembly and the evaluation of a solution need.
#[derive(Debug, Clone)]
pub(crate) struct Model {
    pub lay: Layout,
    pub units: Units,
    pub ds: f64,
    pub lap_length: f64,
    pub gamma: Vec<f64>,
    /// Drag per mass, affine in E: F_d/m = d1·E + d0.
    pub d1: Vec<f64>,
    pub d0: Vec<f64>,
    pub c_s: f64,
    pub pu: Pu,
    /// Problem 1's envelope and per-node grip scale κ_k.
    pub envelope: Option<(crate::envelope::Envelope, Vec<f64>)>,
    /// Problem 3's bound on Ê per node (None where unbounded).
    pub e_max: Vec<Option<f64>>,
}

/// What the program minimises.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Objective {
    /// Stage 1: mean(λ̂), i.e. the lap time.
    LapTime,
    /// Stage 2: the wasted energy, with mean(λ̂) ≤ bound.
    Waste { lap_objective_max: f64 },
}

impl Model {
    /// Checks the inputs and precomputes the scaled data. `kappa` is the per-node grip
    /// scale of Problem 1 (ignored by Problem 3).
    pub fn new(
        profile: &GridProfile,
        vehicle: &Vehicle,
        problem: &Problem,
        kappa: &[f64],
    ) -> Result<Model> {
        let n = profile.n();
        if n < 3 {
            return Err(Error::Usage(format!(
                "the grid needs at least 3 nodes, got {n}"
            )));
        }
        if !(profile.ds.is_finite() && profile.ds > 0.0) {
            return Err(Error::Usage(format!(
                "grid spacing must be > 0, got {}",
                profile.ds
            )));
        }
        for (name, v) in [
            ("gamma", &profile.gamma),
            ("slope", &profile.slope),
            ("v_max", &profile.v_max),
        ] {
            if v.len() != n {
                return Err(Error::Usage(format!(
                    "profile {name} has {} entries, expected {n}",
                    v.len()
                )));
            }
        }
        if let Some(k) = profile.gamma.iter().position(|g| !g.is_finite()) {
            return Err(Error::Usage(format!("curvature at node {k} is not finite")));
        }
        if let Some(k) = profile.slope.iter().position(|g| !g.is_finite()) {
            return Err(Error::Usage(format!("slope at node {k} is not finite")));
        }
        if kappa.len() != n {
            return Err(Error::Usage(format!(
                "grip profile has {} entries, expected {n}",
                kappa.len()
            )));
        }
        if let Some(k) = kappa.iter().position(|g| !(g.is_finite() && *g > 0.0)) {
            return Err(Error::Usage(format!(
                "grip scale kappa at node {k} must be > 0, got {}",
                kappa[k]
            )));
        }
        let c = &vehicle.chassis;
        let units = Units::new(c.mass_kg);
        let m = c.mass_kg;
        let d1 = profile
            .gamma
            .iter()
            .map(|g| 2.0 * (c.drag_c0_ns2pm2 + c.drag_c1_ns2pm * g.abs()) / m)
            .collect();
        let d0 = profile
            .slope
            .iter()
            .map(|t| G * t.sin() + c.roll_coeff * G * t.cos())
            .collect();
        let pu = match &vehicle.powertrain {
            Powertrain::Simple {
                power_max_w,
                power_min_w,
            } => Pu::Simple {
                pmax: power_max_w / units.p0,
                pmin: power_min_w / units.p0,
            },
            Powertrain::F1Hybrid(p) => {
                let t = vehicle.targets.as_ref().ok_or_else(|| {
                    Error::Usage(format!(
                        "vehicle {}: the f1-hybrid power unit needs [targets]",
                        vehicle.name
                    ))
                })?;
                if !(p.batt_energy_min_j <= p.batt_energy_init_j
                    && p.batt_energy_init_j <= p.batt_energy_max_j)
                {
                    return Err(Error::Usage(format!(
                        "vehicle {}: battery energy {} J at the start lies outside [{}, {}] J",
                        vehicle.name,
                        p.batt_energy_init_j,
                        p.batt_energy_min_j,
                        p.batt_energy_max_j
                    )));
                }
                let pf = p.fuel_lhv_jpkg * p.fuel_flow_max_kgps;
                let ak = p.mguk_loss_coeff_pw * units.p0;
                let ah = p.mguh_loss_coeff_pw * units.p0;
                let ab = p.batt_loss_coeff_pw * units.p0;
                let rating_h = p.mguh_eff * pf;
                Pu::Hybrid(HybridData {
                    eta_e: p.willans_eff,
                    pe0: p.engine_drag_w / units.p0,
                    pf_max: pf / units.p0,
                    eta_h: p.mguh_eff,
                    pk_max: p.mguk_power_max_w / units.p0,
                    sqrt_alpha_k: ak.sqrt(),
                    sqrt_alpha_h: ah.sqrt(),
                    sqrt_alpha_b: ab.sqrt(),
                    alpha_k: ak,
                    alpha_h: ah,
                    alpha_b: ab,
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
                })
            }
        };
        let (envelope, e_max) = match problem {
            Problem::P1(env) => {
                match env.fault() {
                    None => {}
                    Some(EnvelopeFault::NotFinite(name)) => {
                        return Err(Error::Usage(format!("envelope {name} is not finite")));
                    }
                    Some(EnvelopeFault::NotPositive(..)) => {
                        return Err(Error::Usage("envelope r_pos and r_neg must be > 0".into()));
                    }
                }
                (Some((*env, kappa.to_vec())), vec![None; n])
            }
            Problem::P3 => (
                None,
                profile
                    .v_max
                    .iter()
                    .map(|&vm| (vm.is_finite() && vm > 0.0).then(|| 0.5 * vm * vm / (V0 * V0)))
                    .collect(),
            ),
        };
        let mut stride = 3;
        let mut field = || {
            stride += 1;
            stride - 1
        };
        let apos = envelope.is_some().then(&mut field);
        let (fu, hy) = match pu {
            Pu::Simple { .. } => (Some(field()), None),
            Pu::Hybrid(_) => (
                None,
                Some(HybridIdx {
                    eb: field(),
                    ef: field(),
                    dk: field(),
                    rk: field(),
                    fh: field(),
                    fkdc: field(),
                    fhdc: field(),
                }),
            ),
        };
        Ok(Model {
            lay: Layout {
                n,
                stride,
                apos,
                fu,
                hy,
            },
            units,
            ds: profile.ds,
            lap_length: profile.lap_length(),
            gamma: profile.gamma.clone(),
            d1,
            d0,
            c_s: c.wheel_slip_coeff,
            pu,
            envelope,
            e_max,
        })
    }

    pub fn n_var(&self) -> usize {
        self.lay.n * self.lay.stride
    }

    fn at(&self, k: usize, field: usize) -> Lin {
        Lin::var(k * self.lay.stride + field)
    }

    pub fn lam(&self, k: usize) -> Lin {
        self.at(k, LAM)
    }

    pub fn v(&self, k: usize) -> Lin {
        self.at(k, VEL)
    }

    /// Ê at state k (k = N is state 0: periodic lap).
    pub fn e(&self, k: usize) -> Lin {
        self.at(k % self.lay.n, EKIN)
    }

    /// â_p,k from the Euler step of the kinetic energy: (E_{k+1} − E_k)/Δs + F_d,k/m.
    pub fn ap(&self, k: usize) -> Lin {
        let diff = V0 * V0 / (A0 * self.ds);
        (self.e(k + 1) - self.e(k)) * diff
            + self.e(k) * (self.d1[k] * V0 * V0 / A0)
            + self.d0[k] / A0
    }

    pub fn apos(&self, k: usize) -> Option<Lin> {
        self.lay.apos.map(|f| self.at(k, f))
    }

    pub fn aneg(&self, k: usize) -> Option<Lin> {
        self.apos(k).map(|p| self.ap(k) - p)
    }

    /// â_lat = 2·E·γ / A0.
    pub fn alat(&self, k: usize) -> Lin {
        self.e(k) * (2.0 * self.gamma[k] * V0 * V0 / A0)
    }

    /// κ_k·(2c1·E + c2·v + c3) / A0.
    pub fn amax(&self, k: usize) -> Option<Lin> {
        self.envelope.as_ref().map(|(env, kap)| {
            (self.e(k) * (2.0 * env.c1 * V0 * V0) + self.v(k) * (env.c2 * V0) + env.c3)
                * (kap[k] / A0)
        })
    }

    /// F̂_u, the power-unit force at the wheels before c_s.
    pub fn fu(&self, k: usize) -> Lin {
        match (&self.pu, self.lay.fu) {
            (Pu::Hybrid(_), _) => self.fe(k) + self.fk(k),
            (_, Some(f)) => self.at(k, f),
            (_, None) => unreachable!("simple power unit has F_u"),
        }
    }

    /// F̂_brk = c_s·F̂_u − â_p (F0 = m·A0).
    pub fn fbrk(&self, k: usize) -> Lin {
        self.fu(k) * self.c_s - self.ap(k)
    }

    fn hy(&self) -> (&HybridData, HybridIdx) {
        match (&self.pu, self.lay.hy) {
            (Pu::Hybrid(h), Some(i)) => (h, i),
            _ => unreachable!("hybrid expression on a simple power unit"),
        }
    }

    /// Fuel energy Ê_f at state j (E_f,0 = 0).
    pub fn ef(&self, j: usize) -> Lin {
        self.cumulative(j, self.hy().1.ef)
    }

    /// Battery energy Ê_b at state j (E_b,0 = E_b,init).
    pub fn eb(&self, j: usize) -> Lin {
        let (h, i) = self.hy();
        if j == 0 {
            Lin::cst(h.eb_init)
        } else {
            self.at(j - 1, i.eb)
        }
    }

    /// Energy per Δs in MJ as a force in F0 units.
    fn flow_coef(&self) -> f64 {
        J0 / (self.ds * self.units.f0)
    }

    pub fn ff(&self, k: usize) -> Lin {
        (self.ef(k + 1) - self.ef(k)) * self.flow_coef()
    }

    pub fn fi(&self, k: usize) -> Lin {
        (self.eb(k) - self.eb(k + 1)) * self.flow_coef()
    }

    pub fn fe(&self, k: usize) -> Lin {
        let (h, _) = self.hy();
        self.ff(k) * h.eta_e - self.lam(k) * h.pe0
    }

    /// Cumulative state j of a hybrid field whose state 0 is 0.
    fn cumulative(&self, j: usize, field: usize) -> Lin {
        if j == 0 {
            Lin::cst(0.0)
        } else {
            self.at(j - 1, field)
        }
    }

    /// MGU-K deployed energy after j nodes [MJ].
    pub fn dk(&self, j: usize) -> Lin {
        self.cumulative(j, self.hy().1.dk)
    }

    /// MGU-K recovered energy after j nodes [MJ].
    pub fn rk(&self, j: usize) -> Lin {
        self.cumulative(j, self.hy().1.rk)
    }

    pub fn fkp(&self, k: usize) -> Lin {
        (self.dk(k + 1) - self.dk(k)) * self.flow_coef()
    }

    pub fn fkm(&self, k: usize) -> Lin {
        (self.rk(k + 1) - self.rk(k)) * self.flow_coef()
    }

    pub fn fk(&self, k: usize) -> Lin {
        self.fkp(k) - self.fkm(k)
    }

    pub fn fh(&self, k: usize) -> Lin {
        self.at(k, self.hy().1.fh)
    }

    pub fn fkdc(&self, k: usize) -> Lin {
        self.at(k, self.hy().1.fkdc)
    }

    pub fn fhdc(&self, k: usize) -> Lin {
        self.at(k, self.hy().1.fhdc)
    }

    pub fn fb(&self, k: usize) -> Lin {
        let (h, _) = self.hy();
        self.fkdc(k) + self.fhdc(k) + self.lam(k) * h.paux
    }

    /// The wasted energy of node k as a force (F0 units): fuel, brakes and losses.
    pub fn waste(&self, k: usize) -> Lin {
        match self.pu {
            Pu::Simple { .. } => self.fbrk(k),
            Pu::Hybrid(_) => {
                self.ff(k)
                    + self.fbrk(k)
                    + (self.fkdc(k) - self.fk(k))
                    + (self.fhdc(k) - self.fh(k))
                    + (self.fi(k) - self.fb(k))
            }
        }
    }

    /// Assembles the conic program.
    pub fn build(&self, objective: Objective) -> Program {
        let n = self.lay.n;
        let n_var = self.n_var();
        let per_node_soc = 2
            + if self.envelope.is_some() { 2 } else { 0 }
            + if self.lay.hy.is_some() { 3 } else { 0 };
        let mut asm = Assembly::new(n_var, 14 * n, per_node_soc * n);
        let mut keys = KeyRows::default();
        for k in 0..n {
            let (lam, v, e) = (self.lam(k), self.v(k), self.e(k));
            asm.soc3(Family::Lethargy, lam + v, Lin::cst(2.0), lam - v);
            asm.soc3(Family::KineticEnergy, e * 2.0 + 1.0, v * 2.0, e * 2.0 - 1.0);
            if let (Some((env, _)), Some(amax), Some(apos), Some(aneg)) =
                (&self.envelope, self.amax(k), self.apos(k), self.aneg(k))
            {
                let alat = self.alat(k);
                let h = asm.soc3(Family::Envelope, amax * env.r_pos, apos, alat * env.r_pos);
                asm.env_heads.push(h);
                let h = asm.soc3(Family::Envelope, amax * env.r_neg, aneg, alat * env.r_neg);
                asm.env_heads.push(h);
                asm.le0(Family::EnvelopeSplit, -apos);
                asm.le0(Family::EnvelopeSplit, aneg);
            }
            if let Some(em) = self.e_max[k] {
                asm.le0(Family::VMax, e - em);
            }
            asm.le0(Family::Braking, -self.fbrk(k));
            match &self.pu {
                Pu::Simple { pmax, pmin } => {
                    let fu = self.fu(k);
                    asm.le0(Family::PowerLimit, fu - lam * *pmax);
                    asm.le0(Family::PowerLimit, lam * *pmin - fu);
                }
                Pu::Hybrid(h) => {
                    let ff = self.ff(k);
                    let fk = self.fk(k);
                    let fh = self.fh(k);
                    asm.le0(Family::FuelFlow, -ff);
                    asm.le0(Family::FuelFlow, ff - lam * h.pf_max);
                    asm.le0(Family::MgukSplit, -self.fkp(k));
                    asm.le0(Family::MgukSplit, -self.fkm(k));
                    asm.le0(Family::MgukPower, fk - lam * h.pk_max);
                    asm.le0(Family::MgukPower, -fk - lam * h.pk_max);
                    asm.le0(Family::MguhWastegate, fh);
                    asm.le0(Family::MguhWastegate, -fh - ff * h.eta_h);
                    let eb = self.eb(k + 1);
                    asm.le0(Family::BatteryBounds, eb - h.eb_max);
                    asm.le0(Family::BatteryBounds, -eb + h.eb_min);
                    // Loss cones α·F² ≤ (F_dc − F)·λ, i.e. P_loss ≥ α·P² per node.
                    let fb = self.fb(k);
                    asm.rotated_soc3(
                        Family::LossMguk,
                        fk * h.sqrt_alpha_k,
                        self.fkdc(k) - fk,
                        lam,
                    );
                    asm.rotated_soc3(
                        Family::LossMguh,
                        fh * h.sqrt_alpha_h,
                        self.fhdc(k) - fh,
                        lam,
                    );
                    asm.rotated_soc3(
                        Family::LossBattery,
                        fb * h.sqrt_alpha_b,
                        self.fi(k) - fb,
                        lam,
                    );
                }
            }
        }
        if let Pu::Hybrid(h) = &self.pu {
            keys.fuel_target = Some(asm.le0(Family::FuelTarget, self.ef(n) - h.ef_target));
            keys.batt_target = Some(asm.le0(
                Family::BatteryTarget,
                -self.eb(n) + (h.eb_init + h.eb_delta),
            ));
            asm.le0(Family::MgukDeploy, self.dk(n) - h.deploy);
            asm.le0(Family::MgukRecover, self.rk(n) - h.recover);
        }
        let mut q = vec![0.0; n_var];
        let inv_n = 1.0 / n as f64;
        let st = self.lay.stride;
        match objective {
            Objective::LapTime => {
                for k in 0..n {
                    q[k * st + LAM] = inv_n;
                }
            }
            Objective::Waste { lap_objective_max } => {
                asm.le0_dense(
                    Family::LapTime,
                    (0..n).map(|k| (k * st + LAM, inv_n)),
                    -lap_objective_max,
                );
                for k in 0..n {
                    for (j, a) in self.waste(k).terms() {
                        q[j] += a * inv_n;
                    }
                }
            }
        }
        asm.finish(q, keys)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::synth::REFERENCE_ENVELOPE;

    const P1: Problem = Problem::P1(REFERENCE_ENVELOPE);

    fn profile(n: usize) -> GridProfile {
        GridProfile {
            ds: 5.0,
            s_m: (0..n).map(|k| 5.0 * k as f64).collect(),
            gamma: (0..n).map(|k| 0.01 * (k as f64).sin()).collect(),
            slope: vec![0.0; n],
            v_max: vec![f64::INFINITY; n],
        }
    }

    #[test]
    fn layout_is_lean() {
        let p = profile(10);
        let k = vec![1.0; 10];
        let m = Model::new(&p, &Vehicle::simple_gt(), &P1, &k).unwrap();
        assert_eq!(m.lay.stride, 5);
        let prog = m.build(Objective::LapTime);
        // 4 SOCs and 5 nonnegative rows per node.
        assert_eq!(prog.b.len(), 10 * (4 * 3 + 5));
        let m = Model::new(&p, &Vehicle::f1_hybrid(), &P1, &k).unwrap();
        assert_eq!(m.lay.stride, 11);
        let m = Model::new(&p, &Vehicle::f1_hybrid(), &Problem::P3, &k).unwrap();
        assert_eq!(m.lay.stride, 10);
    }

    #[test]
    fn csc_columns_are_sorted_and_consistent() {
        let p = profile(7);
        let k = vec![1.0; 7];
        let m = Model::new(&p, &Vehicle::f1_hybrid(), &P1, &k).unwrap();
        let prog = m.build(Objective::Waste {
            lap_objective_max: 1.0,
        });
        let a = &prog.a;
        assert_eq!(a.colptr.len(), a.n + 1);
        for j in 0..a.n {
            let rows = &a.rowval[a.colptr[j]..a.colptr[j + 1]];
            assert!(rows.windows(2).all(|w| w[0] < w[1]), "column {j} unsorted");
            assert!(rows.iter().all(|&r| r < a.m));
        }
        assert_eq!(prog.family.len(), a.m);
        assert_eq!(prog.b.len(), a.m);
        let dims: usize = prog
            .cones
            .iter()
            .map(|c| match c {
                SupportedConeT::NonnegativeConeT(d) | SupportedConeT::SecondOrderConeT(d) => *d,
                _ => 0,
            })
            .sum();
        assert_eq!(dims, a.m);
    }

    #[test]
    fn euler_step_recovers_acceleration() {
        // x with E_k = 1, E_{k+1} = 1.02 (scaled) on a straight flat grid: â_p = Δ·V0²/(A0·Δs) + drag.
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
