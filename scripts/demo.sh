#!/usr/bin/env bash
# `make demo`: the main job on the embedded sample; prints where its outputs are.
set -euo pipefail
cd "$(dirname "$0")/.."
sample=${1:-samples/semicylinder/plybook.json}
out=${2:-out/demo}
mkdir -p "$out"
.venv/bin/plyteam analyze "$sample" --out "$out/analysis.json" --plots "$out/plots"
echo
echo "demo outputs:"
echo "  analysis  $out/analysis.json"
echo "  plots     $out/plots/"
