"""Estimate the belt speed of OpenSim's subject01 treadmill trial from its markers.

The source files do not state the belt speed. While a foot is planted, its markers move
backward with the belt, so the belt speed is the median backward velocity of the mid-foot
marker over the frames where that marker barely moves vertically (|vy| < 30 mm/s).
Run: python3 estimate_belt_speed.py   (needs numpy). Printed on 2026-12-12: R 1.132, L 1.118 m/s.
"""
import numpy as np

lines = open("subject01_walk1.trc").read().split("\n")
names = [n for n in lines[3].split("\t") if n][2:]
rows = [l.split("\t") for l in lines[6:] if l.strip()]
data = np.array([[float(x) for x in r[: 2 + 3 * len(names)]] for r in rows])
t = data[:, 1]
for side in "RL":
    i = names.index(side + ".Midfoot.Sup")
    x, y = data[:, 2 + 3 * i], data[:, 3 + 3 * i]
    vx, vy = np.gradient(x, t), np.gradient(y, t)
    still = np.abs(vy) < 30.0
    print(side, round(-np.median(vx[still]) / 1000.0, 3), "m/s from", still.sum(), "frames")
