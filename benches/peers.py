#!/usr/bin/env python3
"""Peer timings for issue 13: the gear model (MODEL.md 2-3) in a numba
fixed-step RK4 and in SciPy's DOP853, on the work the Rust benches time
(benches/bench_point.rs, benches/bifurcation.rs). Not run by the tests.

    python3 -m venv .venv && .venv/bin/pip install numpy scipy numba
    .venv/bin/python benches/peers.py [--skip-scipy | --sweep-only | --once DEGREE]

Prints, per method: CPU time (process_time, best of REPEATS after a
warm-up, so numba's compile time is excluded; the machine is shared), steps, rejected steps, RHS evaluations, and the
largest mesh-force error against a fine reference (RK4 at 1/65536 s landing
on every pulse edge). An independent implementation: it reads the gearbox
file and derives the equivalent masses itself (as
fixtures/scipy_model/make_reference.py does).
"""
import json
import math
import sys
import time

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

REPEATS = 3
FORCE_RATE_HZ = 4096.0  # the bench recording's internal force rate (8 x 512 Hz)
DURATION_S = 50.0
RPM = 35.0
FAULT_DEGREE = 0.4
# RK4 step of the bench run: two steps per force sample (w_h dt = 0.59, well
# inside RK4's stability interval of 2.8 on the imaginary axis).
RK4_STEPS_PER_SAMPLE = 2
# RK4 step of the sweep, w_h dt at most this (dimensionless): per-step phase
# error (w_h dt)^5 / 120 = 2.6e-4 on the fastest mode, the order of the
# sweep's rtol 1e-4.
SWEEP_WH_DT = 0.5


def load(path="data/bench-gearbox.json"):
    with open(path) as f:
        g = json.load(f)
    gears = {x["number"]: x for x in g["gears"]}
    s1, s2 = g["stages"]
    order = [s1["driving_gear"], s1["driven_gear"], s2["driving_gear"], s2["driven_gear"]]
    m = g["module_mm"] * 1e-3
    z = [gears[n]["teeth"] for n in order]
    j = [gears[n]["inertia_kg_m2"] for n in order]
    r = [m * zi / 2 for zi in z]
    j1, j2, j3, j4 = j
    r1, r2, r3, r4 = r
    j23 = j2 + j3
    me1 = j1 * j23 / (j23 * r1**2 + j1 * r2**2)
    me2 = j23 / (r2 * r3)
    me3 = j4 * j23 / (j23 * r4**2 + j4 * r3**2)
    m1, m2 = s1["mesh"], s2["mesh"]
    tin = g["operating_point"]["input_torque_n_m"]
    tout = tin * (r2 / r1) * (r4 / r3)
    k12, k34 = m1["mean_stiffness_n_per_m"], m2["mean_stiffness_n_per_m"]
    return dict(
        z=z, wh=math.sqrt(k12 / me1), b1=m1["half_backlash_m"],
        # par: k12 k34 eps1 eps2 phk1 phk2 c12 c34 b1 b2 er1 er2 phe1 phe2
        #      1/me1 1/me2 1/me3 load1 load2
        par=np.array([k12, k34, m1["stiffness_variation"], m2["stiffness_variation"],
                      m1["stiffness_phase_rad"], m2["stiffness_phase_rad"],
                      m1["damping_n_s_per_m"], m2["damping_n_s_per_m"],
                      m1["half_backlash_m"], m2["half_backlash_m"],
                      m1["mesh_error_amplitude_m"], m2["mesh_error_amplitude_m"],
                      m1["mesh_error_phase_rad"], m2["mesh_error_phase_rad"],
                      1 / me1, 1 / me2, 1 / me3, r1 * tin / j1, r4 * tout / j4]),
        y0=np.array([m1["half_backlash_m"] + (tin / r1) / k12, 0.0,
                     m2["half_backlash_m"] + (r2 / r3) * (tin / r1) / k34, 0.0]))


@njit(cache=True)
def dz(x, b):
    if x > b:
        return x - b
    if x < -b:
        return x + b
    return 0.0


@njit(cache=True)
def stiff(t, par, wm, drop):
    k1 = par[0] * (1 + par[2] * math.sin(wm[0] * t + par[4]))
    k2 = par[1] * (1 + par[3] * math.sin(wm[1] * t + par[5])) - drop
    return k1, k2


@njit(cache=True)
def rhs(t, y, par, wm, drop, out):
    k1, k2 = stiff(t, par, wm, drop)
    e1 = -par[10] * wm[0] ** 2 * math.sin(wm[0] * t + par[12])
    e2 = -par[11] * wm[1] ** 2 * math.sin(wm[1] * t + par[13])
    f12 = k1 * dz(y[0], par[8]) + par[6] * y[1]
    f34 = k2 * dz(y[2], par[9]) + par[7] * y[3]
    out[0] = y[1]
    out[1] = par[17] - f12 * par[14] + f34 * par[15] - e1
    out[2] = y[3]
    out[3] = par[18] + f12 * par[15] - f34 * par[16] - e2


@njit(cache=True)
def pulse_on(t, period, width):
    if period <= 0.0:
        return False
    return (t - math.floor(t / period) * period) < width


@njit(cache=True)
def rk4_step(t, y, h, par, wm, drop, k1, k2, k3, k4, ys):
    rhs(t, y, par, wm, drop, k1)
    for i in range(4):
        ys[i] = y[i] + 0.5 * h * k1[i]
    rhs(t + 0.5 * h, ys, par, wm, drop, k2)
    for i in range(4):
        ys[i] = y[i] + 0.5 * h * k2[i]
    rhs(t + 0.5 * h, ys, par, wm, drop, k3)
    for i in range(4):
        ys[i] = y[i] + h * k3[i]
    rhs(t + h, ys, par, wm, drop, k4)
    for i in range(4):
        y[i] += h / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])


@njit(cache=True)
def rk4_forces(y0, par, wm, alpha_k, period, width, dt_sample, n, sub):
    """Forces at i dt_sample, i < n, by RK4 with `sub` steps per sample; a
    step that would cross a pulse edge is split there (the stiffness is
    constant in the pulse state on each piece). Returns forces and steps."""
    y = y0.copy()
    k1 = np.empty(4); k2 = np.empty(4); k3 = np.empty(4); k4 = np.empty(4); ys = np.empty(4)
    out = np.empty((n, 2))
    steps = 0
    t = 0.0
    for i in range(n):
        ts = i * dt_sample
        if i > 0:
            h0 = dt_sample / sub
            for s in range(sub):
                t_end = (i - 1) * dt_sample + (s + 1) * h0
                while t < t_end:
                    te = t_end
                    if period > 0.0:
                        # next edge after t
                        c = math.floor(t / period)
                        fall = c * period + width
                        nxt = fall if fall > t else (c + 1) * period
                        if nxt < te - 1e-15:
                            te = nxt
                    on = pulse_on(0.5 * (t + te), period, width)
                    rk4_step(t, y, te - t, par, wm, alpha_k if on else 0.0, k1, k2, k3, k4, ys)
                    steps += 1
                    t = te
        on = pulse_on(ts, period, width)
        a, b = stiff(ts, par, wm, alpha_k if on else 0.0)
        out[i, 0] = a * dz(y[0], par[8]) + par[6] * y[1]
        out[i, 1] = b * dz(y[2], par[9]) + par[7] * y[3]
    return out, steps


@njit(cache=True)
def rk4_sweep_point(y0, par, wm, alpha_k, period, width, strobe_s, strobes_total, per_strobe, record):
    """RK4 from y0 over strobes_total strobes of strobe_s, per_strobe steps
    each (pulse edges are multiples of the strobe, so steps land on them);
    returns the last `record` strobed states and the steps."""
    y = y0.copy()
    k1 = np.empty(4); k2 = np.empty(4); k3 = np.empty(4); k4 = np.empty(4); ys = np.empty(4)
    out = np.empty((record, 4))
    h = strobe_s / per_strobe
    steps = 0
    for k in range(strobes_total):
        t0 = k * strobe_s
        on = pulse_on(t0 + 0.5 * h, period, width)
        drop = alpha_k if on else 0.0
        for s in range(per_strobe):
            rk4_step(t0 + s * h, y, h, par, wm, drop, k1, k2, k3, k4, ys)
            steps += 1
        j = k - (strobes_total - record)
        if j >= 0:
            out[j, :] = y
    return out, steps


def speeds(p, rpm=None, omega1=None):
    z1, z2, z3, z4 = p["z"]
    wm1 = z1 * rpm * 2 * math.pi / 60 if rpm is not None else omega1 * p["wh"]
    return np.array([wm1, wm1 * z3 / z2])


def scipy_forces(p, wm, alpha_k, period, width, times, rtol):
    par = p["par"]
    edges = [0.0]
    if period > 0:
        n = 0
        while n * period < times[-1]:
            for e in (n * period, n * period + width):
                if 0.0 < e < times[-1]:
                    edges.append(e)
            n += 1
    edges = sorted(set(edges + [times[-1]]))
    atol = np.array([1, p["wh"], 1, p["wh"]]) * rtol * p["b1"]
    y = p["y0"].copy()
    f = np.empty((len(times), 2))
    nfev = steps = 0
    buf = np.empty(4)
    j = 0
    for a, b in zip(edges[:-1], edges[1:]):
        drop = alpha_k if pulse_on(0.5 * (a + b), period, width) else 0.0

        def fun(t, yy):
            rhs(t, yy, par, wm, drop, buf)
            return buf.copy()
        sel = times[(times >= a) & (times <= b)]
        sol = solve_ivp(fun, (a, b), y, method="DOP853", rtol=rtol, atol=atol, t_eval=sel)
        nfev += sol.nfev
        steps += len(sol.t)
        for t, col in zip(sol.t, sol.y.T):
            while j < len(times) and times[j] < t:
                j += 1
            if j < len(times) and times[j] == t:
                on = pulse_on(t, period, width)
                k1, k2 = stiff(t, par, wm, alpha_k if on else 0.0)
                f[j] = [k1 * dz(col[0], par[8]) + par[6] * col[1],
                        k2 * dz(col[2], par[9]) + par[7] * col[3]]
        y = sol.y[:, -1]
    return f, nfev


def best(fn):
    """Best CPU time (process_time: the machine is shared) of REPEATS runs
    after a warm-up run that compiles."""
    fn()
    times = []
    for _ in range(REPEATS):
        t = time.process_time()
        r = fn()
        times.append(time.process_time() - t)
    return min(times), r


def bench_point(p, skip_scipy):
    n = int(DURATION_S * FORCE_RATE_HZ)
    dt = 1.0 / FORCE_RATE_HZ
    wm = speeds(p, rpm=RPM)
    t2 = 2 * math.pi / wm[1]
    for degree in (0.0, FAULT_DEGREE):
        alpha_k = degree * p["par"][1]
        period = p["z"][2] * t2 if degree > 0 else 0.0
        ref, ref_steps = rk4_forces(p["y0"], p["par"], wm, alpha_k, period, t2, dt, n, 16)
        secs, (f, steps) = best(lambda: rk4_forces(p["y0"], p["par"], wm, alpha_k, period, t2,
                                                    dt, n, RK4_STEPS_PER_SAMPLE))
        err = np.abs(f - ref).max()
        print(f"bench point 50 s, {RPM} r/min, degree {degree}: numba RK4 {RK4_STEPS_PER_SAMPLE}/sample: "
              f"{secs * 1e3:.1f} ms CPU, {steps} steps, 0 rejected, {4 * steps} rhs, max force error {err:.2e} N "
              f"(reference RK4 16/sample, {ref_steps} steps)")
        if not skip_scipy:
            times = np.arange(n) * dt
            t = time.process_time()
            fs, nfev = scipy_forces(p, wm, alpha_k, period, t2, times, 1e-6)
            secs = time.process_time() - t
            print(f"  SciPy DOP853 rtol 1e-6 (piecewise between edges): {secs:.1f} s CPU, {nfev} rhs, "
                  f"rejected n/a, max force error {np.abs(fs - ref).max():.2e} N")
        sys.stdout.flush()


def bench_sweep(p, points=100):
    par = p["par"]
    total = 0.0
    steps = 0
    for omega1 in np.linspace(0.1, 1.5, points):
        wm = speeds(p, omega1=omega1)
        t1 = 2 * math.pi / wm[0]
        t2 = 2 * math.pi / wm[1]
        strobes_total = int(round(1600 * t1 / t2))
        record = int(round(400 * t1 / t2))
        per_strobe = max(1, math.ceil(t2 * p["wh"] / SWEEP_WH_DT))
        for degree in (0.0, FAULT_DEGREE):
            alpha_k = degree * par[1]
            period = p["z"][2] * t2 if degree > 0 else 0.0
            rk4_sweep_point(p["y0"], par, wm, alpha_k, period, t2, t2, 4, per_strobe, 2)  # compile
            t = time.process_time()
            _, s = rk4_sweep_point(p["y0"], par, wm, alpha_k, period, t2, t2, strobes_total,
                                   per_strobe, record)
            total += time.process_time() - t
            steps += s
    print(f"bifurcation {points} points x (healthy + faulty) x 1600 T1, numba RK4 one core, "
          f"w_h dt <= {SWEEP_WH_DT}: {total:.2f} s CPU, {steps} steps, 0 rejected, {4 * steps} rhs")


def once(p, degree):
    """One numba RK4 bench-point run and nothing else, for timing numba as a
    whole process (interpreter, imports, cached compile, run) against
    `gearfault simulate -o`: `/usr/bin/time python benches/peers.py --once 0.4`."""
    n = int(DURATION_S * FORCE_RATE_HZ)
    wm = speeds(p, rpm=RPM)
    t2 = 2 * math.pi / wm[1]
    period = p["z"][2] * t2 if degree > 0 else 0.0
    _, steps = rk4_forces(p["y0"], p["par"], wm, degree * p["par"][1], period, t2,
                          1.0 / FORCE_RATE_HZ, n, RK4_STEPS_PER_SAMPLE)
    print(f"numba RK4 once, degree {degree}: {steps} steps")


def main():
    p = load()
    if "--once" in sys.argv:
        once(p, float(sys.argv[sys.argv.index("--once") + 1]))
        return
    if "--sweep-only" not in sys.argv:
        bench_point(p, "--skip-scipy" in sys.argv)
    bench_sweep(p)


if __name__ == "__main__":
    main()
