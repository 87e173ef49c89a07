"""Fiat Lux (chapter §6.2.3): light with a position.

Light probes taken at known places are projected onto a proxy model of the
room (:mod:`~iblkit.fiatlux.proxy`, :mod:`~iblkit.fiatlux.bake`), so a ray
leaving the local scene takes the radiance of the wall point it would hit
(:mod:`~iblkit.fiatlux.lookup`); concentrated sources become area lights of
the right shape, place and colour (:mod:`~iblkit.fiatlux.sources`).
"""
from iblkit.fiatlux.bake import Bake, bake_probes, proxy_atlas
from iblkit.fiatlux.extract import scene_sources, write_scene_sources
from iblkit.fiatlux.proxy import Proxy, check_closed, check_inside, read_proxy, signed_volume, weld, winding_number
from iblkit.fiatlux.sources import triangulate

__all__ = ["Bake", "Proxy", "bake_probes", "check_closed", "check_inside", "proxy_atlas", "read_proxy",
           "scene_sources", "signed_volume", "triangulate", "weld", "winding_number", "write_scene_sources"]
