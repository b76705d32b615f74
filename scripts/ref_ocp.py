#!/usr/bin/env python3
"""Independent reference for lapmcap's minimum-lap-time SOCPs (Problems 1 and 3).

Same discretization as DESIGN.md ("Physics ... and its discretization"), written the
natural way in cvxpy (every quantity its own variable, the Euler steps as equalities),
solved by a second solver (ECOS, or Clarabel through cvxpy), in the scaled units of
DESIGN.md ("Scaling"). Reads the curvature CSV of the CLI contract, a vehicle TOML and
an envelope JSON; prints one JSON object: lap time, solver status, iterations, times.

usage: ref_ocp.py --curvature C.csv --ds 5 --vehicle V.toml --envelope E.json
                  --problem p1|p3 [--kappa 1] [--solver ECOS|CLARABEL]
"""
import argparse
import json
import math
import sys
import time
import tomllib

import cvxpy as cp
import numpy as np

V0, A0, J0, G = 50.0, 10.0, 1.0e6, 9.81


def read_profile(path, ds):
    """Curvature CSV -> (ds_eff, gamma, slope, v_max) on the grid N = round(S/ds)."""
    rows = []
    with open(path) as f:
        lines = [l.strip() for l in f if l.strip()]
    header = [c.strip() for c in lines[0].lstrip("#").split(",")]
    col = {c: i for i, c in enumerate(header)}
    for l in lines[1:]:
        if l.startswith("#"):
            continue
        rows.append([c.strip() for c in l.split(",")])

    def num(r, name, default=None):
        if name not in col:
            return default
        i = col[name]
        raw = r[i] if i < len(r) else ""
        if raw == "":
            return default
        return float(raw)

    s = np.array([num(r, "s_m") for r in rows])
    g = np.array([num(r, "gamma_1pm") for r in rows])
    th = np.array([num(r, "slope_rad", 0.0) for r in rows])
    vm = np.array([num(r, "v_max_mps", math.inf) for r in rows])
    vm = np.where(np.isfinite(vm) & (vm > 0), vm, math.inf)
    S = s[-1] + (s[-1] - s[-2]) - s[0]
    n = max(int(math.floor(S / ds + 0.5)), 3)
    h = S / n
    rel = s - s[0]
    if len(s) == n and np.all(np.abs(rel - h * np.arange(n)) <= 1e-6 * h):
        return h, g, th, vm
    q = h * np.arange(n)
    xp = np.concatenate([rel, [S]])

    def per(y):
        return np.interp(q, xp, np.concatenate([y, y[:1]]))

    # v_max: an unbounded neighbour keeps the node unbounded.
    fin = np.where(np.isfinite(vm), vm, 0.0)
    inf_mask = np.interp(q, xp, np.concatenate([~np.isfinite(vm), ~np.isfinite(vm[:1])]).astype(float)) > 0
    vmg = np.where(inf_mask, math.inf, per(fin))
    return h, per(g), per(th), vmg


def build(h, gamma, slope, vmax, veh, env, problem, kappa):
    n = len(gamma)
    ch = veh["chassis"]
    m = ch["mass_kg"]
    F0, P0 = m * A0, m * A0 * V0
    cs = ch["wheel_slip_coeff"]
    d1 = 2.0 * (ch["drag_c0_ns2pm2"] + ch["drag_c1_ns2pm"] * np.abs(gamma)) / m
    d0 = G * np.sin(slope) + ch["roll_coeff"] * G * np.cos(slope)
    nxt = (np.arange(n) + 1) % n

    lam = cp.Variable(n)  # λ̂ = 50·λ
    v = cp.Variable(n)  # v̂ = v/50
    E = cp.Variable(n)  # Ê = E/50², periodic: E_N = E_0
    Fbrk = cp.Variable(n, nonneg=True)  # brake force / (m·10)
    cons = []

    def soc(t, x1, x2):
        return cp.SOC(t, cp.vstack([x1, x2]), axis=0)

    cons.append(soc(lam + v, 2.0 * np.ones(n), lam - v))  # (5) λ·v ≥ 1
    cons.append(soc(2 * E + 1, 2 * v, 2 * E - 1))  # (13) E ≥ v²/2

    pt = veh["powertrain"]
    if pt["kind"] == "simple":
        Fu = cp.Variable(n)
        cons += [Fu <= pt["power_max_w"] / P0 * lam, Fu >= pt["power_min_w"] / P0 * lam]
        hyb = None
    else:
        tg = veh["targets"]
        Ff = cp.Variable(n)
        Fk = cp.Variable(n)
        Fkp = cp.Variable(n, nonneg=True)
        Fkm = cp.Variable(n, nonneg=True)
        Fh = cp.Variable(n)
        Fkdc = cp.Variable(n)
        Fhdc = cp.Variable(n)
        Fi = cp.Variable(n)
        Eb = cp.Variable(n + 1)  # MJ
        Ef = cp.Variable(n + 1)  # MJ
        pf = pt["fuel_lhv_jpkg"] * pt["fuel_flow_max_kgps"] / P0
        Fe = pt["willans_eff"] * Ff - pt["engine_drag_w"] / P0 * lam
        Fu = Fe + Fk
        Fb = Fkdc + Fhdc + pt["aux_power_w"] / P0 * lam
        ak = pt["mguk_loss_coeff_pw"] * P0
        ah = pt["mguh_loss_coeff_pw"] * P0
        ab = pt["batt_loss_coeff_pw"] * P0
        pk = pt["mguk_power_max_w"] / P0
        w = h * F0 / J0  # force·Δs in MJ
        cons += [
            Ff >= 0,
            Ff <= pf * lam,
            Fk == Fkp - Fkm,
            Fk <= pk * lam,
            Fk >= -pk * lam,
            Fh <= 0,
            Fh >= -pt["mguh_eff"] * Ff,
            # rotated cones F_dc − F ≥ α·F²/λ
            soc(Fkdc - Fk + lam, 2 * math.sqrt(ak) * Fk, Fkdc - Fk - lam),
            soc(Fhdc - Fh + lam, 2 * math.sqrt(ah) * Fh, Fhdc - Fh - lam),
            soc(Fi - Fb + lam, 2 * math.sqrt(ab) * Fb, Fi - Fb - lam),
            Eb[1:] == Eb[:-1] - w * Fi,
            Ef[1:] == Ef[:-1] + w * Ff,
            Ef[0] == 0,
            Eb[0] == pt["batt_energy_init_j"] / J0,
            Ef[n] <= tg["fuel_energy_j"] / J0,
            Eb[n] >= (pt["batt_energy_init_j"] + tg["batt_delta_j"]) / J0,
            Eb >= pt["batt_energy_min_j"] / J0,
            Eb <= pt["batt_energy_max_j"] / J0,
            w * cp.sum(Fkp) <= pt["mguk_deploy_max_j"] / J0,
            w * cp.sum(Fkm) <= pt["mguk_recover_max_j"] / J0,
        ]
        hyb = (Ff, Eb, Ef)
    ap = cs * Fu - Fbrk  # propulsive acceleration / 10 m/s²
    # (10): E_{k+1} = E_k + Δs·(a_p − F_d/m)
    cons.append(E[nxt] == E + h * A0 / V0**2 * (ap - cp.multiply(d1 * V0**2 / A0, E) - d0 / A0))
    if problem == "p1":
        c1, c2, c3 = kappa * env["c1"], kappa * env["c2"], kappa * env["c3"]
        apos = cp.Variable(n, nonneg=True)
        aneg = cp.Variable(n, nonpos=True)
        alat = cp.multiply(2 * gamma * V0**2 / A0, E)
        amax = (2 * c1 * V0**2 * E + c2 * V0 * v + c3) / A0
        cons += [
            apos + aneg == ap,
            soc(env["r_pos"] * amax, apos, env["r_pos"] * alat),
            soc(env["r_neg"] * amax, aneg, env["r_neg"] * alat),
        ]
    else:
        fin = np.isfinite(vmax)
        if fin.any():
            idx = np.nonzero(fin)[0]
            cons.append(E[idx] <= 0.5 * vmax[idx] ** 2 / V0**2)
    obj = cp.Minimize(cp.sum(lam) / n)
    return cp.Problem(obj, cons), n * h


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--curvature", required=True)
    ap.add_argument("--ds", type=float, required=True)
    ap.add_argument("--vehicle", required=True)
    ap.add_argument("--envelope", required=True)
    ap.add_argument("--problem", choices=["p1", "p3"], required=True)
    ap.add_argument("--kappa", type=float, default=1.0)
    ap.add_argument("--solver", choices=["ECOS", "CLARABEL"], default="ECOS")
    a = ap.parse_args()
    with open(a.vehicle, "rb") as f:
        veh = tomllib.load(f)
    with open(a.envelope) as f:
        env = json.load(f)
    h, g, th, vm = read_profile(a.curvature, a.ds)
    t0 = time.perf_counter()
    prob, S = build(h, g, th, vm, veh, env, a.problem, a.kappa)
    t1 = time.perf_counter()
    prob.solve(solver=getattr(cp, a.solver), verbose=False)
    t2 = time.perf_counter()
    st = prob.solver_stats
    ok = prob.status in ("optimal", "optimal_inaccurate")
    out = {
        "solver": a.solver,
        "status": prob.status,
        "lap_time_s": prob.value * S / V0 if ok else None,
        "n_nodes": len(g),
        "iterations": st.num_iters,
        "solve_time_s": st.solve_time,
        "build_time_s": t1 - t0,
        "compile_time_s": getattr(prob, "compilation_time", None),
        "total_time_s": t2 - t0,
    }
    print(json.dumps(out))
    return 0 if ok else 3


if __name__ == "__main__":
    sys.exit(main())
