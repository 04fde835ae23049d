"""scripts/maintenance/seam_audit.py's planted bugs still have somewhere to go: each bug's text
is in its file exactly once and its test files exist, so that a refactor that moves the code
does not leave the audit planting nothing (it stops at such a bug; this says so before)."""

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _audit():
    path = ROOT / "scripts" / "maintenance" / "seam_audit.py"
    spec = importlib.util.spec_from_file_location("seam_audit", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["seam_audit"] = module  # the dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_every_planted_bug_finds_its_text_once_and_its_tests():
    bugs = _audit().BUGS
    assert len(bugs) >= 23
    for bug in bugs:
        text = (ROOT / bug.path).read_text()
        assert text.count(bug.old) == 1, (
            f"{bug.what}: {bug.old!r} is in {bug.path} {text.count(bug.old)} times"
        )
        assert bug.new != bug.old
        missing = [t for t in bug.tests if not (ROOT / t).exists()]
        assert not missing, f"{bug.what}: no such test file {missing}"
