#!/usr/bin/env bash
# Leave one sensor out (docs/experiments.md, "On real sensors: leave one sensor out"): for each
# of the 9 real sensors of bench/real_set.py, fine-tune the choice of three (runs/choice3, from
# docs/experiments/pile_choice3_transfer_holes.yaml) on the pile and on the real frames of the
# 8 other sensors (docs/experiments/finetune_choice3_loso.yaml), then score each run by hole
# transfer on the one sensor it never saw (bench/real_loso.py). Every step is skipped or resumed
# when its output is there, so a killed run goes on where it stopped.
#   REAL=runs/real PILE=runs/pile60 OUT=runs/loso docs/experiments/real_loso.sh
# HELD="sevenscenes d435" runs and scores only those held-out sensors (every sensor's frames
# but each one's still train the run that holds it out); SEED=1 trains with another seed;
# EXTRA="data.augment.transfer_in_place=0.5" adds overrides to every fine-tune;
# PILE_DEGRADE=docs/experiments/parametric_view_bounds.yaml re-degrades the pile with that
# artifact model (the pile source's redegrade_config).
set -euo pipefail
REAL=${REAL:-runs/real}
OUT=${OUT:-runs/loso}
PILE=${PILE:-runs/pile60}
RESULTS=${RESULTS:-docs/experiments/real_loso}
BIN=.venv/bin
SEED=${SEED:-0}
PILE_DEGRADE=${PILE_DEGRADE:+, redegrade_config: $PILE_DEGRADE}
read -r -a EXTRA <<< "${EXTRA:-}"
SENSORS=(sevenscenes d435 sun tum nyu redwood d415 kinect_v2 arkit)
read -r -a HELD <<< "${HELD:-${SENSORS[*]}}"
for held in "${HELD[@]}"; do
  others=()
  for s in "${SENSORS[@]}"; do [ "$s" = "$held" ] || others+=("$s"); done
  "$BIN/python" bench/real_selfsup_set.py --imported "$REAL/imported" --sensors "${others[@]}" \
    --out "$OUT/sets/$held"
  sources="data.sources=[{path: $PILE, domain: synthetic, redegrade: true$PILE_DEGRADE},"
  sources+=" {path: $OUT/sets/$held, domain: real, weight: 0.5, val_weight: 0.0, transfer_holes: 1.0}]"
  if [ ! -f "$OUT/$held/checkpoints/best.pt" ] || [ ! -f "$OUT/$held/done" ]; then
    "$BIN/model" train --config docs/experiments/finetune_choice3_loso.yaml --out "$OUT/$held" \
      --device cpu --set tensorboard=false seed="$SEED" "$sources" ${EXTRA[@]+"${EXTRA[@]}"}
    touch "$OUT/$held/done"
  fi
done
args=()
for held in "${HELD[@]}"; do args+=("$held=$OUT/$held/checkpoints/best.pt"); done
"$BIN/python" bench/real_loso.py --sets "$REAL" --checkpoints "${args[@]}" --out "$RESULTS"
