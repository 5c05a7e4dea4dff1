#!/usr/bin/python3
"""SciPy peer of gaintune's micro-benchmarks (issue 6). Run with Debian's /usr/bin/python3
(python3-scipy 1.10), not a pyenv python. Prints one JSON object of medians in seconds.

Plant: the paper's quarter car (REFERENCE.md section 1), states x = [xs, xs', y, y'], y = xs - xw,
  x' = A x + B u + E r + E1 r',  z = [x; q], q' = y,  u = -K z,  K_paper = [250 500 300 200 150].
Road step r = 0.25 m at t = 0: r' is an impulse, so x(0+) = E1 * 0.25 (y'(0+) = -62.5 m/s), then
r = 0.25 constant. Grid t_k = k * 1 ms, k = 0..10000 (10 s).

Kernels (each the idiomatic fast form a SciPy user would write):
  simulate_exact_road_step : the closed-loop state on the grid by precomputed propagators, the
                             fastest exact form (REFERENCE.md section 7; issue 16): Phi =
                             expm(Acl dt), d_k = z_k - z_ss, then the samples by doubling,
                             D[:, m:2m] = Phi^m D[:, 0:m] (14 matrix products instead of 10 000
                             small ones); within 1e-13 of the modal form; the objective uses it;
  simulate_exact_output    : y alone: the same (a row needs the whole state to propagate);
  simulate_exact_road_step_modal, simulate_exact_output_modal : the modal (eigenvector) form,
                             z(t) = z_ss + V exp(L t) V^-1 (z(0+) - z_ss), vectorised, all states
                             and y alone (the form of the runs before issue 16: 5 to 20x slower);
  simulate_exact_lsim      : scipy.signal.lsim of the same loop (ZOH of a constant input is exact),
                             from the jumped initial state;
  simulate_ode_road_step   : scipy.integrate.solve_ivp(Radau, rtol 1e-10, atol 1e-14 * 0.25,
                             analytic Jacobian, t_eval = grid);
  lqr                      : scipy.linalg.solve_continuous_are on the augmented plant
                             (Q = diag(1e4, 1e2, 1e4, 1, 1e5), R = 1e-6), K = R^-1 B' X;
  place                    : scipy.signal.place_poles(-3+3i, -3-3i, -6, -10, -40);
  tune_nelder_mead_2000    : 2000 evaluations of OBJECTIVE below by scipy.optimize.minimize
                             (Nelder-Mead, maxfev 2000, xatol = fatol = 0 so the budget is used).

OBJECTIVE (gaintune's C++ tuner must compute the same number):
  decision variables p in R^5, log-gain coordinates: K = exp(p) (elementwise), p0 = log(K_paper);
  initial simplex: p0 and p0 + 0.25 e_i, i = 1..5 (a 28 % step of each gain);
  simulate the road step above exactly on the grid (y_k = y(t_k), y_0 = y(0+) = 0);
  y_final = 0 (a road step leaves no deflection under integral action);
  e_k = y_k - y_final; peak = max_k |e_k|; e_p = the e_k of largest |e_k| (first occurrence);
  band = 0.02 * peak;
  settling time T_s (MATLAB lsiminfo / stepinfo TransientTime, gaintune settling_time_s):
    if |e_K| > band (K = last sample): not settled;
    else k = first index such that |e_j| <= band for all j >= k; T_s = t_0 if k = 0, else
    T_s = t_{k-1} + clamp(frac, 0, 1) * dt with frac = (a - lev) / (a - b), a = e_{k-1}, b = e_k,
    lev = +band if a > 0 else -band;
  rebound R = 100 * max(0, max_k(-sign(e_p) * e_k)) / |e_p|   [percent];
  J = T_s + 0.1 * R;
  J = 1000 when the closed loop is not asymptotically stable (max Re(eig) >= 0), a sample is not
  finite, or y has not settled within the 10 s horizon.
"""
import json
import statistics
import sys
import time

import numpy as np
import scipy
import scipy.integrate
import scipy.linalg
import scipy.optimize
import scipy.signal

M1, M2 = 700.0, 90.0
K1, K2 = 62000.0, 570000.0
B1, B2 = 500.0, 22500.0
K_PAPER = np.array([250.0, 500.0, 300.0, 200.0, 150.0])
STEP = 0.25
DT, HORIZON = 1e-3, 10.0
T = np.arange(0, int(round(HORIZON / DT)) + 1) * DT
BAND = 0.02
PENALTY = 1000.0
INITIAL_STEP = 0.25

# x = [xs, xs', y, y'], xw = xs - y:
#   xs'' = (-b1 y' - k1 y + u) / M1,
#   y''  = xs'' - xw'',  M2 xw'' = b1 y' + k1 y + b2 (r' - xs' + y') + k2 (r - xs + y) - u.
A = np.array([
    [0, 1, 0, 0],
    [0, 0, -K1 / M1, -B1 / M1],
    [0, 0, 0, 1],
    [K2 / M2, B2 / M2, -K1 / M1 - (K1 + K2) / M2, -B1 / M1 - (B1 + B2) / M2]])
B = np.array([0, 1 / M1, 0, 1 / M1 + 1 / M2])
E = np.array([0, 0, 0, -K2 / M2])
E1 = np.array([0, 0, 0, -B2 / M2])

AZ = np.zeros((5, 5))
AZ[:4, :4] = A
AZ[4, 2] = 1.0
BZ = np.concatenate([B, [0.0]]).reshape(5, 1)
EZ = np.concatenate([E, [0.0]])
Z0 = np.concatenate([E1 * STEP, [0.0]])  # state jump of the road-step impulse


def closed_loop(K):
    return AZ - BZ @ K.reshape(1, 5)


def simulate_modal(K):
    """z(t_k) for the road step, 5 x len(T), and y = z[2]."""
    Acl = closed_loop(K)
    lam, V = np.linalg.eig(Acl)
    z_ss = np.linalg.solve(Acl, -EZ * STEP)
    c = np.linalg.solve(V, (Z0 - z_ss).astype(complex))
    Z = (V * c) @ np.exp(np.outer(lam, T))
    return Z.real + z_ss[:, None], lam


def simulate_modal_y(K):
    """y alone on the grid (what an objective on y needs): row 2 of the modal form only."""
    Acl = closed_loop(K)
    lam, V = np.linalg.eig(Acl)
    z_ss = np.linalg.solve(Acl, -EZ * STEP)
    c = np.linalg.solve(V, (Z0 - z_ss).astype(complex))
    return ((V[2] * c) @ np.exp(np.outer(lam, T))).real + z_ss[2]


def simulate_doubling(K, Acl=None):
    """z(t_k), 5 x len(T), by precomputed propagators and doubling (see the header)."""
    if Acl is None:
        Acl = closed_loop(K)
    Phi = scipy.linalg.expm(Acl * DT)
    z_ss = np.linalg.solve(Acl, -EZ * STEP)
    n_t = T.size
    D = np.empty((5, n_t))
    D[:, 0] = Z0 - z_ss
    m, P = 1, Phi
    while m < n_t:
        n = min(m, n_t - m)
        np.matmul(P, D[:, :n], out=D[:, m:m + n])
        m += n
        if m < n_t:
            P = P @ P
    D += z_ss[:, None]
    return D


def simulate_lsim(K):
    Acl = closed_loop(K)
    sys_ = (Acl, EZ.reshape(5, 1), np.eye(5), np.zeros((5, 1)))
    _, _, Z = scipy.signal.lsim(sys_, np.full(T.shape, STEP), T, X0=Z0)
    return Z.T


def simulate_ode(K):
    Acl = closed_loop(K)
    f = lambda t, z: Acl @ z + EZ * STEP
    sol = scipy.integrate.solve_ivp(f, (0, HORIZON), Z0, method="Radau", t_eval=T, rtol=1e-10,
                                    atol=1e-14 * STEP, jac=lambda t, z: Acl)
    return sol.y


def objective_from_y(y):
    e = y  # y_final = 0
    ae = np.abs(e)
    ip = int(np.argmax(ae))
    peak = ae[ip]
    if not np.all(np.isfinite(e)) or peak == 0:
        return PENALTY
    band = BAND * peak
    if ae[-1] > band:
        return PENALTY
    outside = np.nonzero(ae > band)[0]
    if outside.size == 0:
        ts = T[0]
    else:
        k = outside[-1] + 1
        a, b = e[k - 1], e[k]
        lev = band if a > 0 else -band
        frac = min(max((a - lev) / (a - b), 0.0), 1.0)
        ts = T[k - 1] + frac * (T[k] - T[k - 1])
    ep = e[ip]
    rebound = 100.0 * max(0.0, np.max(-np.sign(ep) * e)) / abs(ep)
    return ts + 0.1 * rebound


def objective(p):
    K = np.exp(p)
    Acl = closed_loop(K)
    if np.max(np.linalg.eigvals(Acl).real) >= 0:
        return PENALTY
    return objective_from_y(simulate_doubling(K, Acl)[2])


def lqr():
    Q = np.diag([1e4, 1e2, 1e4, 1, 1e5])
    R = np.array([[1e-6]])
    X = scipy.linalg.solve_continuous_are(AZ, BZ, Q, R)
    return np.linalg.solve(R, BZ.T @ X)


POLES = np.array([-3 + 3j, -3 - 3j, -6, -10, -40])


def place():
    return scipy.signal.place_poles(AZ, BZ, POLES).gain_matrix


def tune(budget=2000):
    p0 = np.log(K_PAPER)
    simplex = np.vstack([p0] + [p0 + INITIAL_STEP * np.eye(5)[i] for i in range(5)])
    r = scipy.optimize.minimize(objective, p0, method="Nelder-Mead",
                                options={"maxfev": budget, "maxiter": budget, "xatol": 0, "fatol": 0,
                                         "initial_simplex": simplex})
    return r


def median_time(fn, repetitions, min_time=0.05):
    fn()  # warm-up
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        s = time.perf_counter() - t0
        if s >= min_time:
            break
        n *= 2
    per = []
    for _ in range(repetitions):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        per.append((time.perf_counter() - t0) / n)
    return statistics.median(per)


def main():
    reps = int(sys.argv[1]) if len(sys.argv) > 1 else 7
    # Agreement checks, so every kernel does the same work.
    Zm, _ = simulate_modal(K_PAPER)
    Zl = simulate_lsim(K_PAPER)
    check = {
        "modal_vs_lsim_max_abs_y": float(np.max(np.abs(Zm[2] - Zl[2]))),
        "modal_y_vs_modal_max_abs": float(np.max(np.abs(simulate_modal_y(K_PAPER) - Zm[2]))),
        "doubling_vs_modal_max_abs": float(np.max(np.abs(simulate_doubling(K_PAPER) - Zm))),
        "objective_paper_K_modal": objective_from_y(Zm[2]),
        "objective_paper_K": objective(np.log(K_PAPER)),
        "lqr_K": lqr().ravel().tolist(),
        "place_K": place().ravel().tolist(),
    }
    res = {
        "tool": "scipy", "version": scipy.__version__, "numpy": np.__version__,
        "simulate_exact_road_step": median_time(lambda: simulate_doubling(K_PAPER), reps),
        "simulate_exact_output": median_time(lambda: simulate_doubling(K_PAPER)[2], reps),
        "simulate_exact_road_step_modal": median_time(lambda: simulate_modal(K_PAPER), reps),
        "simulate_exact_output_modal": median_time(lambda: simulate_modal_y(K_PAPER), reps),
        "simulate_exact_lsim": median_time(lambda: simulate_lsim(K_PAPER), reps),
        "lqr": median_time(lqr, reps),
        "place": median_time(place, reps),
        "objective_evaluation": median_time(lambda: objective(np.log(K_PAPER)), reps),
    }
    res["simulate_ode_road_step"] = median_time(lambda: simulate_ode(K_PAPER), 3, min_time=0)
    tt = []
    for _ in range(3):
        t0 = time.perf_counter()
        r = tune()
        tt.append(time.perf_counter() - t0)
    res["tune_nelder_mead_2000"] = statistics.median(tt)
    res["tune_nelder_mead_2000_best"] = float(r.fun)
    res["tune_nelder_mead_2000_nfev"] = int(r.nfev)
    res["tune_nelder_mead_2000_K"] = np.exp(r.x).tolist()
    res["checks"] = check
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
