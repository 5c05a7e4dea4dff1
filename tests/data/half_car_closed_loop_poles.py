#!/usr/bin/python3
"""Closed-loop poles of problems/kubota-m110x-half-car.json's given designs (passive, quarter_cars)
from the equations of half_car_reference.py (physical coordinates, its independent model), for
tests/plant/half_car_test.cc: the loop of the problem's half car (its 1867 kg body, 2167 kg m^2,
the seat 0.3 m behind the centre of gravity), 1/30 s actuator lags on both axles and the design's
2 x 10 gain. NumPy's eigvals (LAPACK dgeev, which balances the matrix first).

Run from the repository root with Debian's interpreter:
    /usr/bin/python3 tests/data/half_car_closed_loop_poles.py   # -> tests/data/half_car_closed_loop_poles.json
"""
import contextlib
import importlib.util
import io
import json
import os

import numpy as np

here = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("half_car_reference", os.path.join(here, "half_car_reference.py"))
ref = importlib.util.module_from_spec(spec)
with contextlib.redirect_stdout(io.StringIO()):
    spec.loader.exec_module(ref)

problem = json.load(open(os.path.join(here, "..", "..", "problems", "kubota-m110x-half-car.json")))
par = problem["plant"]["params"]
ref.P.update(M=par["body_mass_kg"], I=par["pitch_inertia_kg_m2"], a=par["front_axle_to_cg_m"], b=par["rear_axle_to_cg_m"])
seat = problem["plant"]["seat"]
assert (seat["mass_kg"], seat["stiffness_N_per_m"], seat["damping_Ns_per_m"], seat["driver"]["mass_kg"]) == \
    (ref.SEAT["m_s"], ref.SEAT["k_s"], ref.SEAT["c_s"], ref.SEAT["m_d"]) and par["seat_position_m"] == ref.SEAT["x_s"]
tau = problem["controller"]["actuator"]["time_constant_s"]
out = {"generator": "tests/data/half_car_closed_loop_poles.py", "numpy": np.__version__, "designs": {}}
for d in problem["designs"]:
    if d["method"] != "given":
        continue
    A, _ = ref.closed_loop(np.array(d["K"], dtype=float), tau, seat=True)
    K = np.array(d["K"], dtype=float)
    # Integrators whose gain column is zero leave the loop (gaintune drops them: a pole at 0).
    ev = np.linalg.eigvals(A)
    ev = sorted(ev, key=lambda z: (z.real, z.imag))
    out["designs"][d["name"]] = {"real": [float(z.real) for z in ev], "imag": [float(z.imag) for z in ev],
                                 "zero_integrator_columns": int(sum(1 for j in (8, 9) if not K[:, j].any()))}
with open(os.path.join(here, "half_car_closed_loop_poles.json"), "w") as fh:
    json.dump(out, fh, indent=1)
    fh.write("\n")
for name, d in out["designs"].items():
    print(name, len(d["real"]), "poles, max real part", max(d["real"]))
