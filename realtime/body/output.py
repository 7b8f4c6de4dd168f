"""Writing a transferred body clip: BVH on the input skeleton, or joint positions as .npz / .csv.

- ``.bvh``: the IK result (:mod:`realtime.body.ik`), loadable by any BVH reader, the input's joint names,
  offsets and channel orders.
- ``.npz``: ``positions`` (F, J, 3) (FK of the BVH, file units), ``raw_positions`` (F, J, 3) (the
  network's, before the skeleton fit), ``joint_names``, ``parents``, ``frame_time``, ``source_frames``,
  ``emotion``, ``attribution``.
- ``.csv``: header ``time_s,<joint>_x,<joint>_y,<joint>_z,...`` (joints in file order), one row per frame,
  positions of the BVH.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from glove_io.bvh import write_bvh
from glove_io.errors import BadInput
from realtime.body.clips import DATASET_ATTRIBUTION
from realtime.body.transfer import BodyTransferResult

OUTPUT_SUFFIXES = (".bvh", ".npz", ".csv")


def write_result(path: str | Path, result: BodyTransferResult) -> Path:
    """Write ``result`` by the extension of ``path`` (module docstring)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in OUTPUT_SUFFIXES:
        raise BadInput(f"{p}: unknown output type {suffix or '(none)'}; "
                       f"expected {', '.join(OUTPUT_SUFFIXES)}")
    if not p.parent.is_dir():
        raise BadInput(f"{p}: folder {p.parent} does not exist")
    m = result.motion
    if suffix == ".bvh":
        return write_bvh(p, m)
    if suffix == ".npz":
        np.savez_compressed(
            p, positions=result.positions, raw_positions=result.raw_positions,
            joint_names=np.array(m.names), parents=np.array(m.parents), frame_time=m.frame_time,
            source_frames=result.source_frames, emotion=result.emotion, attribution=DATASET_ATTRIBUTION,
        )
        return p
    header = ["time_s"] + [f"{n}_{a}" for n in m.names for a in "xyz"]
    table = np.column_stack([result.times, result.positions.reshape(len(result.positions), -1)])
    np.savetxt(p, table, delimiter=",", header=",".join(header), comments="", fmt="%.6g")
    return p
