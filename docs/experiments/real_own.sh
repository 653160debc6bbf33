#!/usr/bin/env bash
# Tuned on the camera's own frames (docs/experiments.md, "On real sensors: tuned on the
# camera's own frames"): for each held-out sensor, the leave-one-sensor-out network that never
# saw it (INIT/<sensor>/checkpoints/best.pt, docs/experiments/real_loso.sh) is fine-tuned on
# the pile and on that sensor's own frames with every pixel that hole transfer or the fused
# truth scores removed, and every pixel that sees such a point from another of its frames
# (bench/real_selfsup_set.py --hide --hide-seen; docs/experiments/finetune_own_frames.yaml),
# then scored on that sensor (bench/real_loso.py, last.pt). Resumable like real_loso.sh.
#   INIT=runs/loso OUT=runs/own SEED=0 HELD="d435 sevenscenes" docs/experiments/real_own.sh
# EXTRA="data.augment.transfer_in_place=1.0" adds overrides to every fine-tune and
# PILE_DEGRADE=Y re-degrades the pile with artifact model Y (as real_loso.sh).
# OTHERS=W keeps the left-out run's real frames of the other sensors (INIT/sets/<sensor>, made
# by real_loso.sh) in the mix at weight W, as domain real_others, beside the own frames;
# PILE_WEIGHT=P gives the pile weight P (default 1), e.g. 1.5 with OTHERS=0.5 keeps its share 1/2.
# START=CKPT starts every sensor's tuning from one checkpoint instead of its left-out run, e.g.
# the pile network (docs/experiments.md, "tuned on its own frames from the pile network"):
#   START=runs/choice3/checkpoints/best.pt OUT=runs/own_pile SEED=0 HELD="$ALL" \
#     EXTRA="data.augment.transfer_in_place=1.0" docs/experiments/real_own.sh
# SELFVAL=1 gives each own frame a self-validation view (bench/real_selfsup_set.py
# --val-holes: its own holes mirrored top to bottom, those pixels removed from training),
# validates on it every 50 steps (the pile at val weight 0, still reported) and so keeps as
# best.pt the checkpoint a user could choose on their camera's frames without truth (on the
# D435 and 7-Scenes no better than last.pt: docs/experiments.md, "a self-validation to choose
# the tuning's checkpoint"); CKPT=best scores best.pt instead of last.pt.
set -euo pipefail
REAL=${REAL:-runs/real}
INIT=${INIT:-runs/loso}
OUT=${OUT:-runs/own}
PILE=${PILE:-runs/pile60}
RESULTS=${RESULTS:-docs/experiments/real_own/seed0}
BIN=.venv/bin
SEED=${SEED:-0}
PILE_DEGRADE=${PILE_DEGRADE:+, redegrade_config: $PILE_DEGRADE}
PILE_WEIGHT=${PILE_WEIGHT:-1.0}
CKPT=${CKPT:-last}
setargs=()
pile_val=""
own_val=0.0
if [ -n "${SELFVAL:-}" ]; then
  setargs=(--val-holes)
  pile_val=", val_weight: 0.0"
  own_val=1.0
  EXTRA="eval.region=holes eval.every=50 ${EXTRA:-}"
fi
read -r -a EXTRA <<< "${EXTRA:-}"
read -r -a HELD <<< "${HELD:-d435 sevenscenes}"
for held in "${HELD[@]}"; do
  "$BIN/python" bench/real_selfsup_set.py --imported "$REAL/imported" --sensors "$held" \
    --hide "$REAL/transfer" "$REAL/sevenscenes_fused" --hide-seen 0.02 --out "$OUT/sets/$held" \
    ${setargs[@]+"${setargs[@]}"}
  sources="data.sources=[{path: $PILE, domain: synthetic, weight: $PILE_WEIGHT,"
  sources+=" redegrade: true$PILE_DEGRADE$pile_val},"
  sources+=" {path: $OUT/sets/$held, domain: real, weight: 1.0, val_weight: $own_val,"
  sources+=" transfer_holes: 1.0}"
  if [ -n "${OTHERS:-}" ]; then
    sources+=", {path: $INIT/sets/$held, domain: real_others, weight: $OTHERS, val_weight: 0.0,"
    sources+=" transfer_holes: 1.0}"
  fi
  sources+="]"
  if [ ! -f "$OUT/$held/checkpoints/last.pt" ] || [ ! -f "$OUT/$held/done" ]; then
    "$BIN/model" train --config docs/experiments/finetune_own_frames.yaml --out "$OUT/$held" \
      --device cpu --set tensorboard=false seed="$SEED" \
      init_from="${START:-$INIT/$held/checkpoints/best.pt}" "$sources" ${EXTRA[@]+"${EXTRA[@]}"}
    touch "$OUT/$held/done"
  fi
done
args=()
for held in "${HELD[@]}"; do args+=("$held=$OUT/$held/checkpoints/$CKPT.pt"); done
"$BIN/python" bench/real_loso.py --sets "$REAL" --checkpoints "${args[@]}" --out "$RESULTS"
