"""Reads written.c3d with ezc3d (>= 1.7) and stores what it sees in ezc3d_reading.json.

Run from this folder with a Python that has ezc3d and numpy: `python ezc3d_read.py`.
The Rust test ingest/tests/c3d_ezc3d_oracle.rs compares gaitlab's reader with this output.
"""
import json
import math

import ezc3d

c = ezc3d.c3d("written.c3d", extract_forceplat_data=True)
p = c["parameters"]
pts = c["data"]["points"]  # 4 x n_points x n_frames, mm
an = c["data"]["analogs"]  # 1 x n_channels x n_samples
labels = p["ANALOG"]["LABELS"]["value"]


def num(x):
    x = float(x)
    return None if math.isnan(x) else x


out = {
    "ezc3d_version": ezc3d.__version__ if hasattr(ezc3d, "__version__") else "unknown",
    "first_frame": int(c["header"]["points"]["first_frame"]),
    "point_rate": float(c["header"]["points"]["frame_rate"]),
    "analog_rate": float(c["header"]["analogs"]["frame_rate"]),
    "point_labels": p["POINT"]["LABELS"]["value"],
    "analog_labels": labels,
    "event_contexts": p["EVENT"]["CONTEXTS"]["value"],
    "event_times": [float(60 * t[0] + t[1]) for t in p["EVENT"]["TIMES"]["value"].T],
    "points": [[[num(pts[d, k, f]) for d in range(3)] for f in range(pts.shape[2])] for k in range(pts.shape[1])],
    "belt_speed": [float(v) for v in an[0, labels.index("belt_speed"), :]],
    "platforms": [
        {
            "force": [[float(v) for v in pf["force"][:, i]] for i in range(pf["force"].shape[1])],
            "cop": [[float(v) for v in pf["center_of_pressure"][:, i]] for i in range(pf["force"].shape[1])],
            "tz": [[float(v) for v in pf["Tz"][:, i]] for i in range(pf["force"].shape[1])],
        }
        for pf in c["data"]["platform"]
    ],
}
with open("ezc3d_reading.json", "w") as f:
    json.dump(out, f, indent=None, separators=(",", ":"))
