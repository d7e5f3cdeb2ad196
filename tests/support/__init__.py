"""Helpers shared by the tests: paths, closed-form skies, meshes."""
from pathlib import Path

#: The repository's root (the tests run from it: sample scenes are also found as "sample_scenes/...").
REPO_ROOT = Path(__file__).resolve().parents[2]
#: Small weather files of the tests.
DATA_DIR = REPO_ROOT / "tests" / "data"
