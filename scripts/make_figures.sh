#!/usr/bin/env sh
# Regenerate every design diagram of `bendact sweep` (thesis Figs. 38-41, eq. 95, 47, 48, 51-54, 77-80).
# Usage: scripts/make_figures.sh [OUT_DIR] [WORKERS]      (defaults: outputs, 2)
# Each config writes OUT_DIR/sweep/<config stem>/ (grid.csv, result.json, figNN_*.png).
# Wall time on 2 cores: analytical < 5 s in all; fig47 ~5 s, fig48 ~30 s, fig77-80 ~10 s,
# fig54 ~2 min, fig51_53 ~5-8 min.  Makefile use:  $(BIN)/python -m ... is not needed, the script
# calls the venv's bendact (BENDACT=... to override).
set -eu
OUT="${1:-outputs}"
WORKERS="${2:-2}"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BENDACT="${BENDACT:-$ROOT/.venv/bin/bendact}"
status=0
for config in "$ROOT"/configs/sweep_*.yaml; do
    stem="$(basename "$config" .yaml)"
    echo "bendact sweep configs/$stem.yaml --out $OUT/sweep/$stem --workers $WORKERS"
    "$BENDACT" sweep "$config" --out "$OUT/sweep/$stem" --workers "$WORKERS" || status=1
done
exit $status
