#!/usr/bin/env bash
# Idempotent set-up used by `make`: a Java 17+ runtime for ENHSP and a Python 3.11 venv in .venv
# with the project installed (editable) and pinned dependencies. A second run installs nothing.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=.venv
STAMP="$VENV/.plyteam-setup"

say() { printf 'plyteam setup: %s\n' "$*" >&2; }

java_major() {
    command -v java >/dev/null 2>&1 || { echo 0; return; }
    java -version 2>&1 | awk -F'"' '/version/ {split($2, v, "."); print (v[1] == "1" ? v[2] : v[1]); exit}'
}

if [ "$(java_major)" -lt 17 ] 2>/dev/null; then
    say "no Java 17+ runtime found (ENHSP needs one); installing default-jre-headless with apt"
    if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null 2>&1; then
        say "cannot install Java: need root and apt-get. Install a Java 17+ runtime and re-run."
        exit 2
    fi
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >&2 || { say "apt-get update failed"; exit 2; }
    apt-get install -y -qq default-jre-headless >&2 || { say "apt-get install default-jre-headless failed"; exit 2; }
    [ "$(java_major)" -ge 17 ] || { say "installed Java is older than 17"; exit 2; }
fi

PY=""
for cand in python3.11 "$HOME/.pyenv/versions/3.11.7/bin/python3.11" /usr/bin/python3.11; do
    if command -v "$cand" >/dev/null 2>&1 && "$cand" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
        PY=$(command -v "$cand"); break
    fi
done
[ -n "$PY" ] || { say "Python 3.11 not found (bpy 5.0.1 needs exactly 3.11)"; exit 2; }

want=$(cat pyproject.toml constraints.txt | sha256sum | cut -c1-16)
if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ] && [ -x "$VENV/bin/plyteam" ]; then
    exit 0
fi
if [ ! -x "$VENV/bin/python" ]; then
    say "creating $VENV with $PY"
    "$PY" -m venv "$VENV"
fi
say "installing the project and its pinned dependencies into $VENV (about 1 GB, once)"
"$VENV/bin/python" -m pip install -q --upgrade pip >&2
"$VENV/bin/python" -m pip install -q -c constraints.txt -e ".[blender,dev]" >&2
echo "$want" > "$STAMP"
say "ready"
