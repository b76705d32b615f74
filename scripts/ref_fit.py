#!/usr/bin/env python3
"""Independent reference of lapmcap's envelope fit (the paper's Problem 2).

Reads a CSV of grip-limited points (columns a_lat_mps2, a_p_mps2, v_mps), minimises
sum_i delta_i over {c1, c2, c3, r_pos, r_neg} with scipy's Nelder-Mead and prints one JSON
object: the parameters, the objective sum_i delta_i and the search statistics.

delta_i is the exact Euclidean distance from (a_lat, a_p) to the half-ellipse of its sign
at its own speed (half-axes A = c1 v^2 + c2 v + c3 and r_pos*A for a_p >= 0, r_neg*A
below). It is computed here independently of the Rust code: vectorised geometric
bisection on w = t + b^2 of Eberly's secular equation
    (a x / (w + a^2 - b^2))^2 + (b y / w)^2 = 1,   a >= b, x, y >= 0,
with the on-axis cases in closed form. The search runs in the natural scaling
(1e3 c1, 1e2 c2, c3 / 10, r_pos, r_neg) from a per-speed-bin hull guess and restarts
until a run stops improving. Usage: ref_fit.py GL.csv [--max-restarts N]
"""

import argparse
import csv
import json
import sys

import numpy as np
from scipy.optimize import minimize

SCALE = np.array([1e-3, 1e-2, 10.0, 1.0, 1.0])
BISECTIONS = 90


def read_points(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"{path}: no data rows")
    try:
        a_lat = np.array([float(r["a_lat_mps2"]) for r in rows])
        a_p = np.array([float(r["a_p_mps2"]) for r in rows])
        v = np.array([float(r["v_mps"]) for r in rows])
    except KeyError as e:
        sys.exit(f"{path}: column missing: {e}")
    return a_lat, a_p, v


def ellipse_distance(ea, eb, px, py):
    """Distance from points (px, py) to ellipses with half-axes ea (x) and eb (y)."""
    x, y = np.abs(px), np.abs(py)
    swap = eb > ea
    a = np.where(swap, eb, ea)
    b = np.where(swap, ea, eb)
    u = np.where(swap, y, x)  # coordinate along the major axis
    w_ = np.where(swap, x, y)  # coordinate along the minor axis
    c = (a - b) * (a + b)
    dist = np.empty_like(u)

    # Generic case: both coordinates non-zero.
    gen = (u > 0) & (w_ > 0)
    if np.any(gen):
        ag, bg, cg, ug, vg = a[gen], b[gen], c[gen], u[gen], w_[gen]
        lo = bg * vg
        hi = np.sqrt((ag * ug) ** 2 + (bg * vg) ** 2)
        for _ in range(BISECTIONS):
            mid = np.sqrt(lo * hi)
            f = (ag * ug / (mid + cg)) ** 2 + (bg * vg / mid) ** 2 - 1.0
            pos = f > 0
            lo = np.where(pos, mid, lo)
            hi = np.where(pos, hi, mid)
        w = np.sqrt(lo * hi)
        qx = ag * ag * ug / (w + cg)
        qy = bg * bg * vg / w
        dist[gen] = np.hypot(qx - ug, qy - vg)

    # On the minor axis (u = 0): the minor vertex.
    on_minor = (u == 0) & ~gen
    dist[on_minor] = np.abs(w_[on_minor] - b[on_minor])

    # On the major axis (w_ = 0, u > 0): inside the evolute the foot is off the axis.
    on_major = (w_ == 0) & (u > 0)
    if np.any(on_major):
        am, bm, cm, um = a[on_major], b[on_major], c[on_major], u[on_major]
        inside = am * um < cm
        q = np.where(inside, am * um / np.where(cm > 0, cm, 1.0), 1.0)
        fx = np.where(inside, am * q, am)
        fy = np.where(inside, bm * np.sqrt(np.clip(1.0 - q * q, 0.0, None)), 0.0)
        dist[on_major] = np.hypot(fx - um, fy)
    return dist


def objective(params, a_lat, a_p, v):
    c1, c2, c3, rp, rn = params
    amax = c1 * v * v + c2 * v + c3
    r = np.where(a_p >= 0, rp, rn)
    return float(np.sum(ellipse_distance(amax, r * amax, a_lat, a_p)))


def admissible(params, vmin, vmax):
    c1, c2, c3, rp, rn = params
    if not (rp > 0 and rn > 0):
        return False
    cand = [vmin, vmax]
    if c1 > 0:
        vs = -c2 / (2 * c1)
        if vmin < vs < vmax:
            cand.append(vs)
    return all(c1 * s * s + c2 * s + c3 > 0 for s in cand)


def initial_guess(a_lat, a_p, v):
    vmin, vmax = v.min(), v.max()
    edges = np.linspace(vmin, vmax, 11)
    vs, hs = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (v >= lo) & (v <= hi)
        if m.sum() >= 5:
            vs.append(v[m].mean())
            hs.append(np.percentile(np.abs(a_lat[m]), 98))
    if len(vs) >= 3:
        c1, c2, c3 = np.polyfit(vs, hs, 2)
    else:
        c1, c2, c3 = 0.0, 0.0, np.percentile(np.abs(a_lat), 98)
    if not admissible([c1, c2, c3, 1, 1], vmin, vmax):
        c1, c2, c3 = 0.0, 0.0, np.percentile(np.abs(a_lat), 98)
    amax = c1 * v * v + c2 * v + c3
    rp = np.percentile(a_p[a_p >= 0] / amax[a_p >= 0], 98)
    rn = np.percentile(-a_p[a_p < 0] / amax[a_p < 0], 98)
    return np.array([c1, c2, c3, max(rp, 0.05), max(rn, 0.05)])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("--max-restarts", type=int, default=8)
    args = ap.parse_args()
    a_lat, a_p, v = read_points(args.csv)
    vmin, vmax = v.min(), v.max()
    n = len(v)

    def cost(x):
        p = x * SCALE
        if not admissible(p, vmin, vmax):
            return 1e10
        return objective(p, a_lat, a_p, v) / n

    x = initial_guess(a_lat, a_p, v) / SCALE
    f = cost(x)
    nfev = nit = runs = 0
    message = ""
    for _ in range(args.max_restarts):
        res = minimize(
            cost,
            x,
            method="Nelder-Mead",
            options={"xatol": 1e-10, "fatol": 1e-13, "maxiter": 20000, "maxfev": 40000},
        )
        runs += 1
        nfev += res.nfev
        nit += res.nit
        message = res.message
        improved = f - res.fun
        if res.fun < f:
            x, f = res.x, res.fun
        if improved <= 1e-10 * f:
            break
    p = x * SCALE
    out = {
        "c1": p[0],
        "c2": p[1],
        "c3": p[2],
        "r_pos": p[3],
        "r_neg": p[4],
        "objective": objective(p, a_lat, a_p, v),
        "n_points": n,
        "runs": runs,
        "nit": nit,
        "nfev": nfev,
        "message": message,
    }
    print(json.dumps({k: (float(v) if isinstance(v, np.floating) else v) for k, v in out.items()}))


if __name__ == "__main__":
    main()
