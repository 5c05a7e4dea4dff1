#!/usr/bin/python3
"""Independent SciPy reference for the quarter car with an electro-hydraulic actuator (spool sign, actuator
limit, tyre lift-off).

Self-contained (numpy + scipy only, no gaintune code), deterministic. Run with Debian's interpreter:
    /usr/bin/python3 tests/data/hydraulic_reference.py      # -> tests/data/hydraulic_reference.json

Model (physical coordinates, deviations from static equilibrium), the paper's tractor of
elements_reference.py:
  M1 = 700 kg (sprung), M2 = 90 kg (unsprung), k1 = 62000 N/m, b1 = 500 N s/m, k2 = 570000 N/m (tyre),
  b2 = 22500 N s/m (tyre damping), g = 9.80665 m/s^2; static tyre load Fs = (M1 + M2) g.
  States z = [xs, vs, xw, vw, q, PL, xv]: body, wheel, q' = y (integral of the suspension deflection),
  PL the load pressure (Pa), xv the spool position (m). y = xs - xw, y' = vs - vw. All zero at t = 0.
  Command: u_lin = -(K0 xs + K1 vs + K2 y + K3 y' + K4 q); u = clamp(u_lin, -umax, umax) (umax infinite:
    no limit).
  Electro-hydraulic actuator between body and wheel (Alleyne-Hedrick model as in Lin and Kanellakopoulos,
  IEEE Control Systems 17(3), 1997), a proportional force loop with velocity feed-forward on its spool:
    F = A PL (actuator force on the body, -F on the wheel)
    xv' = (kf (u - F) + kv (vs - vw) - xv) / tau
    PL' = -beta PL - alpha A (vs - vw) + gamma xv sgn(D) sqrt(|D|),  D = pS - sgn(xv) PL
          (the last term is 0 at xv = 0, from either side: it is continuous, its derivative jumps)
    A = 2e-3 m^2, alpha = 7.56e12 Pa/m^3 (the paper's 4.515e13 scaled by its area ratio 3.35e-4 / 2e-3,
    an assumption: a larger piston has a larger oil volume), beta = 1 1/s, gamma = 1.545e9 (SI),
    pS = 10.34e6 Pa, tau = 1/30 s, kf = 1.5e-9 m/N, kv = alpha A / (gamma sqrt(pS)) (double precision,
    stored) so that at low frequency the feed-forward cancels the piston's flow alpha A y'.
  Tyre: Ft_lin = k2 (r - xw) + b2 (r' - vw); lift-off on: Ft = max(Ft_lin, -Fs) (the contact force
    Fs + Ft cannot be negative); off: Ft = Ft_lin.
  M1 vs' = b1 (vw - vs) + k1 (xw - xs) + F
  M2 vw' = -b1 (vw - vs) - k1 (xw - xs) - F + Ft
  Roads (t >= 0): ramp_step(A, T): r = A t / T on [0, T], then A; r' = A / T on (0, T), 0 after.
                  bump(A, D): r = A sin(pi t / D) on [0, D], 0 after; r' = A pi / D cos(pi t / D)
                    on [0, D), 0 after.

Linearisation: around z = 0 with u = u_lin (no limit, no lift-off) the pressure term is gamma sqrt(pS) xv
  (its PL-derivative is 0 at xv = 0); the 7 x 7 closed-loop matrix's eigenvalues are stored per case as
  linear_eigenvalues (real and imag lists, sorted by real part, then imaginary part), all real parts < 0
  (asserted). The matrix is checked to equal the mode Jacobian at z = 0. The requested gains
  K_requested = [1e5, 2e4, 2.5e5, 8e3, 4e5] give an unstable loop (real part +0.213 at 2.53 rad/s), so
  K is halved until the loop is stable: K = K_requested / 2^7 (K_halvings = 7, spectral abscissa
  -0.0138). Reason (not an error of the model): with the spool lag tau the feed-forward cancels alpha A y'
  only at low frequency; the remainder makes the actuator a large inerter between body and wheel at low
  frequency, alpha A^2 tau / (beta + gamma sqrt(pS) kf A) ~ 6.3e4 kg, so even at K = 0 the body mode is
  0.98 rad/s with damping ratio 0.036, and the integral gain K4 destabilises it.

Cases (horizon 3 s, K = K_requested / 2^7 in both; "requested" and "deviation" are stored per case):
  hydraulic_kerb: no actuator limit, no lift-off, ramp_step 0.05 m over 0.1 s (requested 0.07 m: there
    |PL| reaches 1.048 pS just after the ramp's end, where r' jumps; at 0.05 m max |PL| = 0.748 pS).
  hydraulic_saturated_bump_liftoff: umax = 50 N, lift-off on, bump 0.03 m over 0.2 s (requested 8000 N and
    0.15 m over 0.5 s: with K / 2^7, |u_lin| stays below 220 N on that bump, so no limit of 8000 N is
    reached, there is no lift-off (min contact force 1165 N) and |PL| reaches 1.305 pS). The actuator is
    nearly rigid at road frequencies (hydraulic stiffness alpha A^2 = 3.0e7 N/m), so a lift-off needs a
    road that falls away faster than about g (A (pi / D)^2 > g) while |PL| < pS bounds the road-velocity
    jumps b2 A pi / D at t = 0 and t = D: a shorter, lower bump. It shows 4 actuator switches, 1 lift-off
    and 7 spool sign changes (asserted), max |PL| = 0.656 pS.
  Both cases: |PL| < pS asserted (so D > 0 throughout; the sgn(D) branch is never used).

Method: hybrid simulation. scipy.integrate.solve_ivp, method Radau, rtol 1e-10, per-state atol
  [1e-12 m, 1e-11 m/s, 1e-12 m, 1e-11 m/s, 1e-13 m s, 1e-3 Pa, 1e-13 m], right-hand side of the current
  MODE: spool sign "positive"/"negative" (sgn(xv) in the pressure term is the mode's sign, fixed within
  the mode, so the RHS is smooth there), actuator free / "hi" / "lo", tyre contact free / "lo" (each
  element as in elements_reference.py). The analytic Jacobian of the mode's RHS is passed to Radau (a
  function of the state: d/dPL of gamma xv sgn(D) sqrt|D| with D = pS - s PL is -s gamma xv / (2 sqrt|D|),
  = -gamma |xv| / (2 sqrt|D|) for s = sgn(xv); d/dxv is gamma sgn(D) sqrt|D|); it is checked against
  central differences at start-up. Terminal events on the switching quantities: xv (spool sign),
  u_lin - umax and u_lin + umax (actuator), Ft_lin + Fs (tyre contact). Each event function is armed only
  in the direction that leaves the current mode (xv: downward in "positive", upward in "negative"; so
  the spool event as a whole catches crossings in both directions), the mode after an event follows from
  the direction of the crossing, and the integration is restarted there in that mode. The integration is
  also restarted at the road's breakpoint (t = T for ramp_step, t = D for bump), where r' jumps; there the
  modes are re-determined from the signs of the switching quantities with the new r' (a switch there is
  listed as an event at the breakpoint's time; the spool sign keeps its mode if xv = 0 there). With
  lift-off off, Ft_lin + Fs is tracked by a non-terminal event (no mode change) for airborne_time_s.
  Initial spool sign: at t = 0 all states are 0, so xv = 0 and xv'(0) = 0 as well (u = F = y' = 0); the
  sign is taken from xv(1e-9 s) of a short explicit integration (classical RK4, 100 steps of 1e-11 s)
  from z = 0 with the road's first piece; it is done with both spool modes (the RHS differs only by
  O(|PL| |xv|), both give the same sign, asserted) and xv(1e-9) = 0 would fall back to "positive".
  The result (stored as initial_spool_sign, with xv(1e-9 s) as xv_at_1ns_m) is "negative" for both cases:
  xv''(0+) = (kf u' + kv y'') / tau < 0, dominated by kv y''(0+) = -kv b2 r'(0+) / M2.
  Outputs from the dense output of each segment on a uniform 1 ms grid; values at a discontinuity
  (t = T, t = D; only the contact force jumps) are right limits (the segment that starts there).
  Stored arrays are every 10th sample (10 ms). airborne_time_s is a sum of intervals between event
  times; min_contact_force_N, max_abs_F_N, max_abs_PL_Pa are over the 1 ms grid; |PL| < pS is asserted on
  the 1 ms grid and at every solver step.
  Accuracy: every case is run a second time at rtol 1e-12, atol / 100; the event sequences must agree and
  "self_check" holds the largest absolute difference between the two runs (xs, xw, F, PL, xv, u over the
  1 ms grid; event times).
"""
import json
import math
import os

import numpy as np
import scipy
from scipy.integrate import solve_ivp

M1, M2, K1S, B1, K2T, B2T, G = 700.0, 90.0, 62000.0, 500.0, 570000.0, 22500.0, 9.80665
FS = (M1 + M2) * G
AP, ALPHA, BETA, GAMMA, PS, TAU, KF = 2e-3, 7.56e12, 1.0, 1.545e9, 10.34e6, 1.0 / 30.0, 1.5e-9
KV = ALPHA * AP / (GAMMA * math.sqrt(PS))
# SI: A m^2, alpha Pa/m^3, beta 1/s, gamma Pa^(1/2) / (m s) (PL' in Pa/s from xv in m), pS Pa, tau s,
# kf m/N, kv s (m of spool per m/s of deflection rate)
HYD = dict(A=AP, alpha=ALPHA, beta=BETA, gamma=GAMMA, pS=PS, tau=TAU, kf=KF, kv=KV)
HORIZON, DT = 3.0, 1e-3
ATOL = np.array([1e-12, 1e-11, 1e-12, 1e-11, 1e-13, 1e-3, 1e-13])
TOL = (1e-10, ATOL)
TOL_CHECK = (1e-12, ATOL / 100.0)
NAMES = ("xs", "vs", "xw", "vw", "q", "PL", "xv")
K_REQUESTED = [1.0e5, 2.0e4, 2.5e5, 8.0e3, 4.0e5]


def closed_loop_matrix(K):
    """7 x 7 linearisation around z = 0 with u = u_lin (no limit, no lift-off)."""
    K0, K1, K2, K3, K4 = K
    du = -np.array([K0 + K2, K1 + K3, -K2, -K3, K4, 0.0, 0.0])
    J = np.zeros((7, 7))
    df1 = np.array([-K1S, -B1, K1S, B1, 0.0, AP, 0.0])
    J[0, 1] = 1.0
    J[1] = df1 / M1
    J[2, 3] = 1.0
    J[3] = (np.array([0.0, 0.0, -K2T, -B2T, 0.0, 0.0, 0.0]) - df1) / M2
    J[4, 0], J[4, 2] = 1.0, -1.0
    J[5] = [0.0, -ALPHA * AP, 0.0, ALPHA * AP, 0.0, -BETA, GAMMA * math.sqrt(PS)]
    J[6] = (KF * du + np.array([0.0, KV, 0.0, -KV, 0.0, -KF * AP, -1.0])) / TAU
    return J


def eigenvalues(K):
    ev = np.linalg.eigvals(closed_loop_matrix(K))
    return sorted(ev, key=lambda e: (e.real, e.imag))


def stable_gains(K):
    """Halve K until the linearised closed loop is stable; returns (K, number of halvings)."""
    K, n = np.array(K, dtype=float), 0
    while max(e.real for e in eigenvalues(K)) >= 0.0:
        K, n = K / 2.0, n + 1
        assert n < 60
    return [float(k) for k in K], n


K_USED, K_HALVINGS = stable_gains(K_REQUESTED)

CASES = [
    dict(name="hydraulic_kerb", K=K_USED, umax=math.inf, lift_off=False,
         road=dict(type="ramp_step", amplitude=0.05, rise_time_s=0.1),
         requested=dict(road=dict(type="ramp_step", amplitude=0.07, rise_time_s=0.1), max_force_N=None),
         deviation="kerb 0.05 m instead of 0.07 m: at 0.07 m |PL| reaches 1.048 pS (at t = 0.105 s, "
                   "just after the ramp's end); at 0.05 m max |PL| = 0.748 pS"),
    dict(name="hydraulic_saturated_bump_liftoff", K=K_USED, umax=50.0, lift_off=True,
         road=dict(type="bump", amplitude=0.03, duration_s=0.2),
         requested=dict(road=dict(type="bump", amplitude=0.15, duration_s=0.5), max_force_N=8000.0),
         deviation="bump 0.03 m over 0.2 s and max force 50 N instead of 0.15 m over 0.5 s and 8000 N: "
                   "with K / 2^7, |u_lin| <= 220 N on the requested bump (no actuator-limit switch at 8000 N "
                   "for any bump that keeps |PL| < pS), the requested bump gives no lift-off (min contact "
                   "force 1165 N) and |PL| = 1.305 pS; a lift-off needs a road acceleration above about g, "
                   "|PL| < pS a road-velocity jump b2 A pi / D below about 20 kN, so the bump is shorter "
                   "and lower"),
]

# element -> mode -> [(switching quantity, direction that leaves the mode, new mode)]
TRANSITIONS = {
    "spool_sign": {"positive": [("xv", -1, "negative")], "negative": [("xv", +1, "positive")]},
    "tyre_contact": {"free": [("contact", -1, "lo")], "lo": [("contact", +1, "free")]},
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


def spool_s(modes):
    return 1.0 if modes["spool_sign"] == "positive" else -1.0


def evaluate(case, seg, modes, t, z):
    """Forces and switching quantities at (t, z) in the given modes (z may be 7 x n)."""
    xs, vs, xw, vw, q, PL, xv = z
    r, rdot = road(case, seg, t)
    y, yd = xs - xw, vs - vw
    K0, K1, K2, K3, K4 = case["K"]
    ftl = K2T * (r - xw) + B2T * (rdot - vw)
    ulin = -(K0 * xs + K1 * vs + K2 * y + K3 * yd + K4 * q)
    umax = case["umax"]
    ft = ftl if modes.get("tyre_contact", "free") == "free" else 0.0 * ftl - FS
    am = modes.get("actuator", "free")
    u = ulin if am == "free" else 0.0 * ulin + (umax if am == "hi" else -umax)
    D = PS - spool_s(modes) * PL
    flow = GAMMA * xv * np.sign(D) * np.sqrt(np.abs(D))
    sw = {"xv": xv, "contact": ftl + FS, "u_hi": ulin - umax, "u_lo": ulin + umax}
    return dict(y=y, yd=yd, ft=ft, u=u, F=AP * PL, D=D, flow=flow, sw=sw)


def rhs(case, seg, modes, t, z):
    xs, vs, xw, vw, q, PL, xv = z
    e = evaluate(case, seg, modes, t, z)
    f1 = B1 * (vw - vs) + K1S * (xw - xs) + e["F"]
    return np.array([vs, f1 / M1, vw, (e["ft"] - f1) / M2, e["y"],
                     -BETA * PL - ALPHA * AP * e["yd"] + e["flow"],
                     (KF * (e["u"] - e["F"]) + KV * e["yd"] - xv) / TAU])


def jacobian(case, seg, modes, t, z):
    """Analytic Jacobian of the mode's right-hand side."""
    PL, xv = z[5], z[6]
    K0, K1, K2, K3, K4 = case["K"]
    s = spool_s(modes)
    D = PS - s * PL
    sqd = math.sqrt(abs(D))
    du = np.zeros(7)
    if modes.get("actuator", "free") == "free":
        du = -np.array([K0 + K2, K1 + K3, -K2, -K3, K4, 0.0, 0.0])
    dft = np.zeros(7)
    if modes.get("tyre_contact", "free") == "free":
        dft[2], dft[3] = -K2T, -B2T
    df1 = np.array([-K1S, -B1, K1S, B1, 0.0, AP, 0.0])
    J = np.zeros((7, 7))
    J[0, 1] = 1.0
    J[1] = df1 / M1
    J[2, 3] = 1.0
    J[3] = (dft - df1) / M2
    J[4, 0], J[4, 2] = 1.0, -1.0
    J[5, 1], J[5, 3] = -ALPHA * AP, ALPHA * AP
    J[5, 5] = -BETA - s * GAMMA * xv / (2.0 * sqd)
    J[5, 6] = GAMMA * math.copysign(1.0, D) * sqd if D != 0.0 else 0.0
    J[6] = (KF * du + np.array([0.0, KV, 0.0, -KV, 0.0, -KF * AP, -1.0])) / TAU
    return J


def check_jacobian():
    """Analytic Jacobian vs central differences at a few states in every mode combination."""
    case = dict(CASES[1])
    rng = np.random.RandomState(12345)
    scale = np.array([0.05, 0.5, 0.05, 0.5, 0.01, 3e6, 1e-5])
    worst = 0.0
    for sp in ("positive", "negative"):
        for am in ("free", "hi", "lo"):
            for tc in ("free", "lo"):
                modes = dict(spool_sign=sp, actuator=am, tyre_contact=tc)
                for _ in range(3):
                    z = rng.uniform(-1.0, 1.0, 7) * scale
                    Ja = jacobian(case, 0, modes, 0.1, z)
                    Jn = np.zeros((7, 7))
                    for j in range(7):
                        h = 1e-4 * scale[j]
                        e = np.zeros(7)
                        e[j] = h
                        fp, fm = rhs(case, 0, modes, 0.1, z + e), rhs(case, 0, modes, 0.1, z - e)
                        Jn[:, j] = (fp - fm) / (2 * h)
                    floor = 1e-6 * np.max(np.abs(Ja), axis=1, keepdims=True) + 1e-300
                    rel = np.abs(Ja - Jn) / (np.abs(Ja) + floor)
                    worst = max(worst, float(np.max(rel)))
    assert worst < 1e-6, worst
    return worst


def check_linearisation():
    """closed_loop_matrix equals the mode Jacobian at z = 0 (spool either sign, all elements free)."""
    case = dict(CASES[0])
    for sp in ("positive", "negative"):
        Jz = jacobian(case, 0, dict(spool_sign=sp), 0.0, np.zeros(7))
        assert np.array_equal(Jz, closed_loop_matrix(case["K"])), sp


def initial_spool_sign(case):
    """Sign of xv(1e-9 s) from z = 0 (classical RK4, 100 steps) in both spool modes; must agree."""
    signs, values = [], []
    for sp in ("positive", "negative"):
        modes = dict(spool_sign=sp, actuator="free", tyre_contact="free")
        f = lambda t, z: rhs(case, 0, modes, t, z)
        z, t, h = np.zeros(7), 0.0, 1e-11
        for _ in range(100):
            k1 = f(t, z)
            k2 = f(t + h / 2, z + h / 2 * k1)
            k3 = f(t + h / 2, z + h / 2 * k2)
            k4 = f(t + h, z + h * k3)
            z, t = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), t + h
        values.append(float(z[6]))
        signs.append("negative" if z[6] < 0 else "positive")
    assert signs[0] == signs[1], values
    return signs[0], values[0]


def elements_of(case):
    els = ["spool_sign"]
    if case["lift_off"]:
        els.append("tyre_contact")
    if math.isfinite(case["umax"]):
        els.append("actuator")
    return els


def modes_from_signs(case, e, old):
    sw, modes = e["sw"], {}
    for el in elements_of(case):
        if el == "spool_sign":
            xv = float(sw["xv"])
            modes[el] = "positive" if xv > 0 else ("negative" if xv < 0 else old[el])
        elif el == "tyre_contact":
            modes[el] = "lo" if sw["contact"] < 0 else "free"
        else:
            modes[el] = "hi" if sw["u_hi"] > 0 else ("lo" if sw["u_lo"] < 0 else "free")
    return modes


def make_event(case, seg, modes, key, direction, terminal):
    def fun(t, z):
        return evaluate(case, seg, modes, t, z)["sw"][key]
    fun.terminal, fun.direction = terminal, direction
    return fun


def simulate(case, rtol, atol):
    tb, t0, z, seg = breakpoint_of(case), 0.0, np.zeros(7), 0
    sp0, xv_1ns = initial_spool_sign(case)
    modes = modes_from_signs(case, evaluate(case, 0, {"spool_sign": sp0}, 0.0, z), {"spool_sign": sp0})
    assert modes.get("actuator", "free") == "free" and modes.get("tyre_contact", "free") == "free"
    events, segments, neg_contact = [], [], []  # neg_contact: (t, Fs + Ft_lin < 0) changes
    neg, max_abs_pl_steps, nfev = False, 0.0, 0
    while t0 < HORIZON:
        t_end = tb if seg == 0 else HORIZON
        trans = [(el, key, d, new) for el, m in modes.items() for key, d, new in TRANSITIONS[el][m]]
        evs = [make_event(case, seg, dict(modes), key, d, True) for _, key, d, _ in trans]
        if not case["lift_off"]:
            evs.append(make_event(case, seg, dict(modes), "contact", 0, False))
        f = lambda t, zz, s=seg, m=dict(modes): rhs(case, s, m, t, zz)
        jac = lambda t, zz, s=seg, m=dict(modes): jacobian(case, s, m, t, zz)
        sol = solve_ivp(f, (t0, t_end), z, method="Radau", rtol=rtol, atol=atol, jac=jac,
                        events=evs, dense_output=True)
        assert sol.success, sol.message
        nfev += sol.nfev
        max_abs_pl_steps = max(max_abs_pl_steps, float(np.max(np.abs(sol.y[5]))))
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
                e = evaluate(case, seg, modes, t0, z)
                for el, m in modes_from_signs(case, e, modes).items():
                    if m != modes[el]:
                        modes[el] = m
                        events.append(dict(t=float(t0), element=el, to=m))
                        if el == "tyre_contact":
                            neg_contact.append((t0, m == "lo"))
                if not case["lift_off"] and (e["sw"]["contact"] < 0) != neg:
                    neg = not neg
                    neg_contact.append((t0, neg))
    # outputs on the 1 ms grid; a grid point on a segment boundary belongs to the later segment
    t = np.arange(int(round(HORIZON / DT)) + 1) * DT
    keys = ("xs", "xw", "y", "F_N", "PL_Pa", "xv_m", "u_N", "contact_force_N")
    out = {k: np.full(t.size, np.nan) for k in keys}
    for k, (a, b, dense, s, m) in enumerate(segments):
        last = k == len(segments) - 1
        idx = np.nonzero((t >= a) & ((t <= b) if last else (t < b)))[0]
        zz = dense(t[idx]) if idx.size else np.zeros((7, 0))
        e = evaluate(case, s, m, t[idx], zz)
        out["xs"][idx], out["xw"][idx], out["y"][idx] = zz[0], zz[2], e["y"]
        out["F_N"][idx], out["PL_Pa"][idx], out["xv_m"][idx] = e["F"], zz[5], zz[6]
        out["u_N"][idx], out["contact_force_N"][idx] = e["u"], FS + e["ft"]
        # the mode's spool sign must match the sign of xv on the grid (up to the event location error)
        sgn = 1.0 if m["spool_sign"] == "positive" else -1.0
        assert np.all(sgn * zz[6] > -1e-15), "spool mode and sign of xv disagree"
    assert all(np.all(np.isfinite(v)) for v in out.values())
    assert np.all(np.abs(out["PL_Pa"]) < PS) and max_abs_pl_steps < PS, "|PL| reaches pS"
    return dict(t=t, out=out, events=events, airborne=time_true(neg_contact), initial_spool=sp0,
                xv_1ns=xv_1ns, nfev=nfev, segments=len(segments))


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
    if name == "hydraulic_saturated_bump_liftoff":
        assert count("tyre_contact", "lo") >= 1, name + ": no lift-off"
        assert count("actuator") >= 1, name + ": no actuator-limit switch"
        assert count("spool_sign") >= 1, name + ": no spool sign change"
    ev = eigenvalues(case["K"])
    assert all(e.real < 0 for e in ev)
    o, oc = r["out"], c["out"]
    diff = lambda k: float(np.max(np.abs(o[k] - oc[k])))
    dt_ev = max([abs(a["t"] - b["t"]) for a, b in zip(r["events"], c["events"])], default=0.0)
    every = 10
    return {
        "name": name, "K": [float(k) for k in case["K"]], "K_requested": K_REQUESTED,
        "K_halvings": K_HALVINGS,
        "max_force_N": case["umax"] if math.isfinite(case["umax"]) else None,
        "tyre_lift_off": case["lift_off"], "road": case["road"], "horizon_s": HORIZON,
        "requested": case["requested"], "deviation": case["deviation"],
        "hydraulic": HYD,
        "linear_eigenvalues": {"real": [float(e.real) for e in ev],
                                           "imag": [float(e.imag) for e in ev]},
        "initial_spool_sign": r["initial_spool"], "xv_at_1ns_m": r["xv_1ns"],
        "events": r["events"],
        "t": [float(x) for x in r["t"][::every]],
        **{k: [float(x) for x in o[k][::every]]
           for k in ("xs", "xw", "y", "F_N", "PL_Pa", "xv_m", "u_N", "contact_force_N")},
        "spool_sign_changes": count("spool_sign"),
        "airborne_time_s": float(r["airborne"]),
        "min_contact_force_N": float(np.min(o["contact_force_N"])),
        "max_abs_F_N": float(np.max(np.abs(o["F_N"]))),
        "max_abs_PL_Pa": float(np.max(np.abs(o["PL_Pa"]))),
        "max_abs_u_N": float(np.max(np.abs(o["u_N"]))),
        "self_check": {"max_abs_diff_xs": diff("xs"), "max_abs_diff_xw": diff("xw"),
                       "max_abs_diff_F_N": diff("F_N"), "max_abs_diff_PL_Pa": diff("PL_Pa"),
                       "max_abs_diff_xv_m": diff("xv_m"), "max_abs_diff_u_N": diff("u_N"),
                       "max_abs_diff_event_t": float(dt_ev)},
        "_stats": (r["segments"], r["nfev"], c["nfev"]),
    }


def main():
    jac_err = check_jacobian()
    check_linearisation()
    cases = [run_case(c) for c in CASES]
    stats = [c.pop("_stats") for c in cases]
    doc = {"generator": "tests/data/hydraulic_reference.py", "scipy": scipy.__version__,
           "numpy": np.__version__,
           "method": "hybrid solve_ivp Radau rtol 1e-10, per-state atol [1e-12, 1e-11, 1e-12, 1e-11, 1e-13, "
                     "1e-3, 1e-13] (xs, vs, xw, vw, q, PL, xv), analytic state-dependent Jacobian of the "
                     "mode's RHS, modes spool sign x actuator x tyre contact, terminal events on xv, "
                     "u_lin -+ umax, Fs + Ft_lin armed in the direction that leaves the mode, restart at "
                     "events and road breakpoints, initial spool sign from xv(1e-9 s) of an RK4 start, "
                     "dense output on a 1 ms grid (right limits at discontinuities), stored every 10 ms; "
                     "self_check vs rtol 1e-12, atol / 100",
           "cases": cases}
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "hydraulic_reference.json")
    with open(path, "w") as fh:
        json.dump(doc, fh, indent=1)
        fh.write("\n")
    print("Jacobian vs central differences: max rel %.2e" % jac_err)
    print("kv = %.17g s; K = K_requested / 2^%d = %s" % (KV, K_HALVINGS, K_USED))
    ev = cases[0]["linear_eigenvalues"]
    print("linear closed loop:", ", ".join("%.8g%+.8gi" % (a, b) for a, b in zip(ev["real"], ev["imag"])))
    for c, st in zip(cases, stats):
        print(c["name"], len(c["events"]), "events (%d spool sign);" % c["spool_sign_changes"],
              "initial spool", c["initial_spool_sign"], "airborne", c["airborne_time_s"],
              "min Fc", c["min_contact_force_N"], "max|F|", c["max_abs_F_N"], "max|PL|", c["max_abs_PL_Pa"],
              "max|u|", c["max_abs_u_N"], "segments %d nfev %d / %d" % st)
        for e in c["events"]:
            print("   %.12f %s -> %s" % (e["t"], e["element"], e["to"]))
        print("   self_check", c["self_check"])


if __name__ == "__main__":
    main()
