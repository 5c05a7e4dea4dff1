#!/usr/bin/env python3
"""Independent reference for design::LqrdWeights and the lqrd design (issue 18, item 10).

The paper's quarter car (REFERENCE.md section 1) augmented with the integral of the suspension
deflection y, z = [xs, xs', y, y', int y], u the actuator force; Q = I (5 x 5), R = 1, N = 0.
For Ts in TS it computes, with 40 significant digits (mpmath):

  F = [A B; 0 0],  W = [Q N; N' R],
  [Ad Bd; 0 I] = e^{F Ts}                       (Taylor series of the exponential, mpmath.expm)
  [Qd Nd; Nd' Rd] = int_0^Ts e^{F' t} W e^{F t} dt  (composite Gauss-Legendre quadrature on
                    panels halving towards t = 0 then uniform 1/8 s ones, e^{F t} by mpmath.expm;
                    no Van Loan, no doubling: independent of the C++ algorithm)

then the dlqr gain K = (Rd + Bd' X Bd)^-1 (Bd' X Ad + Nd') from the stabilising DARE solution X,
started from scipy.linalg.solve_discrete_are and polished by Newton (Hewer) steps in mpmath.
The quadrature is repeated with a finer rule and the relative change is recorded as
quadrature_error. Output: r18_design_lqrd_reference.json beside this script.

Needs python3-scipy and python3-mpmath (Debian). The C++ test reads only the JSON:
  /usr/bin/python3 tests/data/r18_design_lqrd_reference.py
"""
import json
import os

import mpmath as mp
import numpy as np
import scipy.linalg

mp.mp.dps = 40
TS = [0.001, 0.1, 20.0]


def plant():
    M1, M2, k1, b1, k2, b2 = 700.0, 90.0, 62000.0, 500.0, 570000.0, 22500.0
    Aq = np.array([[0, 1, 0, 0],
                   [-k1 / M1, -b1 / M1, k1 / M1, b1 / M1],
                   [0, 0, 0, 1],
                   [k1 / M2, b1 / M2, -(k1 + k2) / M2, -(b1 + b2) / M2]])
    Bq = np.array([0, 1 / M1, 0, -1 / M2])
    # x = T q, x = [xs, xs', xs - xw, xs' - xw'];  T is its own inverse.
    T = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [1, 0, -1, 0], [0, 1, 0, -1.0]])
    A4 = T @ Aq @ T
    B4 = T @ Bq
    A = np.zeros((5, 5))
    A[:4, :4] = A4
    A[4, 2] = 1.0  # d/dt int y = y
    B = np.zeros((5, 1))
    B[:4, 0] = B4
    return A, B


def to_mp(M):
    return mp.matrix([[mp.mpf(float(x)) for x in row] for row in np.atleast_2d(M)])


def to_np(M):
    return np.array([[float(M[i, j]) for j in range(M.cols)] for i in range(M.rows)])


def weights(F, W, Ts, nodes, levels=14, width=mp.mpf(1) / 8):
    """int_0^Ts e^{F't} W e^{Ft} dt by composite Gauss-Legendre: panels halving towards t = 0
    (levels of them, resolving the 4 ms mode) up to min(Ts, width), then uniform panels of the
    given width (the 0.7 s oscillation), where e^{F(a + tau)} = e^{Fa} e^{F tau} reuses the
    exponentials of the node offsets."""
    xg, wg = np.polynomial.legendre.leggauss(nodes)
    Ts = mp.mpf(Ts)
    first = min(Ts, width)
    edges = [mp.mpf(0)] + [first / mp.mpf(2) ** k for k in range(levels - 1, -1, -1)]
    k = F.rows
    S = mp.zeros(k, k)

    def panel(a, b, Ea=None, offsets=None):
        nonlocal S
        half, mid = (b - a) / 2, (b + a) / 2
        for idx, (x, w) in enumerate(zip(xg, wg)):
            t = mid + half * mp.mpf(float(x))
            E = Ea * offsets[idx] if Ea is not None else mp.expm(F * t)
            S += (half * mp.mpf(float(w))) * (E.T * W * E)

    for a, b in zip(edges[:-1], edges[1:]):
        panel(a, b)
    rest = Ts - first
    if rest > 0:
        count = int(mp.ceil(rest / width))
        h = rest / count
        offsets = [mp.expm(F * (h / 2 + h / 2 * mp.mpf(float(x)))) for x in xg]
        Eh = mp.expm(F * h)
        Ea = mp.expm(F * first)
        a = first
        for _ in range(count):
            panel(a, a + h, Ea, offsets)
            Ea = Ea * Eh
            a += h
    return (S + S.T) / 2


def stein(Acl, Qm):
    """X with Acl' X Acl - X + Qm = 0 (Kronecker form, mpmath)."""
    n = Acl.rows
    Kr = mp.zeros(n * n, n * n)
    for i in range(n):
        for j in range(n):
            for k in range(n):
                for l in range(n):
                    # (Acl' X Acl)_{ij} = sum_kl Acl_{ki} X_{kl} Acl_{lj}
                    Kr[i * n + j, k * n + l] += Acl[k, i] * Acl[l, j]
            Kr[i * n + j, i * n + j] -= 1
    q = mp.matrix([-Qm[i, j] for i in range(n) for j in range(n)])
    x = mp.lu_solve(Kr, q)
    X = mp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            X[i, j] = x[i * n + j]
    return (X + X.T) / 2


def dlqr(Ad, Bd, Qd, Rd, Nd):
    X0 = scipy.linalg.solve_discrete_are(to_np(Ad), to_np(Bd), to_np(Qd), to_np(Rd), s=to_np(Nd))
    X = to_mp(X0)
    X = (X + X.T) / 2
    for _ in range(6):
        S = Rd + Bd.T * X * Bd
        K = mp.inverse(S) * (Bd.T * X * Ad + Nd.T)
        Acl = Ad - Bd * K
        # Hewer: X_new solves Acl' X Acl - X + Q + K'RK - N K - K'N' = 0
        Qk = Qd + K.T * Rd * K - Nd * K - K.T * Nd.T
        X = stein(Acl, Qk)
    S = Rd + Bd.T * X * Bd
    K = mp.inverse(S) * (Bd.T * X * Ad + Nd.T)
    res = Ad.T * X * Ad - X - (Ad.T * X * Bd + Nd) * K + Qd
    return K, X, mp.mnorm(res, 'f') / mp.mnorm(X, 'f')


def main():
    A, B = plant()
    n, m = B.shape
    k = n + m
    Q, R, N = np.eye(n), np.eye(m), np.zeros((n, m))
    F = mp.zeros(k, k)
    Am, Bm = to_mp(A), to_mp(B)
    for i in range(n):
        for j in range(n):
            F[i, j] = Am[i, j]
        for j in range(m):
            F[i, n + j] = Bm[i, j]
    W = mp.zeros(k, k)
    for i in range(n):
        W[i, i] = mp.mpf(1)
    for j in range(m):
        W[n + j, n + j] = mp.mpf(1)
    cases = []
    for Ts in TS:
        E = mp.expm(F * mp.mpf(Ts))
        Wd = weights(F, W, Ts, 20)
        Wd2 = weights(F, W, Ts, 30, levels=18)
        qerr = mp.mnorm(Wd - Wd2, 'f') / mp.mnorm(Wd2, 'f')
        Wd = Wd2
        Ad = mp.matrix([[E[i, j] for j in range(n)] for i in range(n)])
        Bd = mp.matrix([[E[i, n + j] for j in range(m)] for i in range(n)])
        Qd = mp.matrix([[Wd[i, j] for j in range(n)] for i in range(n)])
        Nd = mp.matrix([[Wd[i, n + j] for j in range(m)] for i in range(n)])
        Rd = mp.matrix([[Wd[n + i, n + j] for j in range(m)] for i in range(m)])
        K, X, rel_res = dlqr(Ad, Bd, Qd, Rd, Nd)
        wmin = min(mp.eighe(Wd)[0])
        cases.append({
            "sample_time_s": Ts,
            "Ad": to_np(Ad).tolist(), "Bd": to_np(Bd).tolist(),
            "Qd": to_np(Qd).tolist(), "Nd": to_np(Nd).tolist(), "Rd": to_np(Rd).tolist(),
            "K": to_np(K).tolist(),
            "min_eigenvalue_weights": float(wmin),
            "quadrature_error": float(qerr),
            "dare_relative_residual": float(rel_res),
        })
        print(f"Ts = {Ts}: quadrature change {float(qerr):.2e}, min eig [Qd Nd; Nd' Rd] "
              f"{float(wmin):.3e}, K = {to_np(K).ravel()}")
    out = {
        "description": "lqrd reference (issue 18 item 10): paper quarter car with int y, Q = I, R = 1, "
                       "weights by 40-digit Gauss-Legendre quadrature of e^{F't} W e^{Ft}, K by DARE "
                       "polished with mpmath Newton steps; made by r18_design_lqrd_reference.py",
        "A": A.tolist(), "B": B.tolist(), "Q": Q.tolist(), "R": R.tolist(),
        "cases": cases,
    }
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "r18_design_lqrd_reference.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
