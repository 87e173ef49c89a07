"""Albedo recovery with interreflection among local surfaces, and the chapter's iterations.

A corner (a ground and a wall rectangle, both ``albedo`` surfaces, wholly in view) is rendered
forward with known reflectances (ground 0.3, wall 0.7) under a sky + sun: that render is the plate. Recovering the albedo from
it with the 50 % gray stand-in misjudges the light the wall throws onto the ground (0.5 instead of
0.7) and the ground throws onto the wall; the iterations (re-render with the last albedo) remove
that bias. The reference is the known input reflectance, not another render of ours.
"""
from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def corner():
    from iblkit.composite import Camera, CompositeScene, Lighting, parse_local_surface
    from iblkit.render import render
    # a sky of uniform radiance above the horizon, black below (nothing outside the modelled corner
    # reflects light), and a sun that lights the wall (facing +Z)
    env = np.zeros((64, 128, 3), np.float32)
    env[:32] = (2.0e5, 2.2e5, 2.6e5)
    sun = {"direction": [0.3, 0.35, 0.887], "diameter_deg": 0.53, "radiance": [5e10, 4.8e10, 4.4e10]}
    light = Lighting(probe=env, mapping="iblkit", sun=sun)
    cam = Camera((0.0, 2.5, 5.0), (0.0, 0.8, -0.5), (0.0, 1.0, 0.0), 60.0, 64, 36)
    ground = [[-3, 0, 2], [3, 0, 2], [3, 0, -2], [-3, 0, -2]]
    wall = [[-3, 0, -2], [3, 0, -2], [3, 3, -2], [-3, 3, -2]]
    plate_scene = {"camera": cam.to_dict(), "environment": {"file": env, "mapping": "iblkit"}, "sun": sun,
                   "objects": [{"name": "ground", "polygon": ground,
                                "material": {"type": "diffuse", "reflectance": [0.3, 0.3, 0.3]}},
                               {"name": "wall", "polygon": wall,
                                "material": {"type": "diffuse", "reflectance": [0.7, 0.7, 0.7]}}],
                   "render": {"max_depth": 8}}
    plate = render(plate_scene, spp=1024, seed=11, aovs=()).image
    local = [parse_local_surface({"type": "polygon", "name": "ground", "vertices": ground}, "g"),
             parse_local_surface({"type": "polygon", "name": "wall", "vertices": wall}, "w")]
    return CompositeScene(plate=plate, camera=cam, local=local, objects=[], lighting=light, max_depth=8)


def test_iterations_remove_the_stand_in_bias(corner):
    from iblkit.composite import RenderSettings, build_local_meshes, recover_albedo
    meshes = build_local_meshes(corner.camera, corner.local, [], None)
    wall_px = meshes[1].pixel_cover
    ground_px = meshes[0].pixel_cover
    res = {}
    for k in (0, 2):
        a, E, cov = recover_albedo(corner.plate, corner.camera, meshes, corner.lighting,
                                   RenderSettings(spp=256, seed=3, max_depth=8), iterations=k)
        res[k] = (np.median(a[ground_px].mean(-1)), np.median(a[wall_px].mean(-1)))
    print(f"\ncorner, ground 0.3 / wall 0.7: recovered (median) after 0 iterations {np.round(res[0], 4)}, "
          f"after 2 iterations {np.round(res[2], 4)}")
    err0 = max(abs(res[0][0] / 0.3 - 1), abs(res[0][1] / 0.7 - 1))
    err2 = max(abs(res[2][0] / 0.3 - 1), abs(res[2][1] / 0.7 - 1))
    assert err2 < 0.01
    assert err2 < err0
