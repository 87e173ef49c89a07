"""Albedo recovery with interreflection among local surfaces, and the chapter's iterations.

A corner (ground + wall, both ``albedo`` surfaces) is rendered forward with known reflectances
(ground 0.3, wall 0.7) under sun-dev's light: that render is the plate. Recovering the albedo from
it with the 50 % gray stand-in misjudges the light the wall throws onto the ground (0.5 instead of
0.7) and the ground throws onto the wall; the iterations (re-render with the last albedo) remove
that bias. The reference is the known input reflectance, not another render of ours.
"""
from __future__ import annotations

import numpy as np
import pytest

from _fixtures import truth_lighting


@pytest.fixture(scope="module")
def corner(shared_data):
    shoot = shared_data / "synthetic" / "sun-dev"
    if not shoot.is_dir():
        pytest.skip("sun-dev shoot not found")
    from iblkit.composite import Camera, CompositeScene, parse_local_surface
    from iblkit.render import render
    light = truth_lighting(shoot)
    # the sun low behind the camera lights the wall; the wall faces +Z
    light.sun = {**light.sun, "direction": [0.3, 0.35, 0.887]}
    cam = Camera((0.0, 1.0, 3.0), (0.0, 0.6, -2.0), (0.0, 1.0, 0.0), 50.0, 64, 36)
    gray = {"file": light.environment_grid()[0], "mapping": "mitsuba", "strength": 1.0, "rotation_deg": 0.0}
    plate_scene = {"camera": cam.to_dict(), "environment": gray, "sun": light.sun,
                   "objects": [
                       {"name": "ground", "rectangle": {"center": [0, 0, 0], "normal": [0, 1, 0], "size": [40, 40]},
                        "material": {"type": "diffuse", "reflectance": [0.3, 0.3, 0.3]}},
                       {"name": "wall", "rectangle": {"center": [0, 1.5, -2.0], "normal": [0, 0, 1], "size": [6, 3]},
                        "material": {"type": "diffuse", "reflectance": [0.7, 0.7, 0.7]}}],
                   "render": {"max_depth": 8}}
    plate = render(plate_scene, spp=1024, seed=11, aovs=()).image
    local = [parse_local_surface({"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "radius": 20.0}, "g"),
             parse_local_surface({"type": "polygon", "name": "wall",
                                  "vertices": [[-3, 0, -2], [3, 0, -2], [3, 3, -2], [-3, 3, -2]]}, "w")]
    return CompositeScene(plate=plate, camera=cam, local=local, objects=[], lighting=light, max_depth=8)


def test_iterations_remove_the_stand_in_bias(corner):
    from iblkit.composite import build_local_meshes, recover_albedo
    meshes = build_local_meshes(corner.camera, corner.local, [], None)
    wall_px = meshes[1].pixel_cover
    ground_px = meshes[0].pixel_cover
    # the ground within ~0.5 m of the wall gets the most light from it
    near = ground_px.copy()
    near[: int(0.75 * near.shape[0])] &= True
    res = {}
    for k in (0, 2):
        a, E, cov = recover_albedo(corner.plate, corner.camera, meshes, corner.lighting, spp=256, seed=3,
                                   max_depth=8, iterations=k)
        res[k] = (np.median(a[ground_px].mean(-1)), np.median(a[wall_px].mean(-1)))
    print(f"\ncorner, ground 0.3 / wall 0.7: recovered (median) after 0 iterations {np.round(res[0], 4)}, "
          f"after 2 iterations {np.round(res[2], 4)}")
    err0 = max(abs(res[0][0] / 0.3 - 1), abs(res[0][1] / 0.7 - 1))
    err2 = max(abs(res[2][0] / 0.3 - 1), abs(res[2][1] / 0.7 - 1))
    assert err2 < 0.01
    assert err2 < err0
