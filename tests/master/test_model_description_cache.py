"""A model description is parsed once per FMU archive and process (cosim/model_description.py).

A run reads each FMU's description several times (scenario checks, the state probe's instance,
the run's instance); the bridge's is ~0.3 MB of XML. The cache must never serve a stale
description: an archive rewritten in place, even with the same size and modification time, is
parsed again (its modelDescription.xml's CRC-32 differs), and a failed read is not cached.
"""

from __future__ import annotations

import os

import fmpy
import pytest
from model_descriptions import fmi2_real, write_fmu

from cosim import model_description
from cosim.errors import FmuError
from cosim.model_description import ModelDescriptionView


@pytest.fixture
def parses(monkeypatch):
    """The paths fmpy parsed, with the cache emptied first."""
    monkeypatch.setattr(model_description, "_PARSED", {}, raising=False)
    seen = []
    original = fmpy.read_model_description

    def counted(path, *args, **kwargs):
        seen.append(path)
        return original(path, *args, **kwargs)

    monkeypatch.setattr(fmpy, "read_model_description", counted)
    return seen


def test_the_same_archive_is_parsed_once(tmp_path, parses):
    path = write_fmu(tmp_path, "Once", [fmi2_real("x", 0, "output"), fmi2_real("u", 1, "input")])
    first = ModelDescriptionView.read(path, "once", FmuError)
    again = ModelDescriptionView.read(tmp_path / ".." / tmp_path.name / path.name, "again", FmuError)
    assert len(parses) == 1
    assert set(again.variables) == set(first.variables) == {"x", "u"}
    assert again.path != first.path  # each view keeps the path it was given


def test_an_archive_rewritten_in_place_with_the_same_size_and_time_is_parsed_again(tmp_path, parses):
    path = write_fmu(tmp_path, "Edited", [fmi2_real("aaa", 0, "output")])
    (tmp_path / "other").mkdir()
    other = write_fmu(tmp_path / "other", "Edited", [fmi2_real("bbb", 0, "output")])
    stamp = os.stat(path)
    assert set(ModelDescriptionView.read(path, "before", FmuError).variables) == {"aaa"}
    with open(path, "r+b") as f:  # same inode, same size: only the content differs
        f.write(other.read_bytes())
    os.utime(path, ns=(stamp.st_atime_ns, stamp.st_mtime_ns))  # within the clock's resolution
    after = os.stat(path)
    assert (after.st_ino, after.st_size, after.st_mtime_ns) == (
        stamp.st_ino,
        stamp.st_size,
        stamp.st_mtime_ns,
    )
    assert set(ModelDescriptionView.read(path, "after", FmuError).variables) == {"bbb"}
    assert len(parses) == 2


def test_a_failed_read_is_not_cached(tmp_path, parses):
    path = tmp_path / "Broken.fmu"
    path.write_bytes(b"not a zip archive")
    for _ in range(2):
        with pytest.raises(FmuError, match="cannot read the model description"):
            ModelDescriptionView.read(path, "broken", FmuError)
    assert len(parses) == 2
    assert model_description._PARSED == {}
