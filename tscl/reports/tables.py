"""The thesis's grid-world tables as declarations: which jobs fill each cell, and how a cell's
value is computed from the store.

Every cell is (block, row, column). A column and a block each add spec filters (`--only`
syntax: a key of the spec, dotted for sub-tables, and a value) to the table's `base` filters;
the jobs of the expanded experiments.toml that match them are the jobs the cell needs, one per
seed. A row is "total" (sum over all tasks of the mean evaluation return: the thesis's "total
mean return"), "solved" (the fraction of tasks with mean return > 0) or a task name. Per seed the
value comes from the job's evaluation after its last CMDP step (thesis: "at the end of 1'000
teacher steps"), then the seeds are aggregated with the chosen statistic (tscl/reports/statistics.py).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from tscl.envs.suite import get_suite
from tscl.teachers.observations import OBSERVATIONS

TASKS = get_suite("minigrid").tasks
FOOTBALL_TASKS = get_suite("football").tasks
HARD_TASKS = ("Empty-16x16", "FourRooms", "DoorKey-16x16", "MultiRoom-N2-S4", "KeyCorridor-S3R3")
# The thesis's observation columns: every history observation (the PCA column is added where a
# table has one).
OBSERVATION_COLUMNS = tuple(
    (kind.label, name) for name, kind in OBSERVATIONS.items() if kind.from_history
)
BASELINES = (("Uniform", "uniform"), ("LP", "lp"), ("Thompson", "thompson"), ("Window", "window"))
# A block (or a configuration) per transfer method: its label and its spec filter.
TRANSFER_BLOCKS = (
    ("Policy", {"transfer": "policy"}),
    ("Reward", {"transfer": "reward"}),
    ("Both", {"transfer": "both"}),
)
# The thesis's EMA alpha ("we propose to use an alpha value of 0.5", 4.2.5), the PPO teacher's
# default (tests/test_teacher_params.py holds them equal); a number here, so that building the
# tables does not import the teacher and torch.
THESIS_ALPHA = 0.5
# A PPO teacher as the thesis ran it, unless a table varies one of these.
PPO = {
    "teacher": "ppo",
    "teacher_params.alpha": THESIS_ALPHA,
    "teacher_ppo.network": "mlp",
    "reward": "source",
    "student.network": "mlp",
    "suite": "minigrid",
}
HEURISTIC = {"reward": "source", "student.network": "mlp", "suite": "minigrid"}
# The teachers beyond the thesis ([experiment.teacher-zoo]) and its learned teacher
# ([experiment.gridworld-learned-teacher], docs/teachers.md) with its own-torso variant
# ([experiment.gridworld-learned-teacher-separate]).
ZOO = (("PLR", "plr"), ("EXP3", "exp3"), ("Exp3.S", "exp3s"), ("Learnability", "learnability"))
# the learned teacher (shared torso: not its own-torso variant, whose jobs share every other key)
LEARNED = {"teacher": "ppo", "observation": "lp", "reward": "progress", "transfer": "policy",
           "teacher_ppo.network": "per-task", "teacher_ppo.shared_torso": True,
           "student.network": "mlp", "suite": "minigrid"}  # fmt: skip
LEARNED_OWN_TORSO = {**LEARNED, "teacher_ppo.shared_torso": False}
# tab:GfootballResults: policy transfer, source reward, the suite's own student.
FOOTBALL = {"suite": "football", "transfer": "policy", "reward": "source"}


@dataclass(frozen=True)
class TableSpec:
    name: str
    label: str  # the thesis's \label
    title: str
    columns: tuple[tuple[str, Mapping[str, Any]], ...]
    rows: tuple[str, ...]
    blocks: tuple[tuple[str, Mapping[str, Any]], ...] = (("", {}),)
    base: Mapping[str, Any] = field(default_factory=dict)
    per_task_columns: frozenset[str] = frozenset()  # columns whose job is the row's task (None)
    source: str = (
        "last"  # "last": evaluation after the last CMDP step; "final": median over final eval seeds
    )
    tasks: tuple[str, ...] = TASKS  # the suite's tasks: "total" needs all of them
    # Columns that stand for a teacher's best configuration (the thesis's best-results table):
    # {column: the configurations it chooses among, (label, filters) each}. The column takes
    # the configuration of its best run, the run with the highest total (tscl/reports/build.py,
    # `resolve_configurations`); its own filters say what every configuration shares.
    configurations: Mapping[str, tuple[tuple[str, Mapping[str, Any]], ...]] = field(
        default_factory=dict
    )
    # Under the default statistic ("max"), each column's cells are one run's, the run with the
    # highest total, so that they add up to its total and its % solved is that run's (the
    # thesis's tab:gridworldBestResults); elsewhere "max" is each cell's maximum over seeds.
    best_run: bool = False


def ppo_filters(observation: str, **more: Any) -> dict[str, Any]:
    """The spec filters of a PPO teacher with `observation`, as the thesis ran it, plus `more`."""
    return {**PPO, "observation": observation, **more}


TABLES: dict[str, TableSpec] = {
    table.name: table
    for table in (
        TableSpec(
            "gridworld-best", "tab:gridworldBestResults", "Best results per teacher (each teacher's best configuration, its best run)",
            columns=(
                ("None", {"teacher": "none", "student.network": "mlp"}),
                *((header, {**HEURISTIC, "teacher": name}) for header, name in BASELINES),
                ("CMDP", ppo_filters("ptr", transfer="policy")),
            ),
            rows=("total", "solved", *TASKS),
            per_task_columns=frozenset({"None"}),
            # the baselines' best transfer method (the thesis's Thompson column is its reward
            # transfer run); the CMDP column is the configuration the thesis's column is
            # (PTR, policy transfer: its total 4.44 is that run's, tab:gridworldTransferMethod)
            configurations={header: TRANSFER_BLOCKS for header, _ in BASELINES},
            best_run=True,
        ),
        TableSpec(
            "gridworld-best-per-task", "tab:gridworldBestResults, per task", "Best per task over seeds (policy transfer; not the thesis's construction)",
            columns=(
                ("None", {"teacher": "none", "student.network": "mlp"}),
                *((header, {**HEURISTIC, "teacher": name, "transfer": "policy"}) for header, name in BASELINES),
                ("CMDP", ppo_filters("ptr", transfer="policy")),
            ),
            rows=("total", "solved", *TASKS),
            per_task_columns=frozenset({"None"}),
        ),
        TableSpec(
            "teacher-zoo", "beyond the thesis", "Teacher zoo: the thesis's teachers beside the field's and a learned one (policy transfer)",
            columns=(
                *((header, {**HEURISTIC, "teacher": name, "transfer": "policy"}) for header, name in BASELINES),
                ("CMDP", ppo_filters("ptr", transfer="policy")),
                *((header, {**HEURISTIC, "teacher": name, "transfer": "policy"}) for header, name in ZOO),
                ("Learned", LEARNED),
                ("Learned (own torso)", LEARNED_OWN_TORSO),
            ),
            rows=("total", "solved", *TASKS),
        ),
        TableSpec(
            "gridworld-transfer", "tab:gridworldTransferMethod", "PPO teacher: transfer methods x observations",
            columns=(*((h, ppo_filters(o)) for h, o in OBSERVATION_COLUMNS), (OBSERVATIONS["pca"].label, ppo_filters("pca"))),
            rows=("total", "solved", *HARD_TASKS),
            blocks=TRANSFER_BLOCKS,
        ),
        TableSpec(
            "gridworld-transfer-baselines", "tab:gridworldTransferBaseline", "Baselines: transfer methods",
            columns=tuple((h, {**HEURISTIC, "teacher": name}) for h, name in BASELINES),
            rows=("total", "solved", *HARD_TASKS),
            blocks=TRANSFER_BLOCKS,
        ),
        TableSpec(
            "gridworld-teacher-reward", "tab:gridworldTeacherReward", "PPO teacher: source vs target reward",
            columns=tuple((h, {k: v for k, v in ppo_filters(o, transfer="policy").items() if k != "reward"}) for h, o in OBSERVATION_COLUMNS),
            rows=("total", "solved", *HARD_TASKS),
            blocks=(("Source", {"reward": "source"}), ("Target", {"reward": "target", "target": "KeyCorridor-S3R3"})),
        ),
        TableSpec(
            "gridworld-alpha", "tab:gridworldAlpha", "EMA observation: alpha",
            columns=tuple((str(a), ppo_filters("ema", transfer="policy", **{"teacher_params.alpha": a})) for a in (0.1, 0.3, 0.5, 0.7, 0.9)),
            rows=("total", "solved", *HARD_TASKS),
        ),
        TableSpec(
            "teacher-mlp-vs-lstm", "tab:teacherLSTMvsMLP", "PPO teacher: MLP vs LSTM (total mean return)",
            columns=tuple((h, {k: v for k, v in ppo_filters(o, transfer="policy").items() if k != "teacher_ppo.network"}) for h, o in OBSERVATION_COLUMNS),
            rows=("total",),
            blocks=(("MLP", {"teacher_ppo.network": "mlp"}), ("LSTM", {"teacher_ppo.network": "lstm"})),
        ),
        TableSpec(
            "football", "tab:GfootballResults", "Google Research Football (policy transfer, source reward)",
            columns=(
                *((h, {**FOOTBALL, "teacher": name}) for h, name in BASELINES),
                *((f"CMDP {h}", {**FOOTBALL, "teacher": "ppo", "observation": o, "teacher_ppo.network": "mlp"})
                  for h, o in OBSERVATION_COLUMNS),
            ),
            rows=("total", "solved", *FOOTBALL_TASKS),
            tasks=FOOTBALL_TASKS,
        ),
        TableSpec(
            "generality", "tab:generality", "Generality: final students, median over 5 evaluation seeds",
            columns=(("Total mean return", {}), ("% environments solved", {})),
            rows=tuple([f"trained on {t}" for t in TASKS] + [f"Curriculum {h}" for h, _ in OBSERVATION_COLUMNS]),
            source="final",
        ),
    )
}  # fmt: skip


def generality_filters(row: str) -> dict[str, Any]:
    """The jobs behind a row of the generality table."""
    if row.startswith("trained on "):
        return {
            "teacher": "none",
            "task": row.removeprefix("trained on "),
            "student.network": "mlp",
        }
    header = row.removeprefix("Curriculum ")
    observation = dict(OBSERVATION_COLUMNS)[header]
    return ppo_filters(observation, transfer="policy")
