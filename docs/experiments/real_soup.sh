#!/usr/bin/env bash
# Weight averages of own-frame tunings (docs/experiments.md, "On real sensors: the mean
# weights of tunings with other seeds"): for each sensor, `model average` of the last.pt of
# every run folder in RUNS (real_own.sh runs of one INIT with other SEEDs, so each sensor's
# runs start from the same left-out network), written to OUT/<sensor>/soup.pt and scored on
# that sensor (bench/real_loso.py) as real_own.sh scores one run, and on the first run's
# validation frames, the pile's part holes, as its trainer scored it (bench/val_score.py:
# RESULTS/val_<sensor>.json).
#   RUNS="runs/own_o05 runs/own_o05_s1" OUT=runs/soup_o05_s01 HELD="d435 sevenscenes" \
#     RESULTS=docs/experiments/real_soup/soup_s01 docs/experiments/real_soup.sh
set -euo pipefail
REAL=${REAL:-runs/real}
OUT=${OUT:?OUT, the folder of the averaged checkpoints}
RESULTS=${RESULTS:?RESULTS, the folder of real_loso.md}
BIN=.venv/bin
read -r -a RUNS <<< "${RUNS:?RUNS, the run folders to average}"
read -r -a HELD <<< "${HELD:-d435 sevenscenes}"
args=()
for held in "${HELD[@]}"; do
  members=()
  for run in "${RUNS[@]}"; do members+=("$run/$held/checkpoints/last.pt"); done
  "$BIN/model" average --checkpoints "${members[@]}" --out "$OUT/$held/soup.pt"
  args+=("$held=$OUT/$held/soup.pt")
  "$BIN/python" bench/val_score.py --run "${RUNS[0]}/$held" --checkpoints "$OUT/$held/soup.pt" \
    --out "$RESULTS/val_$held.json"
done
"$BIN/python" bench/real_loso.py --sets "$REAL" --checkpoints "${args[@]}" --out "$RESULTS"
