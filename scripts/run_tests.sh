#!/usr/bin/env bash
# The test suite, in the bootstrapped environment. Extra arguments go to pytest.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck disable=SC1091
source scripts/env.sh
export FASTDDS_BUILTIN_TRANSPORTS="${FASTDDS_BUILTIN_TRANSPORTS:-UDPv4}"  # no shared-memory leftovers
exec python -m pytest -p no:dash -p no:cacheprovider -q -ra tests "$@"
