#!/usr/bin/env python3
"""Dense NumPy prototype of the rotordaq rig: the speed reference of
`cargo bench --bench case1` (issue 15: "the dense NumPy prototype of the
same rig").

    cargo run --release --example export_model -- /tmp/proto
    python benches/python/prototype.py /tmp/proto/model.json [--steps 100000]
    # physical check against rotordaq (1 s run-in + 0.5 s, as the CLI runs):
    rotordaq simulate --method newmark --duration 0.5 --out x.csv
    python benches/python/prototype.py /tmp/proto/model.json --steps 150000 \
        --compare x.csv

What it integrates is the model rotordaq assembles (`model.json`, written
from `Model::build` by `benches/support/model_json.rs`): the global M, C
(shaft material, bearings, pedestal joints) plus sum_s Omega_s G_s, K, the
gravity load, the unbalance forces `me w^2 (cos(phi + w t), sin(phi + w t))`
and the piecewise-linear vertical law of every pedestal edge (contact /
bolt stretch / bolt cap, stiffness and constant force per regime), with
Newton's restitution law at the loosened edge and the seated edge as a
second closed contact of the impact (the same complementarity law as
`rotordaq::model::pedestal::simultaneous_impact`).

It is written the way a first prototype is: Newmark-beta with average
acceleration (gamma 1/2, beta 1/4) at the model's dt (1e-5 s), dense
83 x 83 matrices, per step

    rhs = f(t1) + M (a0 u + a2 v + a3 a) + C (a1 u + a4 v + a5 a)
    u1  = Khat_s^-1 rhs                 (dense inverse, cached per contact state)
    a1  = a0 (u1 - u) - a2 v - a3 a,    v1 = v + dt ((1 - gamma) a + gamma a1)

then the edge lifts `d = L u1` (L: edges x DOFs) decide the contact state
of the next step from their sign (and the gap). A loosened edge that was
lifted and ends the step at d <= 0 moving down has landed: the pedestal's
velocities take the impact (restitution e_s; 0 below the seating speed
`impact_velocity_min`, which seats it) and it stays lifted if it bounced;
the accelerations are then recomputed from equilibrium (M^-1 cached).

What it simplifies, against rotordaq's Newmark path:

* No event location: a contact change or an impact happens at the end of
  the step in which the lift changed sign, not at the crossing (rotordaq
  splits the step there, on a dt/64 grid plus an exact Taylor sliver), so an
  edge can overshoot into the foundation by up to |v| dt (about 1e-7 m) and
  the contact state lags by up to one step; a bounce and a landing inside
  one step are missed.
* Constant shaft speeds only (no ramps), time counted from 0 at the start
  (the unbalance phases differ from rotordaq's, which counts from -run_in).
* Dense matrices and a dense inverse instead of band LU factors; no
  divergence limit beyond a finiteness check every 1000 steps.
* Starts from the static equilibrium at rest by default (`--start steady`
  adds the linear steady-state unbalance response, as rotordaq's default
  `start = "steady_state"` does); the first modes decay over seconds, so
  after a 1 s run-in the equilibrium start still carries a start-up
  transient.

The missing event location is not harmless on this rig: an edge that changes
regime a fraction of a step late does work against the 3.9e10 N/m contact
(of order k (v dt)^2 / 2, comparable to the pedestal's kinetic energy), so
the loosened edge bounces more and higher than in rotordaq. Measured
(2026-12-17, 1 s run-in + 0.5 s, last 0.5 s): node 13 x RMS 11.7 um
(steady start 11.3 um) against rotordaq Newmark's 8.1 um (1.44x, 1.40x);
about 5000 impacts against 903; max lift of the loosened edge 65 um (57 um)
against 32 um, of the bolted edge 1.5 um against 0.08 um. Same order, so a
fair cost reference, but not a substitute for the located events.

Prints steps/s (wall and CPU time of the stepping loop only) and, last, a
line `RESULT {json}` that the bench parses.
"""

import os

# one core, like the rotordaq runs it is compared with
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

CONTACT, LIFTED, CAPPED = 0, 1, 2


class Rig:
    """The exported model as NumPy arrays."""

    def __init__(self, path):
        with open(path) as f:
            m = json.load(f)
        self.raw = m
        self.n = m["ndof"]
        self.M = np.array(m["M"])
        self.K0 = np.array(m["K"])
        self.omega = np.array(m["omega"])
        self.omega_list = [float(w) for w in m["omega"]]
        self.C = np.array(m["C"]) + sum(w * np.array(g) for w, g in zip(self.omega, m["G"]))
        self.fg = np.array(m["gravity"])
        self.dt = m["dt"]
        self.gamma = m["gamma"]
        self.beta = m["beta"]
        self.v_min = m["impact_velocity_min"]
        edges = m["edges"]
        ne = len(edges)
        self.L = np.zeros((ne, self.n))
        for e, ed in enumerate(edges):
            for i, g in ed["lift"]:
                self.L[e, i] += g
        # ne x 3 (contact, lifted, capped); null (not finite: the capped
        # regime of an edge without a cap) read as nan, never used
        self.k_edge = np.array([ed["stiffness"] for ed in edges], dtype=float)
        self.c_edge = np.array([ed["constant"] for ed in edges], dtype=float)
        self.gap = np.array([np.inf if ed["gap"] is None else ed["gap"] for ed in edges])
        self.rest = [ed["restitution"] for ed in edges]
        self.lever = [ed["lever"] for ed in edges]
        self.ped_of = [ed["pedestal"] for ed in edges]
        self.peds = m["pedestals"]
        # unbalance forcing f(t) = B @ [cos w_s t..., sin w_s t...]
        ns = len(self.omega)
        self.B = np.zeros((self.n, 2 * ns))
        for u in m["unbalances"]:
            s, d, me, ph = u["shaft"], u["dof"], u["me"], u["phase"]
            a = me * self.omega[s] ** 2
            # me w^2 cos(ph + wt) = a (cos ph cos wt - sin ph sin wt), etc.
            self.B[d, s] += a * math.cos(ph)
            self.B[d, ns + s] -= a * math.sin(ph)
            self.B[d + 1, s] += a * math.sin(ph)
            self.B[d + 1, ns + s] += a * math.cos(ph)
        self.ids = np.arange(ne)

    def regimes_of(self, d):
        return np.where(d <= 0.0, CONTACT, np.where(d <= self.gap, LIFTED, CAPPED))

    def stiffness(self, reg):
        k = self.k_edge[self.ids, reg]
        return self.K0 + self.L.T @ (k[:, None] * self.L)

    def constant_force(self, reg):
        return self.fg + self.L.T @ self.c_edge[self.ids, reg]

    def forcing(self, t):
        # a handful of shafts: the trigonometry on Python floats is cheaper
        # than on a tiny array
        w = self.omega_list
        return self.B @ np.array([math.cos(x * t) for x in w] + [math.sin(x * t) for x in w])


def static_equilibrium(rig):
    """Active set over the edge regimes, as rotordaq's `static_equilibrium`."""
    reg = np.zeros(len(rig.ids), dtype=int)
    for _ in range(50):
        u = np.linalg.solve(rig.stiffness(reg), rig.constant_force(reg))
        nxt = rig.regimes_of(rig.L @ u)
        if (nxt == reg).all():
            return u, reg
        reg = nxt
    raise RuntimeError("no static equilibrium")


def steady_state(rig, u0, reg):
    """Static equilibrium plus the linear unbalance response at t = 0."""
    K = rig.stiffness(reg)
    ns = len(rig.omega)
    u, v = u0.copy(), np.zeros(rig.n)
    for s, w in enumerate(rig.omega):
        if w == 0.0:
            continue
        F = rig.B[:, s] - 1j * rig.B[:, ns + s]  # Re(F e^{iwt}) = B [cos; sin]
        U = np.linalg.solve(K - w * w * rig.M + 1j * w * rig.C, F)
        u += U.real
        v += (1j * w * U).real
    return u, v


def simultaneous_impact(m, j, contacts, e, zy, th):
    """Port of `pedestal::simultaneous_impact`: contacts are (lever, normal);
    returns the new (Zy', theta')."""
    n = len(contacts)

    def w(p, q):
        return p[1] * q[1] * (1.0 / m + p[0] * q[0] / j)

    q = [(1.0 + e) * c[1] * (zy + c[0] * th) for c in contacts]
    tol = 1e-12 * max(abs(x) for x in q)

    def feasible(lam):
        return all(
            lam[i] >= 0.0
            and q[i] + sum(w(contacts[i], contacts[k]) * lam[k] for k in range(n)) >= -tol
            for i in range(n)
        )

    lam = [0.0] * n
    if not feasible(lam):
        found = False
        for i in range(n):
            cand = [0.0] * n
            cand[i] = -q[i] / w(contacts[i], contacts[i])
            if feasible(cand):
                lam, found = cand, True
                break
        if not found and n == 2:
            w00, w01, w11 = (
                w(contacts[0], contacts[0]),
                w(contacts[0], contacts[1]),
                w(contacts[1], contacts[1]),
            )
            det = w00 * w11 - w01 * w01
            lam = [
                max((-q[0] * w11 + q[1] * w01) / det, 0.0),
                max((-q[1] * w00 + q[0] * w01) / det, 0.0),
            ]
    dz = sum(c[1] * lam_i / m for c, lam_i in zip(contacts, lam))
    dth = sum(c[1] * c[0] * lam_i / j for c, lam_i in zip(contacts, lam))
    return zy + dz, th + dth


def run(rig, steps, start, record_dof, window_steps=0):
    dt, gamma, beta = rig.dt, rig.gamma, rig.beta
    a0 = 1.0 / (beta * dt * dt)
    a1 = gamma / (beta * dt)
    a2 = 1.0 / (beta * dt)
    a3 = 1.0 / (2.0 * beta) - 1.0
    a4 = gamma / beta - 1.0
    a5 = dt / 2.0 * (gamma / beta - 2.0)
    c1, c2 = dt * (1.0 - gamma), dt * gamma
    M, C = rig.M, rig.C
    Minv = np.linalg.inv(M)
    cache = {}

    def state(reg):
        key = tuple(int(r) for r in reg)
        s = cache.get(key)
        if s is None:
            K = rig.stiffness(reg)
            s = (np.linalg.inv(K + a0 * M + a1 * C), K, rig.constant_force(reg))
            cache[key] = s
        return s

    u, reg = static_equilibrium(rig)
    eq_u = u.copy()
    v = np.zeros(rig.n)
    if start == "steady":
        u, v = steady_state(rig, u, reg)
        reg = rig.regimes_of(rig.L @ u)
    Kinv, K, fc = state(reg)
    t = 0.0
    a = Minv @ (fc + rig.forcing(t) - C @ v - K @ u)
    rec = np.empty(steps)
    max_lift = np.full(len(rig.ids), -np.inf)
    impacts = changes = 0
    impacts_before_window = 0
    window_from = steps - window_steps
    L, gap, regimes_of, forcing = rig.L, rig.gap, rig.regimes_of, rig.forcing

    wall0, cpu0 = time.perf_counter(), time.process_time()
    for k in range(steps):
        t = (k + 1) * dt
        rhs = fc + forcing(t) + M @ (a0 * u + a2 * v + a3 * a) + C @ (a1 * u + a4 * v + a5 * a)
        u1 = Kinv @ rhs
        acc = a0 * (u1 - u) - a2 * v - a3 * a
        v = v + c1 * a + c2 * acc
        u, a = u1, acc
        d = L @ u
        np.maximum(max_lift, d, out=max_lift)
        new = np.where(d <= 0.0, CONTACT, np.where(d <= gap, LIFTED, CAPPED))
        if (new != reg).any():
            dd = L @ v
            for e in np.flatnonzero(new != reg):
                r, es = reg[e], rig.rest[e]
                closing = r == LIFTED and (
                    (new[e] == CONTACT and dd[e] < 0.0) or (new[e] == CAPPED and dd[e] > 0.0)
                )
                if es is not None and r == LIFTED and not closing:
                    new[e] = r  # leaving after a bounce: stays lifted
                    continue
                if closing and es is not None:
                    bounce = abs(dd[e]) >= rig.v_min
                    e_used = es if bounce else 0.0
                    p = rig.ped_of[e]
                    ped = rig.peds[p]
                    dof = ped["dof"]
                    upper = new[e] == CAPPED
                    contacts = [(rig.lever[e], -1.0 if upper else 1.0)]
                    for o in range(len(reg)):
                        if o != e and rig.ped_of[o] == p and reg[o] == CONTACT:
                            contacts.append((rig.lever[o], 1.0))
                            break
                    v[dof + 1], v[dof + 2] = simultaneous_impact(
                        ped["mass"], ped["inertia"], contacts, e_used, v[dof + 1], v[dof + 2]
                    )
                    if bounce and e_used > 0.0:
                        impacts += 1
                        new[e] = r
                if new[e] != reg[e]:
                    changes += 1
            reg = new
            Kinv, K, fc = state(reg)
            a = Minv @ (fc + forcing(t) - C @ v - K @ u)
        rec[k] = u[record_dof]
        if k == window_from:
            impacts_before_window = impacts
            max_lift[:] = -np.inf
        if k % 1000 == 999 and not np.isfinite(u).all():
            raise RuntimeError(f"diverged at t = {t:.6f} s")
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    return {
        "steps": steps,
        "wall": wall,
        "cpu": cpu,
        "impacts": impacts,
        "impacts_in_window": impacts - impacts_before_window,
        "regime_changes": changes,
        "states": len(cache),
        "max_lift": max_lift.tolist(),
        "static_u": eq_u,
        "record": rec,
    }


def csv_column(path, name):
    with open(path) as f:
        rows = csv.reader(f)
        header = next(rows)
        while header and header[0].startswith("#"):
            header = next(rows)
        col = header.index(name)
        return np.array([float(r[col]) for r in rows if r])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", help="model.json from `cargo run --example export_model`")
    ap.add_argument("--steps", type=int, default=100_000, help="steps (default 1e5: 1 s)")
    ap.add_argument("--start", choices=["equilibrium", "steady"], default="equilibrium")
    ap.add_argument("--node", type=int, default=13, help="node whose x is recorded")
    ap.add_argument("--window", type=float, default=0.5, help="RMS over the last s")
    ap.add_argument("--compare", help="rotordaq simulate CSV: compare the RMS of nodeN_x")
    args = ap.parse_args()

    rig = Rig(args.model)
    dof = rig.raw["node_dof"][str(args.node)]
    ref = np.array(rig.raw["reference"]["static_u"])
    n_win = int(round(args.window / rig.dt))
    r = run(rig, args.steps, args.start, dof, n_win if args.steps >= n_win else 0)
    eq_err = np.abs(r["static_u"] - ref).max() / np.abs(ref).max()
    print(
        f"prototype: {rig.raw['config']}, {rig.n} DOF, dt {rig.dt:g} s, start {args.start}, "
        f"numpy {np.__version__}, python {sys.version.split()[0]}"
    )
    print(
        f"  static equilibrium vs rotordaq's: max rel. difference {eq_err:.1e}; "
        f"{r['states']} contact states, {r['regime_changes']} regime changes, "
        f"{r['impacts']} impacts with rebound"
    )
    win = f"the last {args.window:g} s" if args.steps >= n_win else "the run"
    print(
        f"  over {win}: {r['impacts_in_window']} impacts, max lift per edge "
        + ", ".join(f"{x * 1e6:.2f}" for x in r["max_lift"])
        + " um"
    )
    print(
        f"  {r['steps']} steps ({r['steps'] * rig.dt:g} s simulated): {r['wall']:.2f} s wall, "
        f"{r['cpu']:.2f} s CPU: {r['steps'] / r['wall']:.3e} steps/s wall, "
        f"{r['steps'] / r['cpu']:.3e} steps/s CPU"
    )
    out = {k: r[k] for k in ("steps", "wall", "cpu", "impacts", "regime_changes", "states")}
    if args.steps >= n_win:
        x = r["record"][-n_win:]
        rms = float(np.sqrt(np.mean(x * x)))
        out["rms"] = rms
        print(f"  node {args.node} x over the last {args.window:g} s: RMS {rms * 1e6:.3f} um")
        if args.compare:
            y = csv_column(args.compare, f"node{args.node}_x")
            ref_rms = float(np.sqrt(np.mean(y * y)))
            ratio = rms / ref_rms
            ok = 0.5 <= ratio <= 2.0
            out.update(rotordaq_rms=ref_rms, rms_ratio=ratio)
            print(
                f"  rotordaq ({args.compare}, {len(y)} samples): RMS {ref_rms * 1e6:.3f} um; "
                f"prototype / rotordaq {ratio:.3f} ({'within' if ok else 'OUTSIDE'} a factor of 2)"
            )
    print("RESULT " + json.dumps(out))


if __name__ == "__main__":
    main()
