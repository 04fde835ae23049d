import os

import pytest
import torch


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread():
    # Jobs run with one torch thread per worker; tests do the same so results match.
    torch.set_num_threads(1)
    if QUICK_LIMIT_S > 0:
        _compile_kernels()


def _compile_kernels() -> None:
    """Compile the numba kernels (the MiniGrid step and level generators, the evaluation's
    first layer) before the first test, so that a test's time is its own: on a fresh clone the
    first one to step a level would otherwise pay seconds of compiling (cached after,
    tscl/envs/minigrid/kernel.py; MultiRoom's generator alone takes about 5 s)."""
    import numpy as np
    from gymnasium.utils import seeding

    from tscl.envs.minigrid.encoding import MINIGRID_TASKS
    from tscl.envs.minigrid.levels import generate, level_spec
    from tscl.envs.suite import get_suite
    from tscl.rl.config import StudentConfig
    from tscl.rl.evaluate import evaluate
    from tscl.rl.student import student_on_task

    suite = get_suite("minigrid")
    student, env = student_on_task(
        suite, "Empty-5x5", StudentConfig(number_of_actors=1, hidden_sizes=(8,))
    )
    env.close()
    evaluate(student.model, suite, ["Empty-5x5"], 1, seed=0)
    layout = np.zeros((25, 25, 3), dtype=np.uint8)
    for env_id in MINIGRID_TASKS.values():  # every generator family of the suite
        generate(seeding.np_random(0)[0], level_spec(env_id), layout)


# The quick part's promise (docs/testing.md): every test not marked slow runs in under
# TSCL_QUICK_TEST_LIMIT_S seconds (5 from `make test` in CI, where .ci/run sets CI=true; 0, off,
# in a user's `make test`). One that takes longer fails here with its time, so that a slow test
# cannot slip into the quick part; on a busy laptop every test takes longer, which is no fault.
QUICK_LIMIT_S = float(os.environ.get("TSCL_QUICK_TEST_LIMIT_S", "0"))


def pytest_collection_modifyitems(config, items):
    """A hung test still fails (pytest-timeout), but a busy machine gets its load's share more
    time (helpers.patience: the load per usable CPU when the run starts), so that a laptop
    with other work on it runs the whole suite instead of failing its longest tests."""
    from helpers import patience

    factor = patience()
    if factor <= 1:
        return
    for item in items:
        marker = item.get_closest_marker("timeout")
        base = float(marker.args[0]) if marker and marker.args else float(config.getini("timeout"))
        item.add_marker(pytest.mark.timeout(base * factor), append=False)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if (
        QUICK_LIMIT_S > 0
        and report.when == "call"
        and report.passed
        and item.get_closest_marker("slow") is None
        and report.duration > QUICK_LIMIT_S
    ):
        from helpers import patience

        # the limit is the suite's shape on an idle machine: a CI machine that other work
        # slows (the load per CPU above 1) gives each test that much more
        limit = QUICK_LIMIT_S * patience()
        if report.duration > limit:
            report.outcome = "failed"
            report.longrepr = (
                f"{item.nodeid} took {report.duration:.1f} s, over the quick part's "
                f"{limit:.1f} s: mark it @pytest.mark.slow or make it faster"
            )
