#!/usr/bin/python3
"""Independent reference values for the seat + driver comfort model (SciPy, not gaintune code).

Run with Debian's interpreter (scipy 1.10, numpy 1.24):
    cd tests/data && /usr/bin/python3 seat_reference.py > seat_reference.json

Model: seat top mass m_s on (k_s, c_s) on the floor = the body (motion x_b), driver mass m_d on
(k_d, c_d) with k_d = m_d (2 pi f_d)^2, c_d = 2 zeta_d m_d (2 pi f_d):
    m_s z_s'' = -k_s (z_s - x_b) - c_s (z_s' - x_b') + k_d (z_d - z_s) + c_d (z_d' - z_s')
    m_d z_d'' = -k_d (z_d - z_s) - c_d (z_d' - z_s')
and the body feels F_seat = k_s (z_s - x_b) + c_s (z_s' - x_b') on top of its suspension force
(coupled both ways; the body mass is the quarter car's sprung mass, seat and driver come on top).
Laplace transform (numpy polynomials, not a state-space realisation):
    Z_d = G_d Z_s,  G_d = (c_d s + k_d) / (m_d s^2 + c_d s + k_d)
    T = Z_s / X_b = (c_s s + k_s)(m_d s^2 + c_d s + k_d)
        / [(m_s s^2 + (c_s + c_d) s + k_s + k_d)(m_d s^2 + c_d s + k_d) - (c_d s + k_d)^2]
T (degree 3 / 4, strictly proper) is also floor acceleration -> seat acceleration z_s'' (the seat
on a rig that imposes the floor motion: the transmissibility key only).

Keys:
  seat_params       the six parameters.
  transmissibility  |T(j 2 pi f)|, numpy.angle(T) [rad], DC gain T(0) (= 1).
  stationary        REFERENCE.md section 4 quarter car (ms 320, mu 40, ks 18000, cs 1000, kt 2e5,
                    class C, 20 m/s) with the seat on its body, road velocity r' white with
                    two-sided intensity W. Variances (W / 2 pi) int |H(j w)|^2 dw =
                    2 W int_0^inf |H(j 2 pi f)|^2 df by scipy quad (split at the resonances,
                    epsrel 1e-12, analytic f^-2p tail past 1e4 Hz), H from a complex 4 x 4 solve of
                    the second-order equations (M s^2 + C s + K) X = F r at each frequency, times Wk.
                    Self-check: solve_continuous_lyapunov on a state space in spring deflections
                    and absolute velocities (the tyre deflection xw - r takes r' as its input),
                    with the Wk filter balanced, relative difference stored.
  time_response     the paper quarter car (M1 700, M2 90, k1 62000, b1 500, k2 570000, b2 1700),
                    passive, with the seat on its body, 0.07 m x 0.5 s half-sine bump at t = 0.5 s,
                    right-hand side written from the physical equations (body and seat
                    accelerations are algebraic in the state; the two Wk filters, on seat and body acceleration, are tf2ss(NUM, DEN),
                    balanced and scaled to unit input gain). solve_ivp Radau, rtol 1e-10, atol 1e-12,
                    max_step 1e-3, exact constant Jacobian, pieces [0, .5], [.5, 1], [1, 10], output
                    on the 1 ms grid (10001 samples). Metrics: comfort_reference.comfort's formulas
                    (re-coded: its sample indices assume 20 s). Self-check: rtol 1e-8, atol 1e-10.
Self-check results (this run): stationary, frequency domain vs Lyapunov <= 4.3e-12 relative;
body rms = sqrt of REFERENCE's closed form to the last digit; body a_w here 1.00543649435, comfort_reference.json
1.00543649467 (3.3e-10, its Lyapunov uses the unbalanced tf2ss Wk). Time response, rtol 1e-10 vs
1e-8: <= 1.4e-10 relative (outside the script: DOP853 agrees to 4e-12). The paper body mode is
lightly damped (zeta ~ 0.04): the seat still moves 2 m/s^2 at 10 s, metrics depend on the horizon.
Numbers are printed with json repr (%.17g), no timestamps, so the output is reproducible.
"""
import json
import math
import sys

import numpy as np
import scipy
from scipy import integrate, linalg, signal

import comfort_reference as cr  # main() is guarded by __name__; reuse NUM, DEN

P = dict(m_s=25.0, k_s=8883.0, c_s=471.0, m_d=75.0, f_d=5.0, zeta_d=0.475)
WD = 2.0 * math.pi * P["f_d"]
K_D = P["m_d"] * WD ** 2
C_D = 2.0 * P["zeta_d"] * P["m_d"] * WD


# ---------------------------------------------------------------- seat transfer functions
def seat_polynomials():
    ms, ks, cs, md = P["m_s"], P["k_s"], P["c_s"], P["m_d"]
    drv = [md, C_D, K_D]                              # m_d s^2 + c_d s + k_d
    cpl = [C_D, K_D]                                  # c_d s + k_d
    num = np.polymul([cs, ks], drv)
    den = np.polysub(np.polymul([ms, cs + C_D, ks + K_D], drv), np.polymul(cpl, cpl))
    return num, den, np.array(cpl), np.array(drv)


T_NUM, T_DEN, GD_NUM, GD_DEN = seat_polynomials()
TR_HZ = [0.1, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 8.0, 12.5, 20.0, 50.0]


def tf(num, den, s):
    return np.polyval(num, s) / np.polyval(den, s)


def transmissibility():
    t = [tf(T_NUM, T_DEN, 2j * math.pi * f) for f in TR_HZ]
    return {"f_hz": TR_HZ, "magnitude": [float(abs(x)) for x in t],
            "phase_rad": [float(np.angle(x)) for x in t],
            "dc_gain": float(T_NUM[-1] / T_DEN[-1]),
            "num": [float(x) for x in T_NUM], "den": [float(x) for x in T_DEN]}


# ---------------------------------------------------------------- stationary (REFERENCE 4)
QC = dict(ms=320.0, mu=40.0, ks=18000.0, cs=1000.0, kt=200000.0)
N0, GD0, V = 0.1, 256e-6, 20.0
W = 2.0 * math.pi ** 2 * N0 ** 2 * GD0 * V


MS_, MU_, KS_, CS_, KT_ = (QC[k] for k in ("ms", "mu", "ks", "cs", "kt"))
# Coordinates [xs, xw, zs, zd]; road force kt r on the wheel (no tyre damping in this case).
M4 = np.diag([MS_, MU_, P["m_s"], P["m_d"]])
K4 = np.array([[KS_ + P["k_s"], -KS_, -P["k_s"], 0.0], [-KS_, KS_ + KT_, 0.0, 0.0],
               [-P["k_s"], 0.0, P["k_s"] + K_D, -K_D], [0.0, 0.0, -K_D, K_D]])
C4 = np.array([[CS_ + P["c_s"], -CS_, -P["c_s"], 0.0], [-CS_, CS_, 0.0, 0.0],
               [-P["c_s"], 0.0, P["c_s"] + C_D, -C_D], [0.0, 0.0, -C_D, C_D]])
F4 = np.array([0.0, KT_, 0.0, 0.0])


def accel_response(f):
    """Accelerations [xs'', xw'', zs'', zd''] per unit road VELOCITY at f Hz: X = (M s^2 + C s + K)^-1
    F R with R = r' / s, so s^2 X per r' is s (M s^2 + C s + K)^-1 F."""
    s_ = 2j * math.pi * f
    if f == 0.0:
        return np.zeros(4, complex)
    return s_ * np.linalg.solve(M4 * s_ * s_ + C4 * s_ + K4, F4.astype(complex))


OUTPUTS = {"body_accel": (0, False), "body_aw": (0, True), "seat_accel": (2, False),
           "seat_aw": (2, True), "driver_accel": (3, False)}


def freq_rms(name):
    i, weighted = OUTPUTS[name]
    g = lambda f: abs(accel_response(f)[i] * (cr.wk(f) if weighted else 1.0)) ** 2
    edges = [0.0, 0.1, 0.3, 0.6, 1.0, 1.5, 2.0, 3.0, 5.0, 8.0, 11.0, 13.0, 20.0, 50.0, 100.0,
             300.0, 1e3, 3e3, 1e4]
    total = sum(integrate.quad(g, a, b, epsabs=0.0, epsrel=1e-12, limit=500)[0]
                for a, b in zip(edges[:-1], edges[1:]))
    # beyond 1e4 Hz the accelerations per r' fall as f^-p: body/seat/driver p >= 1 more than the wheel
    f1, f2 = 1e4, 2e4
    p = math.log(g(f1) / g(f2)) / math.log(f2 / f1) / 2.0
    total += g(f1) * f1 / (2 * p - 1)
    return math.sqrt(2.0 * W * total)


def balanced_ss(num, den, unit_input=False):
    A, B, C, D = signal.tf2ss(num, den)
    _, (sca, _) = linalg.matrix_balance(A, permute=False, separate=True)
    if unit_input:                                   # uniform rescale so |B| = 1 (states ~ output)
        sca = sca * np.max(np.abs(B / sca[:, None]))
    Tb = np.diag(sca)
    return np.linalg.solve(Tb, A @ Tb), np.linalg.solve(Tb, B), C @ Tb, D


def lyap_rms(name):
    """State [e1 = xs - xw, e2 = zs - xs, e3 = zd - zs, d = xw - r, vs, vw, vzs, vzd], input r'."""
    i, weighted = OUTPUTS[name]
    Minv = np.linalg.inv(M4)
    # positions from deflections: x = [xs, xw, zs, zd] = r + [e1 + d, d, e1 + d + e2, e1 + d + e2 + e3]
    Pd = np.array([[1, 0, 0, 1], [0, 0, 0, 1], [1, 1, 0, 1], [1, 1, 1, 1]], float)  # x - r = Pd e
    # K4 @ (r 1) = [0, kt r, 0, 0]: the road's share cancels F4 r exactly, so forces = -K4 Pd e - C4 v
    A = np.zeros((8, 8))
    A[0, 4:] = [1, -1, 0, 0]
    A[1, 4:] = [-1, 0, 1, 0]
    A[2, 4:] = [0, 0, -1, 1]
    A[3, 4:] = [0, 1, 0, 0]
    A[4:, :4] = -Minv @ K4 @ Pd
    A[4:, 4:] = -Minv @ C4
    B = np.zeros((8, 1))
    B[3, 0] = -1.0
    C = A[4 + i:5 + i, :]
    if weighted:
        Af, Bf, Cf, _ = balanced_ss(cr.NUM, cr.DEN)
        A = np.block([[A, np.zeros((8, Af.shape[0]))], [Bf @ C, Af]])
        B = np.vstack([B, np.zeros((Af.shape[0], 1))])
        C = np.hstack([np.zeros((1, 8)), Cf])
    Pm = linalg.solve_continuous_lyapunov(A, -W * (B @ B.T))
    return math.sqrt(float(C @ Pm @ C.T))


def stationary():
    fd = {k: freq_rms(k) for k in OUTPUTS}
    ly = {k: lyap_rms(k) for k in OUTPUTS}
    return {"quarter_car": QC, "n0": N0, "gd_n0": GD0, "v": V, "W": W,
            "frequency_domain": fd, "lyapunov": ly,
            "self_check_rel_diff": {k: abs(fd[k] - ly[k]) / fd[k] for k in fd}}


# ---------------------------------------------------------------- time response (paper car)
PC = dict(M1=700.0, M2=90.0, k1=62000.0, b1=500.0, k2=570000.0, b2=1700.0)
H_BUMP, T0, DUR, T_END, DT = 0.07, 0.5, 0.5, 10.0, 1e-3
WK_A, WK_B, WK_C, _ = balanced_ss(cr.NUM, cr.DEN, unit_input=True)
NW = WK_A.shape[0]
NX = 8 + 2 * NW  # xs xs' xw xw' | zs zs' zd zd' | Wk(seat) | Wk(body)
SAMPLE_T = [0.6, 0.8, 1.0, 1.5, 3.0]


def road(t, piece):
    """r, r' of the piece (piece 1 = the bump, closed interval [0.5, 1.0])."""
    if piece != 1:
        return 0.0, 0.0
    w = math.pi / DUR
    return H_BUMP * math.sin(w * (t - T0)), H_BUMP * w * math.cos(w * (t - T0))


def accels(x, r=0.0, rd=0.0):
    """Body, wheel, seat, driver accelerations from the physical equations (x may be 2-D)."""
    xs, vs, xw, vw, zs, us, zd, ud = x[:8]
    fs = PC["k1"] * (xs - xw) + PC["b1"] * (vs - vw)
    f_seat = P["k_s"] * (zs - xs) + P["c_s"] * (us - vs)   # the seat pushes back on the body
    ab = (-fs + f_seat) / PC["M1"]
    aw = (fs - PC["k2"] * (xw - r) - PC["b2"] * (vw - rd)) / PC["M2"]
    fd = K_D * (zd - zs) + C_D * (ud - us)
    a_s = (-P["k_s"] * (zs - xs) - P["c_s"] * (us - vs) + fd) / P["m_s"]
    return ab, aw, a_s, -fd / P["m_d"]


def rhs(t, x, piece):
    r, rd = road(t, piece)
    ab, aw, a_s, ad = accels(x, r, rd)
    qs, qb = x[8:8 + NW], x[8 + NW:]
    return np.concatenate([[x[1], ab, x[3], aw, x[5], a_s, x[7], ad],
                           WK_A @ qs + WK_B[:, 0] * a_s, WK_A @ qb + WK_B[:, 0] * ab])


JAC = np.column_stack([rhs(0.0, e, 0) for e in np.eye(NX)])  # linear: exact constant Jacobian


def simulate(rtol, atol):
    n = int(round(T_END / DT)) + 1
    t = np.arange(n) / 1000.0
    X = np.zeros((NX, n))
    x0 = np.zeros(NX)
    for piece, (i0, i1) in enumerate([(0, 500), (500, 1000), (1000, n - 1)]):
        sol = integrate.solve_ivp(rhs, (t[i0], t[i1]), x0, method="Radau", t_eval=t[i0:i1 + 1],
                                  args=(piece,), rtol=rtol, atol=atol, max_step=1e-3, jac=JAC)
        assert sol.success, sol.message
        X[:, i0:i1 + 1] = sol.y                      # states are continuous at the kinks
        x0 = sol.y[:, -1]
    ab, _, a_s, ad = accels(X)
    return t, ab, a_s, WK_C[0] @ X[8:8 + NW], WK_C[0] @ X[8 + NW:]


def comfort(a, dt, tau=1.0):
    """The formulas of comfort_reference.comfort (whose running_rms_samples indices assume a 20 s
    signal, so it cannot be called on 10 s): trapezoid a_w over the duration, VDV, and MTVV = max of
    the 1 s running RMS with the signal taken as zero before t = 0."""
    aw = math.sqrt(integrate.trapezoid(a * a, dx=dt) / ((len(a) - 1) * dt))
    cum = integrate.cumulative_trapezoid(a * a, dx=dt, initial=0.0)
    m = int(round(tau / dt))
    running = np.sqrt(np.maximum(cum - np.concatenate([np.zeros(m), cum[:-m]]), 0.0) / tau)
    k = int(np.argmax(running))
    return {"aw_rms": aw, "vdv": integrate.trapezoid(a ** 4, dx=dt) ** 0.25,
            "mtvv": float(running[k]), "mtvv_time_s": k * dt}


def time_metrics(rtol, atol):
    t, ab, a_s, ws, wb = simulate(rtol, atol)
    cs_, cb_ = comfort(ws, DT), comfort(wb, DT)
    return {"seat_aw": cs_["aw_rms"], "seat_vdv": cs_["vdv"], "seat_mtvv": cs_["mtvv"],
            "seat_mtvv_time_s": cs_["mtvv_time_s"],
            "body_aw": cb_["aw_rms"], "body_vdv": cb_["vdv"], "body_mtvv": cb_["mtvv"],
            "peak_seat_acceleration": float(np.max(np.abs(a_s))),
            "peak_body_acceleration": float(np.max(np.abs(ab))),
            "seat_acceleration_samples": {str(ts): float(a_s[int(round(ts / DT))]) for ts in SAMPLE_T},
            "body_acceleration_samples": {str(ts): float(ab[int(round(ts / DT))]) for ts in SAMPLE_T}}


def flat(d):
    out = []
    for v in d.values():
        out += flat(v) if isinstance(v, dict) else [v]
    return out


def time_response():
    ref, chk = time_metrics(1e-10, 1e-12), time_metrics(1e-8, 1e-10)
    # the times (mtvv_time_s) are grid values; relative differences of signed samples use |ref|
    diff = max(abs(a - b) / abs(a) for a, b in zip(flat(ref), flat(chk)) if a != 0.0)
    ev = np.linalg.eigvals(JAC[:8, :8])             # body, wheel, seat, driver: the coupled modes
    ev = sorted(ev, key=lambda z: (z.real, -z.imag))
    return {"plant": PC, "bump": {"height": H_BUMP, "start_s": T0, "duration_s": DUR},
            "poles_re": [float(z.real) for z in ev], "poles_im": [float(z.imag) for z in ev],
            "dt": DT, "t_end": T_END, "method": "Radau rtol 1e-10 atol 1e-12 max_step 1e-3",
            **ref, "self_check_rtol_1e-8_max_rel_diff": diff}


def main():
    result = {
        "generator": "tests/data/seat_reference.py (scipy %s, numpy %s)" % (scipy.__version__,
                                                                           np.__version__),
        "seat_params": P,
        "transmissibility": transmissibility(),
        "stationary": stationary(),
        "time_response": time_response(),
    }
    json.dump(result, sys.stdout, indent=1)
    sys.stdout.write("\n")
    s, tr, m = result["stationary"], result["time_response"], result["transmissibility"]
    lines = ["|T| at 1.5 Hz %.6g, 5 Hz %.6g, DC %r" % (m["magnitude"][3], m["magnitude"][6], m["dc_gain"])]
    lines += ["stationary %-12s %.10g (Lyapunov rel diff %.1e)" % (k, v, s["self_check_rel_diff"][k])
              for k, v in s["frequency_domain"].items()]
    lines += ["time %-22s %.10g" % (k, v) for k, v in tr.items() if isinstance(v, float)]
    print("\n".join(lines), file=sys.stderr)

if __name__ == "__main__":
    main()
