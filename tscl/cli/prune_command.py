"""`tscl prune`: free the disk that finished jobs no longer need."""

from __future__ import annotations

from pathlib import Path

from tscl.cli.common import ResultsOpt, app, fail, require_store, stderr
from tscl.foundation.errors import UsageError


@app.command()
def prune(results: ResultsOpt = "results") -> None:
    """Free the disk that finished jobs no longer need: their checkpoints and PCA bases.

    A finished job keeps its rows, spec, log and final student (final_student.pt, written from
    the checkpoint for jobs finished before tscl did this itself); unfinished jobs are not
    touched (docs/store.md lists every file).

    \b
    Examples:
      tscl prune
      tscl prune --results /shared/tscl-results
      tscl prune --results s3://my-bucket/tscl
    """
    from tscl.remote.bucket import is_bucket_url

    if is_bucket_url(results):
        from tscl.remote.location import prune_bucket

        pruned, freed = prune_bucket(results)
        stderr.print(f"pruned {pruned} finished jobs, freed {freed / 2**20:.1f} MiB in {results}/")
        return
    from tscl.job.migrations import final_models_of_checkpoint
    from tscl.job.store import JobStore, job_dirs

    folder = Path(results)
    try:
        require_store(folder)
    except UsageError as error:
        raise fail(error) from None
    freed, pruned = 0, 0
    for job_dir in job_dirs(folder):
        store = JobStore(folder, job_dir.name)
        with store.lock() as acquired:
            row = store.job_row() if acquired else None
            if not row or row["status"] != "done":
                continue
            if not store.final_path.exists() and store.checkpoint_path.exists():
                store.save_final(final_models_of_checkpoint(store.load_checkpoint()))
                freed -= store.final_path.stat().st_size
            released = store.drop_resume_files()
            freed += released
            pruned += released > 0
    stderr.print(f"pruned {pruned} finished jobs, freed {freed / 2**20:.1f} MiB in {results}/")
