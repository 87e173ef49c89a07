"""``iblkit composite --shoot DIR`` on the scene-only shoots, through the command line as a user runs it.

A scene-only shoot has ``scene.json`` and no ``shoot.json`` (the light is given, not recovered).
The command's up-front shoot check must let it through, and still refuse a folder with neither.
"""
from __future__ import annotations

import pytest

from iblkit.cli import main


class _Reached(Exception):
    pass


@pytest.mark.parametrize("shoot", ["ilf-dev", "fiatlux-dev"])
def test_composite_command_takes_a_scene_only_shoot(shared_data, tmp_path, monkeypatch, shoot):
    # the API composites these shoots in tests/ilf and tests/fiatlux; here: the command's own
    # up-front checks must hand the folder on to it
    import iblkit.composite
    folder = shared_data / "synthetic" / shoot
    seen = {}

    def fake(path, out_dir=None, **kwargs):
        seen["path"] = path
        raise _Reached

    monkeypatch.setattr(iblkit.composite, "composite_shoot", fake)
    with pytest.raises(_Reached):
        main(["composite", "--shoot", str(folder), "--out", str(tmp_path / "out"), "--spp", "4", "--quiet"])
    assert str(seen["path"]) == str(folder)


def test_composite_command_refuses_a_folder_with_neither_file(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    rc = main(["composite", "--shoot", str(tmp_path / "empty"), "--out", str(tmp_path / "out")])
    assert rc != 0
    err = capsys.readouterr().err
    assert "no shoot.json and no scene.json" in err and "empty" in err
    assert not (tmp_path / "out").exists()
