"""The rules of a job are its spec's and its configs' own (tscl/rl/config.py,
tscl/experiments/spec.py): a JobSpec, a StudentConfig or a TeacherPPOConfig built in code (a
script, a test, `dataclasses.replace`) is refused as a file is, with the key that set the
value. The parser turns the same errors into file:line:key (tests/dsl_errors/)."""

import dataclasses

import pytest

from tscl.experiments.spec import JobSpec
from tscl.foundation.errors import ConfigError
from tscl.rl.config import StudentConfig, TeacherPPOConfig

REFUSED = [
    (lambda: StudentConfig(minibatches=7), "minibatches", "expected a divisor of the batch"),
    (lambda: StudentConfig(unroll_length=2, number_of_actors=2, minibatches=8), "minibatches",
     "8 minibatches exceed the batch of 4 samples"),
    (lambda: StudentConfig(linear_learning_rate_schedule=True), "linear_learning_rate_schedule",
     "constant learning rate"),
    (lambda: StudentConfig(epochs=0), "epochs", "expected a positive integer, found 0"),
    (lambda: StudentConfig(discount=1.5), "discount", "expected a number in [0, 1]"),
    (lambda: StudentConfig(learning_rate=0.0), "learning_rate", "expected a positive number"),
    (lambda: StudentConfig(micro_batch=-1), "micro_batch", "expected an integer >= 0"),
    (lambda: TeacherPPOConfig(number_of_actors=2), "number_of_actors", "one actor"),
    (lambda: TeacherPPOConfig(network="lstm", shared_torso=False), "shared_torso", "lstm"),
    (lambda: JobSpec(teacher_steps=0), "teacher_steps", "expected a positive integer"),
    (lambda: JobSpec(episode_limit=-1), "episode_limit", "expected an integer >= 0"),
    (lambda: JobSpec(teacher="ppo", teacher_ppo=TeacherPPOConfig(network="per-task")),
     "teacher_ppo.network", "needs one of the observations rh, lp, alp, ema, fs-ema, not 'ptr'"),
]  # fmt: skip


@pytest.mark.parametrize("build,key,said", REFUSED, ids=[r[1] for r in REFUSED])
def test_a_config_built_in_code_is_refused_at_its_key(build, key, said):
    with pytest.raises(ConfigError) as refused:
        build()
    assert refused.value.key == key and said in str(refused.value)


def test_a_replaced_spec_is_checked_again():
    spec = JobSpec(
        teacher="ppo", observation="ema", teacher_ppo=TeacherPPOConfig(network="per-task")
    )
    with pytest.raises(ConfigError, match="per-task network"):
        dataclasses.replace(spec, observation="ptr")
    with pytest.raises(ConfigError, match="divisor"):
        dataclasses.replace(spec.student, minibatches=3)


def test_the_thesis_defaults_keep_every_rule():
    JobSpec()
    JobSpec(teacher="ppo", observation="lp", teacher_ppo=TeacherPPOConfig(network="per-task"))
    TeacherPPOConfig(network="lstm")
    StudentConfig(minibatches=4)
