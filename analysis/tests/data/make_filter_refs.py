#!/usr/bin/env python3
"""Golden reference data for gaitlab-analysis' filter and statistics tests.

Run once from the repository root (needs numpy and scipy; the Rust tests never run Python):

    python3 analysis/tests/data/make_filter_refs.py

Writes, next to this script:
  filter_refs.json.gz  Butterworth designs and filtfilt / sosfiltfilt outputs (sampled indices)
  gap_refs.json        the gap-filling + filtering pipeline of `zero_lag_lowpass`, step by step
  stats_refs.json      scipy.stats.pearsonr / linregress on fixed datasets

Versions used for the committed files are recorded in each file ("generator").

Input signals are not stored: they follow a recipe the Rust test reproduces bit for bit, using
only IEEE-exact operations (+, *, integer shifts), no transcendental functions whose last bit
could differ between libm implementations:
  - a 64-bit LCG: state = state * 6364136223846793005 + 1442695040888963407 (mod 2^64),
    u = (state >> 11) * 2^-53 - 0.5
  - three rotating phasors (c, s) <- (c*C - s*S, s*C + c*S), starting at (1, 0), with the
    (C, S) constants stored as IEEE bit patterns in the JSON ("oscillators")
  - x[i] = ((((250.0 + 0.01*i) + 40.0*c1) + 15.0*s2) + 5.0*c3) + 2.0*u, evaluated in this order,
    with the phasors advanced after each sample.
"""

import gzip
import json
import math
import struct
from pathlib import Path

import numpy as np
import scipy
from scipy import signal, stats
from scipy.interpolate import CubicSpline

HERE = Path(__file__).resolve().parent
MASK64 = (1 << 64) - 1
# Per-sample frequencies (cycles/sample) of the three phasors: slow drift, gait-like, fast.
OSC_FREQS = (0.003, 0.021, 0.17)
OSC = [(math.cos(2 * math.pi * f), math.sin(2 * math.pi * f)) for f in OSC_FREQS]


def bits(v):
    return "%016x" % struct.unpack("<Q", struct.pack("<d", v))[0]


def recipe_signal(n, seed):
    state = seed & MASK64
    (c1, s1), (c2, s2), (c3, s3) = (1.0, 0.0), (1.0, 0.0), (1.0, 0.0)
    (C1, S1), (C2, S2), (C3, S3) = OSC
    out = np.empty(n)
    for i in range(n):
        state = (state * 6364136223846793005 + 1442695040888963407) & MASK64
        u = (state >> 11) * 2.0**-53 - 0.5
        out[i] = ((((250.0 + 0.01 * i) + 40.0 * c1) + 15.0 * s2) + 5.0 * c3) + 2.0 * u
        c1, s1 = c1 * C1 - s1 * S1, s1 * C1 + c1 * S1
        c2, s2 = c2 * C2 - s2 * S2, s2 * C2 + c2 * S2
        c3, s3 = c3 * C3 - s3 * S3, s3 * C3 + c3 * S3
    return out


def finite_or_none(a):
    return [float(v) if np.isfinite(v) else None for v in a]


def sample_indices(n):
    if n <= 40:
        return list(range(n))
    mid = np.linspace(8, n - 9, 24).round().astype(int).tolist()
    return sorted(set(list(range(8)) + mid + list(range(n - 8, n))))


def long_indices(n):
    return sorted(set(list(range(100)) + list(range(0, n, 1000)) + list(range(n - 100, n))))


def filter_case(case_id, kind, order, cutoff, fs, n, seed, indices=sample_indices):
    x = recipe_signal(n, seed)
    wn = cutoff[0] if kind != "bandpass" else cutoff
    sos = signal.butter(order, wn, btype=kind, fs=fs, output="sos")
    b, a = signal.butter(order, wn, btype=kind, fs=fs, output="ba")
    y_sos = signal.sosfiltfilt(sos, x)
    with np.errstate(all="ignore"):
        y_ba = signal.filtfilt(b, a, x)
    rng = float(np.ptp(x))
    # filtfilt(b, a) and sosfiltfilt(sos) are the same operation in exact arithmetic (same
    # padding, steady-state initial conditions), so their difference is SciPy's own rounding
    # error of the (b, a) form: the conditioning of that case.
    err = np.max(np.abs(y_ba - y_sos)) / rng
    idx = indices(n)
    return {
        "id": case_id,
        "kind": kind,
        "order": order,
        "cutoff_hz": list(cutoff),
        "fs_hz": fs,
        "n": n,
        "seed": seed,
        "range": rng,
        "sos": sos.tolist(),
        "b": b.tolist(),
        "a": a.tolist(),
        "idx": idx,
        "y_sos": y_sos[idx].tolist(),
        # Outputs of an ill-conditioned (b, a) form are rounding noise, not worth storing.
        "y_ba": finite_or_none(y_ba[idx]) if err <= 1e-9 else None,
        "scipy_ba_vs_sos_rel": float(err) if np.isfinite(err) else None,
    }


def padlen(kind, order):
    ntaps = 2 * order + 1 if kind == "bandpass" else order + 1
    return 3 * ntaps


def filter_cases():
    cases = []
    lengths = lambda kind, order: [padlen(kind, order) + 1, 64, 300, 2000]
    cid = 0
    for fs in (100.0, 1000.0, 2000.0):
        for order in range(1, 9):
            for fc in (0.5, 2.0, 6.0, 15.0, 30.0, 40.0):
                n = lengths("lowpass", order)[cid % 4]
                cases.append(filter_case(cid, "lowpass", order, [fc], fs, n, 1000 + cid))
                cid += 1
    for fs in (100.0, 1000.0, 2000.0):
        for order in (1, 2, 3, 4, 6, 8):
            for fc in (0.5, 6.0, 40.0):
                n = lengths("highpass", order)[cid % 4]
                cases.append(filter_case(cid, "highpass", order, [fc], fs, n, 1000 + cid))
                cid += 1
    for fs in (100.0, 1000.0, 2000.0):
        for order in (1, 2, 3, 4, 6, 8):
            for band in ((0.5, 6.0), (6.0, 30.0), (20.0, 40.0)):
                n = lengths("bandpass", order)[cid % 4]
                cases.append(filter_case(cid, "bandpass", order, list(band), fs, n, 1000 + cid))
                cid += 1
    # 10^6 samples: the thesis defaults (kinematics, kinetics) and a high-order band-pass.
    for kind, order, cut, fs in (
        ("lowpass", 2, [6.0], 100.0),
        ("lowpass", 2, [30.0], 2000.0),
        ("bandpass", 4, [20.0, 40.0], 1000.0),
    ):
        cases.append(filter_case(cid, kind, order, cut, fs, 1_000_000, 1000 + cid, long_indices))
        cid += 1
    return cases


def gap_case():
    """The zero_lag_lowpass pipeline on a 600-sample marker channel at 100 Hz, 6 Hz cut-off."""
    n, fs, fc, max_gap = 600, 100.0, 6.0, 10
    x = recipe_signal(n, 77)
    gaps = [(0, 3), (100, 105), (300, 310), (400, 411), (420, 440), (500, 502), (590, 600)]
    for s, e in gaps:
        x[s:e] = np.nan
    sos = signal.butter(2, fc, fs=fs, output="sos")
    pad = padlen("lowpass", 2)  # 9: one section, ntaps 3; the 9-sample run is too short
    y = np.full(n, np.nan)
    filled_all = {}
    runs, short = [], []
    # Runs as gaitlab defines them: split at gaps longer than max_gap or touching an end.
    split = [(s, e) for s, e in gaps if e - s > max_gap or s == 0 or e == n]
    bounds = []
    cur = 0
    for s, e in split:
        if s > cur:
            bounds.append((cur, s))
        cur = e
    if cur < n:
        bounds.append((cur, n))
    for s, e in bounds:
        seg = x[s:e].copy()
        if e - s <= pad:
            short.append([s, e - s])
            continue
        t = np.arange(e - s, dtype=float)
        ok = ~np.isnan(seg)
        if not ok.all():
            spline = CubicSpline(t[ok], seg[ok], bc_type="natural")
            seg[~ok] = spline(t[~ok])
            for i in np.flatnonzero(~ok):
                filled_all[int(s + i)] = float(seg[i])
        ys = signal.sosfiltfilt(sos, seg)
        ys[~ok] = np.nan
        y[s:e] = ys
        runs.append([s, e - s])
    return {
        "n": n,
        "fs_hz": fs,
        "cutoff_hz": fc,
        "seed": 77,
        "gaps": gaps,
        "runs": runs,
        "short_runs": short,
        "filled": sorted(filled_all.items()),
        "y": finite_or_none(y),
    }


def stats_cases():
    rng = np.random.default_rng(20261212)
    out = []

    def add(name, x, y):
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        entry = {"name": name, "x": x.tolist(), "y": y.tolist()}
        res = stats.pearsonr(x, y)
        lr = stats.linregress(x, y)
        ci = res.confidence_interval(0.95)
        entry.update(
            r=float(res.statistic),
            p=float(res.pvalue),
            slope=float(lr.slope),
            intercept=float(lr.intercept),
            linregress_r=float(lr.rvalue),
            ci95=[float(ci.low), float(ci.high)],
        )
        out.append(entry)

    speed = rng.uniform(1.0, 1.6, 40)
    add("typical_n40", speed, 0.08 + 0.3 * speed + rng.normal(0, 0.05, 40))
    xs = rng.normal(0, 1, 25)
    add("negative_n25", xs, 3.0 - 0.7 * xs + rng.normal(0, 0.5, 25))
    xp = rng.uniform(0.5, 2.0, 30)
    add("near_perfect_n30", xp, 1.0 + 2.0 * xp + rng.normal(0, 1e-4, 30))
    add("n3", [1.1, 1.3, 1.2], [0.21, 0.27, 0.22])
    add("n4", [1.1, 1.3, 1.2, 1.5], [0.21, 0.27, 0.22, 0.33])
    # One subject's five trials (Baseline, PA, 20Fast, 40Fast, 60Fast): speed m/s, I_EPO (s).
    sp = [1.21, 1.27, 1.38, 1.52, 1.66]
    ie = [0.231, 0.244, 0.259, 0.281, 0.297]
    add("five_trials", sp, ie)
    add("five_trials_changes_from_baseline", [v - sp[0] for v in sp], [v - ie[0] for v in ie])
    xl = rng.uniform(0.9, 1.8, 500)
    add("pooled_strides_n500", xl, 0.1 + 0.12 * xl + rng.normal(0, 0.05, 500))
    xw = rng.normal(10, 2, 200)
    add("weak_n200", xw, 5 + 0.05 * xw + rng.normal(0, 0.5, 200))
    add("perfect_line", [1.0, 2.0, 3.0, 4.0, 5.0], [2.0, 4.0, 6.0, 8.0, 10.0])
    undefined = [
        {"name": "n2", "x": [1.0, 2.0], "y": [3.0, 5.0]},
        {"name": "empty", "x": [], "y": []},
        {"name": "constant_x", "x": [1.2, 1.2, 1.2, 1.2], "y": [0.2, 0.3, 0.25, 0.4]},
        {"name": "constant_y", "x": [1.0, 1.2, 1.4, 1.6], "y": [0.3, 0.3, 0.3, 0.3]},
        {"name": "nan_in_x", "x": [1.0, float("nan"), 1.4, 1.6], "y": [0.2, 0.3, 0.25, 0.4]},
        {"name": "length_mismatch", "x": [1.0, 1.2, 1.4], "y": [0.2, 0.3]},
    ]
    # JSON has no NaN: mark it.
    for u in undefined:
        u["x"] = [v if v == v else "NaN" for v in u["x"]]
    return out, undefined


def main():
    gen = {"numpy": np.__version__, "scipy": scipy.__version__, "script": Path(__file__).name}
    cases = filter_cases()
    filt = {
        "generator": gen,
        "oscillators": [[bits(c), bits(s)] for c, s in OSC],
        "cases": cases,
    }
    # mtime=0 keeps the gzip header, and so the committed bytes, reproducible.
    with open(HERE / "filter_refs.json.gz", "wb") as raw:
        with gzip.GzipFile(fileobj=raw, mode="wb", compresslevel=9, mtime=0) as gz:
            gz.write(json.dumps(filt, separators=(",", ":")).encode())
    with open(HERE / "gap_refs.json", "w") as f:
        json.dump({"generator": gen, **gap_case()}, f, separators=(",", ":"))
    defined, undefined = stats_cases()
    with open(HERE / "stats_refs.json", "w") as f:
        json.dump({"generator": gen, "defined": defined, "undefined": undefined}, f, indent=1)
    bad = [(c["id"], c["kind"], c["order"], c["cutoff_hz"], c["fs_hz"], c["scipy_ba_vs_sos_rel"])
           for c in cases if c["scipy_ba_vs_sos_rel"] is None or c["scipy_ba_vs_sos_rel"] > 1e-11]
    print(f"{len(cases)} filter cases; (b,a) ill-conditioned in SciPy (rel err > 1e-11): {len(bad)}")
    for b in bad:
        print("  ", b)


if __name__ == "__main__":
    main()
