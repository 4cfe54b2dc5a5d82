import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).parent))


def pytest_configure(config: pytest.Config) -> None:
    try:
        from ament_index_python.packages import get_package_prefix

        get_package_prefix("anymal_prior_sim")
    except Exception as e:  # noqa: BLE001
        raise pytest.UsageError(f"workspace not built or not sourced ({e}); run `make test` or "
                                "`source scripts/env.sh` after `scripts/bootstrap.sh`")
