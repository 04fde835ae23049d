"""The published store (results/published/, measured thesis-scale rows shipped in the
repository) holds only jobs that experiments.toml declares at the thesis scale, each finished,
with rows a reader can query."""

from pathlib import Path

import pytest

from tscl.dsl import load_jobs
from tscl.store import JobStore, connect, job_dirs

ROOT = Path(__file__).resolve().parent.parent
PUBLISHED = ROOT / "results" / "published"


@pytest.mark.skipif(not job_dirs(PUBLISHED), reason="no published results in this checkout")
def test_published_jobs_are_the_declared_thesis_jobs_and_finished():
    declared = {job.job_id: job for job in load_jobs(ROOT / "experiments.toml", "thesis")}
    folders = job_dirs(PUBLISHED)
    for folder in folders:
        assert folder.name in declared, f"{folder.name} is not a thesis-scale job of the file"
        row = JobStore(PUBLISHED, folder.name).job_row()
        assert row["status"] == "done" and row["scale"] == "thesis"
        assert not (folder / "checkpoint.pt").exists() and not (folder / "log.txt").exists()
    db = connect(PUBLISHED)
    counts = dict(db.execute("SELECT job_id, count(*) FROM final GROUP BY job_id").fetchall())
    for folder in folders:
        spec = declared[folder.name].spec
        assert counts[folder.name] == 18 * spec.final_eval_seeds  # every task, every seed
    size = sum(f.stat().st_size for f in PUBLISHED.rglob("*") if f.is_file())
    assert size < 20 * 2**20  # rows only: the repository stays small


@pytest.mark.skipif(not job_dirs(PUBLISHED), reason="no published results in this checkout")
def test_docs_results_is_what_the_script_makes_of_the_published_store():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "results_doc", ROOT / "scripts" / "results_doc.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert (ROOT / "docs" / "results.md").read_text() == module.page(PUBLISHED.resolve())
