#!/usr/bin/env bash
# The test command: builds the process binaries (the cross-process tests in tests/ start them
# as a user would; cargo does not build another package's binaries for a test crate), then
# runs every test of the workspace. The Python tests (tests/python.rs) use the venv that
# scripts/python-env.sh makes (target/python-venv, from PyPI), tests/python_module.rs the
# module's wheel in the clean venv that scripts/python-module.sh makes (target/cdpr-venv), and
# tests/node the npm packages that scripts/node-env.sh installs.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh iproute2 tshark
scripts/python-env.sh >/dev/null
scripts/node-env.sh >/dev/null
scripts/python-module.sh >/dev/null
cargo build --workspace --bins --locked
cargo test --workspace --locked "$@"
