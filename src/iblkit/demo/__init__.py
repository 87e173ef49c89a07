"""The demo: a synthetic sunlit shoot made in code, then the whole pipeline on it."""
from iblkit.demo.synthetic import SyntheticSky, make_shoot

__all__ = ["SyntheticSky", "make_shoot"]
