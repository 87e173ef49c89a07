"""``iblkit composite --shoot`` on ilf-dev as it is (a scene-only shoot lit by an ILF), downsampled."""
import numpy as np


def test_composite_on_ilf_dev_keeps_the_plate_where_the_field_gives_no_light(ilf_dev, tmp_path):
    from iblkit.composite import composite_shoot
    from iblkit.io import read_image
    res = composite_shoot(ilf_dev, tmp_path / "out", spp=16, downsample=4, figure=False, seed=1)
    assert (tmp_path / "out" / "composite.exr").is_file()
    n = res.stats["no_light_pixels"]
    assert n > 0                                      # the table outside both beams
    cover = res.coverage > 0
    dark = cover & ~(res.irradiance.max(axis=-1) > 0) & (res.object_mask < 1e-6)
    assert 0 < dark.sum() <= n
    assert np.array_equal(res.composite[dark], res.plate[dark])
    # the objects are lit by the field: each diffuse object's mean within 15 % of Cycles at this size
    truth = read_image(ilf_dev / "truth_nocaustics.exr")
    h, w = res.composite.shape[:2]
    t = truth[:h * 4, :w * 4].reshape(h, 4, w, 4, 3).mean(axis=(1, 3))
    for name in ("sphere_white", "suzanne"):
        m = read_image(ilf_dev / f"mask_{name}.exr")[..., 0][:h * 4, :w * 4].reshape(h, 4, w, 4).mean(axis=(1, 3))
        sel = m > 0.99
        assert sel.sum() > 5
        assert abs(res.composite[sel].mean() / t[sel].mean() - 1) < 0.15, name
