#!/usr/bin/env python3
"""Half-car (pitch plane) references for tests/plant/half_car_test.cc, from the equations of motion
written here in physical coordinates, independently of src/plant/half_car.cc:

  M z''       = F_f + F_r
  I theta''   = a F_f - b F_r
  m_i zw_i''  = -F_i + kt_i (r_i - zw_i) + ct_i (r_i' - zw_i')
  F_i         = k_i (zw_i - zb_i) + c_i (zw_i' - zb_i') + A_i,  zb_f = z + a theta, zb_r = z - b theta

A_i is the actuator force: the command u = -K z_c through a first-order lag A_i' = (u_i - A_i) / tau
(tau = None: A_i = u_i). z_c = [z, z', theta, theta', y_f, y_f', y_r, y_r', int y_f, int y_r] with
y_i = zb_i - zw_i. The rear road is the front's delayed by (a + b) / v.

Also the stationary heave a_w on an ISO 8608 class C road at 8 km/h by frequency-domain
integration (the rear tyre on the front's track, delayed), and the same without the delay; and
with a suspended seat and its driver 0.3 m behind the centre of gravity (SEAT: seat top m_s on k_s,
c_s, the driver a 5 Hz, 0.475 one-mass model, both absolute coordinates), its force on heave and
pitch: the kerb's seat-pan and floor accelerations and the stationary seat-pan a_w.

Run with the Debian python3-scipy:  /usr/bin/python3 half_car_reference.py > half_car_reference.json
"""
import json

import numpy as np
from scipy import integrate
from scipy.integrate import solve_ivp
import math
import sys, os
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import comfort_reference as cr  # the ISO 2631-1 Wk polynomials
from scipy import signal

P = dict(M=1967.0, I=2283.0, a=1.449, b=0.801, v=8 / 3.6,
         mf=90.0, kf=62000.0, cf=500.0, ktf=570000.0, ctf=1700.0,
         mr=200.0, kr=112500.0, cr=905.0, ktr=700000.0, ctr=2600.0)
# A gain with every coupling non-zero (close to the problem's LQR gain, rounded).
K = np.array([[106291, 15640.3, 183441, 35247.6, 261876, 8335.46, -15178, 298.554, 399706, -15320.6],
              [174409, 23692.2, -88195.4, -25715.1, -16555.2, 126.749, 195233, 7853.17, 15320.6, 399706]])
TAU = 1 / 30


def kerb_roads(lo, hi):
    """Front and rear kerb (0.07 m ramp over 0.1 s) on the piece [lo, hi] between breakpoints,
    where both are linear: (r_f, r_f', r_r, r_r') at t. The slopes are the piece's (right-
    continuous at a breakpoint, as the engines sample)."""
    delay = (P['a'] + P['b']) / P['v']
    mid = 0.5 * (lo + hi)
    sf = 0.7 if 0 <= mid < 0.1 else 0.0
    sr = 0.7 if delay <= mid < delay + 0.1 else 0.0
    val = lambda t: 0.07 * min(max(t, 0.0), 0.1) / 0.1
    return lambda t: (val(t), sf, val(t - delay), sr)


SEAT = dict(m_s=25.0, k_s=8883.0, c_s=471.0, m_d=75.0, f_d=5.0, zeta_d=0.475, x_s=-0.3)


def rhs(t, s, K, tau, roads, seat=False):
    """The state: [z, z', theta, theta', zw_f, zw_f', zw_r, zw_r', int y_f, int y_r], then the two
    actuator forces (tau), then with `seat` [z_s, z_s', z_d, z_d'] (seat top and driver, absolute)."""
    p = P
    z, zd, th, thd, zwf, zwfd, zwr, zwrd = s[:8]
    rf, rfd, rr, rrd = roads(t)
    zbf, zbr = z + p['a'] * th, z - p['b'] * th
    vbf, vbr = zd + p['a'] * thd, zd - p['b'] * thd
    yf, yr = zbf - zwf, zbr - zwr
    zc = np.array([z, zd, th, thd, yf, vbf - zwfd, yr, vbr - zwrd, s[8], s[9]])
    u = -K @ zc
    A = s[10:12] if tau else u
    Ff = p['kf'] * (zwf - zbf) + p['cf'] * (zwfd - vbf) + A[0]
    Fr = p['kr'] * (zwr - zbr) + p['cr'] * (zwrd - vbr) + A[1]
    d = np.zeros_like(s)
    Fs, xs = 0.0, SEAT['x_s']
    if seat:
        zs, zsd, zdr, zdrd = s[-4:]
        wd = 2 * math.pi * SEAT['f_d']
        kd, cd = SEAT['m_d'] * wd ** 2, 2 * SEAT['zeta_d'] * SEAT['m_d'] * wd
        Fs = SEAT['k_s'] * (zs - (z + xs * th)) + SEAT['c_s'] * (zsd - (zd + xs * thd))  # on the body, up
        Fd = kd * (zdr - zs) + cd * (zdrd - zsd)  # on the seat top, up
        d[-4], d[-3] = zsd, (-Fs + Fd) / SEAT['m_s']
        d[-2], d[-1] = zdrd, -Fd / SEAT['m_d']
    d[0], d[1] = zd, (Ff + Fr + Fs) / p['M']
    d[2], d[3] = thd, (p['a'] * Ff - p['b'] * Fr + xs * Fs) / p['I']
    d[4], d[5] = zwfd, (-Ff + p['ktf'] * (rf - zwf) + p['ctf'] * (rfd - zwfd)) / p['mf']
    d[6], d[7] = zwrd, (-Fr + p['ktr'] * (rr - zwr) + p['ctr'] * (rrd - zwrd)) / p['mr']
    d[8], d[9] = yf, yr
    if tau:
        d[10:12] = (u - A) / tau
    seat_out = dict(seat_acceleration=d[-3], seat_floor_acceleration=d[1] + xs * d[3]) if seat else {}
    outputs = dict(**seat_out,front_suspension_deflection=yf, rear_suspension_deflection=yr, pitch_angle=th,
                   body_acceleration=d[1], pitch_acceleration=d[3],
                   front_dynamic_tyre_force=p['ktf'] * (rf - zwf) + p['ctf'] * (rfd - zwfd),
                   rear_dynamic_tyre_force=p['ktr'] * (rr - zwr) + p['ctr'] * (rrd - zwrd),
                   front_control_force=A[0], rear_control_force=A[1])
    return d, outputs


def simulate(K, tau, horizon=4.0, step=0.01, seat=False):
    delay = (P['a'] + P['b']) / P['v']
    breaks = sorted({0.0, 0.1, delay, delay + 0.1, horizon})
    s = np.zeros((12 if tau else 10) + (4 if seat else 0))
    times = np.round(np.arange(0, horizon + step / 2, step), 10)
    rows = {}
    for t0, t1 in zip(breaks[:-1], breaks[1:]):
        roads = kerb_roads(t0, t1)
        sol = solve_ivp(lambda t, x: rhs(t, x, K, tau, roads, seat)[0], (t0, t1), s,
                        method='Radau', rtol=1e-12, atol=1e-15, dense_output=True)
        assert sol.success, sol.message
        for t in times:
            if t0 <= t < t1 or (t == horizon and t1 == horizon):
                rows[float(t)] = rhs(t, sol.sol(t), K, tau, roads, seat)[1]
        s = sol.y[:, -1]
    ts = sorted(rows)
    return {'t': ts, **{k: [float(rows[t][k]) for t in ts] for k in rows[ts[0]]}}


def open_loop():
    """A, B (forces), E (roads) in physical coordinates by finite differences of rhs with K = 0."""
    Z = np.zeros((2, 10))
    n = 8
    A = np.zeros((n, n))
    for j in range(n):
        e = np.zeros(10); e[j] = 1
        A[:, j] = rhs(1.0, e, Z, None, lambda t: (0.0, 0.0, 0.0, 0.0))[0][:n]
    return A


def closed_loop(K, tau, seat=False):
    """A_cl and the road columns (height b, rate b1) of each tyre, by finite differences of rhs
    (exact: rhs is linear), and the heave acceleration row c (z'' is linear in the state)."""
    n = (12 if tau else 10) + (4 if seat else 0)
    A = np.zeros((n, n))
    zero = lambda t: (0.0, 0.0, 0.0, 0.0)
    for j in range(n):
        e = np.zeros(n); e[j] = 1
        A[:, j] = rhs(0.0, e, K, tau, zero, seat)[0]
    cols = {}
    for name, road in (('bf', (1.0, 0.0, 0.0, 0.0)), ('b1f', (0.0, 1.0, 0.0, 0.0)),
                       ('br', (0.0, 0.0, 1.0, 0.0)), ('b1r', (0.0, 0.0, 0.0, 1.0))):
        cols[name] = rhs(0.0, np.zeros(n), K, tau, lambda t, r=road: r, seat)[0]
    return A, cols


def stationary(K, tau, delay, seat=False):
    """ISO 2631-1 Wk-weighted heave a_w at the centre of gravity on an ISO 8608 class C road at
    8 km/h (white road velocity, two-sided intensity W = 2 pi^2 n0^2 Gd(n0) v), both tyres on one
    track, the rear `delay` s later: a_w^2 = 2 W int_0^inf |Wk(f) (H_f(f) + e^(-i w delay) H_r(f)) / (i w)|^2 df,
    H the heave acceleration per metre of road height, solved per frequency."""
    A, cols = closed_loop(K, tau, seat)
    c = A[-3] if seat else A[1]  # the seat top's z_s'' row, or the heave z'' row
    n0, gd0, v = 0.1, 256e-6, P['v']
    W = 2.0 * math.pi ** 2 * n0 ** 2 * gd0 * v
    I = np.eye(A.shape[0])

    def g(f, weighted=True):
        if f == 0.0:
            return 0.0
        s = 2j * math.pi * f
        x = np.linalg.solve(s * I - A, (cols['bf'] + s * cols['b1f']) + np.exp(-s * delay) * (cols['br'] + s * cols['b1r']))
        a = c @ x / s  # per unit road velocity
        return abs(a * (cr.wk(f) if weighted else 1.0)) ** 2

    # The delay makes the integrand oscillate with period 1 / delay in f: pieces of 0.25 Hz up to
    # 50 Hz, of 1 Hz up to 2 kHz, then the power-law tail (as seat_reference.py).
    edges = [0.25 * k for k in range(201)] + [50.0 + k for k in range(1, 1951)]
    out = {}
    for key, weighted in (('aw', True), ('accel_rms', False)):
        total = sum(integrate.quad(lambda f: g(f, weighted), a, b, epsabs=0.0, epsrel=1e-11, limit=200)[0]
                    for a, b in zip(edges[:-1], edges[1:]))
        f1, f2 = 2000.0, 4000.0
        p = math.log(g(f1, weighted) / g(f2, weighted)) / math.log(f2 / f1) / 2.0
        total += g(f1, weighted) * f1 / (2 * p - 1)
        out[key] = math.sqrt(2.0 * W * total)
    out['W'] = W
    return out


def main():
    A = open_loop()
    poles = np.linalg.eigvals(A)
    poles = sorted(poles, key=lambda z: (round(z.real, 9), z.imag))
    out = {
        'source': 'tests/data/half_car_reference.py (SciPy ' + __import__('scipy').__version__ + ')',
        'params': P, 'K': K.tolist(), 'tau': TAU, 'delay_s': (P['a'] + P['b']) / P['v'],
        'open_loop_poles': [[z.real, z.imag] for z in poles],
        'kerb_lag': simulate(K, TAU),
        'kerb_ideal': simulate(K, None),
        'stationary_lag': stationary(K, TAU, (P['a'] + P['b']) / P['v']),
        'stationary_lag_no_delay': stationary(K, TAU, 0.0),
        'seat': SEAT,
        'kerb_lag_seat': simulate(K, TAU, seat=True),
        'stationary_lag_seat': stationary(K, TAU, (P['a'] + P['b']) / P['v'], seat=True),
    }
    print(json.dumps(out, indent=1))


if __name__ == '__main__':
    main()
