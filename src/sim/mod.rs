//! `lapmcap simulate`: a quasi-steady-state lap simulator that makes realistic telemetry.
//! A session (out-lap from the pit exit, several flying laps with slightly different
//! grip, an in-lap to the pit entry) is solved as one forward–backward profile on a fine
//! grid ([`qss`]), optionally with a driver who is not always at the limit ([`driver`]:
//! stretches inside it, lift-and-coast, a saturating throttle sensor), sampled in time at
//! a fixed rate with optional sensor noise, and
//! written as MCAP in the canonical, a split multi-topic, a ROS 2 or a protobuf layout
//! ([`write`], [`ros2`], [`foxglove`]).

pub mod brake_early;
pub mod driver;
pub mod foxglove;
pub mod qss;
pub mod ros2;
pub mod track;
pub mod write;

use serde::{Deserialize, Serialize};

use crate::envelope::Envelope;
use crate::error::{Error, Result};
use crate::numeric::rng::Rng;
use crate::vehicle::Vehicle;
pub use brake_early::BrakeEarly;
pub use driver::DriverOptions;
use qss::{forward_backward, Ends, QssInput, Regime};
pub use track::SimTrack;

/// Settings of a simulated session.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SimOptions {
    /// The "true" envelope of the car.
    pub envelope: Envelope,
    /// Power at the road [W]; default the vehicle's peak power times c_s.
    pub power_w: Option<f64>,
    /// Number of flying laps.
    pub laps: usize,
    /// Include an out-lap (from the pit exit at 90 % of the lap) and an in-lap (to the pit
    /// entry at 15 %).
    pub out_in_laps: bool,
    /// Sample rate [Hz].
    pub rate_hz: f64,
    /// Add sensor noise.
    pub noise: bool,
    /// Seed of the deterministic noise and lap-to-lap variation.
    pub seed: u64,
    /// Lap-to-lap grip variation: lap κ drawn from [1 − spread, 1].
    pub grip_spread: f64,
    /// Driver mistakes on every flying lap: braking early into a corner.
    #[serde(default)]
    pub brake_early: Vec<BrakeEarly>,
    /// How the driver departs from the limit (default: never).
    pub driver: DriverOptions,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            envelope: default_envelope(),
            power_w: None,
            laps: 3,
            out_in_laps: true,
            rate_hz: 100.0,
            noise: true,
            seed: 1,
            grip_spread: 0.02,
            brake_early: Vec::new(),
            driver: DriverOptions::default(),
        }
    }
}

/// A plausible F1-like envelope (a_lat,max ≈ 14 m/s² at 0, 29 m/s² at 80 m/s; r⁺ ≠ r⁻).
pub fn default_envelope() -> Envelope {
    Envelope {
        c1: 2.2e-3,
        c2: 0.02,
        c3: 13.0,
        r_pos: 0.55,
        r_neg: 1.05,
        rho: 1.0,
    }
}

/// Sensor noise standard deviations.
pub mod noise {
    pub const SPEED_MPS: f64 = 0.05;
    pub const ACCEL_MPS2: f64 = 0.15;
    pub const YAW_RADPS: f64 = 0.003;
    pub const POS_M: f64 = 0.05;
    /// The GPS course's noise is that of the receiver's Doppler velocity across the
    /// direction of travel, σ_χ = this / v [rad] per fix: a u-blox M8/M9 receiver's
    /// stated speed accuracy (0.1° at 30 m/s; the real RaceChrono export of
    /// `../shared/data/real` reads ≤ 0.17° per 25 Hz fix in its second differences, which
    /// hold the car's own yaw accelerations too).
    pub const COURSE_VEL_MPS: f64 = 0.15;
}

/// One time sample of the simulated car (SI, canonical signals).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Sample {
    pub t_s: f64,
    pub speed_mps: f64,
    pub accel_long_mps2: f64,
    pub accel_lat_mps2: f64,
    pub throttle: f64,
    pub brake: f64,
    pub yaw_rate_radps: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub slope_rad: f64,
    pub lap: i64,
    pub distance_m: f64,
    /// GPS course over ground, clockwise from north (the y axis) [rad, 0..2π).
    pub course_rad: f64,
}

/// A heading ψ (counter-clockwise from the x axis) as a course over ground (clockwise
/// from the y axis), in [0, 2π).
pub fn course_of_heading(psi: f64) -> f64 {
    (std::f64::consts::FRAC_PI_2 - psi).rem_euclid(std::f64::consts::TAU)
}

/// What the simulator knows to be true, for checks.
#[derive(Debug, Clone, Serialize)]
pub struct Truth {
    pub track: String,
    pub lap_length_m: f64,
    pub rms_curvature_1pm: f64,
    pub envelope: Envelope,
    pub power_w: f64,
    /// The driver's departures from the limit.
    pub driver: DriverOptions,
    /// Share of the samples on stretches driven inside the limit.
    pub inside_share: f64,
    /// Share of the samples coasting before a braking zone.
    pub coast_share: f64,
    /// (lap number, κ, start time [s], lap time [s] or null for partial laps).
    pub laps: Vec<TruthLap>,
}

/// One lap of the truth.
#[derive(Debug, Clone, Serialize)]
pub struct TruthLap {
    pub number: i64,
    pub kappa: f64,
    pub start_time_s: f64,
    pub lap_time_s: Option<f64>,
}

/// A simulated session.
#[derive(Debug, Clone)]
pub struct Session {
    pub samples: Vec<Sample>,
    /// Noise-free samples at the same times (for checks).
    pub clean: Vec<Sample>,
    pub truth: Truth,
    /// Times of the line crossings [s] with the lap number that starts there.
    pub crossings: Vec<(f64, i64)>,
}

/// Simulates a session on `track` with `vehicle`.
pub fn simulate(track: &SimTrack, vehicle: &Vehicle, opts: &SimOptions) -> Result<Session> {
    if opts.laps == 0 {
        return Err(Error::Usage("--laps must be at least 1".into()));
    }
    opts.driver.validate().map_err(Error::Usage)?;
    if !(opts.rate_hz > 0.0 && opts.rate_hz <= 10_000.0) {
        return Err(Error::Usage(format!(
            "--rate must be in (0, 10000] Hz, got {}",
            opts.rate_hz
        )));
    }
    let power = opts
        .power_w
        .unwrap_or(vehicle.peak_power_w() * vehicle.chassis.wheel_slip_coeff);
    let n = track.gamma.len();
    let s_len = track.length_m;
    let mut rng = Rng::new(opts.seed);
    // The track's heading at each node, from its neighbours (counter-clockwise from x).
    let heading: Vec<f64> = (0..n)
        .map(|k| {
            let (a, b) = ((k + n - 1) % n, (k + 1) % n);
            (track.y[b] - track.y[a]).atan2(track.x[b] - track.x[a])
        })
        .collect();

    // The session as a list of (lap number, start node, end node, κ, power factor).
    let mut parts: Vec<(i64, usize, usize, f64, f64)> = Vec::new();
    let (out_start, in_end) = ((0.90 * n as f64) as usize, (0.15 * n as f64) as usize);
    let best = rng.uniform();
    let kappas: Vec<f64> = (1..=opts.laps)
        .map(|lap| {
            let u = if opts.laps > 1
                && (lap - 1) == ((best * opts.laps as f64) as usize).min(opts.laps - 1)
            {
                0.0
            } else {
                0.25 + 0.75 * rng.uniform()
            };
            1.0 - opts.grip_spread * u
        })
        .collect();
    if opts.out_in_laps {
        // Warm-up, then the driver pushes through the last corners onto the flying lap.
        let warm = out_start + (n - out_start) / 2;
        parts.push((0, out_start, warm, 0.85, 0.7));
        parts.push((0, warm, n, kappas[0], 1.0));
    }
    for (j, k) in kappas.iter().enumerate() {
        parts.push((j as i64 + 1, 0, n, *k, 1.0));
    }
    if opts.out_in_laps {
        // Past the line the driver backs off, then cools down to the pit entry.
        let cool = in_end / 2;
        let last = kappas[kappas.len() - 1];
        parts.push((opts.laps as i64 + 1, 0, cool, last, 0.6));
        parts.push((opts.laps as i64 + 1, cool, in_end, 0.75, 0.6));
    }
    let mut gamma = Vec::new();
    let mut slope = Vec::new();
    let mut kappa = Vec::new();
    let mut pw = Vec::new();
    let mut node_of = Vec::new();
    let mut lap_of = Vec::new();
    for &(lap, a, b, k, pf) in &parts {
        for i in a..b {
            gamma.push(track.gamma[i]);
            slope.push(track.slope[i]);
            kappa.push(k);
            pw.push(power * pf);
            node_of.push(i);
            lap_of.push(lap);
        }
    }
    let m = gamma.len();
    let vmax = vec![f64::INFINITY; m];
    let v_pit = 22.0;
    let ends = if opts.out_in_laps {
        Ends::Open {
            v_start: v_pit,
            v_end: v_pit,
        }
    } else {
        // A session of flying laps only: start and end at the periodic lap's speed.
        let one = QssInput {
            ds: track.step,
            gamma: &track.gamma,
            slope: &track.slope,
            v_max: &vmax[..n],
            kappa: &kappa[..n],
            power_w: &pw[..n],
        };
        let p = forward_backward(&one, vehicle, &opts.envelope, Ends::Periodic);
        Ends::Open {
            v_start: p.v[0],
            v_end: p.v[0],
        }
    };
    // The driver: stretches inside the limit use less grip; coasting before braking
    // zones (found on the profile at the limit) has no power.
    let inside = driver::inside_stretches(m, track.step, &opts.driver, opts.seed);
    for (k, i) in kappa.iter_mut().zip(&inside) {
        if *i {
            *k *= opts.driver.inside_grip;
        }
    }
    let qss = |power_w: &[f64]| {
        let inp = QssInput {
            ds: track.step,
            gamma: &gamma,
            slope: &slope,
            v_max: &vmax,
            kappa: &kappa,
            power_w,
        };
        forward_backward(&inp, vehicle, &opts.envelope, ends)
    };
    let mut prof = qss(&pw);
    let coast_nodes = (opts.driver.lift_and_coast_m / track.step).round() as usize;
    let coast = driver::coast_before_braking(&prof.regime, coast_nodes);
    if coast.iter().any(|c| *c) {
        for (p, c) in pw.iter_mut().zip(&coast) {
            if *c {
                *p = 0.0;
            }
        }
        prof = qss(&pw);
    }
    if !opts.brake_early.is_empty() {
        // The flying laps' first nodes in the session profile.
        let mut starts = Vec::new();
        let mut at = 0;
        for &(lap, a, b, _, _) in &parts {
            if lap >= 1 && lap <= opts.laps as i64 && a == 0 && b == n {
                starts.push(at);
            }
            at += b - a;
        }
        let mut caps = vmax.clone();
        for m in &opts.brake_early {
            brake_early::brake_early_caps(&prof, track.step, n, &starts, m, &mut caps).map_err(
                |e| Error::Usage(format!("--brake-early {}:{}: {e}", m.corner_s_m, m.metres)),
            )?;
        }
        let capped = QssInput {
            ds: track.step,
            gamma: &gamma,
            slope: &slope,
            v_max: &caps,
            kappa: &kappa,
            power_w: &pw,
        };
        prof = forward_backward(&capped, vehicle, &opts.envelope, ends);
    }

    // Time at each node: explicit Euler in time consistent with dt = ds / v.
    let mut t = vec![0.0; m + 1];
    for k in 0..m {
        t[k + 1] = t[k] + 2.0 * track.step / (prof.v[k] + prof.v[k + 1]);
    }
    // Truth laps.
    let mut truth_laps = Vec::new();
    let mut crossings = Vec::new();
    let mut idx = 0;
    for &(lap, a, b, k, _) in &parts {
        let len = b - a;
        let full = a == 0 && b == n;
        if a == 0 {
            crossings.push((t[idx], lap));
        }
        if truth_laps.last().is_none_or(|l: &TruthLap| l.number != lap) {
            truth_laps.push(TruthLap {
                number: lap,
                kappa: k,
                start_time_s: t[idx],
                lap_time_s: full.then(|| t[idx + len] - t[idx]),
            });
        }
        idx += len;
    }

    // Sample in time.
    let dt = 1.0 / opts.rate_hz;
    let total = t[m];
    let count = (total / dt).floor() as usize + 1;
    let c = &vehicle.chassis;
    let mut clean = Vec::with_capacity(count);
    let mut j = 0;
    let mut dist = 0.0;
    let (mut inside_samples, mut coast_samples) = (0usize, 0usize);
    for i in 0..count {
        let ti = i as f64 * dt;
        while j + 1 < m && t[j + 1] <= ti {
            j += 1;
        }
        let f = ((ti - t[j]) / (t[j + 1] - t[j])).clamp(0.0, 1.0);
        let v = prof.v[j] + (prof.v[j + 1] - prof.v[j]) * f;
        let node = node_of[j];
        let nxt = (node + 1) % n;
        let g = track.gamma[node] + (track.gamma[nxt] - track.gamma[node]) * f;
        let x = track.x[node] + (track.x[nxt] - track.x[node]) * f;
        let turn = (heading[nxt] - heading[node] + std::f64::consts::PI)
            .rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let psi = heading[node] + turn * f;
        let y = track.y[node] + (track.y[nxt] - track.y[node]) * f;
        let sl = track.slope[node];
        let a_p = prof.a_p[j];
        let drag = vehicle.drag_force(v, g, sl) / c.mass_kg;
        let avail = pw[j] / (c.mass_kg * v.max(1.0));
        let coasting = coast[j] && prof.regime[j] != Regime::Brake;
        let (throttle, brake) = match prof.regime[j] {
            _ if coasting => (0.0, 0.0),
            Regime::Power => (1.0, 0.0),
            Regime::GripAccel => ((0.55 + 0.4 * a_p / avail).clamp(0.3, 0.95), 0.0),
            Regime::Corner => ((a_p / avail).clamp(0.05, 0.9), 0.0),
            Regime::Brake => {
                let bmax = opts.envelope.scaled(kappa[j]).r_neg
                    * opts.envelope.scaled(kappa[j]).a_lat_max(v);
                (0.0, (-a_p / bmax.max(1e-6)).clamp(0.0, 1.0))
            }
        };
        if i > 0 {
            dist += v * dt;
        }
        inside_samples += usize::from(inside[j]);
        coast_samples += usize::from(coasting);
        clean.push(Sample {
            t_s: ti,
            speed_mps: v,
            accel_long_mps2: a_p - drag,
            accel_lat_mps2: v * v * g,
            throttle: throttle.min(opts.driver.throttle_saturation),
            brake,
            yaw_rate_radps: v * g,
            x_m: x,
            y_m: y,
            slope_rad: sl,
            lap: lap_of[j],
            distance_m: dist,
            course_rad: course_of_heading(psi),
        });
    }
    // The throttle sensor's and the course's noise have their own generators: without
    // them nothing else moves.
    let mut th_rng = Rng::new(opts.seed ^ 0x0074_077e);
    let mut course_rng = Rng::new(opts.seed ^ 0x00c0_75e0);
    let samples = if opts.noise {
        clean
            .iter()
            .map(|s| Sample {
                speed_mps: s.speed_mps + noise::SPEED_MPS * rng.normal(),
                accel_long_mps2: s.accel_long_mps2 + noise::ACCEL_MPS2 * rng.normal(),
                accel_lat_mps2: s.accel_lat_mps2 + noise::ACCEL_MPS2 * rng.normal(),
                yaw_rate_radps: s.yaw_rate_radps + noise::YAW_RADPS * rng.normal(),
                x_m: s.x_m + noise::POS_M * rng.normal(),
                y_m: s.y_m + noise::POS_M * rng.normal(),
                throttle: if opts.driver.throttle_noise > 0.0 {
                    driver::throttle_reading(&opts.driver, s.throttle, th_rng.normal())
                } else {
                    s.throttle
                },
                course_rad: (s.course_rad
                    + noise::COURSE_VEL_MPS / s.speed_mps.max(1.0) * course_rng.normal())
                .rem_euclid(std::f64::consts::TAU),
                ..*s
            })
            .collect()
    } else {
        clean.clone()
    };
    Ok(Session {
        samples,
        clean,
        truth: Truth {
            track: track.name.clone(),
            lap_length_m: s_len,
            rms_curvature_1pm: track.rms_curvature(),
            envelope: opts.envelope,
            power_w: power,
            driver: opts.driver,
            inside_share: inside_samples as f64 / count.max(1) as f64,
            coast_share: coast_samples as f64 / count.max(1) as f64,
            laps: truth_laps,
        },
        crossings,
    })
}
