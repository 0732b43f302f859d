#!/usr/bin/env python3
"""Times scipy.signal.filtfilt / sosfiltfilt on the samples `benches/filtering.rs` uses
(10^6 recipe samples, seed 1; 2000 Hz, 30 Hz low-pass, order 2 per pass).

    python3 analysis/benches/scipy_filtfilt_timing.py

Prints the median of 20 single runs (timeit), in milliseconds, for docs/PERFORMANCE.md.
"""

import sys
import timeit
from pathlib import Path

import numpy as np
import scipy
from scipy import signal

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "data"))
from make_filter_refs import recipe_signal  # noqa: E402

x = recipe_signal(1_000_000, 1)
b, a = signal.butter(2, 30.0, fs=2000.0)
sos = signal.butter(2, 30.0, fs=2000.0, output="sos")
print(f"numpy {np.__version__}, scipy {scipy.__version__}")
for name, stmt in (("filtfilt(b, a)", lambda: signal.filtfilt(b, a, x)),
                   ("sosfiltfilt(sos)", lambda: signal.sosfiltfilt(sos, x))):
    times = timeit.repeat(stmt, number=1, repeat=20)
    print(f"{name}: median {1e3 * np.median(times):.2f} ms, min {1e3 * min(times):.2f} ms")
