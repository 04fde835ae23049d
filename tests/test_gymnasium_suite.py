"""The `gymnasium` suite (tscl/envs/gymnasium/suite.py) on real environments: MiniGrid and
BabyAI ids beyond the thesis's 18, classic control, toy text. Its batch against each
environment stepped by hand, its encodings, its errors at plan time, and evaluations that do
not depend on the batch."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from helpers import tscl

from tscl.envs.suite import TaskDefinition, get_suite
from tscl.experiments.parser import Document, expand
from tscl.foundation.errors import DSLError
from tscl.foundation.seeding import torch_generator
from tscl.rl.evaluate import episode_plan, episode_returns
from tscl.rl.networks import make_network

CARTPOLES = (
    TaskDefinition("CartPole-v1", "CartPole-v1"),
    TaskDefinition("CartPole-60", "CartPole-v1", (("max_episode_steps", 60),)),
)
GRIDS = (
    TaskDefinition("LavaGap", "MiniGrid-LavaGapS5-v0"),
    TaskDefinition("GoToRedBall", "BabyAI-GoToRedBallGrey-v0"),
    TaskDefinition("Empty-9", "MiniGrid-Empty-5x5-v0", (("size", 9),)),
)


def by_hand(definition: TaskDefinition, seed: int, actions: list[int], encode) -> list[tuple]:
    """One environment stepped as the VecEnv contract says: the first episode reset with
    `seed`, each later one continuing the environment's generator, the next episode's first
    observation returned at an episode's end."""
    env = gymnasium.make(definition.env_id, **definition.kwargs_dict())
    observation, _ = env.reset(seed=seed)
    trace = []
    for action in actions:
        observation, reward, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            observation, _ = env.reset()
        trace.append((encode(observation), np.float32(reward), terminated, truncated))
    return trace


@pytest.mark.parametrize(
    ("tasks", "encode"),
    [
        (CARTPOLES, lambda o: np.asarray(o, dtype=np.float32)),
        (GRIDS, lambda o: o["image"]),
        ((TaskDefinition("FrozenLake", "FrozenLake-v1"),), lambda o: np.eye(16, dtype=np.uint8)[o]),
    ],
    ids=["cartpole", "minigrid-babyai", "frozenlake"],
)
def test_the_batch_steps_each_environment_as_it_steps_alone(tasks, encode):
    suite = get_suite("gymnasium", tasks=tasks)
    names = [t.name for t in tasks] * 2
    seeds = list(range(10, 10 + len(names)))
    rng = np.random.default_rng(0)
    actions = rng.integers(0, suite.num_actions, size=(150, len(names)))
    env = suite.make_vec(names, seeds)
    env.reset()
    traces = [[] for _ in names]
    for row in actions:
        obs, rewards, terminated, truncated = env.step(row)
        for i in range(len(names)):
            traces[i].append((obs[i].copy(), rewards[i], terminated[i], truncated[i]))
    env.close()
    definitions = {t.name: t for t in tasks}
    for i, name in enumerate(names):
        expected = by_hand(definitions[name], seeds[i], actions[:, i].tolist(), encode)
        for got, want in zip(traces[i], expected, strict=True):
            np.testing.assert_array_equal(got[0], want[0])
            assert got[1:] == want[1:]
    assert any(t[2] or t[3] for trace in traces for t in trace)  # episodes ended and restarted


def test_encodings_and_limits():
    carts = get_suite("gymnasium", tasks=CARTPOLES)
    assert (carts.obs_shape, carts.obs_dtype, carts.num_actions) == ((4,), np.float32, 2)
    assert (carts.max_steps("CartPole-v1"), carts.max_steps("CartPole-60")) == (500, 60)
    grids = get_suite("gymnasium", tasks=GRIDS)
    assert (grids.obs_shape, grids.obs_dtype, grids.num_actions) == ((7, 7, 3), np.uint8, 7)
    # minigrid's own limits, BabyAI's read after its first level is built
    assert [grids.max_steps(t.name) for t in GRIDS] == [100, 64, 4 * 9 * 9]
    limited = get_suite("gymnasium", episode_limit=30, tasks=CARTPOLES)
    assert limited.max_steps("CartPole-v1") == limited.max_steps("CartPole-60") == 30


def test_evaluation_returns_do_not_depend_on_the_batch():
    """Each episode's return is a function of its own seeds: any cap on the batch, the same."""
    for tasks in (CARTPOLES, GRIDS):  # float32 inputs (chunked), uint8 (incremental first layer)
        suite = get_suite("gymnasium", tasks=tasks)
        model = make_network("mlp", suite.obs_shape, suite.num_actions, (16,),
                             torch_generator(1, "test"))  # fmt: skip
        plan = episode_plan(suite, [t.name for t in tasks], 5, seed=3)
        whole = episode_returns(model, suite, plan)
        for cap in (1, 4, 7):
            np.testing.assert_array_equal(episode_returns(model, suite, plan, batch_cap=cap), whole)


GRID_FILE = """
[experiment.e]
suite = "gymnasium"
teacher = "lp"
tasks = {tasks}
"""


def plan(tasks: str, extra: str = "") -> list:
    return expand(Document.parse(GRID_FILE.format(tasks=tasks) + extra), "smoke")


def test_task_tables_name_the_tasks_and_define_the_suite():
    (job,) = plan(
        '["MiniGrid-Empty-5x5-v0", { id = "MiniGrid-Empty-5x5-v0", kwargs = { size = 7 } },'
        ' { id = "MiniGrid-Empty-5x5-v0", kwargs = { size = 9 }, name = "Empty-9" }]'
    )
    names = ("MiniGrid-Empty-5x5-v0", "MiniGrid-Empty-5x5-v0(size=7)", "Empty-9")
    assert job.spec.tasks == names
    assert [d.name for d in job.spec.task_definitions] == list(names)
    assert job.spec.task_definitions[2].kwargs == (("size", 9),)
    (other,) = plan(
        '["MiniGrid-Empty-5x5-v0", { id = "MiniGrid-Empty-5x5-v0", kwargs = { size = 7 } },'
        ' { id = "MiniGrid-Empty-5x5-v0", kwargs = { size = 10 }, name = "Empty-9" }]'
    )
    assert other.job_id != job.job_id  # another environment behind a name: another job


@pytest.mark.parametrize(
    ("tasks", "extra", "key", "message"),
    [
        ('["CartPole-v1", "MiniGrid-Empty-5x5-v0"]', "", "tasks",
         "task 'MiniGrid-Empty-5x5-v0' gives 7x7x3 minigrid image observations and 7 actions, "
         "task 'CartPole-v1' 4 float32 box observations and 2 actions"),
        ('["Pendulum-v1"]', "", "tasks", "action space Box(-2.0, 2.0, (1,), float32) is not Discrete"),
        ('["NoSuchEnv-v0"]', "", "tasks", "task 'NoSuchEnv-v0': cannot make it"),
        ('[{ env = "CartPole-v1" }]', "", "tasks", "entry 1: unknown key 'env'"),
        ('[{ name = "x" }]', "", "tasks", "entry 1: expected an environment id"),
        ('[{ id = "CartPole-v1", kwargs = { a = { b = 1 } } }]', "", "tasks",
         "keyword argument 'a': expected a number, string, boolean or a list of them"),
        ('["CartPole-v1", { id = "CartPole-v1", kwargs = { max_episode_steps = 9 }, '
         'name = "CartPole-v1" }]', "", "tasks", "two tasks are named 'CartPole-v1'"),
        ('["MiniGrid-Empty-5x5-v0"]', '[experiment.e.student]\nnetwork = "cnn"\n', "student.network",
         "network 'cnn' cannot read the suite's 7x7x3 observations"),
    ],
)  # fmt: skip
def test_a_task_set_the_student_cannot_use_is_an_error_at_plan_time(tasks, extra, key, message):
    with pytest.raises(DSLError) as error:
        plan(tasks, extra)
    assert error.value.key.endswith(key) and message in error.value.message, error.value.message


def test_task_tables_belong_to_suites_that_take_them():
    with pytest.raises(DSLError, match="suite 'minigrid' has its own: name them"):
        expand(Document.parse('[experiment.e]\nteacher = "lp"\ntasks = [{ id = "Empty-5x5" }]'))
    with pytest.raises(DSLError, match="suite 'gymnasium' takes its tasks from the experiment"):
        expand(Document.parse('[experiment.e]\nsuite = "gymnasium"\nteacher = "lp"'))


def test_tscl_tasks_lists_an_experiments_own_tasks_with_ids_limits_and_spaces(tmp_path):
    grid = tmp_path / "mine.toml"
    grid.write_text(
        '[experiment.carts]\nsuite = "gymnasium"\nteacher = "lp"\nepisode_limit = 300\n'
        'tasks = ["CartPole-v1", { id = "CartPole-v1", kwargs = { max_episode_steps = 60 }, '
        'name = "CartPole-60" }]\n'
    )
    listed = tscl("tasks", "-x", "carts", "--experiments", str(grid))
    assert listed.returncode == 0, listed.stderr
    assert listed.stdout.splitlines() == [
        "task\tmax_steps\tid\tkwargs",
        "CartPole-v1\t300\tCartPole-v1\t{}",  # the job's episode_limit below the task's 500
        'CartPole-60\t60\tCartPole-v1\t{"max_episode_steps": 60}',
    ]
    assert "2 tasks; observations 4 float32, 2 actions" in listed.stderr
    both = tscl("tasks", "minigrid", "-x", "carts", "--experiments", str(grid))
    assert both.returncode == 2 and "give a SUITE or --experiment, not both" in both.stderr
    bare = tscl("tasks", "gymnasium")
    assert bare.returncode == 2 and "tscl tasks --experiment NAME --experiments FILE" in bare.stderr


def test_gymnasiums_own_warnings_are_passed_on_once_and_plain():
    """CartPole-v0's deprecation came in terminal colour codes, once per environment made (a
    grid makes one per job): once per process now, without the codes, naming the task."""
    import warnings

    from tscl.envs.gymnasium import suite as module
    from tscl.envs.gymnasium.suite import GymnasiumSuite
    from tscl.envs.suite import TaskDefinition

    module._said.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(3):
            GymnasiumSuite([TaskDefinition("CartPole-v0", "CartPole-v0")])
    said = [str(w.message) for w in caught if "out of date" in str(w.message)]
    assert len(said) == 1 and said[0].startswith("CartPole-v0: ") and "\x1b[" not in said[0]
