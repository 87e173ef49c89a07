"""``iblkit export``: the summary it prints and its errors (no traceback, exit 2)."""
import json

from iblkit.cli import main


def test_export_cli_json(run_dir, tmp_path, capsys):
    out = tmp_path / "sub" / "rig.usdc"
    assert main(["export", str(run_dir), "--usd", str(out), "--json", "--lights", str(run_dir / "lights" / "lights.json")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["usd"] == str(out) and out.is_file()
    assert set(doc["rigs"]) == {"sun_and_dome", "lights"}
    assert doc["rigs"]["sun_and_dome"] == ["/World/Lights/Sun", "/World/Lights/Environment"]
    assert len(doc["rigs"]["lights"]) == 8 and doc["camera"] == "/World/PlateCamera"
    assert all((tmp_path / "sub" / n).is_file() for n in ("rig_environment.exr", "rig_albedo.exr"))
    assert not [p for p in (tmp_path / "sub").iterdir() if p.name.startswith(".")]  # atomic: no temp files left


def test_export_cli_errors(run_dir, tmp_path, capsys):
    assert main(["export", str(run_dir), "--usd", str(tmp_path / "light.txt")]) == 2
    assert ".usda" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "nowhere"), "--usd", str(tmp_path / "l.usda")]) == 2
    assert "not a folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["export", str(tmp_path / "empty"), "--usd", str(tmp_path / "l.usda")]) == 2
    assert "no light to export" in capsys.readouterr().err
    assert not (tmp_path / "l.usda").exists()


def test_export_rotation_turns_every_light(run_dir, tmp_path):
    import math

    import numpy as np
    from pxr import Usd, UsdGeom
    from iblkit.export import export_usd
    out = tmp_path / "turned.usda"
    export_usd(run_dir, out, rotation=90.0)
    st = Usd.Stage.Open(str(out))
    sun = json.loads((run_dir / "sun" / "sun.json").read_text())
    m = np.array(UsdGeom.Xformable(st.GetPrimAtPath("/World/Lights/Sun")).ComputeLocalToWorldTransform(
        Usd.TimeCode.Default()), float).T
    d = np.asarray(sun["direction"])
    # a yaw of +90° about +Y (right-handed): −Z swings to −X, so (x, y, z) → (z, y, −x)
    want = np.array([d[2], d[1], -d[0]])
    assert math.degrees(math.acos(np.clip(m[:3, 2] @ want, -1, 1))) < 1e-4
    dome = np.array(UsdGeom.Xformable(st.GetPrimAtPath("/World/Lights/Environment")).ComputeLocalToWorldTransform(
        Usd.TimeCode.Default()), float).T
    np.testing.assert_allclose(dome[:3, :3] @ d, want, atol=1e-9)
