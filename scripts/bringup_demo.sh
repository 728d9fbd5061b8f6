#!/usr/bin/env bash
# README "Bringing up a real arm", end to end, on a simulated arm the filter does not know
# (docs/bringup_arm.yaml: N = 6, five parameters off nominal by 6-12 %) behind the generic driver
# node, exactly as a user runs it on hardware with --hardware my_pkg.driver:MyArm:
#   1. record the excitation (identification scenario) with the driver;
#   2. flexarm identify: the arm's model from that bag;
#   3. record collision-free runs on the identified model (detectors disarmed), flexarm calibrate;
#   4. run the collision scenario with the identified model and the calibration.
#   5. (CAMPAIGN_RUNS > 0) the same hits and collision-free runs on that arm, side by side: the
#      nominal model as shipped, and the identified model with the bag calibration.
# Usage: scripts/bringup_demo.sh [OUT_DIR] (default out/bringup); CAL_RUNS (default 12),
# EXCITATION_S (default: the scenario's 48 s), MODES (the identified model's N, default 2),
# CAMPAIGN_RUNS (hits per campaign, default 0: no step 5; the collision-free runs are half as many).
set -euo pipefail
OUT=${1:-out/bringup}
ARM=${ARM:-docs/bringup_arm.yaml}
CAL_RUNS=${CAL_RUNS:-12}
MODES=${MODES:-2}
DUR=()
[[ -n "${EXCITATION_S:-}" ]] && DUR=(--set "duration=${EXCITATION_S}")
DRIVER=(--hardware sim --hardware-params "$ARM")
DISARMED=(--set parameters.ukf.nis_threshold=1e300 --set parameters.ukf.paper_threshold=1e300)
mkdir -p "$OUT/bags" "$OUT/model"
step() { printf '\n== bring-up %s\n' "$*"; }

step "1/4: the excitation, recorded with the driver"
flexarm launch identification "${DRIVER[@]}" "${DUR[@]}" --record "$OUT/bags/excitation" --overwrite

step "2/4: flexarm identify"
flexarm identify "$OUT/bags/excitation" --out "$OUT/model/arm_params.yaml" --modes "$MODES"

step "3/4: $CAL_RUNS collision-free runs on the identified model, detectors disarmed; flexarm calibrate"
NODES="$OUT/model/arm_params.nodes.yaml"
FREE=()
for i in $(seq 1 "$CAL_RUNS"); do
  flexarm launch nis_collision "${DRIVER[@]}" --set collision=null --set "seed=$((5000 + i))" \
    --set "parameter_files=[$NODES]" "${DISARMED[@]}" --record "$OUT/bags/free_$i" --overwrite >/dev/null
  FREE+=("$OUT/bags/free_$i")
  echo "recorded $OUT/bags/free_$i"
done
flexarm calibrate "${FREE[@]}" --out "$OUT/model/calibration.yaml"

step "4/4: the collision scenario on the identified model with the calibration"
flexarm launch nis_collision "${DRIVER[@]}" --set "parameter_files=[$NODES, $OUT/model/calibration.yaml]" \
  --record "$OUT/run" --overwrite
CAMPAIGN_RUNS=${CAMPAIGN_RUNS:-0}
if (( CAMPAIGN_RUNS > 0 )); then
  step "5/5: campaigns on the same arm: nominal model against identified + calibrated"
  python - "$OUT" "$ARM" "$CAMPAIGN_RUNS" <<'PY'
import sys
from pathlib import Path

import yaml

out, arm, runs = Path(sys.argv[1]).resolve(), yaml.safe_load(open(sys.argv[2])), int(sys.argv[3])
root = Path("ros2_ws/config/scenarios").resolve()
sc = yaml.safe_load((root / "nis_collision.yaml").read_text())
sc["parameter_files"] = [str(out / "model/arm_params.nodes.yaml"), str(out / "model/calibration.yaml")]
sc["name"] = "nis_identified"
(out / "nis_identified.yaml").write_text(yaml.safe_dump(sc, sort_keys=False))
plant = {k: v for k, v in arm.items() if k != "modes"}
for name, base in (("nominal", "nis_collision"), ("identified", str(out / "nis_identified.yaml"))):
    c = {
        "name": f"bringup_{name}", "base": base, "runs": runs, "collision_free_runs": max(1, runs // 2),
        "seed": 11, "truth": {"modes": int(arm.get("modes", 6))},
        "hits": {"links": [1, 2], "position": [0.1, 1.0], "time": [0.5, 2.0],
                 "impulse": {1: [0.04, 0.08], 2: [0.012, 0.018]}},
        "parameters": {"plant": plant},
    }
    (out / f"campaign_{name}.yaml").write_text(yaml.safe_dump(c, sort_keys=False))
PY
  for name in nominal identified; do
    rm -rf "$OUT/campaign_$name"
    flexarm campaign "$OUT/campaign_$name.yaml" --out "$OUT/campaign_$name"
  done
fi
echo "bring-up done: model $OUT/model/arm_params.yaml, calibration $OUT/model/calibration.yaml, run $OUT/run"
