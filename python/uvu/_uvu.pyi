"""Types of uvu's compiled module. Shapes: T frames, J joints, C channels; units are the
file's (positions) and degrees (channel rotations); quaternions are (w, x, y, z)."""

from os import PathLike
from typing import Any

import numpy as np
import numpy.typing as npt

class Error(ValueError):
    """A file uvu cannot read or a motion it cannot use; the message is the command
    line's (`FILE: line L, column C: what is wrong` for a malformed BVH)."""

class Motion:
    """One take of a motion file: a skeleton and its channel values, exactly as read."""

    @property
    def names(self) -> list[str]:
        """Joint names as in the file, root first, every parent before its children."""
    @property
    def parents(self) -> npt.NDArray[np.int64]:
        """(J,): each joint's parent index, -1 for the root."""
    @property
    def offsets(self) -> npt.NDArray[np.float64]:
        """(J, 3): rest offsets from the parent, file units."""
    @property
    def channels(self) -> list[list[str]]:
        """Each joint's BVH channels in file order, e.g. ["Xposition", ..., "Zrotation"]."""
    @property
    def end_sites(self) -> list[tuple[int, tuple[float, float, float]]]:
        """End Sites as (parent joint index, offset)."""
    @property
    def values(self) -> npt.NDArray[np.float64]:
        """(T, C): every channel value of every frame in file order (positions in file
        units, rotations in degrees). The motion's own array: edits change the motion."""
    @property
    def frames(self) -> int: ...
    @property
    def joints(self) -> int: ...
    @property
    def frame_time(self) -> float:
        """Seconds per frame (BVH `Frame Time`)."""
    @property
    def fps(self) -> float:
        """1 / frame_time."""
    @property
    def take(self) -> str | None:
        """The FBX stack or glTF animation name; None for BVH and npz."""
    @property
    def warnings(self) -> list[str]:
        """What the reader tolerated or approximated."""
    @property
    def diameter(self) -> float:
        """The longest root-to-leaf chain of rest offsets (End Sites included), file units."""
    def local_rotations(self) -> npt.NDArray[np.float64]:
        """(T, J, 4): rotations relative to the parent, unit quaternions (w, x, y, z)."""
    def local_translations(self) -> npt.NDArray[np.float64]:
        """(T, J, 3): translations from the parent: the OFFSET, or the position channels."""
    def world_positions(self) -> npt.NDArray[np.float64]:
        """(T, J, 3): world positions by forward kinematics, file units."""
    def world_rotations(self) -> npt.NDArray[np.float64]:
        """(T, J, 4): world rotations, unit quaternions (w, x, y, z)."""
    def theta(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float64]]:
        """The paper's features (T, J, 9) and the root's start position (3,). Root row:
        displacement from the previous frame (zero at frame 0), rot6D of its world
        rotation; other rows: zeros, rot6D relative to the parent. Only the root may
        translate (clean() first)."""
    @staticmethod
    def from_theta(
        theta: npt.NDArray[np.float32],
        skeleton: Motion,
        fps: float | None = None,
        start_position: tuple[float, float, float] | None = None,
    ) -> Motion:
        """The motion theta (T, J, 9) describes on skeleton's joints, names and offsets."""
    def to_bvh(self) -> str:
        """BVH text: the same hierarchy, names, channels and values (bit-exact round trip)."""
    def to_glb(self) -> bytes:
        """GLB (binary glTF 2.0): the joints as a skinned node hierarchy, one animation (named
        as the take) with rotation keys per joint and translation keys where a joint has
        position channels, float32."""
    def write(self, path: str | PathLike[str]) -> None:
        """Writes to_bvh() or to_glb() by path's extension (.bvh, .glb); never over anything
        but a regular file."""
    def resample(self, fps: float) -> Motion:
        """The motion at fps, as the build's resample pass does it (every m-th frame for a
        whole multiple m, else slerp); channels become root positions + 3 rotations."""

def read(path: str | PathLike[str], take: str | None = None, fps: float | None = None) -> Motion:
    """Reads one take (default the first) of a .bvh, .fbx, .gltf, .glb or AMASS .npz file;
    FBX and glTF sampled at fps (default their own rate, glTF 30), an npz keeps every
    int(rate / fps)-th frame. Raises Error."""

def takes(path: str | PathLike[str]) -> list[str | None]:
    """The take names of a motion file; [None] for BVH and npz."""

def passes() -> list[str]:
    """The cleaning pass names in their default order (`uvu passes`)."""

def clean(
    motion: Motion,
    source: str = "bvh",
    pipeline: str | PathLike[str] | None = None,
    canonical_names: bool = False,
) -> tuple[Motion | None, dict[str, Any]]:
    """The passes of `uvu build` (source's built-in pipeline, or the pipeline file), with
    the name rules alone. Returns (cleaned motion or None when rejected, report with
    pipeline, passes [{pass, changed, notes}], rejected {stage, reason} or None,
    canonical_names, unmapped, diameter_raw)."""

def humanml3d_features(positions: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """HumanML3D's 263 features of joint positions (frames, 22, 3): metres, SMPL joint
    order, Y up, frames >= 2, as its motion_representation.ipynb computes them. Returns
    (frames - 1, 263): root angular velocity, root linear velocity (x, z), root height,
    ric (21 x 3), rot6D (21 x 6), joint velocities (22 x 3), foot contacts (4)."""

def humanml3d_joints(features: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The joint positions (frames, 22, 3) that features (frames, 263) hold (HumanML3D's
    new_joints, its recover_from_ric)."""
