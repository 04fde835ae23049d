"""Process counts follow the CPUs this process may use (tscl/foundation/cpus.py): its affinity mask and
its cgroup's CPU quota, not the host's CPU count. The cgroup trees here are written by the
tests (v2's cpu.max and v1's cfs files, at the process's cgroup and above it)."""

from pathlib import Path

import pytest

from tscl.executors import local
from tscl.experiments.spec import JobSpec, PlannedJob, Resources
from tscl.foundation import cpus


def cgroup_v2(tmp_path: Path, limits: dict[str, str]) -> tuple[Path, Path]:
    """A v2 hierarchy with the process in /pod/worker; `limits`: folder -> cpu.max."""
    mount = tmp_path / "cgroup"
    (mount / "pod" / "worker").mkdir(parents=True)
    for folder, text in limits.items():
        (mount / folder / "cpu.max").write_text(text + "\n")
    membership = tmp_path / "self-cgroup"
    membership.write_text("0::/pod/worker\n")
    return mount, membership


def test_a_v2_quota_is_the_smallest_on_the_way_up_to_the_root(tmp_path):
    mount, membership = cgroup_v2(
        tmp_path, {"pod/worker": "max 100000", "pod": "250000 100000", "": "max 100000"}
    )
    assert cpus.quota_cpus(mount, membership) == 2.5
    mount, membership = cgroup_v2(tmp_path / "b", {"pod/worker": "50000 100000", "pod": "max"})
    assert cpus.quota_cpus(mount, membership) == 0.5


def test_no_quota_anywhere_is_none(tmp_path):
    mount, membership = cgroup_v2(tmp_path, {"pod/worker": "max 100000"})
    assert cpus.quota_cpus(mount, membership) is None
    assert cpus.quota_cpus(tmp_path / "absent", tmp_path / "absent-file") is None


def test_a_v1_quota_is_read_from_the_cpu_controller(tmp_path):
    mount = tmp_path / "cgroup"
    group = mount / "cpu,cpuacct" / "docker" / "abc"
    group.mkdir(parents=True)
    (group / "cpu.cfs_quota_us").write_text("300000\n")
    (group / "cpu.cfs_period_us").write_text("100000\n")
    (mount / "cpu,cpuacct" / "cpu.cfs_quota_us").write_text("-1\n")
    (mount / "cpu,cpuacct" / "cpu.cfs_period_us").write_text("100000\n")
    membership = tmp_path / "self-cgroup"
    membership.write_text("4:memory:/docker/abc\n3:cpu,cpuacct:/docker/abc\n0::/\n")
    assert cpus.quota_cpus(mount, membership) == 3.0


@pytest.mark.parametrize(
    ("affinity", "quota", "usable"),
    [(64, None, 64), (64, 4.0, 4), (64, 1.5, 2), (2, 8.0, 2), (1, None, 1), (64, 0.2, 1)],
)
def test_usable_cpus_is_the_affinity_within_the_quota(monkeypatch, affinity, quota, usable):
    monkeypatch.setattr(cpus.os, "sched_getaffinity", lambda pid: set(range(affinity)))
    monkeypatch.setattr(cpus, "quota_cpus", lambda: quota)
    assert cpus.usable_cpus() == usable


def test_a_pinned_process_starts_evaluation_processes_for_its_cpus_only(monkeypatch):
    """`taskset -c 0` on a 2-core host: one evaluation process, not two (the issue's case), and
    a 4-CPU quota on a 64-core host: at most 4."""
    job = PlannedJob(("a",), JobSpec(), Resources())
    monkeypatch.setattr(cpus.os, "sched_getaffinity", lambda pid: {0})
    monkeypatch.setattr(cpus.os, "cpu_count", lambda: 2)
    monkeypatch.setattr(cpus, "quota_cpus", lambda: None)
    monkeypatch.setattr(local, "usable_cpus", cpus.usable_cpus)
    assert local.eval_processes(job, workers=1) == 1
    monkeypatch.setattr(cpus.os, "sched_getaffinity", lambda pid: set(range(64)))
    monkeypatch.setattr(cpus, "quota_cpus", lambda: 4.0)
    assert local.eval_processes(job, workers=1) == 4


def test_the_jobs_option_defaults_to_the_usable_cpus():
    """`tscl run --help` shows where --jobs' default comes from, and the default is the count
    tscl/foundation/cpus.py gives (read when the command line is built)."""
    import inspect

    from tscl.cli import run_command

    default = inspect.signature(run_command.run).parameters["jobs"].default
    assert default == cpus.usable_cpus()
