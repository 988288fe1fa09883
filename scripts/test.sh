#!/usr/bin/env bash
# Run ruff and the whole test suite (sets up first if needed). Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# Drake's model package (iiwa, WSG) from a local copy when this machine has one (no network).
if [ -z "${TOPO_DRAKE_DRAKE_MODELS:-}" ] && [ -f ../shared/drake_models/package.xml ]; then
  export TOPO_DRAKE_DRAKE_MODELS="$(cd ../shared/drake_models && pwd)"
fi
# Lint and format first (ruff, configured in pyproject.toml): one line per problem.
.venv/bin/ruff check --quiet .
.venv/bin/ruff format --check --quiet .
exec .venv/bin/python -m pytest -n 2 --dist loadgroup -q "$@"
