"""Atomic outputs: one file, a set of files as one, clean-up on errors and on SIGTERM."""
from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.io import atomic_output, atomic_output_set, termination_as_interrupt, write_image, write_json
from iblkit.io.atomic import Terminated


def _listing(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_a_set_appears_only_at_its_end(tmp_path):
    a, b = tmp_path / "a.exr", tmp_path / "b.json"
    with atomic_output_set():
        write_image(a, np.ones((2, 2, 3), np.float32))
        write_json(b, {"x": 1})
        assert not a.exists() and not b.exists()  # finished, but waiting for the set
        assert len(list(tmp_path.iterdir())) == 2  # the two temporaries
    assert a.is_file() and b.is_file() and _listing(tmp_path) == ["a.exr", "b.json"]


@pytest.mark.parametrize("stop", [RuntimeError("boom"), KeyboardInterrupt()])
def test_an_error_leaves_nothing_and_keeps_the_old_files(tmp_path, stop):
    old = tmp_path / "a.json"
    old.write_text("old")
    out = tmp_path / "new" / "deeper"
    with pytest.raises(type(stop)):
        with atomic_output_set() as s:
            s.make_folder(out)
            write_json(old, {"new": True})
            write_json(out / "b.json", {"x": 1})
            raise stop
    assert old.read_text() == "old" and _listing(tmp_path) == ["a.json"]


def test_sigterm_inside_a_set_cleans_up(tmp_path):
    with pytest.raises(Terminated) as e:
        with termination_as_interrupt(), atomic_output_set() as s:
            s.make_folder(tmp_path / "out")
            write_json(tmp_path / "out" / "one.json", [1])
            with atomic_output(tmp_path / "out" / "two.bin") as tmp:
                tmp.write_bytes(b"half")
                os.kill(os.getpid(), signal.SIGTERM)
                for _ in range(1000):  # the handler runs between bytecodes
                    pass
    assert e.value.signum == signal.SIGTERM and _listing(tmp_path) == []


def test_handler_is_restored(tmp_path):
    before = signal.getsignal(signal.SIGTERM)
    with termination_as_interrupt():
        assert signal.getsignal(signal.SIGTERM) is not before
    assert signal.getsignal(signal.SIGTERM) is before


def test_immediate_set_rolls_back_and_restores(tmp_path):
    old = tmp_path / "a.json"
    old.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_output_set(defer=False):
            write_json(old, {"new": 1})
            assert "new" in old.read_text()  # placed at once: it can be read back
            write_json(tmp_path / "b.json", {"x": 1})
            raise RuntimeError("later step failed")
    assert old.read_text() == "old" and _listing(tmp_path) == ["a.json"]


def test_two_outputs_with_one_name_are_refused(tmp_path):
    with pytest.raises(IblkitError, match="same file name"):
        with atomic_output_set():
            write_json(tmp_path / "a.json", 1)
            write_json(tmp_path / "a.json", 2)
    assert _listing(tmp_path) == []


def test_a_file_in_the_way_is_a_message(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(IblkitError, match="file is in the way") as e:
        write_json(tmp_path / "file" / "a.json", 1)
    assert "file" in str(e.value)
    with pytest.raises(IblkitError, match="existing folder"):
        write_json(tmp_path, 1)


def test_sets_nest(tmp_path):
    with atomic_output_set() as outer:
        with atomic_output_set() as inner:
            write_json(tmp_path / "a.json", 1)
        assert inner is outer and not (tmp_path / "a.json").exists()
    assert (tmp_path / "a.json").exists()


def test_json_has_no_bare_nan(tmp_path):
    import json
    p = write_json(tmp_path / "a.json", {"x": float("nan"), "y": np.array([1.0, np.inf]), "z": np.float32("nan")})
    assert json.loads(p.read_text(), parse_constant=lambda c: pytest.fail(c)) == {"x": None, "y": [1.0, None],
                                                                                  "z": None}
