#!/usr/bin/python3
"""Independent SciPy reference for the nonlinear half car (tyre lift-off, bump stops, actuator limit,
actuator lag with a rate limit), per axle.

Self-contained (numpy + scipy only, no gaintune code), deterministic. Run with Debian's interpreter:
    /usr/bin/python3 tests/data/half_car_elements_reference.py   # -> tests/data/half_car_elements_reference.json

Model (pitch plane, physical coordinates, deviations from static equilibrium), the parameters of
half_car_reference.py:
  M = 1967 kg (body), I = 2283 kg m^2 (pitch), a = 1.449 m (cg to front axle), b = 0.801 m (cg to rear
  axle), v = 8/3.6 m/s, D = (a + b) / v (rear road delay), g = 9.80665 m/s^2.
  Front axle: m_f = 90 kg, k_f = 62000 N/m, c_f = 500 N s/m, kt_f = 570000 N/m, ct_f = 1700 N s/m.
  Rear axle:  m_r = 200 kg, k_r = 112500 N/m, c_r = 905 N s/m, kt_r = 700000 N/m, ct_r = 2600 N s/m.
  Static tyre loads Fs_f = (M b / (a + b) + m_f) g, Fs_r = (M a / (a + b) + m_r) g.
  States q = [z, z', theta, theta', zw_f, zw_f', zw_r, zw_r'] (z heave of the body's centre of gravity,
  up; theta pitch, nose up; zw_i wheel displacement, up), with an actuator lag also [A_f, A_r].
  zb_f = z + a theta, zb_r = z - b theta (body at the axles); y_i = zb_i - zw_i (suspension
  deflection), y_i' = zb_i' - zw_i'.
  Controller: x = [z, z', theta, theta', y_f, y_f', y_r, y_r'], u_lin = -K x (K 2 x 8, row 0 the front
    actuator, row 1 the rear), u_i = clamp(u_lin_i, -umax, umax) (umax infinite: no limit).
  Actuator: ideal A_i = u_i; or a lag tau: A_i' = clip((u_i - A_i) / tau, -rate, rate) (rate infinite:
    no rate limit).
  Tyre: Ft_lin_i = kt_i (r_i - zw_i) + ct_i (r_i' - zw_i'); lift-off on: Ft_i = max(Ft_lin_i, -Fs_i)
    (the contact force Fs_i + Ft_i cannot be negative); off: Ft_i = Ft_lin_i.
  Bump stop (same on both axles; compression c > 0, extension e > 0, stiffness ks):
    Fstop_i = ks (clamp(y_i, -c, e) - y_i); absent: 0.
  Suspension force on the body (up) at axle i: F_i = k_i (zw_i - zb_i) + c_i (zw_i' - zb_i') + A_i + Fstop_i.
  M z'' = F_f + F_r;  I theta'' = a F_f - b F_r;  m_i zw_i'' = -F_i + Ft_i.
  Initial state all zero at t = 0.
  Roads: r_f(t) = road(t), r_r(t) = road(t - D) (0 for t < D), with (t >= 0)
    ramp_step(A, T): road = A t / T on [0, T], then A; road' = A / T on (0, T), 0 after.
    bump(A, Dur): road = A sin(pi t / Dur) on [0, Dur], 0 after; road' = A pi / Dur cos(pi t / Dur) on
      [0, Dur), 0 after.
  Road breakpoints: T (Dur) for the front; D and D + T (D + Dur) for the rear.

Method: hybrid simulation, as elements_reference.py. scipy.integrate.solve_ivp, method Radau, rtol 1e-10,
  atol 1e-12 (per state), right-hand side of the current MODE (each element free / "hi" at its upper /
  "lo" at its lower bound; in a fixed mode the right-hand side is affine in the state and smooth in t;
  its constant Jacobian is passed to Radau). Elements per axle i in {front, rear}:
    <i>_tyre_contact (lift-off on): switching quantity Fs_i + Ft_lin_i; modes free / lo (Ft_i = -Fs_i).
    <i>_bump_stop (stops present): y_i - e (free -> hi) and y_i + c (free -> lo).
    <i>_actuator (umax finite): u_lin_i - umax (free -> hi, u_i = umax) and u_lin_i + umax (free -> lo).
    <i>_actuator_rate (lag with a finite rate): (u_i - A_i)/tau - rate (free -> hi, A_i' = rate) and
      (u_i - A_i)/tau + rate (free -> lo, A_i' = -rate), u_i the limited command in its current mode.
  Terminal events on the switching quantities, each armed only in the direction that leaves the
  current mode, so the mode after an event follows from the direction of the crossing; the integration
  is restarted there in that mode. The integration is also restarted at every breakpoint of either
  road, where r_i' jumps; there the modes are re-determined from the signs of the switching quantities
  with the new road piece (a switch there is listed as an event at the breakpoint's time).
  Outputs from the dense output of each segment on a uniform 1 ms grid; values at a discontinuity
  (a road breakpoint; only the contact forces jump) are right limits (the segment that starts there).
  Stored arrays are every 10th sample (10 ms). airborne_time_s_* (mode lo of the tyre contact),
  time_on_stop_s_* (stop not free) and time_at_rate_limit_s_* (rate element not free) are sums of
  intervals between event times (0 when the element is absent); min_contact_force_N_* is over the 1 ms
  grid.
  Accuracy: every case is run a second time at rtol 1e-12, atol 1e-14 (the event sequences must be
  equal); "self_check" holds the largest absolute difference between the two runs (z, theta, zw_f, zw_r,
  contact forces, u (and A with a lag) over the 1 ms grid; event times).
  The linear closed loop (all elements free) is checked to be stable: "linear_closed_loop_max_real_pole".
"""
import json
import math
import os

import numpy as np
import scipy
from scipy.integrate import solve_ivp

P = dict(M=1967.0, I=2283.0, a=1.449, b=0.801, v=8 / 3.6, g=9.80665,
         m_f=90.0, k_f=62000.0, c_f=500.0, kt_f=570000.0, ct_f=1700.0,
         m_r=200.0, k_r=112500.0, c_r=905.0, kt_r=700000.0, ct_r=2600.0)
M, I, A_CG, B_CG, G = P["M"], P["I"], P["a"], P["b"], P["g"]
DELAY = (A_CG + B_CG) / P["v"]
FS = ((M * B_CG / (A_CG + B_CG) + P["m_f"]) * G, (M * A_CG / (A_CG + B_CG) + P["m_r"]) * G)
AXLES = ("front", "rear")
ARM = (A_CG, -B_CG)  # zb_i = z + ARM_i theta; moment arm of F_i about the cg
MW = (P["m_f"], P["m_r"])
KS = (P["k_f"], P["k_r"])
CS = (P["c_f"], P["c_r"])
KT = (P["kt_f"], P["kt_r"])
CT = (P["ct_f"], P["ct_r"])
HORIZON, DT = 3.0, 1e-3
TOL = (1e-10, 1e-12)
TOL_CHECK = (1e-12, 1e-14)

CASES = [
    dict(name="liftoff_stops_passive_kerb", K=[[0.0] * 8, [0.0] * 8], umax=math.inf, tau=None,
         rate=math.inf, lift_off=True,
         stop=dict(compression_m=0.05, extension_m=0.05, stiffness_N_per_m=2e6),
         road=dict(type="ramp_step", amplitude=0.25, rise_time_s=0.05)),
    dict(name="liftoff_stops_saturated_bump",
         K=[[0.0, 4000.0, 0.0, 3000.0, 0.0, 0.0, 0.0, 0.0], [0.0, 6000.0, 0.0, -3000.0, 0.0, 0.0, 0.0, 0.0]],
         umax=2000.0, tau=None, rate=math.inf, lift_off=True,
         stop=dict(compression_m=0.04, extension_m=0.04, stiffness_N_per_m=2e6),
         road=dict(type="bump", amplitude=0.25, duration_s=0.5)),
    dict(name="lag_rate_saturated_kerb",
         K=[[2000.0, 3000.0, 0.0, 1000.0, 0.0, 1500.0, 0.0, 0.0],
            [2000.0, 3000.0, 0.0, -1000.0, 0.0, 0.0, 0.0, 1500.0]],
         umax=1500.0, tau=1.0 / 30.0, rate=20000.0, lift_off=True, stop=None,
         road=dict(type="ramp_step", amplitude=0.12, rise_time_s=0.1)),
]

# element kind -> mode -> [(switching quantity, direction that leaves the mode, new mode)]
TRANSITIONS = {
    "tyre_contact": {"free": [("contact", -1, "lo")], "lo": [("contact", +1, "free")]},
    "bump_stop": {"free": [("stop_hi", +1, "hi"), ("stop_lo", -1, "lo")],
                  "hi": [("stop_hi", -1, "free")], "lo": [("stop_lo", +1, "free")]},
    "actuator": {"free": [("u_hi", +1, "hi"), ("u_lo", -1, "lo")],
                 "hi": [("u_hi", -1, "free")], "lo": [("u_lo", +1, "free")]},
    "actuator_rate": {"free": [("rate_hi", +1, "hi"), ("rate_lo", -1, "lo")],
                      "hi": [("rate_hi", -1, "free")], "lo": [("rate_lo", +1, "free")]},
}
KINDS = ("tyre_contact", "bump_stop", "actuator", "actuator_rate")


def n_states(case):
    return 10 if case["tau"] else 8


def road_breakpoint(case):
    rd = case["road"]
    return rd["rise_time_s"] if rd["type"] == "ramp_step" else rd["duration_s"]


def breakpoints(case):
    tb = road_breakpoint(case)
    return sorted(t for t in {tb, DELAY, DELAY + tb} if 0.0 < t < HORIZON)


def road_piece(case, t_local):
    """0: before the road starts (t < 0), 1: on [0, breakpoint), 2: after."""
    return 0 if t_local < 0.0 else (1 if t_local < road_breakpoint(case) else 2)


def pieces_of(case, t0, t1):
    """The road piece of each axle on the segment [t0, t1] (both roads are smooth inside it)."""
    mid = 0.5 * (t0 + t1)
    return (road_piece(case, mid), road_piece(case, mid - DELAY))


def road(case, piece, t):
    """road, road' on the given piece at local time t (t may be an array)."""
    rd, zero = case["road"], 0.0 * np.asarray(t, dtype=float)
    A = rd["amplitude"]
    if piece == 0:
        return zero, zero
    if rd["type"] == "ramp_step":
        T = rd["rise_time_s"]
        return (A * t / T, zero + A / T) if piece == 1 else (zero + A, zero)
    w = math.pi / rd["duration_s"]
    return (A * np.sin(w * t), A * w * np.cos(w * t)) if piece == 1 else (zero, zero)


def evaluate(case, pieces, modes, t, s):
    """Forces, derivatives and switching quantities at (t, s) in the given modes (s may be n x k)."""
    z, zd, th, thd = s[0], s[1], s[2], s[3]
    Kg = case["K"]
    umax, stop, tau, rate = case["umax"], case["stop"], case["tau"], case["rate"]
    ys, yds = [], []
    for i in range(2):
        zw, zwd = s[4 + 2 * i], s[5 + 2 * i]
        ys.append(z + ARM[i] * th - zw)
        yds.append(zd + ARM[i] * thd - zwd)
    x = [z, zd, th, thd, ys[0], yds[0], ys[1], yds[1]]
    out = dict(y=ys, ft=[], u=[], A=[], F=[], Ad=[], sw={})
    for i, ax in enumerate(AXLES):
        zw, zwd = s[4 + 2 * i], s[5 + 2 * i]
        r, rdot = road(case, pieces[i], t - (DELAY if i else 0.0))
        ftl = KT[i] * (r - zw) + CT[i] * (rdot - zwd)
        ulin = -sum(Kg[i][j] * x[j] for j in range(8))
        cm = modes.get(ax + "_tyre_contact", "free")
        ft = ftl if cm == "free" else 0.0 * ftl - FS[i]
        am = modes.get(ax + "_actuator", "free")
        u = ulin if am == "free" else 0.0 * ulin + (umax if am == "hi" else -umax)
        sm, fstop = modes.get(ax + "_bump_stop", "free"), 0.0 * ys[i]
        if sm == "hi":
            fstop = stop["stiffness_N_per_m"] * (stop["extension_m"] - ys[i])
        elif sm == "lo":
            fstop = stop["stiffness_N_per_m"] * (-stop["compression_m"] - ys[i])
        sw = {"contact": FS[i] + ftl, "u_hi": ulin - umax, "u_lo": ulin + umax}
        if stop is not None:
            sw["stop_hi"], sw["stop_lo"] = ys[i] - stop["extension_m"], ys[i] + stop["compression_m"]
        if tau:
            act = s[8 + i]
            dem = (u - act) / tau
            rm = modes.get(ax + "_actuator_rate", "free")
            ad = dem if rm == "free" else 0.0 * dem + (rate if rm == "hi" else -rate)
            sw["rate_hi"], sw["rate_lo"] = dem - rate, dem + rate
            out["Ad"].append(ad)
        else:
            act = u
        F = KS[i] * (-ys[i]) + CS[i] * (-yds[i]) + act + fstop
        out["ft"].append(ft)
        out["u"].append(u)
        out["A"].append(act)
        out["F"].append(F)
        out["sw"].update({k + "_" + ax: v for k, v in sw.items()})
    return out


def rhs(case, pieces, modes, t, s):
    q = evaluate(case, pieces, modes, t, s)
    Ff, Fr = q["F"]
    d = [s[1], (Ff + Fr) / M, s[3], (ARM[0] * Ff + ARM[1] * Fr) / I]
    for i in range(2):
        d += [s[5 + 2 * i], (q["ft"][i] - q["F"][i]) / MW[i]]
    if case["tau"]:
        d += q["Ad"]
    return np.array(d)


def elements_of(case):
    els = []
    for ax in AXLES:
        if case["lift_off"]:
            els.append((ax + "_tyre_contact", "tyre_contact", ax))
        if case["stop"] is not None:
            els.append((ax + "_bump_stop", "bump_stop", ax))
        if math.isfinite(case["umax"]):
            els.append((ax + "_actuator", "actuator", ax))
        if case["tau"] and math.isfinite(case["rate"]):
            els.append((ax + "_actuator_rate", "actuator_rate", ax))
    return els


def modes_from_signs(case, pieces, modes, t, s):
    """Modes from the signs of the switching quantities; the rate elements after the actuators
    (their quantity uses the limited command u_i of the actuator's new mode)."""
    new = dict(modes)
    for order in (("tyre_contact", "bump_stop", "actuator"), ("actuator_rate",)):
        sw = evaluate(case, pieces, new, t, s)["sw"]
        for el, kind, ax in elements_of(case):
            if kind not in order:
                continue
            if kind == "tyre_contact":
                new[el] = "lo" if sw["contact_" + ax] < 0 else "free"
            else:
                pre = {"bump_stop": "stop", "actuator": "u", "actuator_rate": "rate"}[kind]
                hi, lo = sw[pre + "_hi_" + ax], sw[pre + "_lo_" + ax]
                new[el] = "hi" if hi > 0 else ("lo" if lo < 0 else "free")
    return new


def make_event(case, pieces, modes, key, direction):
    def fun(t, s):
        return evaluate(case, pieces, modes, t, s)["sw"][key]
    fun.terminal, fun.direction = True, direction
    return fun


def jacobian(f, t0, n):
    f0 = f(t0, np.zeros(n))
    return np.column_stack([f(t0, e) - f0 for e in np.eye(n)])


def linear_closed_loop_max_real_pole(case):
    """Spectral abscissa of the linear closed loop (every element free, no limits)."""
    n = n_states(case)
    f = lambda t, s: rhs(case, (0, 0), {}, t, s)
    return float(np.max(np.linalg.eigvals(jacobian(f, 0.0, n)).real))


def simulate(case, rtol, atol):
    n = n_states(case)
    t0, s = 0.0, np.zeros(n)
    bps = breakpoints(case)
    modes = modes_from_signs(case, pieces_of(case, 0.0, bps[0] if bps else HORIZON),
                             {el: "free" for el, _, _ in elements_of(case)}, 0.0, s)
    kind_of = {el: (kind, ax) for el, kind, ax in elements_of(case)}
    events, segments = [], []
    while t0 < HORIZON:
        t_end = min([b for b in bps if b > t0] + [HORIZON])
        pieces = pieces_of(case, t0, t_end)
        trans = []
        for el, m in modes.items():
            kind, ax = kind_of[el]
            for key, d, new in TRANSITIONS[kind][m]:
                trans.append((el, key + "_" + ax, d, new))
        evs = [make_event(case, pieces, dict(modes), key, d) for _, key, d, _ in trans]
        f = lambda t, ss, p=pieces, m=dict(modes): rhs(case, p, m, t, ss)
        sol = solve_ivp(f, (t0, t_end), s, method="Radau", rtol=rtol, atol=atol, jac=jacobian(f, t0, n),
                        events=evs or None, dense_output=True)
        assert sol.success, sol.message
        t1 = sol.t[-1]
        segments.append((t0, t1, sol.sol, pieces, dict(modes)))
        if sol.status == 1:  # a terminal event: switch the element that triggered it
            hits = [(sol.t_events[i][0], i) for i in range(len(trans)) if len(sol.t_events[i])]
            te, i = min(hits)
            assert te > t0 and te == t1
            el, _, _, new = trans[i]
            modes[el] = new
            events.append(dict(t=float(te), element=el, to=new))
            t0, s = te, sol.y_events[i][0]
        else:  # a road breakpoint (or the horizon)
            t0, s = t_end, sol.y[:, -1]
            if t0 < HORIZON:
                nxt = min([b for b in bps if b > t0] + [HORIZON])
                new_modes = modes_from_signs(case, pieces_of(case, t0, nxt), modes, t0, s)
                for el, _, _ in elements_of(case):
                    if new_modes[el] != modes[el]:
                        events.append(dict(t=float(t0), element=el, to=new_modes[el]))
                modes = new_modes
    # outputs on the 1 ms grid; a grid point on a segment boundary belongs to the later segment
    t = np.arange(int(round(HORIZON / DT)) + 1) * DT
    keys = ["z", "theta", "zw_f", "zw_r", "y_f", "y_r", "contact_force_f_N", "contact_force_r_N",
            "u_f_N", "u_r_N"] + (["A_f_N", "A_r_N"] if case["tau"] else [])
    out = {k: np.full(t.size, np.nan) for k in keys}
    for k, (a, b, dense, p, m) in enumerate(segments):
        last = k == len(segments) - 1
        idx = np.nonzero((t >= a) & ((t <= b) if last else (t < b)))[0]
        if not idx.size:
            continue
        ss = dense(t[idx])
        q = evaluate(case, p, m, t[idx], ss)
        out["z"][idx], out["theta"][idx], out["zw_f"][idx], out["zw_r"][idx] = ss[0], ss[2], ss[4], ss[6]
        out["y_f"][idx], out["y_r"][idx] = q["y"]
        out["contact_force_f_N"][idx], out["contact_force_r_N"][idx] = FS[0] + q["ft"][0], FS[1] + q["ft"][1]
        out["u_f_N"][idx], out["u_r_N"][idx] = q["u"]
        if case["tau"]:
            out["A_f_N"][idx], out["A_r_N"][idx] = q["A"]
    assert all(np.all(np.isfinite(v)) for v in out.values())
    scal = {}
    for ax in AXLES:
        ev = lambda kind: [e for e in events if e["element"] == ax + "_" + kind]
        scal["airborne_time_s_" + ax] = time_true([(e["t"], e["to"] == "lo") for e in ev("tyre_contact")])
        scal["time_on_stop_s_" + ax] = time_true([(e["t"], e["to"] != "free") for e in ev("bump_stop")])
        scal["time_at_rate_limit_s_" + ax] = time_true([(e["t"], e["to"] != "free") for e in ev("actuator_rate")])
    return dict(t=t, out=out, events=events, scalars=scal)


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
    pole = linear_closed_loop_max_real_pole(case)
    assert pole < 0.0, case["name"] + ": linear closed loop unstable"
    r, c = simulate(case, *TOL), simulate(case, *TOL_CHECK)
    seq = [(e["element"], e["to"]) for e in r["events"]]
    assert seq == [(e["element"], e["to"]) for e in c["events"]], case["name"] + ": event sequences differ"
    count = lambda el, to=None: sum(1 for e in r["events"] if e["element"] == el and to in (None, e["to"]))
    name = case["name"]
    if name == "liftoff_stops_passive_kerb":
        assert count("front_tyre_contact", "lo") >= 1, name + ": no front lift-off"
        assert count("rear_tyre_contact", "lo") >= 1, name + ": no rear lift-off"
        assert count("front_bump_stop") + count("rear_bump_stop") >= 1, name + ": no stop contact"
    elif name == "liftoff_stops_saturated_bump":
        assert count("front_tyre_contact", "lo") + count("rear_tyre_contact", "lo") >= 1, name + ": no lift-off"
        assert count("front_bump_stop") + count("rear_bump_stop") >= 1, name + ": no stop contact"
        assert count("front_actuator") + count("rear_actuator") >= 1, name + ": no actuator-limit switch"
    elif name == "lag_rate_saturated_kerb":
        assert count("front_actuator") + count("rear_actuator") >= 1, name + ": no actuator-limit switch"
        assert count("front_actuator_rate") + count("rear_actuator_rate") >= 1, name + ": no rate-limit switch"
    o, oc = r["out"], c["out"]
    diff = lambda k: float(np.max(np.abs(o[k] - oc[k])))
    dt_ev = max([abs(a["t"] - b["t"]) for a, b in zip(r["events"], c["events"])], default=0.0)
    every = 10
    stored = ["z", "theta", "zw_f", "zw_r", "y_f", "y_r", "contact_force_f_N", "contact_force_r_N",
              "u_f_N", "u_r_N"] + (["A_f_N", "A_r_N"] if case["tau"] else [])
    checked = ["z", "theta", "zw_f", "zw_r", "contact_force_f_N", "contact_force_r_N", "u_f_N", "u_r_N"] + \
        (["A_f_N", "A_r_N"] if case["tau"] else [])
    return {
        "name": name, "K": [[float(k) for k in row] for row in case["K"]],
        "max_force_N": case["umax"] if math.isfinite(case["umax"]) else None,
        "actuator_time_constant_s": case["tau"],
        "max_force_rate_N_per_s": case["rate"] if case["tau"] and math.isfinite(case["rate"]) else None,
        "tyre_lift_off": case["lift_off"], "bump_stop": case["stop"], "road": case["road"],
        "delay_s": DELAY, "horizon_s": HORIZON, "events": r["events"],
        "t": [float(x) for x in r["t"][::every]],
        **{k: [float(x) for x in o[k][::every]] for k in stored},
        **{k: float(v) for k, v in r["scalars"].items()},
        "min_contact_force_N_front": float(np.min(o["contact_force_f_N"])),
        "min_contact_force_N_rear": float(np.min(o["contact_force_r_N"])),
        "linear_closed_loop_max_real_pole": pole,
        "self_check": {**{"max_abs_diff_" + k: diff(k) for k in checked},
                       "max_abs_diff_event_t": float(dt_ev)},
    }


def main():
    doc = {"generator": "tests/data/half_car_elements_reference.py", "scipy": scipy.__version__,
           "numpy": np.__version__,
           "method": "hybrid solve_ivp Radau rtol 1e-10 atol 1e-12, mode-wise affine RHS with its constant "
                     "Jacobian, terminal events on the switching quantities, restart at events and at the "
                     "breakpoints of both roads, dense output on a 1 ms grid (right limits at "
                     "discontinuities), stored every 10 ms; self_check vs rtol 1e-12 atol 1e-14",
           "params": {**P, "delay_s": DELAY, "static_tyre_load_N_front": FS[0], "static_tyre_load_N_rear": FS[1]},
           "cases": [run_case(c) for c in CASES]}
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "half_car_elements_reference.json")
    with open(path, "w") as fh:
        json.dump(doc, fh, indent=1)
        fh.write("\n")
    for c in doc["cases"]:
        print(c["name"], len(c["events"]), "events; max Re pole %.6g" % c["linear_closed_loop_max_real_pole"])
        for ax in AXLES:
            print("   %-5s airborne %.9f on stop %.9f at rate limit %.9f min Fc %.6f" % (
                ax, c["airborne_time_s_" + ax], c["time_on_stop_s_" + ax], c["time_at_rate_limit_s_" + ax],
                c["min_contact_force_N_" + ax]))
        for e in c["events"]:
            print("   %.12f %s -> %s" % (e["t"], e["element"], e["to"]))
        print("   self_check", c["self_check"])


if __name__ == "__main__":
    main()
