"""The numpy + scipy equivalent of `gaitlab filter` for docs/PERFORMANCE.md.

Writes the same 10^6-row CSV as cli/benches/commands.rs (if absent), then times
loadtxt → filtfilt (butter 2, 6 Hz at 1000 Hz) on every data column → savetxt.
Run: python3 docs/perf/filter_numpy.py /tmp/big.csv
"""
import sys
import time

import numpy as np
from scipy import signal

path = sys.argv[1] if len(sys.argv) > 1 else "/tmp/big.csv"
try:
    open(path).close()
except FileNotFoundError:
    t = np.arange(1_000_000) / 1000.0
    a = np.sin(t * 3.0) * 100.0 + np.sin(t * 91.0)
    b = np.cos(t * 0.7) * 50.0 + np.cos(t * 211.0) * 2.0
    np.savetxt(path, np.column_stack([t, a, b]), delimiter=",", header="time,a,b", comments="")

runs = []
for _ in range(3):
    t0 = time.perf_counter()
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    bb, aa = signal.butter(2, 6.0, fs=1000.0)
    for c in range(1, data.shape[1]):
        data[:, c] = signal.filtfilt(bb, aa, data[:, c])
    np.savetxt(path + ".out.csv", data, delimiter=",", header="time,a,b", comments="")
    runs.append(time.perf_counter() - t0)
print("numpy+scipy loadtxt/filtfilt/savetxt: best %.2f s of %s" % (min(runs), ["%.2f" % r for r in runs]))
