"""A sun.json (and extracted lights) live in the probe's frame: they turn with environment.rotation_deg."""
import json

import numpy as np
import pytest

from iblkit.render import render


def _scene(tmp_path, sun, rotation_deg):
    # a white plate facing −Z, seen from −Z; the only light is the sun
    return {
        "camera": {"position": [0, 0, -3], "look_at": [0, 0, 0], "up": [0, 1, 0], "vfov_deg": 10,
                   "width": 4, "height": 4},
        "environment": {"constant": [0.0, 0.0, 0.0], "rotation_deg": rotation_deg},
        "sun": sun,
        "objects": [{"rectangle": {"center": [0, 0, 0], "normal": [0, 0, -1], "size": [2, 2]},
                     "material": {"type": "diffuse", "reflectance": [1, 1, 1]}}],
        "render": {"spp": 16, "max_depth": 2, "seed": 0},
    }


@pytest.mark.parametrize("frame, lit", [("probe", True), ("world", False)])
def test_sun_json_turns_with_the_environment(tmp_path, frame, lit):
    E = 3.0
    doc = {"direction": [1.0, 0.0, 0.0], "diameter_deg": 0.53, "radiance": [E / 6.720407e-5] * 3}
    if frame == "world":
        doc["frame"] = "world"
    (tmp_path / "sun.json").write_text(json.dumps(doc))
    # yaw +90° turns +X (the probe's sun) to −Z in the world: straight onto the plate
    img = render(_scene(tmp_path, str(tmp_path / "sun.json"), 90.0), aovs=()).image
    if lit:
        assert np.allclose(img, E / np.pi, rtol=2e-3)
    else:
        assert img.max() < 0.01 * E / np.pi     # grazing: only the disk's rim peeks over the plate


def test_inline_sun_is_world_frame(tmp_path):
    sun = {"direction": [0.0, 0.0, -1.0], "diameter_deg": 0.53, "irradiance": [2.0, 2.0, 2.0]}
    img = render(_scene(tmp_path, sun, 90.0), aovs=()).image
    assert np.allclose(img, 2.0 / np.pi, rtol=2e-3)
