#!/bin/sh
# gaitlab's C3D reader against ezc3d on the same 60 s file (docs/PERFORMANCE.md, "Reading C3D").
# Three interleaved rounds: the divan bench (20 samples), then ezc3d best/median of 5, each with
# the load average first. Needs a Python with ezc3d: PY=/path/to/python (default python3), e.g.
#   python3 -m venv /tmp/ezvenv && /tmp/ezvenv/bin/pip install ezc3d && PY=/tmp/ezvenv/bin/python sh docs/perf/c3d_vs_ezc3d.sh
# Run from the repository root; the bench writes ${TMPDIR:-/tmp}/gaitlab-bench-60s.c3d.
set -e
PY=${PY:-python3}
FILE=${TMPDIR:-/tmp}/gaitlab-bench-60s.c3d
cargo bench -p gaitlab-ingest --bench c3d_read --no-run
for round in 1 2 3; do
  echo "== round $round $(date -u +%H:%M:%S) load $(cut -d' ' -f1-3 /proc/loadavg)"
  cargo bench -q -p gaitlab-ingest --bench c3d_read 2>&1 | grep -A1 read_60s
  "$PY" -c "
import time, ezc3d
ts = []
for _ in range(5):
    t = time.perf_counter(); ezc3d.c3d('$FILE'); ts.append(time.perf_counter() - t)
ts.sort(); print('ezc3d %s: best %.3f s, median %.3f s' % (ezc3d.__version__, ts[0], ts[2]))"
done
