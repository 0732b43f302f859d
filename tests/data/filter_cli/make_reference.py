"""Golden output for the `gaitlab filter` end-to-end test, made once with SciPy.

input.csv: 400 rows at 100 Hz — time, a marker-like trajectory `hip_x` (mm), and `fz`
(a force-like signal, N). expected_low6.csv: both columns through
scipy.signal.filtfilt(*butter(2, 6, fs=100)); expected_band_sos.csv: `fz` through
sosfiltfilt(butter(3, [2, 20], 'bandpass', fs=100, output='sos')).
Run: python3 make_reference.py   (numpy 2.4.6, scipy 1.17.1 when made).
"""
import numpy as np
from scipy import signal

fs = 100.0
t = np.arange(400) / fs
hip_x = 250.0 + 12.0 * t + 30.0 * np.sin(2 * np.pi * 1.0 * t) + 4.0 * np.sin(2 * np.pi * 17.0 * t + 0.3)
fz = 700.0 * np.abs(np.sin(np.pi * t / 0.55)) + 15.0 * np.sin(2 * np.pi * 23.0 * t)

def write(name, cols):
    with open(name, "w") as f:
        f.write(",".join(cols.keys()) + "\n")
        for row in zip(*cols.values()):
            f.write(",".join(repr(float(v)) for v in row) + "\n")

write("input.csv", {"time": t, "hip_x": hip_x, "fz": fz})
b, a = signal.butter(2, 6.0, fs=fs)
write("expected_low6.csv", {"time": t, "hip_x": signal.filtfilt(b, a, hip_x), "fz": signal.filtfilt(b, a, fz)})
sos = signal.butter(3, [2.0, 20.0], "bandpass", fs=fs, output="sos")
write("expected_band_sos.csv", {"time": t, "hip_x": hip_x, "fz": signal.sosfiltfilt(sos, fz)})
