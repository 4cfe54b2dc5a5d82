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


@pytest.fixture(scope="session")
def tiny_exports(tmp_path_factory):
    """A low-level export (1 PPO iteration) and an untrained student, built once per session."""
    from tiny_exports import build

    return build(tmp_path_factory.mktemp("exports"))
