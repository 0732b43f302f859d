"""Energy budget of one gait cycle after repeated push-offs (docs/RESULTS.md, Scenario II on
gait (6)): for each controller and impulse, the cycle of steps 46-47 of a 50-step run, from the
CSVs of `gaitlab simulate` (no third-party packages).

    for c in coordination setpoint; do for i in 0 0.0002; do
      gaitlab simulate --gait docs/results/stable_both_087_gait.json --controller $c \
        --steps 50 --impulse-bw-s $i --impulse-from-step 4 --out DIR/${c}_$i.csv
    done; done
    python3 docs/results/scenario2_energy.py DIR

Prints per run: the cycle's time, length and speed; its impact losses (steps CSV
`impact_loss_j`); the joint work inside each swing and over the cycle's samples (time
series `work_joints_j`, the simulator's own ∫q̇ᵀBu dt); and the push-off's energy (the jump of `energy_total_j` across
the unassisted liftoff of step 46, less the joint work over that sample).
"""
import csv
import sys
from pathlib import Path

CYCLE = (46.0, 47.0)


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def budget(ts, steps):
    cyc = [r for r in steps if float(r["step"]) in CYCLE]
    time_s = sum(float(r["step_time_s"]) for r in cyc)
    length_m = sum(float(r["step_length_m"]) for r in cyc)
    impact_j = sum(float(r["impact_loss_j"]) for r in cyc)
    work = {}
    push_off_j = 0.0
    inside = [r for r in ts if float(r["step"]) in CYCLE]
    for a, b in zip(inside, inside[1:]):
        dw = float(b["work_joints_j"]) - float(a["work_joints_j"])
        if a["phase"] == b["phase"]:
            work[a["phase"]] = work.get(a["phase"], 0.0) + dw
        elif float(a["step"]) == CYCLE[0] and (a["phase"], b["phase"]) == ("DS1", "US"):
            de = float(b["energy_total_j"]) - float(a["energy_total_j"])
            push_off_j = de - dw
    total_j = float(inside[-1]["work_joints_j"]) - float(inside[0]["work_joints_j"])
    return time_s, length_m, impact_j, work, total_j, push_off_j


def main(out):
    for c in ("coordination", "setpoint"):
        for i in ("0", "0.0002"):
            base = Path(out) / f"{c}_{i}"
            t, l, imp, work, total, po = budget(rows(f"{base}.csv"), rows(f"{base}_steps.csv"))
            print(
                f"{c:12s} impulse {i:>6s} BW s: cycle {t:.4f} s, {l:.4f} m, {l / t:.4f} m/s; "
                f"impact losses {imp:.3f} J; joint work AS {work.get('AS', 0):+.3f} J, "
                f"US {work.get('US', 0):+.3f} J (inside each), cycle {total:+.3f} J; "
                f"push-off (the liftoff sample's jump; 0 without an impulse) {po:+.3f} J"
            )


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else ".")
