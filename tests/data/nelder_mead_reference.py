#!/usr/bin/python3
"""Reference for GT_NELDERMEAD (tests/tune/nelder_mead_test.cc): SciPy's Nelder-Mead on the
peers' objective (bench/peers/scipy_peer.py: J = peak-relative 2 % settling of y on the 0.25 m
road step + 0.1 rebound %, K = exp(p), p0 = log K_paper, simplex p0 + 0.25 e_i, 2000 evaluations,
xatol = fatol = 0). Also J at a few gains. Run with Debian's /usr/bin/python3 (python3-scipy):

  /usr/bin/python3 tests/data/nelder_mead_reference.py > tests/data/nelder_mead_reference.json
"""
import json
import os
import sys

import numpy as np
import scipy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "bench", "peers"))
import scipy_peer  # noqa: E402  (the peers' objective, one definition)


def main():
    r = scipy_peer.tune(2000)
    gains = {
        "paper": scipy_peer.K_PAPER.tolist(),
        "scaled": (scipy_peer.K_PAPER * np.array([2.0, 3.0, 0.5, 4.0, 1.5])).tolist(),
    }
    out = {
        "generator": "tests/data/nelder_mead_reference.py",
        "scipy": scipy.__version__,
        "objective_at": {name: float(scipy_peer.objective(np.log(np.array(K)))) for name, K in gains.items()},
        "gains": gains,
        "nelder_mead": {"best": float(r.fun), "nfev": int(r.nfev), "K": [float(v) for v in np.exp(r.x)]},
    }
    json.dump(out, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
