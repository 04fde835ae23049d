"""Results on object storage (`--results s3://BUCKET/PREFIX`, docs/cluster.md) against a real
S3-compatible server: moto's server mode, started on 127.0.0.1 for this module (a separate
process speaking S3's HTTP API, the conditional puts included), never a mock of the client.

The local store's promises, on a bucket: the rows of a folder's run, a killed worker or a
killed run resumed to the same rows, two drivers running each job once, a kill before any of a
job's write requests, and Ray workers with no shared folder. Skipped, with the reason, where
moto or boto3 is not installed (`make test` installs both)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from helpers import (
    FAULT_VARIABLE,
    all_rows,
    patience,
    straight_run,
    tscl,
    tscl_background,
    wait_for,
    write_grid,
)

pytest.importorskip("boto3", reason="object storage needs boto3 (make test installs it)")
pytest.importorskip("moto", reason="the S3 server of these tests is moto's (make test installs it)")

from tscl.remote import lease as leases
from tscl.remote.bucket import Bucket
from tscl.remote.location import readable
from tscl.remote.sync import JobMirror, pull_rows

pytestmark = [pytest.mark.timeout(600), pytest.mark.xdist_group("object-storage")]


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture(scope="module", autouse=True)
def s3_server(tmp_path_factory):
    """moto's S3 server in its own process, and the environment every client here and every
    `tscl` these tests start reads: its endpoint, dummy credentials, a scratch and a cache
    folder of this module's own."""
    port = _free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    folder = tmp_path_factory.mktemp("s3")
    variables = {
        "AWS_ENDPOINT_URL": f"http://127.0.0.1:{port}",
        "AWS_ACCESS_KEY_ID": "testing",
        "AWS_SECRET_ACCESS_KEY": "testing",
        "AWS_DEFAULT_REGION": "us-east-1",
        "TSCL_SCRATCH": str(folder / "scratch"),
        "TSCL_CACHE": str(folder / "cache"),
    }
    saved = {k: os.environ.get(k) for k in variables}
    os.environ.update(variables)

    def answers() -> bool:
        with socket.socket() as probe:
            return probe.connect_ex(("127.0.0.1", port)) == 0

    wait_for(answers, 60, "moto's server to listen")
    yield variables
    server.terminate()
    server.wait(30)
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


def new_bucket() -> str:
    """A bucket of its own for a test, and its URL with a prefix."""
    import boto3

    name = f"tscl-{uuid.uuid4().hex[:12]}"
    boto3.client("s3").create_bucket(Bucket=name)
    return f"s3://{name}/results"


def objects(url: str) -> list[str]:
    bucket = Bucket(url)
    return sorted(bucket.listing(""))


# -- leases and the row's fencing, in process (seconds)


def test_a_lease_has_one_holder_until_it_expires_and_a_taken_over_holder_knows_it():
    bucket = Bucket(new_bucket())
    first = leases.acquire(bucket, "job1", "first", ttl_s=1.0)
    assert first is not None
    assert leases.acquire(bucket, "job1", "second", ttl_s=1.0) is None  # held
    assert leases.is_held(bucket, "job1")
    assert first.renew()  # the holder renews while it holds it
    time.sleep(2.5)  # past the ttl by the server's clock (Last-Modified has 1 s resolution)
    assert not leases.is_held(bucket, "job1")
    second = leases.acquire(bucket, "job1", "second", ttl_s=1.0)
    assert second is not None and leases.holder(bucket, "job1") == "second"
    assert not first.renew() and first.lost.is_set()  # the stalled holder learns it lost
    with pytest.raises(leases.LeaseLost):
        first.check()
    first.release()  # not its own any more: the new holder's lease stays
    assert leases.holder(bucket, "job1") == "second"
    second.release()
    assert leases.holder(bucket, "job1") is None
    assert leases.acquire(bucket, "job1", "third", ttl_s=1.0) is not None  # free again


def test_a_writer_whose_job_row_another_wrote_cannot_overwrite_it(tmp_path):
    """The job row is put on the ETag its writer last saw: after another process wrote it (it
    took the job over), the old writer's next upload is refused before it changes anything."""
    bucket = Bucket(new_bucket())
    mine = JobMirror(bucket, "job1", tmp_path / "mine")
    mine.pull()
    (mine.job_dir / "job.parquet").write_bytes(b"mine, step 1")
    mine.push()
    theirs = JobMirror(bucket, "job1", tmp_path / "theirs")
    theirs.pull()
    (theirs.job_dir / "job.parquet").write_bytes(b"theirs, step 1 again")
    theirs.push()
    (mine.job_dir / "job.parquet").write_bytes(b"mine, step 2")
    with pytest.raises(leases.LeaseLost):
        mine.push()
    assert bucket.get("jobs/job1/job.parquet").data == b"theirs, step 1 again"


def test_a_push_deletes_what_the_job_deleted_and_uploads_only_what_changed(tmp_path):
    bucket = Bucket(new_bucket())
    mirror = JobMirror(bucket, "job1", tmp_path / "job1")
    mirror.pull()
    for name in ("parts/steps/0000000.parquet", "checkpoint.pt", "job.parquet"):
        (mirror.job_dir / name).parent.mkdir(parents=True, exist_ok=True)
        (mirror.job_dir / name).write_bytes(name.encode())
    (mirror.job_dir / "lock").write_bytes(b"")  # the local flock's file: never uploaded
    (mirror.job_dir / ".checkpoint.pt.123.tmp").write_bytes(b"half")  # being written: never
    mirror.push()
    assert objects(bucket.url) == [
        "jobs/job1/checkpoint.pt", "jobs/job1/job.parquet", "jobs/job1/parts/steps/0000000.parquet"
    ]  # fmt: skip
    puts = []
    original = bucket.put
    bucket.put = lambda key, data, **kw: puts.append(key) or original(key, data, **kw)
    (mirror.job_dir / "parts/steps/0000000.parquet").unlink()
    (mirror.job_dir / "steps.parquet").write_bytes(b"compacted")
    mirror.push()
    assert puts == ["jobs/job1/steps.parquet"]
    assert objects(bucket.url) == [
        "jobs/job1/checkpoint.pt",
        "jobs/job1/job.parquet",
        "jobs/job1/steps.parquet",
    ]


def test_readers_download_only_what_changed_and_see_deletions(tmp_path):
    """The cache is refreshed by ETag: a second read downloads nothing, a rewritten file is
    fetched again, a deleted one leaves the cache."""
    bucket = Bucket(new_bucket())
    for key in ("jobs/a/steps.parquet", "jobs/a/spec.json", "jobs/a/checkpoint.pt"):
        bucket.put(key, key.encode())
    gets = []
    original = bucket.get
    bucket.get = lambda key: gets.append(key) or original(key)
    cache = pull_rows(bucket)
    assert sorted(gets) == ["jobs/a/spec.json", "jobs/a/steps.parquet"]  # no checkpoint
    gets.clear()
    pull_rows(bucket)
    assert gets == []
    bucket.put("jobs/a/spec.json", b"rewritten")
    bucket.delete("jobs/a/steps.parquet")
    pull_rows(bucket)
    assert gets == ["jobs/a/spec.json"]
    assert (cache / "jobs/a/spec.json").read_bytes() == b"rewritten"
    assert not (cache / "jobs/a/steps.parquet").exists()


def test_a_job_whose_lease_another_took_stops_writing_and_says_busy(tmp_path, monkeypatch):
    """A worker that stalled past its lease while another process took the job over: at its
    next commit point the renewal is refused, so it uploads nothing more, and answers BUSY (the
    run then waits for the job's holder) instead of failing or crashing."""
    from tscl.experiments.parser import load_jobs
    from tscl.job.runner import BUSY
    from tscl.remote.location import run_job_at

    (job,) = load_jobs(write_grid(tmp_path, steps=3), "tiny")[:1]
    url = new_bucket()
    bucket = Bucket(url)
    checks = []

    def taken_after_the_first_step(lease):
        checks.append(1)
        if len(checks) == 3:  # the start's row, step 0's row, then: taken over
            bucket.put(leases.lease_path(job.job_id), b'{"owner": "other", "ttl_s": 60}')
        real_check(lease)

    real_check = leases.Lease.check
    monkeypatch.setattr(leases.Lease, "check", taken_after_the_first_step)
    assert run_job_at(url, job.spec, job.experiments) == BUSY
    held = objects(url)
    assert leases.holder(bucket, job.job_id) == "other"  # not released by the stalled one
    assert f"jobs/{job.job_id}/parts/steps/0000000.parquet" in held
    assert f"jobs/{job.job_id}/parts/steps/0000001.parquet" not in held  # nothing after


def test_a_bucket_that_does_not_exist_is_one_line_and_exit_3(tmp_path):
    grid = write_grid(tmp_path, steps=1)
    url = f"s3://tscl-absent-{uuid.uuid4().hex[:8]}/results"
    answer = tscl("run", str(grid), "--scale", "tiny", "-r", url)
    assert answer.returncode == 3, answer.stderr
    assert "NoSuchBucket" in answer.stderr and "Traceback" not in answer.stderr
    assert "AWS_ENDPOINT_URL" in answer.stderr
    assert not list(Path(os.environ["TSCL_SCRATCH"]).rglob("*.parquet"))


# -- whole runs through `tscl` (slow: real jobs, tens of seconds)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The small grid with the PPO-teacher job, run straight into a folder."""
    return straight_run(tmp_path_factory.mktemp("folder"), steps=2, ppo=True)


def bucket_rows(url: str) -> dict:
    return all_rows(readable(url))


@pytest.mark.slow
def test_two_drivers_on_one_bucket_give_a_folders_rows_running_each_job_once(reference, tmp_path):
    """Two `tscl run` on one bucket at once: every job ran once (one start in its log, no
    resume), the rows are the folder's, and the bucket holds rows only (no lease, part or
    checkpoint); plan, query and a third run read it as they read a folder."""
    grid, rows = reference
    url = new_bucket()
    runs = [
        tscl_background("run", str(grid), "--scale", "tiny", "-r", url, "--jobs", "2",
                        log=tmp_path / f"run{i}.log")
        for i in range(2)
    ]  # fmt: skip
    for i, run in enumerate(runs):
        assert run.wait(300 * patience()) == 0, (tmp_path / f"run{i}.log").read_text()
    assert bucket_rows(url) == rows
    for job_dir in (readable(url) / "jobs").iterdir():
        log = Bucket(url).get(f"jobs/{job_dir.name}/log.txt").data.decode()
        assert log.count("starting job") == 1 and "resuming" not in log, log
    resume_only = ("checkpoint.pt", "pca.npz")
    held = objects(url)
    assert not [k for k in held if k.startswith("leases/") or "/parts/" in k
                or k.endswith(resume_only)], held  # fmt: skip
    plan = tscl("plan", str(grid), "--scale", "tiny", "-r", url, "--format", "json")
    assert json.loads(plan.stdout)["counts"]["done"] == 3
    sql = "SELECT job_id, step, task, mean_return FROM evals ORDER BY ALL"
    here = tscl("query", sql, "-r", str(grid.parent / "results"), "--format", "csv")
    there = tscl("query", sql, "-r", url, "--format", "csv")
    assert there.returncode == 0 and there.stdout == here.stdout
    again = tscl("run", str(grid), "--scale", "tiny", "-r", url)
    assert again.returncode == 0 and "nothing to run" in again.stderr
    # what a worker stopped after its done row leaves (its last deletions): prune removes it
    job_id = next(iter(readable(url).joinpath("jobs").iterdir())).name
    leftovers = [f"jobs/{job_id}/checkpoint.pt", f"jobs/{job_id}/parts/steps/0000000.parquet"]
    for key in leftovers:
        Bucket(url).put(key, b"left behind")
    pruned = tscl("prune", "-r", url)
    assert pruned.returncode == 0 and "pruned 1 finished jobs" in pruned.stderr, pruned.stderr
    assert not set(leftovers) & set(objects(url)) and bucket_rows(url) == rows


@pytest.mark.slow
def test_a_killed_worker_and_a_killed_run_resume_from_the_bucket_to_the_same_rows(
    reference, tmp_path
):
    """A worker SIGKILLed after a step's rows were uploaded: the run records its death (taking
    the dead worker's lease at once), the next run resumes. Then the run and its worker killed
    together: their lease stays until its ttl, the next run waits for it and takes over."""
    grid, rows = reference
    url = new_bucket()
    once = tmp_path / "fired"
    killed = tscl(
        "run", str(grid), "--scale", "tiny", "-r", url, "--jobs", "1",
        env={FAULT_VARIABLE: f"at=parts step=1 kill=worker once={once}"},
    )  # fmt: skip
    assert killed.returncode == 1 and once.exists(), killed.stderr
    assert not [k for k in objects(url) if k.startswith("leases/")]
    resumed = tscl("run", str(grid), "--scale", "tiny", "-r", url, "--jobs", "2")
    assert resumed.returncode == 0, resumed.stderr
    assert bucket_rows(url) == rows

    url = new_bucket()
    short = {"TSCL_LEASE_S": "3"}
    killed = tscl(
        "run", str(grid), "--scale", "tiny", "-r", url, "--jobs", "1",
        env={FAULT_VARIABLE: "at=checkpoint step=1 kill=run", **short},
    )  # fmt: skip
    assert killed.returncode != 0
    assert [k for k in objects(url) if k.startswith("leases/")]  # the dead worker's
    resumed = tscl("run", str(grid), "--scale", "tiny", "-r", url, "--jobs", "2", env=short)
    assert resumed.returncode == 0, resumed.stderr
    assert bucket_rows(url) == rows


@pytest.mark.slow
def test_a_kill_before_every_write_request_of_a_job_resumes_to_the_same_rows(tmp_path):
    """tests/bucket_crash_sweep.py: a single-task job killed right before each of its write
    requests to the bucket (its lease, each step's parts, checkpoint and row, its tables, the
    done row, the deletions after it), its death recorded, resumed: every point gives the
    folder's rows and final model."""
    grid = write_grid(tmp_path, steps=2).read_text()
    single = tmp_path / "single.toml"
    single.write_text(grid.replace('task = ["Empty-5x5", "DoorKey-5x5"]', 'task = "Empty-5x5"'))
    sweep = subprocess.run(
        [sys.executable, str(Path(__file__).parent / "bucket_crash_sweep.py"), str(single), "tiny"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert sweep.returncode == 0, sweep.stderr[-3000:]
    report = json.loads(sweep.stdout)
    requests = report["requests"]
    kinds = {line.split()[2] + " " + line.split()[3].rsplit("/", 1)[-1] for line in requests}
    assert {"put job.parquet", "put checkpoint.pt", "delete checkpoint.pt"} <= kinds
    assert len(report["points"]) == len(requests) > 20
    wrong = [(p, requests[p["n"] - 1]) for p in report["points"] if not p["identical"]]
    assert not wrong, wrong


@pytest.mark.slow
def test_ray_workers_with_no_shared_folder_one_of_them_killed_give_the_local_rows(
    reference, tmp_path
):
    """Each Ray task works in a scratch folder of its own process (TSCL_SCRATCH/<host>-<pid>),
    removed when its job ends; the driver reads the bucket only. One worker is SIGKILLed after
    a step's upload: Ray retries its task, which finds the dead worker's lease held and says
    so; the driver waits for the lease to expire and runs the job again, from its last
    uploaded checkpoint."""
    pytest.importorskip("ray")
    grid, rows = reference
    url = new_bucket()
    once = tmp_path / "fired"
    fault = {FAULT_VARIABLE: f"at=parts step=1 kill=worker once={once}", "TSCL_LEASE_S": "3"}
    done = tscl("run", str(grid), "--scale", "tiny", "-r", url, "--executor", "ray", "--jobs", "2",
                cwd=tmp_path, env=fault)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert once.exists()
    assert bucket_rows(url) == rows
    assert not [p for p in Path(os.environ["TSCL_SCRATCH"]).rglob("*.parquet")
                if url.split("/")[2] in str(p)]  # every job's scratch copy is gone  # fmt: skip
