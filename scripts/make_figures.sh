#!/usr/bin/env sh
# Regenerate every design diagram of `bendact sweep` (thesis Figs. 38-41, eq. 95, 47, 48, 51-54, 77-80).
# Usage: scripts/make_figures.sh [OUT_DIR] [WORKERS]      (defaults: outputs, 2)
# Each config writes OUT_DIR/sweep/<config stem>/ (grid.csv, result.json, figNN_*.png).
# Wall time (2 workers on the shared 2-core machine): about 2.5 min in all -- analytical configs ~1 s each,
# fig48 ~20 s, fig51_53 ~1 min, fig53_half_span ~25 s, fig54 ~15 s, the others a few s.
# Makefile use: `scripts/make_figures.sh $(OUT) 2`; the script calls the venv's bendact (BENDACT=... to override).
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
