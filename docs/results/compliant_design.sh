#!/usr/bin/env bash
# How docs/results/stable_compliant_096_gait.json and stable_compliant_0865_gait.json were
# found (docs/RESULTS.md, "A stable gait with a compliant touchdown"). Development probes of
# gaitlab-fit (fit/examples/), run in order; each stage starts from the last one's design
# vector. Takes 15–19 min on 2 cores (docs/PERFORMANCE.md).
#
#   1. the D-SLIP walker's fixed point (k 20 kN/m, α0 71°, 800 J) as a biped with a compliant
#      touchdown and light legs, continued to Table 1's leg masses (slip_homotopy);
#   2. the nested design without the stability bound, the assisted foot's clearance bound
#      raised from −3 cm to the default +1 cm (|u| ≤ 260 N m);
#   3. with ρ ≤ 0.98 (gains ε 0.07, Kd 1), the torque bound lowered from 220 to 100 N m;
#   4. the speed target lowered to Table 2's 0.865 m/s without the stability bound (with it,
#      not even a 0.0045 m/s step is taken: the line search stalls), then ρ ≤ 1 and ρ ≤ 0.98
#      imposed again;
#   5. (added 2026-12-13) from the 0.865 m/s gait's gait.json, with ρ ≤ 0.98 and a
#      second vertical-GRF hump of ≥ 0.1 BW on each side (min_second_hump_bw), the least
#      peak knee flexion (min_knee_deg) raised 40 → 40 → 44 → 48°; 4–8 min more.
#   7. (added 2026-12-13, later) from gait (4)'s gait.json, a wider stability margin: ρ ≤ 0.9 (ρ
#      itself; the line search stalls where −0.900 and +0.900 share the largest modulus), then
#      the smooth bound (Σ|λ|¹⁶)^{1/16} ≤ 0.9 and ≤ 0.8 (stability_measure = "smooth_radius"),
#      then a firmer unassisted touchdown (min_touchdown_speed_m_s 0.05 → 0.15); 7 min more.
#      ONLY=7 runs this stage alone.
#   8. (added 2026-12-14) from gait (3)'s gait.json, the set-point controller's return map
#      bounded as well (setpoint_stability_margin; the continuous set point tracking the
#      gait's own cycle): both smooth bounds ≤ 1, then ≤ 0.995 (the speed equality then
#      stops 2e-3 m/s short), then at 0.87 m/s with the knee and second-hump rows of stage 6
#      (knee ≥ 30°, not binding); 7 min more. ONLY=8 runs this stage alone.
#   9. (added 2026-12-14, later) from gait (6), the set point's metric τ = 0.007 s, with
#      `gaitlab gait design` alone (its --report resumed); ONLY=9.
# The gaits: $OUT/3_torque_100.gait.json (docs/results/stable_compliant_096_gait.json),
# $OUT/5_stable_0.02.gait.json (docs/results/stable_compliant_0865_gait.json) and
# $OUT/6_knee_48.gait.json (docs/results/stable_compliant_0865_knee_gait.json) and
# $OUT/7_touchdown_0.15.gait.json (docs/results/stable_compliant_0865_margin_gait.json) and
# $OUT/8_speed_0.87.gait.json (docs/results/stable_both_087_gait.json), provenance added by
# hand.
# A stage whose SQP cannot run leaves the previous design vector in place.
# (2026-12-14) The chain no longer reproduces these gaits: run again from the committed start
# it takes another path at stage 2 and stalls there (docs/RESULTS.md, "`gait design` from the
# compliant default guess"); the recorded gait files are checked by tests from the files
# themselves. One `gaitlab gait design --model fit/models/thesis_table1_compliant.toml
# --settings fit/models/compliant_design.toml --free-step-length` now replaces stages 2-6
# (gait (8) of RESULTS.md: stage 6's Table 2 knee, from the default guess).
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${OUT:-/tmp/compliant_design}
mkdir -p "$out"
cargo build --release -p gaitlab-fit --example slip_homotopy --example design_nested
bin=target/release/examples

# Stage 1 made fit/models/compliant_start_096.json (gains then set to ε 0.07, Kd 1); it is
# re-run here for its log, but the chain starts from the committed file: the SQP's path is
# sensitive to the last digits of its start, and a regenerated start ends elsewhere.
[[ -n ${ONLY:-} ]] || DTHF=-0.02 ALPHA=71 E=800 KNEE=1.5,0.5,0 TARGET=0.9595 N=50 MU0=0.02 \
  "$bin/slip_homotopy" > "$out/1_homotopy.log"
from=fit/models/compliant_start_096.json

stage() { # name settings-toml extra-env...
  local name=$1 toml=$2
  shift 2
  printf '%b' "$toml" > "$out/$name.toml"
  if env FROM="$from" COMPLIANT=1 EPS=0.07 KD=1 SETTINGS="$out/$name.toml" STEP=none "$@" \
    "$bin/design_nested" > "$out/$name.log" 2>&1; then
    cp /tmp/nested_z.json "$out/$name.z.json"
    from="$out/$name.z.json"
    [[ -f /tmp/nested_gait.json ]] && cp /tmp/nested_gait.json "$out/$name.gait.json"
  fi
  rm -f /tmp/nested_gait.json
  echo "$name: $(grep -h '^status' "$out/$name.log" || echo 'did not run') $(grep -h '^polished' "$out/$name.log" | cut -c1-30)"
}

if [[ -z ${ONLY:-} ]]; then
for c in -0.03 -0.02 -0.01 0.0 0.01; do
  stage "2_clearance_$c" "speed_m_s = 0.9595\nmax_torque_nm = 260.0\nmin_clearance_m = $c\n" ITER=40
done
for u in 220 180 150 120 100; do
  stage "3_torque_$u" "speed_m_s = 0.9595\nmax_torque_nm = $u\ncompliant_impulse_margin = 0.001\nstability_measure = \"spectral_radius\"\nstability_margin = 0.02\n" EIG=1 STAB=1 ITER=60
done
for v in 0.93 0.90 0.88 0.865; do
  stage "4_speed_$v" "speed_m_s = $v\nmax_torque_nm = 100.0\ncompliant_impulse_margin = 0.001\n" ITER=60
done
for m in 0.0 0.02; do
  stage "5_stable_$m" "speed_m_s = 0.865\nmax_torque_nm = 100.0\ncompliant_impulse_margin = 0.001\nstability_measure = \"spectral_radius\"\nstability_margin = $m\n" EIG=1 STAB=1 ITER=60
done
# stage 6 starts from the recorded gait (3) itself, as it was run
from=docs/results/stable_compliant_0865_gait.json
for k in 40 40b 44 48; do
  stage "6_knee_$k" "speed_m_s = 0.865\nmax_torque_nm = 100.0\ncompliant_impulse_margin = 0.001\nstability_measure = \"spectral_radius\"\nstability_margin = 0.02\nmin_knee_deg = ${k%b}.0\nmin_second_hump_bw = 0.1\n" EIG=1 STAB=1 ITER=60
done
fi
if [[ -z ${ONLY:-} || ${ONLY} == 7 ]]; then
# stage 7 starts from the recorded gait (4)
from=docs/results/stable_compliant_0865_knee_gait.json
g4="speed_m_s = 0.865\nmax_torque_nm = 100.0\ncompliant_impulse_margin = 0.001\nmin_knee_deg = 48.0\nmin_second_hump_bw = 0.1\n"
stage "7_radius_0.1" "${g4}stability_measure = \"spectral_radius\"\nstability_margin = 0.1\n" EIG=1 STAB=1 ITER=60
for m in 0.1 0.2; do
  stage "7_smooth_$m" "${g4}stability_measure = \"smooth_radius\"\nstability_margin = $m\n" STAB=1 ITER=60
done
stage "7_touchdown_0.15" "${g4}stability_measure = \"smooth_radius\"\nstability_margin = 0.2\nmin_touchdown_speed_m_s = 0.15\n" STAB=1 ITER=60
fi
if [[ -z ${ONLY:-} || ${ONLY} == 8 ]]; then
# stage 8 starts from the recorded gait (3): both controllers' maps bounded. It made gait (6)
# (stable_both_087_gait.json) at 30a9fea; since the set point's faster projection (0f36f63)
# it ends on the nearby gait (6') of docs/RESULTS.md, the set-point row having moved by ~1e-13
from=docs/results/stable_compliant_0865_gait.json
g3="max_torque_nm = 100.0\ncompliant_impulse_margin = 0.001\nstability_measure = \"smooth_radius\"\n"
stage "8_both_0" "${g3}speed_m_s = 0.865\nstability_margin = 0.0\nsetpoint_stability_margin = 0.0\n" STAB=1 ITER=40
stage "8_both_0.005" "${g3}speed_m_s = 0.865\nstability_margin = 0.005\nsetpoint_stability_margin = 0.005\n" STAB=1 ITER=60
stage "8_speed_0.87" "${g3}speed_m_s = 0.87\nstability_margin = 0.005\nsetpoint_stability_margin = 0.005\nmin_knee_deg = 30.0\nmin_second_hump_bw = 0.1\n" STAB=1 ITER=40
fi
if [[ -z ${ONLY:-} || ${ONLY} == 9 ]]; then
# stage 9 starts from the recorded gait (6): two `gaitlab gait design` runs, each settings file
# saying why (docs/results/tau_design.toml, tau_resume.toml): the set point's metric a tenth of
# ε·Kd/Kp stops infeasible on the speed, and its report resumed at 0.90 m/s gives
# $OUT/9_tau_resume.gait.json (docs/results/stable_both_tau_090_gait.json; docs/RESULTS.md,
# "The set point's metric"). 5 min more.
cargo build --release -p gaitlab
target/release/gaitlab gait design --from docs/results/stable_both_087_gait.json \
  --settings docs/results/tau_design.toml --free-step-length --quiet \
  --report "$out/9_tau_design.report.json" --out "$out/9_tau_design.gait.json" \
  > "$out/9_tau_design.log" 2>&1 || true
target/release/gaitlab gait design --from "$out/9_tau_design.report.json" \
  --settings docs/results/tau_resume.toml --free-step-length --quiet \
  --out "$out/9_tau_resume.gait.json" > "$out/9_tau_resume.log" 2>&1
echo "9_tau_resume: $(tail -n 2 "$out/9_tau_resume.log" | head -n 1)"
fi
