#!/usr/bin/python3
"""SciPy peer for the nonlinear (hybrid) quarter car: how fast the fastest reasonable solve_ivp code
simulates the 10 s tractor scenario with tyre lift-off, bump stop and actuator saturation, events
located, outputs on the 1 ms grid. gaintune's CVODE engine is compared against it (target: >= 50x
faster than solve_ivp BDF or Radau on the same model, same events, same run).

Model and hybrid method: exactly tests/data/elements_reference.py (see its docstring), case
"liftoff_stop_skyhook_bump" (K = [0, 3000, 0, 0] on [xs, vs, y, y'], |u| <= 2000 N, lift-off on,
bump stop 0.04 / 0.04 m, 2e6 N/m, half-sine bump 0.25 m over 0.5 s), horizon 10 s (a parameter).
Modes per element (tyre free/lo, stop free/hi/lo, actuator free/hi/lo); terminal events armed only
in the direction that leaves the current mode; restart at each event and at the road breakpoint
t = 0.5 s (modes re-determined from the signs there); outputs xs, xw, y, Fs + Ft, u on the 1 ms grid
(10001 samples, right limits at segment boundaries) from each segment's dense output.

Fastest reasonable form (measured with scipy 1.10 / numpy 1.24, one core; solver overhead per step
dominates, the model functions take < 10 % of the time):
  * everything is precomputed once per mode (all 18) and road segment: in a mode the right-hand side
    is z' = A z + c (+ the road terms while the tyre touches: G [1, sin wt, cos wt]), one 4x4
    matrix-vector product, 1.1 us (2.4 us with the road terms) vs 5.4 us for the reference's
    evaluate()-dict form; the reference's code as a whole is ~1.3x slower than this (Radau);
  * the Jacobian is the constant A, passed as an array to Radau/BDF (never re-evaluated: njev = 0),
    and as a callable returning that array to LSODA (which requires a callable); a callable for
    Radau/BDF or no Jacobian (finite differences) was the same or up to ~20 % slower;
  * vectorized=True (with a broadcasting RHS) was 0-20 % slower: with an analytic Jacobian it is
    never used, and single calls then pay a reshape;
  * events are scalar expressions on the state (z[0] - z[2] - e etc., 0.4 us vs 3.6 us for the
    reference's; np.dot on a 4-vector alone costs 0.7 us); only the events leaving the mode are armed;
  * outputs: dense_output=True and one vectorised OdeSolution call per segment, then the mode's
    output expressions on arrays; t_eval = the grid gave the same time (within 1-3 %, noise), and
    carrying the last step size into first_step of the next segment gave nothing.
  The per-mode precomputation (build(), ~0.6 ms) is done once outside the timed region; each timed
  repetition is the whole 10 s simulation including the 1 ms outputs.
Accuracy: every method at the benchmark tolerance is compared against Radau at rtol 1e-10,
  atol 1e-13 (xs, xw over the grid; event times), and the 3 s form is checked against
  tests/data/elements_reference.json (event sequence, times within 1e-7 s, airborne / on-stop times).

Run (Debian's interpreter; N repetitions, default 9):
    /usr/bin/python3 bench/peers/scipy_hybrid_peer.py 9 > bench/out/peers/scipy_hybrid.json
"""
import json
import math
import os
import statistics
import sys
import time

import numpy as np
import scipy
from scipy.integrate import solve_ivp

M1, M2, K1S, B1, K2T, B2T, G = 700.0, 90.0, 62000.0, 500.0, 570000.0, 22500.0, 9.80665
FS = (M1 + M2) * G
CASE = dict(name="liftoff_stop_skyhook_bump", M1=M1, M2=M2, k1=K1S, b1=B1, k2=K2T, b2=B2T, g=G,
            K=[0.0, 3000.0, 0.0, 0.0], max_force_N=2000.0, tyre_lift_off=True,
            bump_stop=dict(compression_m=0.04, extension_m=0.04, stiffness_N_per_m=2e6),
            road=dict(type="bump", amplitude=0.25, duration_s=0.5), horizon_s=10.0, dt_s=1e-3)
RTOL, ATOL = 1e-6, 2.5e-10          # gaintune's atol 1e-9 per unit input amplitude x 0.25 m
REF_TOL = (1e-10, 1e-13)
ELEMENTS = ("tyre_contact", "bump_stop", "actuator")
# element -> mode -> [(switching quantity, direction that leaves the mode, new mode)]
TRANSITIONS = (
    {"free": [("contact", -1, "lo")], "lo": [("contact", +1, "free")]},
    {"free": [("stop_hi", +1, "hi"), ("stop_lo", -1, "lo")], "hi": [("stop_hi", -1, "free")],
     "lo": [("stop_lo", +1, "free")]},
    {"free": [("u_hi", +1, "hi"), ("u_lo", -1, "lo")], "hi": [("u_hi", -1, "free")],
     "lo": [("u_lo", +1, "free")]})
ALL_MODES = [(a, b, c) for a in ("free", "lo") for b in ("free", "hi", "lo") for c in ("free", "hi", "lo")]


def build(case=CASE):
    """Per (mode, road segment): rhs, constant Jacobian, armed events, output function."""
    K0, K1, K2, K3 = case["K"]
    kz = np.array([K0 + K2, K1 + K3, -K2, -K3])           # u_lin = -kz . z, z = [xs, vs, xw, vw]
    k0, k1, k2, k3 = (float(v) for v in kz)
    umax, st = case["max_force_N"], case["bump_stop"]
    ks, ce, ee = st["stiffness_N_per_m"], st["compression_m"], st["extension_m"]
    A_r, D = case["road"]["amplitude"], case["road"]["duration_s"]
    w = math.pi / D
    ar, ad = K2T * A_r, B2T * A_r * w                      # k2 r + b2 r' = ar sin(w t) + ad cos(w t)
    sin, cos = math.sin, math.cos
    def sw(key, seg):  # a fresh function per use (solve_ivp reads .terminal / .direction from it)
        if key == "contact":
            if seg == 0:
                return lambda t, z: FS - K2T * z[2] - B2T * z[3] + ar * sin(w * t) + ad * cos(w * t)
            return lambda t, z: FS - K2T * z[2] - B2T * z[3]
        if key in ("stop_hi", "stop_lo"):
            off = -ee if key == "stop_hi" else ce
            return lambda t, z: z[0] - z[2] + off
        off = -umax if key == "u_hi" else umax
        return lambda t, z: off - (k0 * z[0] + k1 * z[1] + k2 * z[2] + k3 * z[3])
    table = {}
    for modes in ALL_MODES:
        tm, sm, am = modes
        a1 = np.array([-K1S, -B1, K1S, B1]); c1 = 0.0          # f1 = a1 z + c1 (+ u + Fstop)
        if am == "free":
            a1 = a1 - kz
        else:
            c1 += umax if am == "hi" else -umax
        if sm != "free":
            a1 = a1 + ks * np.array([-1.0, 0.0, 1.0, 0.0]); c1 += ks * (ee if sm == "hi" else -ce)
        aT, cT = (np.array([0.0, 0.0, -K2T, -B2T]), 0.0) if tm == "free" else (np.zeros(4), -FS)
        A = np.array([[0.0, 1.0, 0.0, 0.0], a1 / M1, [0.0, 0.0, 0.0, 1.0], (aT - a1) / M2])
        c = np.array([0.0, c1 / M1, 0.0, (cT - c1) / M2])
        Gr = np.column_stack([c, [0.0, 0.0, 0.0, ar / M2], [0.0, 0.0, 0.0, ad / M2]])
        trans = [(i, key, d, new) for i, el in enumerate(ELEMENTS) for key, d, new in TRANSITIONS[i][modes[i]]]
        for seg in (0, 1):
            if seg == 0 and tm == "free":
                f = lambda t, z, A=A, Gr=Gr: A @ z + Gr @ np.array((1.0, sin(w * t), cos(w * t)))
            else:
                f = lambda t, z, A=A, c=c: A @ z + c
            evs = []
            for _, key, d, _ in trans:
                e = sw(key, seg)
                e.terminal, e.direction = True, d
                evs.append(e)

            def outputs(t, Z, seg=seg, tm=tm, am=am):
                xs, vs, xw, vw = Z
                if tm == "free":
                    fc = FS - K2T * xw - B2T * vw
                    if seg == 0:
                        fc = fc + ar * np.sin(w * t) + ad * np.cos(w * t)
                else:
                    fc = np.zeros_like(xs)
                u = -(kz @ Z) if am == "free" else np.full_like(xs, umax if am == "hi" else -umax)
                return xs, xw, xs - xw, fc, u
            table[modes, seg] = (f, A, evs, trans, outputs)
    keys = ("contact", "stop_hi", "stop_lo", "u_hi", "u_lo")
    return dict(table=table, sw=[{k: sw(k, seg) for k in keys} for seg in (0, 1)], tb=D)


def modes_from_signs(P, seg, t, z):
    s = {k: g(t, z) for k, g in P["sw"][seg].items()}
    return ("lo" if s["contact"] < 0 else "free",
            "hi" if s["stop_hi"] > 0 else ("lo" if s["stop_lo"] < 0 else "free"),
            "hi" if s["u_hi"] > 0 else ("lo" if s["u_lo"] < 0 else "free"))


def time_true(changes, horizon):
    total, since = 0.0, None
    for t, flag in changes:
        if flag and since is None:
            since = t
        elif not flag and since is not None:
            total, since = total + (t - since), None
    return total + (horizon - since if since is not None else 0.0)


def simulate(method, rtol, atol, horizon=CASE["horizon_s"], P=None, dt=CASE["dt_s"]):
    P = P or build()
    table, tb = P["table"], P["tb"]
    tgrid = np.arange(int(round(horizon / dt)) + 1) * dt
    out = np.empty((5, tgrid.size))
    t0, z, seg = 0.0, np.zeros(4), 0
    modes = modes_from_signs(P, 0, 0.0, z)
    events, stats = [], dict(nfev=0, njev=0, nlu=0, segments=0)
    while t0 < horizon:
        t_end = min(tb, horizon) if seg == 0 else horizon
        f, A, evs, trans, outputs = table[modes, seg]
        jac = A if method != "LSODA" else (lambda t, y, A=A: A)
        sol = solve_ivp(f, (t0, t_end), z, method=method, rtol=rtol, atol=atol, jac=jac,
                        events=evs, dense_output=True)
        assert sol.success, sol.message
        for k in ("nfev", "njev", "nlu"):
            stats[k] += int(getattr(sol, k))
        stats["segments"] += 1
        t1 = sol.t[-1]
        last = sol.status == 0 and t_end >= horizon
        i0, i1 = np.searchsorted(tgrid, [t0, t1], side="left")
        if last:
            i1 = tgrid.size
        if i1 > i0:  # grid points in [t0, t1) (or [t0, t1] at the horizon); later segments own t1
            out[:, i0:i1] = outputs(tgrid[i0:i1], sol.sol(tgrid[i0:i1]))
        if sol.status == 1:
            te, i = min((sol.t_events[i][0], i) for i in range(len(trans)) if len(sol.t_events[i]))
            el, _, _, new = trans[i]
            modes = modes[:el] + (new,) + modes[el + 1:]
            events.append((float(te), ELEMENTS[el], new))
            t0, z = te, sol.y_events[i][0]
        else:
            t0, z = t_end, sol.y[:, -1]
            if seg == 0 and t0 < horizon:
                seg = 1
                new_modes = modes_from_signs(P, 1, t0, z)
                events += [(float(t0), ELEMENTS[k], m) for k, m in enumerate(new_modes) if m != modes[k]]
                modes = new_modes
    air = time_true([(t, m == "lo") for t, el, m in events if el == "tyre_contact"], horizon)
    stop = time_true([(t, m != "free") for t, el, m in events if el == "bump_stop"], horizon)
    return dict(events=events, airborne_time_s=air, time_on_stop_s=stop, t=tgrid, out=out, **stats)


def reference_check_3s(P):
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "data",
                        "elements_reference.json")
    ref = next(c for c in json.load(open(path))["cases"] if c["name"] == CASE["name"])
    r = simulate("Radau", 1e-10, 1e-12, horizon=ref["horizon_s"], P=P)
    seq = [(el, m) for _, el, m in r["events"]]
    assert seq == [(e["element"], e["to"]) for e in ref["events"]], "event sequence differs from the reference"
    dte = max(abs(a[0] - b["t"]) for a, b in zip(r["events"], ref["events"]))
    da, ds = abs(r["airborne_time_s"] - ref["airborne_time_s"]), abs(r["time_on_stop_s"] - ref["time_on_stop_s"])
    assert dte < 1e-7 and da < 1e-7 and ds < 1e-7, (dte, da, ds)
    dxs = float(np.max(np.abs(r["out"][0, ::10] - np.array(ref["xs"]))))
    dxw = float(np.max(np.abs(r["out"][1, ::10] - np.array(ref["xw"]))))
    return dict(horizon_s=ref["horizon_s"], method="Radau", rtol=1e-10, atol=1e-12, passed=True,
                n_events=len(seq), event_sequence_matches=True, max_event_time_diff_s=dte,
                airborne_time_diff_s=da, time_on_stop_diff_s=ds,
                max_abs_diff_xs_m_10ms=dxs, max_abs_diff_xw_m_10ms=dxw)


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 9
    tb0 = time.perf_counter(); P = build(); t_build = time.perf_counter() - tb0
    check = reference_check_3s(P)
    ref = simulate("Radau", *REF_TOL, P=P)
    methods = {}
    for m in ("Radau", "BDF", "LSODA"):
        times = []
        for _ in range(n):
            t_0 = time.perf_counter()
            r = simulate(m, RTOL, ATOL, P=P)
            times.append(time.perf_counter() - t_0)
        same = [(el, mo) for _, el, mo in r["events"]] == [(el, mo) for _, el, mo in ref["events"]]
        methods[m] = dict(
            median_s=statistics.median(times), times_s=times,
            **{k: r[k] for k in ("nfev", "njev", "nlu", "segments")},
            events=[list(e) for e in r["events"]], n_events=len(r["events"]), event_sequence_matches_reference=same,
            airborne_time_s=r["airborne_time_s"], time_on_stop_s=r["time_on_stop_s"],
            max_abs_diff_xs_m=float(np.max(np.abs(r["out"][0] - ref["out"][0]))),
            max_abs_diff_xw_m=float(np.max(np.abs(r["out"][1] - ref["out"][1]))),
            max_event_time_diff_s=(max(abs(a[0] - b[0]) for a, b in zip(r["events"], ref["events"]))
                                   if same else None))
    fastest = min(methods, key=lambda k: methods[k]["median_s"])
    doc = dict(generator="bench/peers/scipy_hybrid_peer.py", scipy=scipy.__version__, numpy=np.__version__,
               case=CASE, rtol=RTOL, atol=ATOL, repetitions=n, build_s=t_build,
               reference=dict(method="Radau", rtol=REF_TOL[0], atol=REF_TOL[1], n_events=len(ref["events"]),
                              airborne_time_s=ref["airborne_time_s"], time_on_stop_s=ref["time_on_stop_s"]),
               methods=methods, fastest=fastest, reference_check_3s=check)
    json.dump(doc, sys.stdout, indent=1)
    sys.stdout.write("\n")
    err = sys.stderr
    print("scipy %s, %s, %d reps, rtol %g atol %g, horizon %g s" % (scipy.__version__, CASE["name"], n, RTOL,
                                                                   ATOL, CASE["horizon_s"]), file=err)
    for m, d in methods.items():
        print("  %-5s median %8.2f ms  nfev %6d njev %4d nlu %5d segments %3d events %2d  |dxs| %.1e |dxw| %.1e "
              "|dt_ev| %s" % (m, 1e3 * d["median_s"], d["nfev"], d["njev"], d["nlu"], d["segments"], d["n_events"],
                              d["max_abs_diff_xs_m"], d["max_abs_diff_xw_m"], d["max_event_time_diff_s"]), file=err)
    print("  fastest: %s; reference: %d events, airborne %.6f s, on stop %.6f s" % (
        fastest, len(ref["events"]), ref["airborne_time_s"], ref["time_on_stop_s"]), file=err)
    print("  3 s check vs elements_reference.json: passed, %d events, max |dt| %.1e s" % (
        check["n_events"], check["max_event_time_diff_s"]), file=err)


if __name__ == "__main__":
    main()
