"""What ezc3d 1.7.2 reads from kineticstoolkit's walk.c3d (inside walk.c3d.zip), for
ingest/tests/c3d_realdata.rs: header facts, events, two markers and, per plate, the force,
CoP and Tz at the plate's peak vertical force (ezc3d's force-platform module).

Run from this folder with a Python that has ezc3d and numpy: `python ezc3d_walk.py`; it
writes ezc3d_walk.json. The zip member is extracted to a temporary file (the repository keeps
only the zip).
"""
import json
import tempfile
import zipfile

import ezc3d
import numpy as np

with zipfile.ZipFile("walk.c3d.zip") as z, tempfile.NamedTemporaryFile(suffix=".c3d") as f:
    f.write(z.read("walk.c3d"))
    f.flush()
    c = ezc3d.c3d(f.name, extract_forceplat_data=True)
p = c["parameters"]
labels = p["POINT"]["LABELS"]["value"]
pts = c["data"]["points"]
ev = p["EVENT"]
times = np.asarray(ev["TIMES"]["value"], dtype=float)  # 2 x n: minutes, seconds
out = {
    "ezc3d_version": getattr(ezc3d, "__version__", "unknown"),
    "point_rate": float(c["header"]["points"]["frame_rate"]),
    "analog_rate": float(c["header"]["analogs"]["frame_rate"]),
    "first_frame_0based": int(c["header"]["points"]["first_frame"]),
    "frames": int(pts.shape[2]),
    "point_labels": labels,
    "analog_channels": int(c["data"]["analogs"].shape[1]),
    "analog_samples": int(c["data"]["analogs"].shape[2]),
    "events": [
        {"context": cx, "label": lb, "time_s": float(60 * times[0, k] + times[1, k])}
        for k, (cx, lb) in enumerate(zip(ev["CONTEXTS"]["value"], ev["LABELS"]["value"]))
    ],
    "markers_mm": {
        name: {str(i): pts[:3, labels.index(name), i].tolist() for i in (0, 100)}
        for name in ("LASI", "RHEE")
    },
    "plates": [],
}
for fp in c["data"]["platform"]:
    force = np.asarray(fp["force"], dtype=float)
    i = int(np.argmax(force[2]))
    out["plates"].append(
        {
            "corners_mm": np.asarray(fp["corners"], dtype=float).T.tolist(),
            "peak_sample": i,
            "force_n": force[:, i].tolist(),
            "cop_mm": np.asarray(fp["center_of_pressure"])[:, i].tolist(),
            "tz_nmm": np.asarray(fp["Tz"])[:, i].tolist(),
        }
    )


def finite(x):
    """NaN (ezc3d's CoP on an unloaded plate) as null: JSON has no NaN."""
    if isinstance(x, list):
        return [finite(v) for v in x]
    if isinstance(x, dict):
        return {k: finite(v) for k, v in x.items()}
    return None if isinstance(x, float) and x != x else x


with open("ezc3d_walk.json", "w") as f:
    json.dump(finite(out), f, indent=1)
print(out["plates"])
print(out["events"])
