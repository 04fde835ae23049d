"""Reading what older versions of tscl wrote: every migration of the store in one place.

A store outlives the code that wrote it (docs/store.md): a job started by an older tscl is
resumed by a newer one, and published rows are read by every later version. Each change of a
file's layout is one entry here, applied where the file is read (tscl/job/store.py), so that the
code that uses a checkpoint, a model file or a table sees only today's form:

- table columns renamed (`RENAMED_COLUMNS`) or added (`ADDED_COLUMNS`, with the value a file
  written before them reads as);
- checkpoints: the success rates the learnability teacher reads (absent before it existed:
  NaN, as for an unevaluated step) and the step count's new name;
- a finished job's models: stores written before finished jobs dropped their checkpoint keep
  the full checkpoint, from which the final models are taken.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pyarrow as pa

from tscl.job.rows import SCHEMAS, distribution_summary

# Columns renamed since a store was first written: {table: {old name: new name}}. A store's
# views read the old files under the new names (tscl.job.store.connect).
RENAMED_COLUMNS: dict[str, dict[str, str]] = {
    "steps": {"student_steps": "total_student_steps"},
    "evals": {"student_steps": "total_student_steps"},
}


# Values written differently since: {table: {column: (old SQL value, today's)}}. Jobs run
# without --scale were recorded with scale '' before they were labelled 'none'.
REWRITTEN_VALUES: dict[str, dict[str, tuple[str, str]]] = {"jobs": {"scale": ("''", "'none'")}}


# Columns added since a store was first written: {table: {column: its SQL value for files
# written before}}, a function of the old columns (`fill_added_columns` is the same in Python;
# a test holds the two equal) or NULL where the old rows hold nothing to compute it from.
ADDED_COLUMNS: dict[str, dict[str, str]] = {
    "jobs": {"attempts": "NULL"},
    "steps": {
        "teacher_entropy": "0.0 - list_sum(list_transform(action_probabilities, "
        "lambda p: CASE WHEN p > 0 THEN p * ln(p) ELSE 0 END))",
        "teacher_max_probability": "list_max(action_probabilities)",
        "teacher_value": "NULL",
        "teacher_approx_kl": "NULL",
        "teacher_clip_fraction": "NULL",
    },
}


def fill_added_columns(table: str, data: pa.Table) -> pa.Table:
    """`data` (read from a file) with the columns of ADDED_COLUMNS it lacks, in Python."""
    added = ADDED_COLUMNS.get(table, {})
    missing = [name for name in added if name not in data.column_names]
    if not missing:
        return data
    schema = SCHEMAS[table]
    computed: dict[str, list[Any]] = {}
    if table == "steps":
        probabilities = data.column("action_probabilities").to_pylist()
        summaries = [distribution_summary(p) for p in probabilities]
        computed["teacher_entropy"] = [entropy for entropy, _ in summaries]
        computed["teacher_max_probability"] = [largest for _, largest in summaries]
    for name in missing:
        values = computed.get(name, [None] * data.num_rows)
        data = data.append_column(schema.field(name), pa.array(values, schema.field(name).type))
    return data


def migrate_table(table: str, data: pa.Table) -> pa.Table:
    """A file of `table`'s rows (any version) with today's column names and every column."""
    renames = RENAMED_COLUMNS.get(table, {})
    data = data.rename_columns([renames.get(name, name) for name in data.column_names])
    return fill_added_columns(table, data)


def migrate_checkpoint(saved: dict) -> dict:
    """A job's checkpoint (tscl.job.loop.state_dict, any version) in today's form."""
    saved = dict(saved)
    if "total_student_steps" not in saved:  # renamed (RENAMED_COLUMNS): "student_steps"
        saved["total_student_steps"] = saved.pop("student_steps")
    if "success_rates" not in saved:  # before the learnability teacher: none kept
        saved["success_rates"] = [np.full(len(r), np.nan).tolist() for r in saved["returns"]]
    return saved


def final_models_of_checkpoint(saved: dict) -> dict:
    """tscl.job.loop.final_models from a finished job's full checkpoint: the store of a job
    finished before finished jobs dropped their checkpoint (`tscl prune` writes it out)."""
    return {"student": saved["student"]["model"], "previous_value": saved["previous_value"]}


def migrate_final_models(saved: dict[str, Any]) -> dict[str, Any]:
    """A finished job's models in today's form (`final_models`), from either file."""
    is_checkpoint = "optimizer" in saved["student"]
    return final_models_of_checkpoint(saved) if is_checkpoint else saved
