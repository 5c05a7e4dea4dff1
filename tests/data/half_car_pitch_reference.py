#!/usr/bin/python3
"""Stationary pitch-angle rms of the half car of half_car_reference.py (its parameters, gain and
1/30 s lags) on an ISO 8608 class C road at 8 km/h, both tyres on one track, the rear a wheelbase
later: the pitch follows the two road heights' difference r(t) - r(t - tau), which is stationary
although each height is a random walk. By frequency-domain integration, independently of the
Lyapunov route of src/metrics/stationary.cc:
    var(theta) = 2 W int_0^inf |Theta(f) / (i w)|^2 df,
Theta the pitch per metre of road height (both tyres, the rear delayed: e^(-i w tau)), solved
per frequency on the reference's closed loop; W = 2 pi^2 n0^2 Gd(n0) v the two-sided intensity of
the white road velocity, as half_car_reference.py's stationary(). quad may warn of roundoff on a
piece at its 1e-11 relative tolerance.

Run from the repository root with Debian's interpreter:
    /usr/bin/python3 tests/data/half_car_pitch_reference.py   # -> tests/data/half_car_pitch_reference.json
"""
import contextlib
import importlib.util
import io
import json
import math
import os

import numpy as np
from scipy import integrate

here = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("half_car_reference", os.path.join(here, "half_car_reference.py"))
ref = importlib.util.module_from_spec(spec)
with contextlib.redirect_stdout(io.StringIO()):
    spec.loader.exec_module(ref)

P = ref.P
tau_road = (P['a'] + P['b']) / P['v']
A, cols = ref.closed_loop(ref.K, ref.TAU)
I = np.eye(A.shape[0])
n0, gd0, v = 0.1, 256e-6, P['v']
W = 2.0 * math.pi ** 2 * n0 ** 2 * gd0 * v
THETA = 2  # the reference's state order: z, z', theta, theta', ...


def integrand(f, delay):
    if f == 0.0:
        # Finite there (the pitch follows the heights' difference, Theta ~ i w delay / wheelbase):
        # evaluated at 1e-9 Hz.
        f = 1e-9
    s = 2j * math.pi * f
    x = np.linalg.solve(s * I - A, (cols['bf'] + s * cols['b1f']) + np.exp(-s * delay) * (cols['br'] + s * cols['b1r']))
    return abs(x[THETA] / s) ** 2


def rms(delay):
    edges = [0.25 * k for k in range(201)] + [50.0 + k for k in range(1, 1951)]
    total = sum(integrate.quad(lambda f: integrand(f, delay), a, b, epsabs=0.0, epsrel=1e-11, limit=200)[0]
                for a, b in zip(edges[:-1], edges[1:]))
    f1, f2 = 2000.0, 4000.0
    p = math.log(integrand(f1, delay) / integrand(f2, delay)) / math.log(f2 / f1) / 2.0
    total += integrand(f1, delay) * f1 / (2 * p - 1)
    return math.sqrt(2.0 * W * total)


out = {"generator": "tests/data/half_car_pitch_reference.py", "W": W, "delay_s": tau_road,
       "pitch_angle_rms_rad": rms(tau_road)}
with open(os.path.join(here, "half_car_pitch_reference.json"), "w") as fh:
    json.dump(out, fh, indent=1)
    fh.write("\n")
print(json.dumps(out, indent=1))
