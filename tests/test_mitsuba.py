"""The LLVM backend must be found by ``import iblkit`` alone, and render."""
import os

import numpy as np


def test_libllvm_found_and_llvm_render():
    import iblkit  # noqa: F401  (sets DRJIT_LIBLLVM_PATH)
    from iblkit._mitsuba import ensure_libllvm, mitsuba
    assert ensure_libllvm() is not None
    assert os.environ["DRJIT_LIBLLVM_PATH"]
    mi = mitsuba()
    assert mi.variant() in ("llvm_ad_rgb", "cuda_ad_rgb")
    scene = mi.load_dict({
        "type": "scene", "integrator": {"type": "path", "max_depth": 3},
        "sensor": {"type": "perspective", "fov": 30,
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 4], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": 16, "height": 16, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": 16}},
        "emitter": {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}},
        "sphere": {"type": "sphere", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 1.0}}},
    })
    img = np.array(mi.render(scene))
    # furnace: a white sphere in a white environment is white everywhere
    assert img.shape == (16, 16, 3)
    assert abs(img.mean() - 1.0) < 0.02
