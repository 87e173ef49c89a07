"""Make the test helpers in this folder importable as `_fixtures`."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
