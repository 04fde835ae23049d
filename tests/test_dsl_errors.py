"""A corpus of malformed experiment files (tests/dsl_errors/*.toml): each states, in its first
line, the message it must produce (`# expect: ...`, located by file, line and key)."""

from pathlib import Path

import pytest

from tscl.experiments.parser import Document, expand
from tscl.foundation.errors import DSLError

CORPUS = sorted((Path(__file__).parent / "dsl_errors").glob("*.toml"))


def test_the_corpus_is_large_enough():
    assert len(CORPUS) >= 15


@pytest.mark.parametrize("path", CORPUS, ids=lambda p: p.stem)
def test_malformed_file_gives_its_message(path):
    expected = path.read_text().splitlines()[0].removeprefix("# expect: ")
    with pytest.raises(DSLError) as caught:
        expand(Document.load(path), "smoke" if "[scale.smoke]" in path.read_text() else None)
    message = str(caught.value)
    assert message.startswith(str(path)), message
    assert expected in message, message


@pytest.mark.parametrize("name", ["missing.toml", "a_folder"])
def test_a_file_that_cannot_be_read_is_a_dsl_error_naming_it(tmp_path, name):
    (tmp_path / "a_folder").mkdir()
    with pytest.raises(DSLError, match="cannot read") as caught:
        Document.load(tmp_path / name)
    assert str(caught.value).startswith(str(tmp_path / name))
