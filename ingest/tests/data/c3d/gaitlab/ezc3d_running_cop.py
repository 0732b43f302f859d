"""ezc3d's TYPE-3 (Kistler) CoP with the FPCOPPOLY correction on pyorerun's Running_0002.c3d.

Run from this folder with a Python that has ezc3d (1.7.2 was used) and numpy:
`python ezc3d_running_cop.py`; it writes ezc3d_running_cop.json, which
ingest/tests/c3d_realdata.rs compares gaitlab's forceplate maths with.

ezc3d computes the CoP in plate axes (relative to the surface centre, mm), corrects it with
FPCOPPOLY, then maps it into the file frame with its own plate axes (x from corner 1 − corner 2,
y re-orthogonalised from corner 1 − corner 4) and the corners' mean. Those axes differ by about a
milliradian from gaitlab's on this file (its surveyed corners are not a perfect rectangle), so
the script also maps ezc3d's CoP back into ezc3d's plate axes, where the two implementations
must agree whatever the corners: `plate_cop_mm = R_ezc3d^T (cop_mm - mean_corners)`.
"""
import json

import ezc3d
import numpy as np

c = ezc3d.c3d("../pyorerun/Running_0002.c3d", extract_forceplat_data=True)
fp = c["data"]["platform"][0]
corners = np.array(fp["corners"], dtype=float)  # 3 x 4, mm
center = corners.mean(axis=1)
ax = corners[:, 0] - corners[:, 1]
ay = corners[:, 0] - corners[:, 3]
az = np.cross(ax, ay)
ay = np.cross(az, ax)
R = np.column_stack([v / np.linalg.norm(v) for v in (ax, ay, az)])
force = np.asarray(fp["force"], dtype=float)  # 3 x n, N
cop = np.asarray(fp["center_of_pressure"], dtype=float)  # 3 x n, mm
tz = np.asarray(fp["Tz"], dtype=float)  # 3 x n, N mm
poly = c["parameters"]["FORCE_PLATFORM"]["FPCOPPOLY"]["value"]
rows = []
for i in range(force.shape[1]):
    if force[2, i] > 200.0 and i % 10 == 0:
        plate = R.T @ (cop[:, i] - center)
        rows.append(
            {
                "sample": i,
                "force_n": force[:, i].tolist(),
                "cop_mm": cop[:, i].tolist(),
                "plate_cop_mm": plate[:2].tolist(),
                "tz_plate_nmm": float((R.T @ tz[:, i])[2]),
            }
        )
out = {
    "ezc3d_version": getattr(ezc3d, "__version__", "unknown"),
    "file": "pyorerun/Running_0002.c3d",
    "plate": 1,
    "fpcoppoly_dims": list(np.shape(poly)),
    "fpcoppoly_plate1": np.asarray(poly, dtype=float).reshape(-1, order="F")[:12].tolist(),
    "rows": rows,
}
with open("ezc3d_running_cop.json", "w") as f:
    json.dump(out, f, indent=1)
print(len(rows), "rows")
