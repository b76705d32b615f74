//! Exact Euclidean distance from a point to an ellipse, and from a g-g sample to the
//! half of its sign at its own speed (the δ_i of the paper's Problem 2): the paper's
//! half-ellipse, or with a combined radius ρ the box of the pure limits cut by the wider
//! ellipse ([`shape_distance`]).
//!
//! The closest point is found by the method of D. Eberly ("Distance from a Point to an
//! Ellipse, an Ellipsoid, or a Hyperellipsoid"): with the point reflected into the first
//! quadrant and the axes ordered e0 ≥ e1, the closest point is
//! x_i = e_i² y_i / (t + e_i²) where t is the unique root of
//! F(t) = (e0 y0 / (t + e0²))² + (e1 y1 / (t + e1²))² − 1 on t > −e1².
//! F is convex and decreasing there, so a Halley iteration (Newton where Halley's
//! denominator fails) safeguarded by a bracket (bisection whenever a step leaves the
//! bracket or stalls) converges from any start, typically in 2–4 steps.
//! Points on the axes, on the curve, inside and outside, and near-degenerate ellipses are
//! handled explicitly.

use super::{Envelope, GlPoint};

/// Below this minor/major axis ratio the ellipse is treated as the segment on its major
/// axis; the distance error is then at most the minor half-axis, i.e. < 1e-12 · major.
const DEGENERATE_RATIO: f64 = 1e-12;

/// Halley steps smaller than this (relative to the root) end the iteration: it converges
/// cubically, so the error left after such a step is ~(1e-5)³ = 1e-15 relative
/// (checked against a Newton iteration run to 1e-10 steps: distances agree to 1e-14 m/s²).
const STEP_TOL: f64 = 1e-5;

/// Iteration cap of the root find; bisection alone needs < 1100 halvings for any f64
/// bracket, and the safeguarded Halley iteration typically ends in 2–4 steps.
const MAX_ITERS: usize = 200;

/// Closest point on the ellipse (X/a)² + (Y/b)² = 1 (centre at the origin, half-axes
/// a ≥ 0 along X and b ≥ 0 along Y) to the point (x, y). Degenerate ellipses are handled:
/// a = b = 0 is the origin, one zero half-axis is a segment on the other axis.
/// The closest point lies in the quadrant of (x, y) (same signs).
pub fn closest_point(a: f64, b: f64, x: f64, y: f64) -> (f64, f64) {
    let (a, b) = (a.max(0.0), b.max(0.0));
    let (y0, y1) = (x.abs(), y.abs());
    let (cx, cy) = if a >= b {
        first_quadrant(a, b, y0, y1)
    } else {
        let (c1, c0) = first_quadrant(b, a, y1, y0);
        (c0, c1)
    };
    (cx.copysign(x), cy.copysign(y))
}

/// Euclidean distance from (x, y) to the ellipse (X/a)² + (Y/b)² = 1, for points inside
/// and outside alike (always ≥ 0).
pub fn ellipse_distance(a: f64, b: f64, x: f64, y: f64) -> f64 {
    let (cx, cy) = closest_point(a, b, x, y);
    let (dx, dy) = (cx - x, cy - y);
    (dx * dx + dy * dy).sqrt()
}

/// δ of one g-g sample: the distance from (a_lat, a_p) to the half of its sign at
/// speed v, i.e. the upper half (half-axes a_lat,max(v), r⁺·a_lat,max(v)) for a_p ≥ 0 and
/// the lower half (r⁻) for a_p < 0. The closest point of the full shape of that half
/// lies in the sample's own half-plane, so the full-shape distance is the half's
/// distance. A non-positive a_lat,max(v) degenerates the shape to the origin. With a
/// combined radius ρ > 1 the half is the box of the pure limits cut by the wider
/// ellipse ([`shape_distance`]).
pub fn gg_distance(env: &Envelope, a_lat: f64, a_p: f64, v: f64) -> f64 {
    let a = env.a_lat_max(v);
    if a <= 0.0 {
        return a_lat.hypot(a_p);
    }
    let r = if a_p >= 0.0 { env.r_pos } else { env.r_neg };
    if env.is_paper_shape() {
        ellipse_distance(a, r * a, a_lat, a_p)
    } else {
        shape_distance(a, r * a, env.rho, a_lat, a_p)
    }
}

/// Euclidean distance from (x, y) to the boundary of the box |X| ≤ a, |Y| ≤ b cut by the
/// ellipse (X/a)² + (Y/b)² ≤ ρ² (1 ≤ ρ ≤ √2), inside and outside alike (≥ 0).
///
/// The boundary is four arcs of the wider ellipse and four box edges, each edge the part
/// of |X| = a or |Y| = b inside the ellipse. The nearest point is the nearest of: the
/// wider ellipse's closest point (exact, [`closest_point`]) where it lies on an arc, and
/// the closest points of the two edges of the point's quadrant (the edge's ends are the
/// arcs' ends). Where the ellipse's closest point lies off its arcs, an edge is nearer.
pub fn shape_distance(a: f64, b: f64, rho: f64, x: f64, y: f64) -> f64 {
    let (x, y) = (x.abs(), y.abs());
    let c = (rho * rho - 1.0).max(0.0).sqrt();
    // Ends of the edges: X = a for |Y| ≤ b·min(1, c), Y = b for |X| ≤ a·min(1, c).
    let (y_end, x_end) = (b * c.min(1.0), a * c.min(1.0));
    let d_side = (x - a).hypot(y - y.min(y_end));
    let d_top = (x - x.min(x_end)).hypot(y - b);
    let (ex, ey) = closest_point(rho * a, rho * b, x, y);
    let slack = 1e-12 * (a + b);
    let d_arc = if ex <= a + slack && ey <= b + slack {
        (ex - x).hypot(ey - y)
    } else {
        f64::INFINITY
    };
    d_arc.min(d_side).min(d_top)
}

/// The gauge of a point at its speed's half ([`Envelope::gauge`]): on the paper's shape
/// √((a_lat/A)² + (a_p/(r·A))²), the normalised radius; < 1 inside, > 1 outside (infinite
/// where a_lat,max(v) ≤ 0).
pub fn normalised_radius(env: &Envelope, p: &GlPoint) -> f64 {
    let a = env.a_lat_max(p.v);
    let r = if p.a_p >= 0.0 { env.r_pos } else { env.r_neg };
    if a <= 0.0 {
        return f64::INFINITY;
    }
    env.gauge(p.a_lat / a, p.a_p / (r * a))
}

/// First-quadrant closest point for e0 ≥ e1 ≥ 0 and y0, y1 ≥ 0.
fn first_quadrant(e0: f64, e1: f64, y0: f64, y1: f64) -> (f64, f64) {
    if e0 <= 0.0 {
        return (0.0, 0.0);
    }
    if e1 <= e0 * DEGENERATE_RATIO {
        // A segment [-e0, e0] on the major axis.
        return (y0.min(e0), 0.0);
    }
    if y1 > 0.0 {
        if y0 > 0.0 {
            let z0 = y0 / e0;
            let z1 = y1 / e1;
            let g = z0 * z0 + z1 * z1 - 1.0;
            if g == 0.0 {
                return (y0, y1);
            }
            let r = e0 / e1;
            let r0 = r * r;
            // r0 − 1 without cancellation for nearly circular ellipses.
            let d = (e0 - e1) * (e0 + e1) / (e1 * e1);
            let u = root(r0, d, z0, z1, g);
            (r0 * y0 / (u + d), y1 / u)
        } else {
            // On the minor axis: the nearest point is the minor vertex.
            (0.0, e1)
        }
    } else {
        // On the major axis: inside the evolute the nearest point is off the axis.
        let numer = e0 * y0;
        let denom = (e0 - e1) * (e0 + e1);
        if numer < denom {
            let q = numer / denom;
            (e0 * q, e1 * (1.0 - q * q).max(0.0).sqrt())
        } else {
            (e0, 0.0)
        }
    }
}

/// Root u > 0 of G(u) = (r0 z0 / (u + d))² + (z1 / u)² − 1 with r0 = (e0/e1)² ≥ 1,
/// d = r0 − 1, z = y/e > 0 and g = G(1). This is Eberly's normalised function shifted by
/// one (u = t/e1² + 1): near the major axis inside the evolute the root lies just above
/// u = 0, where u keeps its relative precision (t/e1² would sit next to −1 and lose it).
/// G is convex and decreasing on u > 0; the bracket [z1, 1] (g < 0) or
/// [z1, |(r0 z0, z1)|] (g > 0) holds the root, and a Halley step is taken whenever it
/// stays in the bracket and shrinks fast enough, a bisection otherwise.
fn root(r0: f64, d: f64, z0: f64, z1: f64, g: f64) -> f64 {
    let mut lo = z1;
    let mut hi = if g < 0.0 {
        1.0
    } else {
        ((r0 * z0) * (r0 * z0) + z1 * z1).sqrt()
    };
    if hi.is_nan() || hi <= lo {
        return 0.5 * (lo + hi);
    }
    // Most samples lie near the ellipse, where the root is near u = 1.
    let mut u = 1.0f64.clamp(lo, hi);
    let mut dx_old = hi - lo;
    let mut dx = dx_old;
    for _ in 0..MAX_ITERS {
        let iu = 1.0 / u;
        let id = 1.0 / (u + d);
        let a0 = (r0 * z0 * id) * (r0 * z0 * id);
        let a1 = (z1 * iu) * (z1 * iu);
        let f = a0 + a1 - 1.0;
        if f == 0.0 {
            return u;
        }
        if f > 0.0 {
            lo = u;
        } else {
            hi = u;
        }
        // G' = −2 [a0/(u + d) + a1/u] < 0, G'' = 6 [a0/(u + d)² + a1/u²] > 0.
        let f1 = -2.0 * (a0 * id + a1 * iu);
        let f2 = 6.0 * (a0 * id * id + a1 * iu * iu);
        // Halley's step (cubic convergence), Newton's where Halley's denominator fails.
        let den = 2.0 * f1 * f1 - f * f2;
        let step = if den > 0.0 {
            2.0 * f * f1 / den
        } else {
            f / f1
        };
        let trial = u - step;
        let use_trial =
            trial.is_finite() && trial > lo && trial < hi && 2.0 * step.abs() <= dx_old.abs();
        let next = if use_trial {
            dx_old = dx;
            dx = trial - u;
            trial
        } else {
            dx_old = dx;
            dx = 0.5 * (hi - lo);
            lo + dx
        };
        if next == u || (use_trial && dx.abs() <= STEP_TOL * next) {
            return next;
        }
        if hi - lo <= 2.0 * f64::EPSILON * hi {
            return next;
        }
        u = next;
    }
    u
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force distance by dense sampling of the angle plus local golden refinement.
    fn brute(a: f64, b: f64, x: f64, y: f64) -> f64 {
        let d = |t: f64| (a * t.cos() - x).hypot(b * t.sin() - y);
        let n = 20_000;
        let mut best = (0.0, f64::INFINITY);
        for i in 0..n {
            let t = std::f64::consts::TAU * i as f64 / n as f64;
            let v = d(t);
            if v < best.1 {
                best = (t, v);
            }
        }
        let h = std::f64::consts::TAU / n as f64;
        let (mut l, mut r) = (best.0 - h, best.0 + h);
        let gr = (5f64.sqrt() - 1.0) / 2.0;
        for _ in 0..200 {
            let m1 = r - gr * (r - l);
            let m2 = l + gr * (r - l);
            if d(m1) < d(m2) {
                r = m2;
            } else {
                l = m1;
            }
        }
        d(0.5 * (l + r)).min(best.1)
    }

    #[test]
    fn circle_is_radial_distance() {
        let r = 7.5;
        for &(x, y) in &[
            (1.0, 2.0),
            (10.0, -3.0),
            (-0.1, 0.05),
            (-20.0, -20.0),
            (0.0, 3.0),
            (4.0, 0.0),
        ] {
            let d = ellipse_distance(r, r, x, y);
            let exact = (x * x + y * y).sqrt() - r;
            assert!((d - exact.abs()).abs() < 1e-12, "({x},{y}): {d} vs {exact}");
        }
        // Centre of a circle: every point is nearest, the distance is R.
        assert!((ellipse_distance(r, r, 0.0, 0.0) - r).abs() < 1e-12);
    }

    #[test]
    fn points_on_the_axes() {
        let (a, b) = (10.0, 4.0);
        // Minor axis, outside and inside: nearest is the minor vertex.
        assert!((ellipse_distance(a, b, 0.0, 9.0) - 5.0).abs() < 1e-12);
        assert!((ellipse_distance(a, b, 0.0, -1.0) - 3.0).abs() < 1e-12);
        // Major axis outside and beyond the evolute: nearest is the major vertex.
        assert!((ellipse_distance(a, b, 13.0, 0.0) - 3.0).abs() < 1e-12);
        assert!((ellipse_distance(a, b, -9.0, 0.0) - 1.0).abs() < 1e-12);
        // Major axis inside the evolute (x < (a² − b²)/a = 8.4): off-axis nearest point,
        // distance b·sqrt(1 − x²/(a² − b²)).
        let x = 3.0;
        let exact = b * (1.0 - x * x / (a * a - b * b)).sqrt();
        assert!((ellipse_distance(a, b, x, 0.0) - exact).abs() < 1e-12);
        assert!((ellipse_distance(a, b, x, 0.0) - brute(a, b, x, 0.0)).abs() < 1e-9);
        // Centre: the minor half-axis.
        assert!((ellipse_distance(a, b, 0.0, 0.0) - b).abs() < 1e-12);
        // Tall ellipse (a < b): the roles of the axes swap.
        assert!((ellipse_distance(b, a, 0.0, 13.0) - 3.0).abs() < 1e-12);
        assert!((ellipse_distance(b, a, 0.0, x) - exact).abs() < 1e-12);
    }

    #[test]
    fn points_on_the_curve_are_at_zero() {
        for &(a, b) in &[(12.0, 6.6), (12.0, 12.6), (3.0, 30.0), (1.0, 1e-4)] {
            for i in 0..360 {
                let t = (i as f64).to_radians() + 0.01;
                let (x, y) = (a * t.cos(), b * t.sin());
                let d = ellipse_distance(a, b, x, y);
                assert!(d < 1e-12 * a.max(b), "a={a} b={b} t={t}: {d}");
            }
        }
    }

    #[test]
    fn closest_point_lies_on_the_ellipse_and_in_the_quadrant() {
        let (a, b) = (9.0, 5.0);
        for &(x, y) in &[(3.0, 1.0), (-12.0, 7.0), (0.5, -0.2), (-1.0, -9.0)] {
            let (cx, cy) = closest_point(a, b, x, y);
            let g = (cx / a).powi(2) + (cy / b).powi(2) - 1.0;
            assert!(g.abs() < 1e-12, "({x},{y}) → ({cx},{cy}), g={g}");
            assert!(cx * x >= 0.0 && cy * y >= 0.0);
        }
    }

    #[test]
    fn random_points_match_brute_force() {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut uni = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..400 {
            let a = 0.5 + 20.0 * uni();
            let b = a * (0.05 + 3.0 * uni());
            let x = (uni() - 0.5) * 3.0 * a;
            let y = (uni() - 0.5) * 3.0 * b;
            let d = ellipse_distance(a, b, x, y);
            let e = brute(a, b, x, y);
            assert!(
                (d - e).abs() <= 1e-9 * (1.0 + a.max(b)),
                "a={a} b={b} ({x},{y}): {d} vs {e}"
            );
        }
    }

    /// Over aspect ratios 1e-9..1e9, scales 1e-3..1e4 and points near and far, the closest
    /// point satisfies the optimality conditions on its own: it lies on the ellipse, p − c
    /// is along the normal there, and no sampled point of the ellipse is nearer.
    #[test]
    fn random_points_satisfy_the_optimality_conditions() {
        let mut state = 0x0123_4567_89AB_CDEFu64;
        let mut uni = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..3000 {
            let a = 10f64.powf(-3.0 + 7.0 * uni());
            let b = a * 10f64.powf(-9.0 + 18.0 * uni());
            let m = a.max(b);
            // One point in ten far away (10⁶ times the ellipse's size).
            let far = if uni() < 0.1 { 1e6 } else { 1.0 };
            let x = (uni() - 0.5) * 4.0 * a * far;
            let y = (uni() - 0.5) * 4.0 * b * far;
            let (cx, cy) = closest_point(a, b, x, y);
            let d = (cx - x).hypot(cy - y);
            if b.min(a) <= DEGENERATE_RATIO * m {
                continue; // the segment limit; covered by near_degenerate_ellipses
            }
            let g = (cx / a).powi(2) + (cy / b).powi(2) - 1.0;
            assert!(g.abs() < 1e-12, "a={a:e} b={b:e} ({x:e},{y:e}): g={g:e}");
            // Normal (cx/a², cy/b²) parallel to p − c: the 2-D cross product vanishes, up
            // to the rounding of p − c (a few ulps of |p|).
            let (nx, ny) = (cx / (a * a), cy / (b * b));
            let cross = (x - cx) * ny - (y - cy) * nx;
            let ulps = 8.0 * f64::EPSILON * x.abs().max(y.abs());
            assert!(
                cross.abs() <= nx.hypot(ny) * (1e-9 * d + ulps),
                "a={a:e} b={b:e} ({x:e},{y:e}): cross={cross:e}"
            );
            for k in 0..720 {
                let t = std::f64::consts::TAU * k as f64 / 720.0;
                let s = (a * t.cos() - x).hypot(b * t.sin() - y);
                assert!(
                    d <= s * (1.0 + 1e-15) + 1e-12 * m,
                    "a={a:e} b={b:e} ({x:e},{y:e}): {d:e} > {s:e}"
                );
            }
        }
    }

    #[test]
    fn near_degenerate_ellipses() {
        // Very flat: b ≪ a.
        let (a, b) = (10.0, 1e-6);
        assert!((ellipse_distance(a, b, 3.0, 2.0) - (2.0 - 0.0)).abs() < 1e-5);
        assert!((ellipse_distance(a, b, 12.0, 0.0) - 2.0).abs() < 1e-12);
        assert!((ellipse_distance(a, b, 3.0, 2.0) - brute(a, b, 3.0, 2.0)).abs() < 1e-9);
        // Very tall: a ≪ b.
        let (a, b) = (1e-6, 10.0);
        assert!((ellipse_distance(a, b, 2.0, 3.0) - brute(a, b, 2.0, 3.0)).abs() < 1e-9);
        // Degenerate to a segment and to a point.
        assert!((ellipse_distance(10.0, 0.0, 3.0, 2.0) - 2.0).abs() < 1e-12);
        assert!((ellipse_distance(10.0, 0.0, 12.0, 0.0) - 2.0).abs() < 1e-12);
        assert!((ellipse_distance(0.0, 0.0, 3.0, 4.0) - 5.0).abs() < 1e-12);
        // Near the minor and major axes (tiny but non-zero off-axis coordinate).
        let (a, b) = (10.0, 4.0);
        for &(x, y) in &[
            (1e-13, 2.0),
            (1e-300, 9.0),
            (3.0, 1e-14),
            (9.0, 1e-300),
            (8.4, 1e-9),
        ] {
            let d = ellipse_distance(a, b, x, y);
            assert!((d - brute(a, b, x, y)).abs() < 1e-9, "({x},{y}): {d}");
        }
    }

    #[test]
    fn gg_distance_uses_the_half_of_its_sign() {
        let env = Envelope {
            c1: 0.0,
            c2: 0.0,
            c3: 10.0,
            r_pos: 0.5,
            r_neg: 1.2,
            rho: 1.0,
        };
        // Pure longitudinal: distances to the vertices r⁺·A and r⁻·A.
        assert!((gg_distance(&env, 0.0, 6.0, 40.0) - 1.0).abs() < 1e-12);
        assert!((gg_distance(&env, 0.0, -10.0, 40.0) - 2.0).abs() < 1e-12);
        // On the lateral axis: the lateral vertex.
        assert!((gg_distance(&env, 11.0, 0.0, 40.0) - 1.0).abs() < 1e-12);
        // a_lat,max ≤ 0 degenerates to the origin.
        let dead = Envelope { c3: -1.0, ..env };
        assert!((gg_distance(&dead, 3.0, 4.0, 40.0) - 5.0).abs() < 1e-12);
    }

    /// Brute force over the shape's boundary: the arcs and edges sampled densely.
    fn brute_shape(a: f64, b: f64, rho: f64, x: f64, y: f64) -> f64 {
        let n = 40_000;
        let mut best = f64::INFINITY;
        for i in 0..n {
            let t = std::f64::consts::TAU * i as f64 / n as f64;
            // The ray from the origin at angle t meets the boundary where the gauge is 1.
            let (ux, uy) = (t.cos() / a, t.sin() / b);
            let g = ux.abs().max(uy.abs()).max(ux.hypot(uy) / rho);
            let (px, py) = (t.cos() / g, t.sin() / g);
            best = best.min((px - x).hypot(py - y));
        }
        best
    }

    #[test]
    fn shape_distance_matches_its_boundary_sampled() {
        let mut rng = crate::numeric::rng::Rng::new(7);
        for _ in 0..300 {
            let a = 5.0 + 10.0 * rng.uniform();
            let b = a * (0.3 + 1.0 * rng.uniform());
            let rho = 1.0 + (MAX_RHO_TEST - 1.0) * rng.uniform();
            let x = 2.0 * a * (rng.uniform() - 0.5) * 1.6;
            let y = 2.0 * b * (rng.uniform() - 0.5) * 1.6;
            let d = shape_distance(a, b, rho, x, y);
            let want = brute_shape(a, b, rho, x, y);
            // The sampled boundary is a polygon of 40 000 sides: within 1e-3 of the curve.
            assert!(
                (d - want).abs() < 2e-3 * a,
                "({a},{b},{rho}) at ({x},{y}): {d} vs {want}"
            );
        }
        // ρ = 1: the half-ellipse itself; ρ = √2: the box.
        assert!(
            (shape_distance(10.0, 5.0, 1.0, 9.0, 4.0) - ellipse_distance(10.0, 5.0, 9.0, 4.0))
                .abs()
                < 1e-12
        );
        assert!(
            (shape_distance(10.0, 5.0, MAX_RHO_TEST, 12.0, 7.0) - 2.0f64.hypot(2.0)).abs() < 1e-9
        );
        assert!((shape_distance(10.0, 5.0, MAX_RHO_TEST, 9.0, 4.0) - 1.0).abs() < 1e-9);
    }

    const MAX_RHO_TEST: f64 = crate::envelope::MAX_RHO;
}
