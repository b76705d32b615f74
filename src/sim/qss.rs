//! Quasi-steady-state forward–backward speed profile on a distance grid, with the same
//! explicit-Euler discretization as the optimal-control problems (DESIGN.md):
//! E_{k+1} = E_k + Δs·(a_p,k − F_d,k/m), a_p,k bounded by the g-g envelope at
//! (v_k, a_lat,k = 2E_k·γ_k) and by the power limit P_k/(m·v_k). Used by the lap
//! simulator (fine grid, open ends) and as an independent check of the SOCP (periodic).

use crate::envelope::Envelope;
use crate::vehicle::{Vehicle, G};

/// How the speed profile starts and ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ends {
    /// A closed lap: the last state equals the first.
    Periodic,
    /// An open stretch from a given start speed to an end speed bound [m/s].
    Open { v_start: f64, v_end: f64 },
}

/// What limits the car at a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Regime {
    /// Accelerating at the power limit (full throttle).
    Power,
    /// Accelerating at the grip limit (traction-limited, throttle modulated).
    GripAccel,
    /// At the cornering (or v_max) limit: throttle modulated to hold speed.
    Corner,
    /// Braking at the grip limit.
    Brake,
}

/// Per-node inputs of the forward–backward pass (all of length N).
#[derive(Debug, Clone)]
pub struct QssInput<'a> {
    /// Δs between nodes [m].
    pub ds: f64,
    pub gamma: &'a [f64],
    pub slope: &'a [f64],
    /// Speed cap per node [m/s] (`INFINITY` where none).
    pub v_max: &'a [f64],
    /// Grip scale κ per node (paper eq. 65).
    pub kappa: &'a [f64],
    /// Power available at the road per node [W] (e.g. c_s·P_max).
    pub power_w: &'a [f64],
}

/// The result: states at N+1 positions (the last closes the stretch), per-node
/// propulsive acceleration and regime.
#[derive(Debug, Clone)]
pub struct QssProfile {
    pub v: Vec<f64>,
    pub a_p: Vec<f64>,
    pub regime: Vec<Regime>,
}

impl QssProfile {
    /// Euler lap time Σ Δs / v_k over the N nodes.
    pub fn lap_time(&self, ds: f64) -> f64 {
        self.v[..self.v.len() - 1].iter().map(|v| ds / v).sum()
    }
}

/// Largest v with v²·|γ| ≤ κ·a_lat,max(v) (∞ when the envelope grows faster than v²|γ|).
pub fn corner_speed(env: &Envelope, kappa: f64, gamma: f64) -> f64 {
    let (c1, c2, c3) = (kappa * env.c1, kappa * env.c2, kappa * env.c3);
    let a = gamma.abs() - c1;
    if a <= 1e-12 {
        return f64::INFINITY;
    }
    let disc = c2 * c2 + 4.0 * a * c3;
    if disc < 0.0 {
        return 0.0;
    }
    (c2 + disc.sqrt()) / (2.0 * a)
}

/// Runs the forward–backward pass.
pub fn forward_backward(
    inp: &QssInput<'_>,
    vehicle: &Vehicle,
    env: &Envelope,
    ends: Ends,
) -> QssProfile {
    let n = inp.gamma.len();
    let m = vehicle.chassis.mass_kg;
    let c = &vehicle.chassis;
    let ds = inp.ds;
    // Drag per mass, affine in E: d(E) = d1·E + d0.
    let d1: Vec<f64> = (0..n)
        .map(|k| 2.0 * (c.drag_c0_ns2pm2 + c.drag_c1_ns2pm * inp.gamma[k].abs()) / m)
        .collect();
    let d0: Vec<f64> = (0..n)
        .map(|k| G * inp.slope[k].sin() + c.roll_coeff * G * inp.slope[k].cos())
        .collect();
    let e_lim: Vec<f64> = (0..n)
        .map(|k| {
            let v = corner_speed(env, inp.kappa[k], inp.gamma[k]).min(inp.v_max[k]);
            0.5 * v * v
        })
        .collect();
    let env_k = |k: usize| env.scaled(inp.kappa[k]);
    let accel = |k: usize, e: f64| -> (f64, Regime) {
        let v = (2.0 * e).sqrt().max(1e-3);
        let grip = env_k(k).a_p_max(v, 2.0 * e * inp.gamma[k]);
        let power = inp.power_w[k] / (m * v);
        if power < grip {
            (power, Regime::Power)
        } else {
            (grip, Regime::GripAccel)
        }
    };
    let brake = |k: usize, e: f64| -> f64 {
        let v = (2.0 * e).sqrt();
        env_k(k).a_p_min_abs(v, 2.0 * e * inp.gamma[k])
    };
    let step_fwd = |k: usize, e: f64| -> f64 {
        let (a, _) = accel(k, e);
        (e + ds * (a - d1[k] * e - d0[k])).max(1e-6)
    };
    // Largest E_k from which braking reaches at most e_next: g(E) = E − Δs(b(E)+d(E)) = e_next.
    let step_bwd = |k: usize, e_next: f64| -> f64 {
        let g = |e: f64| e - ds * (brake(k, e) + d1[k] * e + d0[k]);
        let hi = e_lim[k];
        if hi.is_finite() && g(hi) <= e_next {
            return hi;
        }
        let mut lo = e_next.min(1e-6);
        if g(lo) > e_next {
            return lo;
        }
        let mut hi = if hi.is_finite() {
            hi
        } else {
            (e_next + 1.0) * 4.0
        };
        while g(hi) <= e_next {
            hi *= 2.0;
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if g(mid) <= e_next {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    };
    let lim_at = |k: usize| if k < n { e_lim[k] } else { f64::INFINITY };

    let (fwd, bwd) = match ends {
        Ends::Open { v_start, v_end } => {
            let mut fwd = vec![0.0; n + 1];
            fwd[0] = (0.5 * v_start * v_start).min(e_lim[0]);
            for k in 0..n {
                fwd[k + 1] = step_fwd(k, fwd[k]).min(lim_at(k + 1));
            }
            let mut bwd = vec![0.0; n + 1];
            bwd[n] = 0.5 * v_end * v_end;
            for k in (0..n).rev() {
                bwd[k] = step_bwd(k, bwd[k + 1]);
            }
            (fwd, bwd)
        }
        Ends::Periodic => {
            // Start both passes at the slowest corner, run two laps, keep the second.
            let kstar = (0..n)
                .min_by(|&a, &b| e_lim[a].total_cmp(&e_lim[b]))
                .unwrap_or(0);
            let mut e_start = e_lim[kstar];
            if !e_start.is_finite() {
                // No finite corner limit: settle the top speed by running laps forward.
                let mut e = 1.0;
                for _ in 0..20 {
                    for k in 0..n {
                        e = step_fwd(k, e);
                    }
                }
                e_start = e;
            }
            let mut fwd = vec![0.0; n + 1];
            let mut e = e_start;
            for lap in 0..2 {
                for j in 0..n {
                    let k = (kstar + j) % n;
                    if lap == 1 {
                        fwd[k] = e;
                    }
                    e = step_fwd(k, e).min(e_lim[(k + 1) % n]);
                }
            }
            fwd[n] = fwd[0];
            let mut bwd = vec![0.0; n + 1];
            let mut e = e_start;
            for lap in 0..2 {
                for j in 1..=n {
                    let k = (kstar + n - j) % n;
                    e = step_bwd(k, e);
                    if lap == 1 {
                        bwd[k] = e;
                    }
                }
            }
            bwd[n] = bwd[0];
            (fwd, bwd)
        }
    };

    let mut v = vec![0.0; n + 1];
    let mut a_p = vec![0.0; n];
    let mut regime = vec![Regime::Corner; n];
    let e: Vec<f64> = fwd.iter().zip(&bwd).map(|(f, b)| f.min(*b)).collect();
    for k in 0..=n {
        v[k] = (2.0 * e[k]).sqrt();
    }
    for k in 0..n {
        // The acceleration that moves E_k to E_{k+1} under the Euler step.
        let need = (e[k + 1] - e[k]) / ds + d1[k] * e[k] + d0[k];
        a_p[k] = need;
        let (amax, reg) = accel(k, e[k]);
        regime[k] = if need < -1e-9 && bwd[k] <= fwd[k] {
            Regime::Brake
        } else if need >= amax * (1.0 - 1e-9) {
            reg
        } else {
            Regime::Corner
        };
    }
    QssProfile { v, a_p, regime }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env() -> Envelope {
        Envelope {
            c1: 0.0,
            c2: 0.0,
            c3: 10.0,
            r_pos: 0.5,
            r_neg: 1.0,
            rho: 1.0,
        }
    }

    #[test]
    fn constant_radius_circle_runs_at_the_corner_limit() {
        let n = 200;
        let g = vec![1.0 / 100.0; n];
        let z = vec![0.0; n];
        let inf = vec![f64::INFINITY; n];
        let one = vec![1.0; n];
        let p = vec![1e6; n];
        let mut veh = Vehicle::simple_gt();
        veh.chassis.drag_c0_ns2pm2 = 0.0;
        veh.chassis.roll_coeff = 0.0;
        let inp = QssInput {
            ds: 2.0,
            gamma: &g,
            slope: &z,
            v_max: &inf,
            kappa: &one,
            power_w: &p,
        };
        let prof = forward_backward(&inp, &veh, &env(), Ends::Periodic);
        // v = sqrt(a_max / γ) = sqrt(10·100) ≈ 31.62 m/s
        for v in &prof.v {
            assert!((v - 1000f64.sqrt()).abs() < 1e-6, "{v}");
        }
    }

    #[test]
    fn straight_acceleration_matches_closed_form() {
        // No drag, pure grip-limited acceleration a = r+·c3 = 5 m/s² from 10 m/s.
        let n = 100;
        let z = vec![0.0; n];
        let inf = vec![f64::INFINITY; n];
        let one = vec![1.0; n];
        let p = vec![1e9; n];
        let mut veh = Vehicle::simple_gt();
        veh.chassis.drag_c0_ns2pm2 = 0.0;
        veh.chassis.roll_coeff = 0.0;
        let inp = QssInput {
            ds: 1.0,
            gamma: &z,
            slope: &z,
            v_max: &inf,
            kappa: &one,
            power_w: &p,
        };
        let prof = forward_backward(
            &inp,
            &veh,
            &env(),
            Ends::Open {
                v_start: 10.0,
                v_end: 1e3,
            },
        );
        // Euler on E is exact for constant a: E_N = 50 + 5·100
        assert!((prof.v[n] - (2.0 * 550.0f64).sqrt()).abs() < 1e-9);
        assert!(prof.regime.iter().all(|r| *r == Regime::GripAccel));
    }
}
