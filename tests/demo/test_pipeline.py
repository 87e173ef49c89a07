"""`iblkit demo` end to end, on a small synthetic shoot (the real demo is larger)."""
import json

import numpy as np

from iblkit.cli import main
from iblkit.demo.synthetic import make_local_scene, make_shoot
from iblkit.io import read_image


def test_demo_on_small_shoot(tmp_path, capsys):
    shoot = make_shoot(tmp_path / "shoot", probe_size=128, gray_size=64, seed=1)
    make_local_scene(shoot, width=96, height=54, spp=16, seed=1)
    out = tmp_path / "out"
    assert main(["demo", "--shoot", str(shoot), "--out", str(out), "--spp", "16", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    truth = json.loads((shoot / "truth.json").read_text())
    # the recovered sun against the synthetic truth (coarse: small probe, tiny gray sphere)
    assert summary["sun"]["found"]
    d = np.asarray(summary["sun"]["direction"])
    assert np.degrees(np.arccos(np.clip(d @ truth["sun_direction"], -1, 1))) < 0.5
    assert np.allclose(summary["sun"]["radiance"], truth["sun_radiance_dn"], rtol=0.05)
    for name in ["probe.exr", "never_recorded.png", "probe_latlong.exr", "probe.png", "sun/sun.json",
                 "sun/sun.rad", "composite/composite.exr", "composite/composite.png"]:
        assert (out / name).is_file(), name
    comp = read_image(out / "composite" / "composite.exr")
    assert comp.shape == (54, 96, 3) and np.isfinite(comp).all()
