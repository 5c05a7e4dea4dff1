#!/usr/bin/python3
"""Independent SciPy reference for the nonlinear quarter car (tyre lift-off, bump stop, actuator limit).

Self-contained (numpy + scipy only, no gaintune code), deterministic. Run with Debian's interpreter:
    /usr/bin/python3 tests/data/elements_reference.py      # -> tests/data/elements_reference.json

Model (physical coordinates, deviations from static equilibrium), the paper's tractor:
  M1 = 700 kg (sprung), M2 = 90 kg (unsprung), k1 = 62000 N/m, b1 = 500 N s/m, k2 = 570000 N/m (tyre),
  b2 = 22500 N s/m (tyre damping), g = 9.80665 m/s^2; static tyre load Fs = (M1 + M2) g.
  States xs, vs (body), xw, vw (wheel); y = xs - xw (suspension deflection), y' = vs - vw.
  Actuator: u = clamp(-(K0 xs + K1 vs + K2 y + K3 y'), -umax, umax) (umax infinite: no limit).
  Tyre: Ft_lin = k2 (r - xw) + b2 (r' - vw); lift-off on: Ft = max(Ft_lin, -Fs) (the contact force
    Fs + Ft cannot be negative); off: Ft = Ft_lin.
  Bump stop (compression c > 0, extension e > 0, stiffness ks): Fstop = ks (clamp(y, -c, e) - y); absent: 0.
  M1 vs' = b1 (vw - vs) + k1 (xw - xs) + u + Fstop
  M2 vw' = b1 (vs - vw) + k1 (xs - xw) - u - Fstop + Ft
  Initial state all zero at t = 0.
  Roads (t >= 0): ramp_step(A, T): r = A t / T on [0, T], then A; r' = A / T on (0, T), 0 after.
                  bump(A, D): r = A sin(pi t / D) on [0, D], 0 after; r' = A pi / D cos(pi t / D) on [0, D), 0 after.

Method: hybrid simulation. scipy.integrate.solve_ivp, method Radau, rtol 1e-10, atol 1e-12 (per state),
  right-hand side of the current MODE (each element free / "hi" at its upper / "lo" at its lower bound;
  in a fixed mode the right-hand side is linear and smooth; its constant Jacobian is passed to Radau).
  Terminal events on the switching quantities: Ft_lin + Fs (tyre contact), y - e and y + c (stop),
  u_lin - umax and u_lin + umax (actuator, u_lin = the unclipped -K z). Each event function is armed
  only in the direction that leaves the current mode, so the mode after an event follows from the
  direction of the crossing; the integration is restarted there in that mode. The integration is also
  restarted at the road's breakpoint (t = T for ramp_step, t = D for bump), where r' jumps; there the
  modes are re-determined from the signs of the switching quantities with the new r' (a switch there
  is listed as an event at the breakpoint's time). With lift-off off, Ft_lin + Fs is tracked by a
  non-terminal event (no mode change) for airborne_time_s.
  Outputs from the dense output of each segment on a uniform 1 ms grid; values at a discontinuity
  (t = T, t = D; only the contact force jumps) are right limits (the segment that starts there).
  Stored arrays are every 10th sample (10 ms). airborne_time_s and time_on_stop_s are sums of
  intervals between event times; min_contact_force_N, min_free_contact_force_N (Fs + Ft_lin, the load a
  tyre that could pull would carry) and max_abs_deflection_m are over the 1 ms grid.
  Accuracy: every case is run a second time at rtol 1e-12, atol 1e-14; "self_check" holds the largest
  absolute difference between the two runs (xs, xw, contact force, u over the 1 ms grid; event times).
"""
import json
import math
import os

import numpy as np
import scipy
from scipy.integrate import solve_ivp

M1, M2, K1S, B1, K2T, B2T, G = 700.0, 90.0, 62000.0, 500.0, 570000.0, 22500.0, 9.80665
FS = (M1 + M2) * G
HORIZON, DT = 3.0, 1e-3
TOL = (1e-10, 1e-12)
TOL_CHECK = (1e-12, 1e-14)

CASES = [
    dict(name="liftoff_passive_ramped_step", K=[0.0, 0.0, 0.0, 0.0], umax=math.inf, lift_off=True,
         stop=None, road=dict(type="ramp_step", amplitude=0.25, rise_time_s=0.05)),
    dict(name="liftoff_stop_skyhook_bump", K=[0.0, 3000.0, 0.0, 0.0], umax=2000.0, lift_off=True,
         stop=dict(compression_m=0.04, extension_m=0.04, stiffness_N_per_m=2e6),
         road=dict(type="bump", amplitude=0.25, duration_s=0.5)),
    dict(name="stop_passive_ramped_step", K=[0.0, 0.0, 0.0, 0.0], umax=math.inf, lift_off=False,
         stop=dict(compression_m=0.03, extension_m=0.03, stiffness_N_per_m=1e6),
         road=dict(type="ramp_step", amplitude=0.25, rise_time_s=0.05)),
]

# element -> mode -> [(switching quantity, direction that leaves the mode, new mode)]
TRANSITIONS = {
    "tyre_contact": {"free": [("contact", -1, "lo")], "lo": [("contact", +1, "free")]},
    "bump_stop": {"free": [("stop_hi", +1, "hi"), ("stop_lo", -1, "lo")],
                  "hi": [("stop_hi", -1, "free")], "lo": [("stop_lo", +1, "free")]},
    "actuator": {"free": [("u_hi", +1, "hi"), ("u_lo", -1, "lo")],
                 "hi": [("u_hi", -1, "free")], "lo": [("u_lo", +1, "free")]},
}


def breakpoint_of(case):
    rd = case["road"]
    return rd["rise_time_s"] if rd["type"] == "ramp_step" else rd["duration_s"]


def road(case, seg, t):
    """r, r' on road segment seg (0: before the breakpoint, 1: after)."""
    rd, zero = case["road"], 0.0 * np.asarray(t, dtype=float)
    A = rd["amplitude"]
    if rd["type"] == "ramp_step":
        T = rd["rise_time_s"]
        return (A * t / T, zero + A / T) if seg == 0 else (zero + A, zero)
    w = math.pi / rd["duration_s"]
    return (A * np.sin(w * t), A * w * np.cos(w * t)) if seg == 0 else (zero, zero)


def evaluate(case, seg, modes, t, z):
    """Forces and switching quantities at (t, z) in the given modes (z may be 4 x n)."""
    xs, vs, xw, vw = z
    r, rdot = road(case, seg, t)
    y, yd = xs - xw, vs - vw
    K0, K1, K2, K3 = case["K"]
    ftl = K2T * (r - xw) + B2T * (rdot - vw)
    ulin = -(K0 * xs + K1 * vs + K2 * y + K3 * yd)
    umax, stop = case["umax"], case["stop"]
    ft = ftl if modes.get("tyre_contact", "free") == "free" else 0.0 * ftl - FS
    am = modes.get("actuator", "free")
    u = ulin if am == "free" else 0.0 * ulin + (umax if am == "hi" else -umax)
    sm, fstop = modes.get("bump_stop", "free"), 0.0 * y
    if sm == "hi":
        fstop = stop["stiffness_N_per_m"] * (stop["extension_m"] - y)
    elif sm == "lo":
        fstop = stop["stiffness_N_per_m"] * (-stop["compression_m"] - y)
    sw = {"contact": ftl + FS, "u_hi": ulin - umax, "u_lo": ulin + umax}
    if stop is not None:
        sw["stop_hi"], sw["stop_lo"] = y - stop["extension_m"], y + stop["compression_m"]
    return dict(y=y, ft=ft, u=u, fstop=fstop, sw=sw)


def rhs(case, seg, modes, t, z):
    xs, vs, xw, vw = z
    q = evaluate(case, seg, modes, t, z)
    f1 = B1 * (vw - vs) + K1S * (xw - xs) + q["u"] + q["fstop"]
    return np.array([vs, f1 / M1, vw, (q["ft"] - f1) / M2])


def elements_of(case):
    els = ["tyre_contact"] if case["lift_off"] else []
    if case["stop"] is not None:
        els.append("bump_stop")
    if math.isfinite(case["umax"]):
        els.append("actuator")
    return els


def modes_from_signs(case, q):
    sw, modes = q["sw"], {}
    for el in elements_of(case):
        if el == "tyre_contact":
            modes[el] = "lo" if sw["contact"] < 0 else "free"
        else:
            hi, lo = ("stop_hi", "stop_lo") if el == "bump_stop" else ("u_hi", "u_lo")
            modes[el] = "hi" if sw[hi] > 0 else ("lo" if sw[lo] < 0 else "free")
    return modes


def make_event(case, seg, modes, key, direction, terminal):
    def fun(t, z):
        return evaluate(case, seg, modes, t, z)["sw"][key]
    fun.terminal, fun.direction = terminal, direction
    return fun


def simulate(case, rtol, atol):
    tb, t0, z, seg = breakpoint_of(case), 0.0, np.zeros(4), 0
    modes = modes_from_signs(case, evaluate(case, 0, {}, 0.0, z))
    events, segments, neg_contact = [], [], []  # neg_contact: (t, Fs + Ft_lin < 0) changes
    neg = False
    while t0 < HORIZON:
        t_end = tb if seg == 0 else HORIZON
        trans = [(el, key, d, new) for el, m in modes.items() for key, d, new in TRANSITIONS[el][m]]
        evs = [make_event(case, seg, dict(modes), key, d, True) for _, key, d, _ in trans]
        if not case["lift_off"]:
            evs.append(make_event(case, seg, dict(modes), "contact", 0, False))
        f = lambda t, zz, s=seg, m=dict(modes): rhs(case, s, m, t, zz)
        f0 = f(t0, np.zeros(4))
        jac = np.column_stack([f(t0, e) - f0 for e in np.eye(4)])
        sol = solve_ivp(f, (t0, t_end), z, method="Radau", rtol=rtol, atol=atol, jac=jac,
                        events=evs, dense_output=True)
        assert sol.success, sol.message
        t1 = sol.t[-1]
        segments.append((t0, t1, sol.sol, seg, dict(modes)))
        if not case["lift_off"]:
            for te in sol.t_events[-1]:
                neg = not neg
                neg_contact.append((te, neg))
        if sol.status == 1:  # a terminal event: switch the element that triggered it
            hits = [(sol.t_events[i][0], i) for i in range(len(trans)) if len(sol.t_events[i])]
            te, i = min(hits)
            assert te > t0 and te == t1
            el, _, _, new = trans[i]
            modes[el] = new
            events.append(dict(t=float(te), element=el, to=new))
            if el == "tyre_contact":
                neg_contact.append((te, new == "lo"))
            t0, z = te, sol.y_events[i][0]
        else:  # the road's breakpoint (or the horizon)
            t0, z = t_end, sol.y[:, -1]
            if seg == 0:
                seg = 1
                q = evaluate(case, seg, modes, t0, z)
                for el, m in modes_from_signs(case, q).items():
                    if m != modes[el]:
                        modes[el] = m
                        events.append(dict(t=float(t0), element=el, to=m))
                        if el == "tyre_contact":
                            neg_contact.append((t0, m == "lo"))
                if not case["lift_off"] and (q["sw"]["contact"] < 0) != neg:
                    neg = not neg
                    neg_contact.append((t0, neg))
    # outputs on the 1 ms grid; a grid point on a segment boundary belongs to the later segment
    t = np.arange(int(round(HORIZON / DT)) + 1) * DT
    out = {k: np.full(t.size, np.nan) for k in ("xs", "xw", "y", "contact_force_N", "u_N", "free_contact_force_N")}
    for k, (a, b, dense, s, m) in enumerate(segments):
        last = k == len(segments) - 1
        idx = np.nonzero((t >= a) & ((t <= b) if last else (t < b)))[0]
        zz = dense(t[idx]) if idx.size else np.zeros((4, 0))
        q = evaluate(case, s, m, t[idx], zz)
        out["xs"][idx], out["xw"][idx], out["y"][idx] = zz[0], zz[2], q["y"]
        out["contact_force_N"][idx], out["u_N"][idx] = FS + q["ft"], q["u"]
        out["free_contact_force_N"][idx] = q["sw"]["contact"]  # Fs + Ft_lin: what a tyre that could pull would carry
    assert all(np.all(np.isfinite(v)) for v in out.values())
    on_stop = time_true([(e["t"], e["to"] != "free") for e in events if e["element"] == "bump_stop"])
    return dict(t=t, out=out, events=events, airborne=time_true(neg_contact), on_stop=on_stop)


def time_true(changes):
    """Total time a flag is true; changes = [(t, new flag)] in time order, false at t = 0."""
    total, since = 0.0, None
    for t, flag in changes:
        if flag and since is None:
            since = t
        elif not flag and since is not None:
            total, since = total + (t - since), None
    return total + (HORIZON - since if since is not None else 0.0)


def run_case(case):
    r, c = simulate(case, *TOL), simulate(case, *TOL_CHECK)
    seq = [(e["element"], e["to"]) for e in r["events"]]
    assert seq == [(e["element"], e["to"]) for e in c["events"]], "event sequences differ"
    count = lambda el, to=None: sum(1 for e in r["events"] if e["element"] == el and to in (None, e["to"]))
    name = case["name"]
    if name == "liftoff_passive_ramped_step":
        assert count("tyre_contact", "lo") >= 1, name + ": no lift-off"
    elif name == "liftoff_stop_skyhook_bump":
        assert count("tyre_contact", "lo") >= 1, name + ": no lift-off"
        assert count("bump_stop") >= 1, name + ": no stop contact"
        assert count("actuator") >= 1, name + ": no actuator-limit switch"
    else:
        assert count("bump_stop") >= 1, name + ": no stop contact"
    o, oc = r["out"], c["out"]
    diff = lambda k: float(np.max(np.abs(o[k] - oc[k])))
    dt_ev = max([abs(a["t"] - b["t"]) for a, b in zip(r["events"], c["events"])], default=0.0)
    every = 10
    return {
        "name": name, "K": [float(k) for k in case["K"]],
        "max_force_N": case["umax"] if math.isfinite(case["umax"]) else None,
        "tyre_lift_off": case["lift_off"], "bump_stop": case["stop"], "road": case["road"],
        "horizon_s": HORIZON, "events": r["events"],
        "t": [float(x) for x in r["t"][::every]],
        **{k: [float(x) for x in o[k][::every]] for k in ("xs", "xw", "y", "contact_force_N", "u_N")},
        "airborne_time_s": float(r["airborne"]),
        "min_contact_force_N": float(np.min(o["contact_force_N"])),
        "min_free_contact_force_N": float(np.min(o["free_contact_force_N"])),
        "max_abs_deflection_m": float(np.max(np.abs(o["y"]))),
        "time_on_stop_s": float(r["on_stop"]),
        "self_check": {"max_abs_diff_xs": diff("xs"), "max_abs_diff_xw": diff("xw"),
                       "max_abs_diff_contact_force_N": diff("contact_force_N"),
                       "max_abs_diff_u_N": diff("u_N"), "max_abs_diff_event_t": float(dt_ev)},
    }


def main():
    doc = {"generator": "tests/data/elements_reference.py", "scipy": scipy.__version__,
           "numpy": np.__version__,
           "method": "hybrid solve_ivp Radau rtol 1e-10 atol 1e-12, mode-wise linear RHS, terminal events "
                     "on the switching quantities, restart at events and road breakpoints, dense output "
                     "on a 1 ms grid (right limits at discontinuities), stored every 10 ms; self_check vs "
                     "rtol 1e-12 atol 1e-14",
           "cases": [run_case(c) for c in CASES]}
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "elements_reference.json")
    with open(path, "w") as fh:
        json.dump(doc, fh, indent=1)
        fh.write("\n")
    for c in doc["cases"]:
        print(c["name"], len(c["events"]), "events; airborne", c["airborne_time_s"], "on stop",
              c["time_on_stop_s"], "min Fc", c["min_contact_force_N"], "max|y|", c["max_abs_deflection_m"])
        for e in c["events"][:8]:
            print("   %.12f %s -> %s" % (e["t"], e["element"], e["to"]))
        print("   self_check", c["self_check"])


if __name__ == "__main__":
    main()
