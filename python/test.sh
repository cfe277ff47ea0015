#!/usr/bin/env bash
# The Python package's tests: build bellows (the CLI the results are compared with),
# install the package into .venv from ./python (maturin builds the extension, reusing
# CARGO_TARGET_DIR), check the extension's type stubs against it (mypy stubtest) and
# the package against them (mypy), then pytest python/tests. Needs scripts/setup.sh
# first (the venv, with python/tests' requirements).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
# The CLI as the README's `cargo test` builds it (a no-op right after it): a plain
# `cargo build --bin bellows` would unify features differently and build polars again.
cargo test --workspace --release --no-run --quiet
.venv/bin/pip install --quiet --disable-pip-version-check --force-reinstall --no-deps ./python
# From outside python/, so that `bellows` is the installed package, not the source tree.
cd python/tests
../../.venv/bin/python -m mypy.stubtest bellows._native --concise
echo "stubtest: bellows/_native.pyi matches the module"
# The package's annotations against those stubs (pyarrow ships no stubs).
../../.venv/bin/python -m mypy ../bellows --ignore-missing-imports --no-error-summary
echo "mypy: bellows type-checks"
BELLOWS_BIN="$CARGO_TARGET_DIR/release/bellows" ../../.venv/bin/python -m pytest -q -p no:cacheprovider .
