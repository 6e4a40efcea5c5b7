#!/usr/bin/env bash
# Regenerate the Python bindings in lcmtypes/ from the .lcm files beside them.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
gen="${LCM_GEN:-$(command -v lcm-gen || echo "$root/.venv/bin/lcm-gen")}"
rm -f "$root"/lcmtypes/*_t.py "$root"/lcmtypes/__init__.py
"$gen" -p --ppath "$root" "$root"/lcmtypes/*.lcm
