"""A floor under the hand's targets: joint targets that would put the grasp point below a height are raised.

A real arm's controller keeps its hand out of the table (a workspace limit); ours did not. A learned
policy's joint targets carry errors of a few mm in height, and where they point into the table the
fingers press on it (session 33: 8 of the main job's 10 unfinished white-plate pushes had a finger
below the table top near the plate; the expert's never went under 0.8 cm), and the table's friction
holds the hand. Beyond the paper, and off unless asked for (``eval.py ee_floor=...``).

The floor acts on the target, not on the physics: each 7-joint target is run through the arm's forward
kinematics in a physics client of its own (no contact, no time: the world being simulated is not
touched); when its grasp point is below ``floor`` metres above the table, the target becomes the IK
solution of the same point and hand orientation at ``floor``, seeded from the target itself. The
gripper command is left alone.
"""

from __future__ import annotations

import numpy as np
import pybullet as p
from pybullet_utils.bullet_client import BulletClient

from tfa_lightning.sim.robot import ARM_JOINTS, Panda
from tfa_lightning.sim.world import TABLE_Z

MAX_FLOOR = 0.1  # m above the table: higher would forbid the push and the grasp


def check_floor(floor, key: str = "ee_floor") -> float | None:
    """``floor`` as metres above the table, or None (off)."""
    if floor is None:
        return None
    try:
        value = float(floor)
    except (TypeError, ValueError):
        raise ValueError(f"{key}={floor!r}: give the grasp point's lowest height above the table in metres "
                         f"(0 to {MAX_FLOOR}), or null for no floor") from None
    if not 0.0 <= value <= MAX_FLOOR or not np.isfinite(value):
        raise ValueError(f"{key}={floor!r}: use 0 to {MAX_FLOOR} m above the table (the expert pushes with the "
                         "grasp point 1.7-2.1 cm up and grasps at 1.1-3 cm), or null for no floor")
    return value


class TableFloor:
    """``floor(action) -> action`` with the grasp point kept at least ``floor`` m above the world's table."""

    def __init__(self, floor: float) -> None:
        self.floor = float(floor)
        self.bc = BulletClient(connection_mode=p.DIRECT)
        self.robot = Panda(self.bc, (0.0, 0.0, TABLE_Z))  # where TabletopWorld stands it
        self.raised = 0  # targets changed since construction

    def grasp_point(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position, orientation) of the grasp point at arm joints ``q``."""
        for j, angle in zip(ARM_JOINTS, q):
            self.bc.resetJointState(self.robot.uid, j, float(angle))
        return self.robot.ee_pose()

    def __call__(self, action: np.ndarray) -> np.ndarray:
        action = np.asarray(action, dtype=np.float32)
        q = np.clip(action[:7].astype(np.float64), self.robot.lower, self.robot.upper)
        pos, orn = self.grasp_point(q)
        low = TABLE_Z + self.floor
        if pos[2] >= low:
            return action
        self.raised += 1
        out = action.copy()
        out[:7] = self.solve(np.array([pos[0], pos[1], low]), orn)  # seeded from q: grasp_point left the arm there
        return out

    def solve(self, position: np.ndarray, orientation, tol: float = 2e-3, rounds: int = 8) -> np.ndarray:
        """IK of the grasp point at ``position`` from the arm's current joints, re-seeded from each solution until it
        lands within ``tol`` m across the table and no lower than ``tol`` under it (one call of PyBullet's null-space
        solver stops short over a long way; it tends to end a little high, which a floor allows)."""
        q = self.robot.ik(position, orientation)
        for _ in range(rounds):
            pos, _ = self.grasp_point(q)
            if np.linalg.norm(pos[:2] - position[:2]) < tol and pos[2] > position[2] - tol:
                break
            q = self.robot.ik(position, orientation)
        return q

    def close(self) -> None:
        self.bc.disconnect()
