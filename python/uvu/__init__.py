"""uvu from Python: read BVH, FBX, glTF/GLB and AMASS motion into numpy, clean it with the
passes of `uvu build`, write BVH, and load uvu dataset folders for PyTorch.

    import uvu
    m = uvu.read("samples/cmu_02_01_walk.bvh")
    m.world_positions().shape        # (frames, joints, 3), file units
    ds = uvu.Dataset("dataset-folder", split="train", window=64)

The file functions (read, takes, clean, Motion, Error) live in the compiled module
uvu._uvu, imported on first use, so that uvu.dataset (numpy and pyarrow only) works
without it.
"""

from .dataset import Dataset, collate

__all__ = [
    "Dataset",
    "Error",
    "Motion",
    "clean",
    "collate",
    "humanml3d_features",
    "humanml3d_joints",
    "passes",
    "read",
    "takes",
]

_NATIVE = {
    "Error",
    "Motion",
    "clean",
    "humanml3d_features",
    "humanml3d_joints",
    "passes",
    "read",
    "takes",
}


def __getattr__(name: str):
    if name in _NATIVE:
        from . import _uvu

        return getattr(_uvu, name)
    raise AttributeError(f"module 'uvu' has no attribute {name!r}")
