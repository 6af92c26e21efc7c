#!/usr/bin/env bash
# `make demo`: the main job on the embedded sample; prints where its outputs are.
set -euo pipefail
cd "$(dirname "$0")/.."
sample=${1:-samples/semicylinder/plybook.json}
out=${2:-out/demo}
mkdir -p "$out"
.venv/bin/plyteam analyze "$sample" --out "$out/analysis.json" --plots "$out/plots"
# --verify: the plan's robot motion is checked in the simulation's rigs and re-planned until no collision
.venv/bin/plyteam plan "$sample" --approach parallel --out "$out/plan.json" --gantt "$out/gantt.png"
# the simulation exits 1 when it flags a ply (off tolerance, sag, breakaway) or a collision (shown above,
# with the per-ply table; the outputs exist):
# keep the demo going then; any other failure (2: an error already explained) stops it
rc=0
.venv/bin/plyteam simulate "$out/plan.json" --out "$out/video.avi" --report "$out/simulation.json" \
    --heatmap "$out/heatmap.png" || rc=$?
[ "$rc" -le 1 ] || exit "$rc"
echo
echo "demo outputs:"
echo "  analysis  $out/analysis.json"
echo "  plots     $out/plots/"
echo "  plan      $out/plan.json  (Gantt chart $out/gantt.png)"
echo "  video     $out/video.avi  (checks $out/simulation.json, heat-map $out/heatmap.png)"
