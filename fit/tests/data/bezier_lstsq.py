"""Golden values for gaitlab-fit's unconstrained Bézier least squares (fit/src/subject/coordination.rs).

Independent of the Rust code: the Bernstein design matrix from math.comb and numpy.linalg.lstsq
(SVD). Run: python3 fit/tests/data/bezier_lstsq.py > fit/tests/data/bezier_lstsq.json
"""
import json
import math

import numpy as np


def case(name, degree, s, y):
    s = np.asarray(s, dtype=float)
    y = np.asarray(y, dtype=float)
    b = np.array([[math.comb(degree, k) * si**k * (1 - si) ** (degree - k) for k in range(degree + 1)] for si in s])
    alpha, *_ = np.linalg.lstsq(b, y, rcond=None)
    r = b @ alpha - y
    return {"name": name, "degree": degree, "s": s.tolist(), "y": y.tolist(), "coefficients": alpha.tolist(),
            "rms": float(np.sqrt(np.mean(r**2)))}


s1 = np.linspace(0.0, 1.0, 51)
# a hip-like curve (rad): extension to flexion with a wobble
y1 = 0.45 - 1.2 * s1 + 0.25 * np.sin(5.0 * s1) + 0.05 * np.cos(11.0 * s1)
s2 = np.sort(np.concatenate([np.linspace(0.02, 0.97, 23), [0.0, 0.31, 0.5, 1.0]]))
# a knee-like bump (rad)
y2 = 1.1 * np.exp(-((s2 - 0.35) / 0.18) ** 2) + 0.02 * s2
out = {"generator": "fit/tests/data/bezier_lstsq.py (numpy " + np.__version__ + ")",
       "cases": [case("hip_like_deg5", 5, s1, y1), case("knee_like_deg6", 6, s2, y2), case("line_deg1", 1, s1, y1)]}
print(json.dumps(out, indent=1))
