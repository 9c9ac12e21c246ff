#!/usr/bin/env bash
# The boundary's mutation check: 20 mutants, each removing or weakening one validation rule of
# the IPC contract, must each make the tests fail (docs/ipc.md, "How the rules are tested").
#   scripts/mutants.sh
# Works in a clone of HEAD under /tmp (the tree here is not touched); about a minute a mutant.
set -euo pipefail
cd "$(dirname "$0")/.."
for a in "$@"; do case "$a" in -h|--help) sed -n '2,5p' "$0"; exit 0 ;; esac; done
work=$(mktemp -d /tmp/cdpr-mutants.XXXXXX)
trap 'rm -rf "$work"' EXIT
git clone -q . "$work/repo"
cd "$work/repo"
python3 scripts/mutants.py
