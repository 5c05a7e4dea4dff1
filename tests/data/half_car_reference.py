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

Run with the Debian python3-scipy:  /usr/bin/python3 half_car_reference.py > half_car_reference.json
"""
import json

import numpy as np
from scipy.integrate import solve_ivp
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


def rhs(t, s, K, tau, roads):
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
    d[0], d[1] = zd, (Ff + Fr) / p['M']
    d[2], d[3] = thd, (p['a'] * Ff - p['b'] * Fr) / p['I']
    d[4], d[5] = zwfd, (-Ff + p['ktf'] * (rf - zwf) + p['ctf'] * (rfd - zwfd)) / p['mf']
    d[6], d[7] = zwrd, (-Fr + p['ktr'] * (rr - zwr) + p['ctr'] * (rrd - zwrd)) / p['mr']
    d[8], d[9] = yf, yr
    if tau:
        d[10:12] = (u - A) / tau
    outputs = dict(front_suspension_deflection=yf, rear_suspension_deflection=yr, pitch_angle=th,
                   body_acceleration=d[1], pitch_acceleration=d[3],
                   front_dynamic_tyre_force=p['ktf'] * (rf - zwf) + p['ctf'] * (rfd - zwfd),
                   rear_dynamic_tyre_force=p['ktr'] * (rr - zwr) + p['ctr'] * (rrd - zwrd),
                   front_control_force=A[0], rear_control_force=A[1])
    return d, outputs


def simulate(K, tau, horizon=4.0, step=0.01):
    delay = (P['a'] + P['b']) / P['v']
    breaks = sorted({0.0, 0.1, delay, delay + 0.1, horizon})
    s = np.zeros(12 if tau else 10)
    times = np.round(np.arange(0, horizon + step / 2, step), 10)
    rows = {}
    for t0, t1 in zip(breaks[:-1], breaks[1:]):
        roads = kerb_roads(t0, t1)
        sol = solve_ivp(lambda t, x: rhs(t, x, K, tau, roads)[0], (t0, t1), s,
                        method='Radau', rtol=1e-12, atol=1e-15, dense_output=True)
        assert sol.success, sol.message
        for t in times:
            if t0 <= t < t1 or (t == horizon and t1 == horizon):
                rows[float(t)] = rhs(t, sol.sol(t), K, tau, roads)[1]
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
    }
    print(json.dumps(out, indent=1))


if __name__ == '__main__':
    main()
