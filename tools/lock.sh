#!/usr/bin/env bash
# Writes the lock (constraints.txt): the exact version of every package that `pip install
# -e '.[dev]'` brings today, resolved in a venv of its own from pyproject.toml's ranges.
# `make test` and CI install from it; `make lock` runs this to move the pins forward.
set -euo pipefail
python=${1:-python3}
lock=${2:-constraints.txt}
cd "$(dirname "$0")/.."
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
"$python" -m venv "$scratch/venv"
"$scratch/venv/bin/python" -m pip install -q --upgrade pip
"$scratch/venv/bin/python" -m pip install -q '.[dev]'
{
  echo "# The lock: every package's exact version for \`make test\`, \`make demo\` and CI"
  echo "# (pip install -c $lock). Written by \`make lock\` ($(date -u +%Y-%m-%d), $("$scratch/venv/bin/python" -V));"
  echo "# pyproject.toml keeps the ranges a user's pip install resolves."
  "$scratch/venv/bin/python" -m pip freeze --all --exclude mimika --exclude setuptools --exclude wheel
} > "$lock.new"
mv "$lock.new" "$lock"
echo "wrote $lock ($(grep -vc '^#' "$lock") pins); run make test, then commit it"
