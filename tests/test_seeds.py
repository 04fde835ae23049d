"""A job's seed reaches every random component of a CMDP step, each through its own stream
(tscl/foundation/seeding.py): the student's initial weights, the teacher's draw, the training
environments and updates, the evaluation. Every stream a step uses is recorded here, for two
seeds and two steps, and all of them must differ: a component that ignored the seed, the step
or its purpose would repeat another's stream."""

import dataclasses

from tscl.experiments.spec import JobSpec
from tscl.job import loop as curriculum
from tscl.rl.config import StudentConfig

SPEC = JobSpec(
    teacher="uniform", tasks=("Empty-5x5", "DoorKey-5x5"), teacher_steps=2, student_steps=16,
    eval_episodes=1, final_eval_seeds=0, scale="test",
    student=StudentConfig(number_of_actors=2, unroll_length=8, hidden_sizes=(8,)),
)  # fmt: skip


def streams(monkeypatch, seed: int) -> list[tuple[str, int, object]]:
    """(kind of generator, CMDP step, the numbers that identify its stream) for every stream a
    2-step job derives, in the order they are derived."""
    recorded: list[tuple[str, int, object]] = []
    step = {"now": -1}
    real = {
        name: getattr(curriculum, name)
        for name in ("numpy_generator", "torch_generator", "int_seeds", "step")
    }

    def spy_numpy(*args):
        generator = real["numpy_generator"](*args)
        recorded.append(
            ("numpy", step["now"], generator.bit_generator.seed_seq.generate_state(2).tobytes())
        )
        return generator

    def spy_torch(*args):
        generator = real["torch_generator"](*args)
        recorded.append(("torch", step["now"], generator.initial_seed()))
        return generator

    def spy_int(*args, count):
        seeds = real["int_seeds"](*args, count=count)
        recorded.append(("int", step["now"], tuple(seeds)))
        return seeds

    def counting_step(state, spec, *args):
        step["now"] = state.step
        return real["step"](state, spec, *args)

    monkeypatch.setattr(curriculum, "numpy_generator", spy_numpy)
    monkeypatch.setattr(curriculum, "torch_generator", spy_torch)
    monkeypatch.setattr(curriculum, "int_seeds", spy_int)
    monkeypatch.setattr(curriculum, "step", counting_step)
    spec = dataclasses.replace(SPEC, seed=seed)
    for _ in curriculum.run(spec, curriculum.initial_state(spec)):
        pass
    monkeypatch.undo()
    return recorded


def test_every_stream_of_a_job_differs_by_seed_step_and_purpose(monkeypatch):
    one, two = streams(monkeypatch, 1), streams(monkeypatch, 2)
    assert [(c, s) for c, s, _ in one] == [(c, s) for c, s, _ in two]
    # the student's initial weights (torch), then per step: the teacher's draw (numpy), the
    # training environments (int), the training updates (torch), the evaluation (int)
    assert [kind for kind, _, _ in one] == ["torch"] + ["numpy", "int", "torch", "int"] * 2
    identities = [identity for _, _, identity in one + two]
    assert len(set(identities)) == len(identities), "two streams coincide"


def test_the_same_seed_gives_the_same_streams(monkeypatch):
    assert streams(monkeypatch, 3) == streams(monkeypatch, 3)
