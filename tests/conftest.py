import os

import pytest
import torch


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread():
    # Jobs run with one torch thread per worker; tests do the same so results match.
    torch.set_num_threads(1)


# The quick part's promise (docs/testing.md): every test not marked slow runs in under
# TSCL_QUICK_TEST_LIMIT_S seconds (set by `make test` for the quick part). One that takes
# longer fails here with its time, so that a slow test cannot slip into the quick part.
QUICK_LIMIT_S = float(os.environ.get("TSCL_QUICK_TEST_LIMIT_S", "0"))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if (
        QUICK_LIMIT_S > 0
        and report.when == "call"
        and report.passed
        and report.duration > QUICK_LIMIT_S
        and item.get_closest_marker("slow") is None
    ):
        report.outcome = "failed"
        report.longrepr = (
            f"{item.nodeid} took {report.duration:.1f} s, over the quick part's "
            f"{QUICK_LIMIT_S:g} s: mark it @pytest.mark.slow or make it faster"
        )
