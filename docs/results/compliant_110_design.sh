#!/usr/bin/env bash
# How docs/results/stable_compliant_110_w70_gait.json was found: the model fit's library gait
# at a human's Froude speed and step (fit/src/subject/model_fit.rs, LIBRARY; docs/subject-fit.md).
# Development probes of gaitlab-fit (fit/examples/design_nested), run in order, each stage
# starting from the last one's gait:
#
#   1. a stable gait of Winter's 70 kg, 1.75 m model (docs/results/w70_start_0915.json,
#      0.915 m/s, ρ 0.98, from an earlier run of `--example winter_gait`), carried up in speed and step length together without the stability
#      bound: 0.95 m/s / 0.50 m, 1.00 / 0.53, 1.05 / 0.56, 1.10 / 0.60 (speed and step are
#      equalities; |u| ≤ 100 N m; the orbits are unstable, ρ 2.4–3.5);
#   2. at 1.10 m/s, 0.60 m, with ρ ≤ 0.98 imposed (the spectral radius itself).
# The start, docs/results/w70_start_0915.json, is kept: from the regenerated fixture
# tests/data/fit/w70_gait.json (the same gait to 1.5e-4) the chain ends at ρ 1.036.
# The gait: $OUT/2_stable.gait.json (ρ 0.987: the last stage's line search stops short of its
# 0.98 bound, inside the fit's 0.99), provenance added by hand. Takes about 5 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${OUT:-/tmp/compliant_110_design}
mkdir -p "$out"
cargo build --release -p gaitlab-fit --example design_nested
bin=target/release/examples
from=docs/results/w70_start_0915.json

stage() { # name settings-toml extra-env...
  local name=$1 toml=$2
  shift 2
  printf '%b' "$toml" > "$out/$name.toml"
  if env FROM="$from" COMPLIANT=1 SETTINGS="$out/$name.toml" ITER=60 "$@" \
    "$bin/design_nested" > "$out/$name.log" 2>&1 && [[ -f /tmp/nested_gait.json ]]; then
    cp /tmp/nested_gait.json "$out/$name.gait.json"
    from="$out/$name.gait.json"
  fi
  rm -f /tmp/nested_gait.json
  echo "$name: $(grep -h '^status' "$out/$name.log" || echo 'did not run') $(grep -h '^polished' "$out/$name.log" | cut -c1-30)"
}

for st in "0.95 0.50" "1.0 0.53" "1.05 0.56" "1.10 0.60"; do
  set -- $st
  stage "1_speed_$1" "speed_m_s = $1\nstep_length_m = $2\nmax_torque_nm = 100.0\ncompliant_impulse_margin = 0.001\n"
done
stage "2_stable" "speed_m_s = 1.10\nstep_length_m = 0.60\nmax_torque_nm = 100.0\ncompliant_impulse_margin = 0.001\nstability_measure = \"spectral_radius\"\nstability_margin = 0.02\n" EIG=1 STAB=1
