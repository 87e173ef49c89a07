"""A tiny scene (the demo's sphere on a ground, lit by the demo's probe) and a real LocalCluster."""
from __future__ import annotations

import json
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def tiny_scene(tmp_path_factory) -> Path:
    from iblkit.demo.synthetic import make_local_scene, make_shoot
    from iblkit.io import write_image
    from iblkit.probe import resample
    from iblkit.io import read_image
    root = tmp_path_factory.mktemp("batch")
    shoot = make_shoot(root / "shoot", probe_size=64, gray_size=32, seed=2)
    make_local_scene(shoot, width=32, height=18, spp=4, seed=2)
    env = resample(read_image(shoot / "probe_float.exr"), "mirrorball", "latlong", 32)
    write_image(root / "env.exr", env)
    scene = {"camera": {"position": [0, 1.1, 3.4], "look_at": [0, 0.3, 0], "up": [0, 1, 0], "vfov_deg": 40,
                        "width": 32, "height": 18},
             "environment": {"file": "env.exr", "mapping": "iblkit"},
             "objects": [{"name": "ball", "mesh": "shoot/objects/diffuse_sphere.obj",
                          "material": {"type": "diffuse", "reflectance": 0.8}}],
             "ground_plane": {"point": [0, 0, 0], "normal": [0, 1, 0], "size": 20}}
    (root / "scene.json").write_text(json.dumps(scene))
    return root / "scene.json"


@pytest.fixture(scope="module")
def cluster_client():
    """The local cluster a batch starts: here 2 CPU process workers (nannies restart a killed one)."""
    from distributed import Client
    from iblkit.batch.cluster import local_workers, start_local_cluster
    cluster = start_local_cluster(local_workers(2, "none"), silence_logs=50)
    client = Client(cluster)
    yield client
    client.close()
    cluster.close()
