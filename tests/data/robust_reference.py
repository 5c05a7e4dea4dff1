#!/usr/bin/python3
"""Reference values for the robust (uncertain-parameter) pole metrics of gaintune, plus a few
statistics helpers (normal quantile, Wilson interval, type-7 percentile).

Run from /work/main with Debian's python (numpy, scipy; no other module needed):

    /usr/bin/python3 tests/data/robust_reference.py > tests/data/robust_reference.json

Deterministic: no random numbers, no timestamps. Takes about 10 s.

Model (REFERENCE.md section 1, equations (1)-(2) as corrected there), built here from the
equations, independently of the C++ code:

    M1 xs'' = b1 (xw' - xs') + k1 (xw - xs) + u
    M2 xw'' = b1 (xs' - xw') + k1 (xs - xw) + b2 (r' - xw') + k2 (r - xw) - u

x = [xs, xs', y, y'], y = xs - xw (so xw = xs - y), r = 0; y'' = xs'' - xw''.
z = [xs, xs', y, y', v], v' = y; u = -K z, K = [250, 500, 300, 200, 150]. Acl = A_z - B_z K.
Nominal M1 = 700, M2 = 90, k1 = 62000, b1 = 500, k2 = 570000, b2 = 22500 (SI).

Pole metrics (MATLAB TuningGoal.Poles conventions), over the poles s of Acl:
    min_decay_rate              = min(-Re s)      (= minus the spectral abscissa)
    max_natural_frequency_rad_s = max |s|
    min_damping_ratio           = min(-Re s / |s|)

How the numbers are made:
- Double-precision poles: numpy.linalg.eigvals(Acl) (reported for the nominal plant and, over the
  grid, as a comparison column).
- Accurate poles: the characteristic polynomial det(sI - Acl) is computed EXACTLY in rational
  arithmetic (fractions.Fraction, Faddeev-LeVerrier). 1/M1 and k2 enter Acl through rank-one terms,
  so every coefficient is affine in 1/M1 (resp. k2); the script checks this exactly at a third
  point. The root that sets a metric (the slow real pole for the decay rate, the fast real pole
  for the natural frequency; the script checks that no other pole comes near) is refined with
  Newton's method on that polynomial in numpy.longdouble, and spot-checked with Newton in
  decimal arithmetic at 60 digits.
  Why: with the paper's K the slow pole is s ~ -K5/(k1 + K1 + K3) = -0.0023981..., and it depends
  on M1 only in the 8th significant digit (relative change 9e-8 over 500..1500 kg). Over one
  grid cell (0.0025 kg) d changes by ~5e-16 absolute (2e-13 relative), so monotonicity on the
  grid and the threshold sets need values good to well below that. The "eig_double" block shows
  that numpy's eig (LAPACK, balanced) does get there here: abs error < 2e-17, grid monotone.
- Monotonicity: sign of the implicit derivative ds/dp = -(dP/dp)/(dP/ds) at every grid point
  (P the characteristic polynomial, p = 1/M1 or k2) and the sign of successive differences of
  the accurate grid values.
- Probabilities: the set where the inequality holds is found on the grid of midpoints and its
  edges refined by bisection on the accurate metric; for a monotone metric it is an interval
  whose end is the threshold's parameter value, so the probability is exact (uniform: length /
  1000; truncated normal: scipy.stats.truncnorm cdf/sf). The plain grid-count fraction is
  reported next to it.
- Quantiles of the push-forward distribution: "exact" = metric at the parameter quantile (valid
  because the metric is monotone, decreasing maps p to 1 - p); "grid" = inverted-CDF quantile
  of the sorted accurate grid values (numpy.quantile method="inverted_cdf").
"""
import json
import sys
from decimal import Decimal, getcontext
from fractions import Fraction as F

import numpy as np
import scipy
import scipy.stats

SOURCE = "tests/data/robust_reference.py"
NOMINAL = dict(M1=700, M2=90, k1=62000, b1=500, k2=570000, b2=22500)
K_PAPER = [250, 500, 300, 200, 150]
N_GRID = 400001
LD = np.longdouble


# ---------------------------------------------------------------- model (exact rationals)
def plant_x(M1, M2, k1, b1, k2, b2):
    """A (4x4) and B (4) in x = [xs, xs', y, y'] as Fractions, derived from (1)-(2).

    xs'' = (-k1 y - b1 y' + u) / M1
    xw'' = (k1 y + b1 y' - k2 xw - b2 xw' - u) / M2,  xw = xs - y, xw' = xs' - y'
    y''  = xs'' - xw''
    """
    M1, M2, k1, b1, k2, b2 = (F(v) for v in (M1, M2, k1, b1, k2, b2))
    A = [[F(0), F(1), F(0), F(0)],
         [F(0), F(0), -k1 / M1, -b1 / M1],
         [F(0), F(0), F(0), F(1)],
         [k2 / M2, b2 / M2, -k1 / M1 - k1 / M2 - k2 / M2, -b1 / M1 - b1 / M2 - b2 / M2]]
    B = [F(0), 1 / M1, F(0), 1 / M1 + 1 / M2]
    return A, B


def closed_loop(K=K_PAPER, **over):
    p = dict(NOMINAL)
    p.update(over)
    A, B = plant_x(**p)
    Az = [row + [F(0)] for row in A] + [[F(0), F(0), F(1), F(0), F(0)]]  # v' = y
    Bz = B + [F(0)]
    Kf = [F(k) for k in K]
    return [[Az[i][j] - Bz[i] * Kf[j] for j in range(5)] for i in range(5)]


def charpoly(M):
    """Exact det(sI - M) coefficients, highest power first (Faddeev-LeVerrier)."""
    n = len(M)
    I = [[F(int(i == j)) for j in range(n)] for i in range(n)]
    c = [F(1)]
    Mk = [[F(0)] * n for _ in range(n)]
    for k in range(1, n + 1):
        AM = [[sum(M[i][l] * Mk[l][j] for l in range(n)) for j in range(n)] for i in range(n)]
        Mk = [[AM[i][j] + c[-1] * I[i][j] for j in range(n)] for i in range(n)]
        AMk = [[sum(M[i][l] * Mk[l][j] for l in range(n)) for j in range(n)] for i in range(n)]
        c.append(-sum(AMk[i][i] for i in range(n)) / k)
    return c


def affine_charpoly(name, p_a, p_b, p_check, to_param):
    """Coefficients c(p) = c0 + p c1 (p = to_param(value)); exact affinity checked at p_check."""
    ca = charpoly(closed_loop(**{name: p_a}))
    cb = charpoly(closed_loop(**{name: p_b}))
    pa, pb = to_param(F(p_a)), to_param(F(p_b))
    c1 = [(y - x) / (pb - pa) for x, y in zip(ca, cb)]
    c0 = [x - pa * d for x, d in zip(ca, c1)]
    cc = charpoly(closed_loop(**{name: p_check}))
    pc = to_param(F(p_check))
    if any(c0[i] + pc * c1[i] != cc[i] for i in range(len(cc))):
        raise RuntimeError("characteristic polynomial not affine in " + name)
    return c0, c1


def as_float_matrix(M):
    return np.array([[float(v) for v in row] for row in M])


# ---------------------------------------------------------------- metrics
def metrics(poles):
    poles = np.asarray(poles)
    a = np.abs(poles)
    return dict(min_decay_rate=float(np.min(-poles.real)),
                max_natural_frequency_rad_s=float(np.max(a)),
                min_damping_ratio=float(np.min(-poles.real / a)))


def horner(c, s):
    """Value and derivative of the polynomial c (highest first) at s (arrays broadcast)."""
    v = np.zeros_like(s)
    dv = np.zeros_like(s)
    for ci in c:
        dv = dv * s + v
        v = v * s + ci
    return v, dv


def newton_ld(c0, c1, p, s0, iters=8):
    """Real root of sum (c0 + p c1) s^k near s0, in long double (vectorised over p)."""
    C0 = [LD(x.numerator) / LD(x.denominator) for x in c0]
    C1 = [LD(x.numerator) / LD(x.denominator) for x in c1]
    p = np.asarray(p, dtype=LD)
    c = [a + p * b for a, b in zip(C0, C1)]
    s = np.asarray(s0, dtype=LD) * np.ones_like(p)
    for _ in range(iters):
        v, dv = horner(c, s)
        s = s - v / dv
    v, dv = horner(c, s)
    dPdp, _ = horner(C1, s)  # dP/dp = sum c1_k s^k
    return s, -dPdp / dv      # root and ds/dp


def newton_decimal(c0, c1, p, s0, digits=60):
    getcontext().prec = digits
    c = [Decimal(a.numerator) / Decimal(a.denominator) + p * (Decimal(b.numerator) / Decimal(b.denominator))
         for a, b in zip(c0, c1)]
    s = Decimal(s0)
    for _ in range(60):
        v = Decimal(0)
        dv = Decimal(0)
        for ci in c:
            dv = dv * s + v
            v = v * s + ci
        step = v / dv
        s -= step
        if step == 0 or abs(step) < abs(s) * Decimal(10) ** (-digits + 5):
            break
    return s


def dec_frac(x):
    return Decimal(x.numerator) / Decimal(x.denominator)


# ---------------------------------------------------------------- helpers
def poles_json(poles):
    order = np.lexsort((poles.imag, poles.real))
    return [[float(poles[i].real), float(poles[i].imag)] for i in order]


def strictly_monotone(v):
    d = np.diff(v)
    if np.all(d > 0):
        return "increasing"
    if np.all(d < 0):
        return "decreasing"
    return None


def sign_changes(v):
    d = np.sign(np.diff(v))
    d = d[d != 0]
    return int(np.count_nonzero(d[1:] != d[:-1]))


# ---------------------------------------------------------------- case 1
def case_uniform_sprung_mass():
    lo, hi = 500.0, 1500.0
    c0, c1 = affine_charpoly("M1", 700, 1400, 1000, lambda M1: 1 / M1)
    M1 = lo + (np.arange(N_GRID, dtype=LD) + LD(0.5)) * (LD(hi - lo) / LD(N_GRID))
    m = 1 / M1

    # double eig over the grid (comparison, and to check which pole sets each metric)
    Anom = as_float_matrix(closed_loop())
    # float build at the grid points, as a user would write it
    p = NOMINAL
    M1f = M1.astype(float)
    k1, b1, M2, k2, b2 = p["k1"], p["b1"], p["M2"], p["k2"], p["b2"]
    A = np.zeros((N_GRID, 5, 5))
    A[:, 0, 1] = 1
    A[:, 1, 2] = -k1 / M1f
    A[:, 1, 3] = -b1 / M1f
    A[:, 2, 3] = 1
    A[:, 3, 0] = k2 / M2
    A[:, 3, 1] = b2 / M2
    A[:, 3, 2] = -k1 / M1f - k1 / M2 - k2 / M2
    A[:, 3, 3] = -b1 / M1f - b1 / M2 - b2 / M2
    A[:, 4, 2] = 1
    Bv = np.zeros((N_GRID, 5))
    Bv[:, 1] = 1 / M1f
    Bv[:, 3] = 1 / M1f + 1 / M2
    A -= Bv[:, :, None] * np.array(K_PAPER, dtype=float)[None, None, :]
    if np.max(np.abs(A[N_GRID // 2] - as_float_matrix(closed_loop(M1=float(M1f[N_GRID // 2]))))) > 1e-9:
        raise RuntimeError("float closed-loop build disagrees with the exact one")
    ev = np.linalg.eigvals(A)
    del A
    decay = -ev.real
    mod = np.abs(ev)
    d_eig = decay.min(axis=1)
    w_eig = mod.max(axis=1)
    slow_idx = decay.argmin(axis=1)
    fast_idx = mod.argmax(axis=1)
    rows = np.arange(N_GRID)
    s_slow0 = ev[rows, slow_idx]
    s_fast0 = ev[rows, fast_idx]
    # separation: the metric-setting pole is real and isolated from the others
    decay_sorted = np.sort(decay, axis=1)
    mod_sorted = np.sort(mod, axis=1)
    sep = dict(
        slow_pole_max_abs_imag=float(np.max(np.abs(s_slow0.imag))),
        fast_pole_max_abs_imag=float(np.max(np.abs(s_fast0.imag))),
        max_slowest_decay=float(decay_sorted[:, 0].max()),
        min_second_slowest_decay=float(decay_sorted[:, 1].min()),
        max_second_largest_modulus=float(mod_sorted[:, -2].max()),
        min_largest_modulus=float(mod_sorted[:, -1].min()),
    )
    if not (sep["max_slowest_decay"] < 0.1 * sep["min_second_slowest_decay"]
            and sep["max_second_largest_modulus"] < 0.5 * sep["min_largest_modulus"]
            and sep["slow_pole_max_abs_imag"] == 0 and sep["fast_pole_max_abs_imag"] == 0):
        raise RuntimeError("metric-setting poles not isolated")

    # accurate roots (Newton on the exact polynomial, long double)
    s_slow, dsdm_slow = newton_ld(c0, c1, m, s_slow0.real)
    s_fast, dsdm_fast = newton_ld(c0, c1, m, s_fast0.real)
    d = -s_slow            # min decay rate
    w = -s_fast            # max natural frequency (real negative pole)
    # d(d)/dM1 = -(ds/dm) * dm/dM1 = (ds/dm) / M1^2 ; dw/dM1 likewise
    dd_dM1 = dsdm_slow / M1**2
    dw_dM1 = dsdm_fast / M1**2

    def accurate_at(M1v, which):
        """Accurate metric at M1v as numpy.longdouble."""
        s0 = -float(np.interp(M1v, M1f, (d if which == "d" else w).astype(float)))
        s, _ = newton_ld(c0, c1, np.array([1 / LD(M1v)]), s0)
        return -s[0]

    def decimal_at(M1v, which):
        s0 = -Decimal(repr(accurate_at(M1v, which)))
        mdec = Decimal(1) / dec_frac(F(M1v))
        return -newton_decimal(c0, c1, mdec, s0)

    # spot check vs 60-digit decimal Newton
    spots = [500, 600, 700, 800, 1000, 1234.5, 1500]
    spot = []
    for v in spots:
        for which in ("d", "w"):
            ref = decimal_at(v, which)
            got = accurate_at(v, which)
            spot.append(abs(Decimal(repr(got)) - ref) / abs(ref))
    spot_err = float(max(spot))
    if spot_err > 1e-15:
        raise RuntimeError("long double root disagrees with decimal Newton: %g" % spot_err)

    mono_d = strictly_monotone(d)
    mono_w = strictly_monotone(w)
    deriv_d = "decreasing" if np.all(dd_dM1 < 0) else ("increasing" if np.all(dd_dM1 > 0) else None)
    deriv_w = "decreasing" if np.all(dw_dM1 < 0) else ("increasing" if np.all(dw_dM1 > 0) else None)
    if mono_d is None or mono_d != deriv_d or mono_w is None or mono_w != deriv_w:
        raise RuntimeError("monotonicity checks disagree")

    # nominal
    pol_nom = np.linalg.eigvals(Anom)
    nominal = dict(M1=700.0, **{k + "_eig_double": v for k, v in metrics(pol_nom).items()})
    nominal["min_decay_rate"] = float(decimal_at(700, "d"))
    nominal["max_natural_frequency_rad_s"] = float(decimal_at(700, "w"))

    def quant(vals, mono, pr):
        exact = {}
        grid = {}
        for q in pr:
            qq = q if mono == "increasing" else 1 - q
            exact[repr(q)] = float(decimal_at(lo + (hi - lo) * qq, "d" if vals is d else "w"))
            grid[repr(q)] = float(np.quantile(vals.astype(float), q, method="inverted_cdf"))
        return exact, grid

    probs = [0.05, 0.5, 0.95]
    qd_exact, qd_grid = quant(d, mono_d, probs)
    qw_exact, qw_grid = quant(w, mono_w, probs)

    def probability_ge(threshold_M1):
        d0 = float(decimal_at(threshold_M1, "d"))
        d0_ld = LD(str(decimal_at(threshold_M1, "d")))  # string: keeps the long double digits
        mask = d >= d0_ld
        # exact set: d monotone decreasing -> {M1 <= threshold_M1}; refine the grid edge by bisection
        idx = np.flatnonzero(np.diff(mask.astype(np.int8)))
        if len(idx) != 1:
            raise RuntimeError("expected a single crossing")
        a, b = float(M1[idx[0]]), float(M1[idx[0] + 1])
        for _ in range(200):
            c = 0.5 * (a + b)
            if c in (a, b):
                break
            if (accurate_at(c, "d") >= d0_ld) == bool(mask[idx[0]]):
                a = c
            else:
                b = c
        edge = 0.5 * (a + b)
        measure = (edge - lo) if mask[0] else (hi - edge)
        # eig-double grid with the same threshold
        d0_eig = metrics(np.linalg.eigvals(as_float_matrix(closed_loop(M1=threshold_M1))))["min_decay_rate"]
        return dict(
            threshold_defined_as="min_decay_rate at M1 = %r kg" % threshold_M1,
            threshold_M1=float(threshold_M1),
            d0=d0,
            set_where_holds="M1 in [500, %r]" % threshold_M1 if mask[0] else "M1 in [%r, 1500]" % threshold_M1,
            probability_exact=float((threshold_M1 - lo) / (hi - lo)) if mask[0] else float((hi - threshold_M1) / (hi - lo)),
            crossing_M1_bisection=edge,
            probability_bisection=measure / (hi - lo),
            probability_grid_count=float(np.count_nonzero(mask)) / N_GRID,
            eig_double_d0=d0_eig,
            probability_grid_count_eig_double=float(np.count_nonzero(d_eig >= d0_eig)) / N_GRID,
        )

    p_main = probability_ge(1000)
    p_second = probability_ge(800 if mono_d == "decreasing" else 1200)

    err_d = np.abs(d_eig - d.astype(float))
    err_w = np.abs(w_eig - w.astype(float))
    return dict(
        distribution="M1 ~ Uniform(500, 1500) kg, other parameters nominal",
        grid="%d midpoints M1_i = 500 + (i + 1/2) * 1000 / %d" % (N_GRID, N_GRID),
        nominal=nominal,
        nominal_poles_eig_double=poles_json(pol_nom),
        nominal_open_loop_poles_eig_double=poles_json(np.linalg.eigvals(as_float_matrix(plant_x(**NOMINAL)[0]))),
        nominal_closed_loop_stable=bool(np.all(pol_nom.real < 0)),
        range=dict(d_at_500=float(decimal_at(500, "d")), d_at_1500=float(decimal_at(1500, "d")),
                   w_at_500=float(decimal_at(500, "w")), w_at_1500=float(decimal_at(1500, "w"))),
        min_decay_rate=dict(
            monotone=mono_d,
            monotone_check="all %d successive differences of the accurate grid values, and the implicit derivative at every grid point, are %s" % (N_GRID - 1, "negative" if mono_d == "decreasing" else "positive"),
            derivative_range_per_kg=[float(dd_dM1.min()), float(dd_dM1.max())],
            quantiles_exact=qd_exact,
            quantiles_grid_inverted_cdf=qd_grid,
            probability_d_ge_d0=p_main,
            probability_d_ge_d1_second_threshold=p_second,
        ),
        max_natural_frequency_rad_s=dict(
            monotone=mono_w,
            derivative_range_per_kg=[float(dw_dM1.min()), float(dw_dM1.max())],
            quantiles_exact=qw_exact,
            quantiles_grid_inverted_cdf=qw_grid,
        ),
        pole_separation_on_grid=sep,
        eig_double=dict(
            note="numpy.linalg.eigvals in double at the grid points, compared with the accurate values",
            max_abs_error_min_decay_rate=float(err_d.max()),
            max_rel_error_min_decay_rate=float((err_d / d.astype(float)).max()),
            max_abs_error_max_natural_frequency=float(err_w.max()),
            total_variation_of_d_over_range=float(abs(d[-1] - d[0])),
            min_decay_rate_grid_monotone=strictly_monotone(d_eig),
            min_decay_rate_sign_changes_of_differences=sign_changes(d_eig),
            max_natural_frequency_grid_monotone=strictly_monotone(w_eig),
            quantiles_min_decay_rate_inverted_cdf={repr(q): float(np.quantile(d_eig, q, method="inverted_cdf")) for q in probs},
        ),
        decimal_spot_check_max_rel_error=spot_err,
    )


# ---------------------------------------------------------------- case 2
def case_truncated_normal_tyre_stiffness():
    mu, sd, lo, hi = 570000.0, 60000.0, 450000.0, 650000.0
    a, b = (lo - mu) / sd, (hi - mu) / sd
    dist = scipy.stats.truncnorm(a, b, loc=mu, scale=sd)
    c0, c1 = affine_charpoly("k2", 450000, 650000, 570000, lambda k2: k2)
    n = N_GRID
    k2 = lo + (np.arange(n, dtype=LD) + LD(0.5)) * (LD(hi - lo) / LD(n))
    k2f = k2.astype(float)

    # double eig over the grid
    p = NOMINAL
    M1, M2, k1, b1, b2 = p["M1"], p["M2"], p["k1"], p["b1"], p["b2"]
    A = np.zeros((n, 5, 5))
    A[:, 0, 1] = 1
    A[:, 1, 2] = -k1 / M1
    A[:, 1, 3] = -b1 / M1
    A[:, 2, 3] = 1
    A[:, 3, 0] = k2f / M2
    A[:, 3, 1] = b2 / M2
    A[:, 3, 2] = -k1 / M1 - k1 / M2 - k2f / M2
    A[:, 3, 3] = -b1 / M1 - b1 / M2 - b2 / M2
    A[:, 4, 2] = 1
    Bv = np.array([0, 1 / M1, 0, 1 / M1 + 1 / M2, 0])
    A -= (Bv[:, None] * np.array(K_PAPER, dtype=float)[None, :])[None, :, :]
    ev = np.linalg.eigvals(A)
    del A
    mod = np.abs(ev)
    w_eig = mod.max(axis=1)
    s_fast0 = ev[np.arange(n), mod.argmax(axis=1)]
    mod_sorted = np.sort(mod, axis=1)
    if not (np.all(s_fast0.imag == 0) and mod_sorted[:, -2].max() < 0.5 * mod_sorted[:, -1].min()):
        raise RuntimeError("fast pole not isolated")

    s_fast, dsdk = newton_ld(c0, c1, k2, s_fast0.real)
    w = -s_fast
    dw_dk2 = -dsdk
    mono = strictly_monotone(w)
    deriv = "decreasing" if np.all(dw_dk2 < 0) else ("increasing" if np.all(dw_dk2 > 0) else None)
    if mono is None or mono != deriv:
        raise RuntimeError("monotonicity checks disagree (k2)")

    def w_at(kv):
        s0 = float(np.interp(kv, k2f, s_fast.astype(float)))
        return -newton_decimal(c0, c1, dec_frac(F(kv)), s0)

    w0 = float(w_at(600000))
    mask = w <= LD(w_at(600000))
    # exact: w monotone; {w <= w0} = {k2 >= 600000} (decreasing) or {k2 <= 600000} (increasing)
    if mono == "decreasing":
        prob = float(dist.sf(600000.0))
        where = "k2 in [600000, 650000]"
    else:
        prob = float(dist.cdf(600000.0))
        where = "k2 in [450000, 600000]"
    # grid: midpoint rule of the truncated density over the grid cells where it holds
    h = (hi - lo) / n
    dens = dist.pdf(k2f)
    prob_grid = float(np.sum(dens[mask]) * h)
    # cell-exact: cdf differences of the cells where it holds
    edges = lo + np.arange(n + 1) * h
    cell = np.diff(dist.cdf(edges))
    prob_cells = float(np.sum(cell[mask]))
    ld = np.flatnonzero(np.diff(mask.astype(np.int8)))
    w0_eig = metrics(np.linalg.eigvals(as_float_matrix(closed_loop(k2=600000))))["max_natural_frequency_rad_s"]
    return dict(
        distribution="k2 ~ Normal(570000, 60000) truncated to [450000, 650000] N/m, other parameters nominal",
        standardized_bounds=[a, b],
        truncnorm_mean=float(dist.mean()),
        truncnorm_std=float(dist.std()),
        truncnorm_var=float(dist.var()),
        truncnorm_cdf_at_600000=float(dist.cdf(600000.0)),
        truncnorm_moments_closed_form=truncnorm_moments(mu, sd, a, b),
        grid="%d midpoints" % n,
        w_at_450000=float(w_at(450000)),
        w_at_570000=float(w_at(570000)),
        w_at_650000=float(w_at(650000)),
        max_natural_frequency_rad_s=dict(
            monotone=mono,
            derivative_range_per_N_per_m=[float(dw_dk2.min()), float(dw_dk2.max())],
            threshold_defined_as="max_natural_frequency_rad_s at k2 = 600000 N/m",
            w0=w0,
            w0_eig_double=w0_eig,
            set_where_holds=where,
            probability_w_le_w0_exact=prob,
            probability_grid_midpoint_density=prob_grid,
            probability_grid_cells_cdf=prob_cells,
            grid_crossing_between_k2=[float(k2[ld[0]]), float(k2[ld[0] + 1])] if len(ld) == 1 else None,
            probability_grid_cells_cdf_eig_double=float(np.sum(cell[w_eig <= w0_eig])),
            grid_note="the grid sets are unions of whole cells; the first cell inside starts at "
                      "k2 = %r, so the grid misses the truncated-normal mass %r of [600000, that edge]"
                      % (float(edges[ld[0] + 1]), float(dist.cdf(edges[ld[0] + 1]) - dist.cdf(600000.0)))
                      if len(ld) == 1 else None,
        ),
        eig_double_max_abs_error_w=float(np.max(np.abs(w_eig - w.astype(float)))),
    )


def truncnorm_moments(mu, sd, a, b):
    """Mean and std of the truncated normal from the textbook formulas (check on scipy)."""
    phi = scipy.stats.norm.pdf
    Z = scipy.stats.norm.cdf(b) - scipy.stats.norm.cdf(a)
    r = (phi(a) - phi(b)) / Z
    var = 1 + (a * phi(a) - b * phi(b)) / Z - r * r
    return dict(mean=float(mu + sd * r), std=float(sd * np.sqrt(var)))


# ---------------------------------------------------------------- cases 3-5
def case_norm_ppf():
    ps = [1e-12, 1e-6, 0.001, 0.025, 0.3, 0.5, 0.7, 0.975, 0.999, 0.999999]
    out = []
    resid = []
    for p in ps:
        x = float(scipy.stats.norm.ppf(p))
        out.append([p, x])
        # residual check: tail probability reproduces the tail of p
        if p <= 0.5:
            resid.append(abs(scipy.stats.norm.cdf(x) / p - 1))
        else:
            resid.append(abs(scipy.stats.norm.sf(x) / (1 - p) - 1))
    return out, float(max(resid))


def wilson(k, n, z):
    z2 = z * z
    center = (k + z2 / 2) / (n + z2)
    half = z / (n + z2) * np.sqrt(k * (n - k) / n + z2 / 4)
    return dict(k=k, n=n, center=float(center), half_width=float(half),
                lower=float(center - half), upper=float(center + half))


def main():
    z = float(scipy.stats.norm.ppf(0.975))
    ppf, ppf_resid = case_norm_ppf()
    data = [3.0, 1.0, 4.0, 1.5, 9.0, 2.6, 5.3]
    qs = [0, 5, 50, 95, 100]
    out = {
        "source": SOURCE,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "model": "REFERENCE.md section 1; x = [xs, xs', y, y'], y = xs - xw; z = [x, v], v' = y; u = -K z",
        "nominal_parameters": NOMINAL,
        "K": K_PAPER,
        "metric_conventions": "min_decay_rate = min(-Re s); max_natural_frequency_rad_s = max |s|; "
                              "min_damping_ratio = min(-Re s / |s|) (MATLAB TuningGoal.Poles)",
        "uniform_sprung_mass": case_uniform_sprung_mass(),
        "truncated_normal_tyre_stiffness": case_truncated_normal_tyre_stiffness(),
        "norm_ppf": ppf,
        "norm_ppf_max_rel_tail_residual": ppf_resid,
        "wilson_interval": {
            "z": z,
            "formula": "center = (k + z^2/2)/(n + z^2), half = z/(n + z^2) sqrt(k (n - k)/n + z^2/4)",
            "cases": [wilson(k, n, z) for k, n in [(0, 50), (37, 50), (50, 50), (930, 1000)]],
        },
        "percentile_type7": {
            "data": data,
            "method": "numpy.percentile default (linear, Hyndman-Fan type 7)",
            "values": [[q, float(np.percentile(data, q))] for q in qs],
        },
    }
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
