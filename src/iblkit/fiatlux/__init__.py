"""Fiat Lux (chapter §6.2.3): light with a position.

Light probes taken at known places are projected onto a proxy model of the
room (:mod:`~iblkit.fiatlux.proxy`, :mod:`~iblkit.fiatlux.bake`), so a ray
leaving the local scene takes the radiance of the wall point it would hit
(:mod:`~iblkit.fiatlux.lookup`); concentrated sources become area lights of
the right shape, place and colour (:mod:`~iblkit.fiatlux.sources`).
"""
from iblkit.fiatlux.proxy import Proxy, check_closed, check_inside, read_proxy, signed_volume, weld, winding_number

__all__ = ["Proxy", "check_closed", "check_inside", "read_proxy", "signed_volume", "weld", "winding_number"]
