"""The Franka Panda: loading, joint position control, IK and the gripper opening.

State and action (ARCHITECTURE.md) are one vector of 8: the 7 arm joint angles
(rad) and the gripper opening in [0, 1] (1 = fingers 0.08 m apart).
"""

from __future__ import annotations

import numpy as np
import pybullet as p
import pybullet_data

ARM_JOINTS = tuple(range(7))
FINGER_JOINTS = (9, 10)
EE_LINK = 11  # panda_grasptarget: between the fingertips
FINGER_MAX = 0.04  # each finger's travel (m)
# The start pose: hand above the work area, pointing down, out of the camera's way.
HOME_JOINTS = np.array([0.0, -0.55, 0.0, -2.45, 0.0, 1.9, np.pi / 4], dtype=np.float64)
# Hand pointing straight down, fingers closing along world x.
DOWN = p.getQuaternionFromEuler([np.pi, 0.0, 0.0])


class Panda:
    """A fixed-base Panda in one physics client."""

    def __init__(self, client, base_position=(0.0, 0.0, 0.0)) -> None:
        self.bc = client
        self.uid = client.loadURDF(
            pybullet_data.getDataPath() + "/franka_panda/panda.urdf",
            basePosition=base_position,
            useFixedBase=True,
            flags=p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT,
        )
        info = [client.getJointInfo(self.uid, j) for j in ARM_JOINTS]
        self.lower = np.array([i[8] for i in info])
        self.upper = np.array([i[9] for i in info])
        self.max_force = np.array([i[10] for i in info])
        for j in FINGER_JOINTS:
            client.changeDynamics(self.uid, j, lateralFriction=1.5, spinningFriction=0.01)
        self.home_state = np.append(HOME_JOINTS, 1.0).astype(np.float32)

    def reset(self, state: np.ndarray | None = None) -> None:
        """Teleport to ``state`` (default: home) with zero velocity and matching targets."""
        state = self.home_state if state is None else np.asarray(state, dtype=np.float64)
        for j, q in zip(ARM_JOINTS, state[:7]):
            self.bc.resetJointState(self.uid, j, float(q))
        for j in FINGER_JOINTS:
            self.bc.resetJointState(self.uid, j, float(state[7]) * FINGER_MAX)
        self.set_targets(state)

    def set_targets(self, action: np.ndarray) -> None:
        """Position targets for the 7 joints (clipped to their limits) and both fingers."""
        q = np.clip(np.asarray(action[:7], dtype=np.float64), self.lower, self.upper)
        self.bc.setJointMotorControlArray(
            self.uid, ARM_JOINTS, p.POSITION_CONTROL, targetPositions=q.tolist(),
            forces=self.max_force.tolist(), positionGains=[0.3] * 7,
        )
        finger = float(np.clip(action[7], 0.0, 1.0)) * FINGER_MAX
        self.bc.setJointMotorControlArray(
            self.uid, FINGER_JOINTS, p.POSITION_CONTROL, targetPositions=[finger, finger],
            forces=[40.0, 40.0],
        )

    def state(self) -> np.ndarray:
        js = self.bc.getJointStates(self.uid, ARM_JOINTS + FINGER_JOINTS)
        q = [s[0] for s in js]
        opening = (q[7] + q[8]) / (2 * FINGER_MAX)
        return np.array(q[:7] + [opening], dtype=np.float32)

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        ls = self.bc.getLinkState(self.uid, EE_LINK, computeForwardKinematics=True)
        return np.array(ls[4]), np.array(ls[5])

    def ik(self, position, orientation=DOWN) -> np.ndarray:
        """Arm joint angles putting the grasp point at ``position`` (seeded from the current pose)."""
        q = self.bc.calculateInverseKinematics(
            self.uid, EE_LINK, list(position), list(orientation),
            lowerLimits=self.lower.tolist() + [0.0, 0.0],
            upperLimits=self.upper.tolist() + [FINGER_MAX, FINGER_MAX],
            jointRanges=(self.upper - self.lower).tolist() + [FINGER_MAX, FINGER_MAX],
            restPoses=HOME_JOINTS.tolist() + [0.0, 0.0],
            maxNumIterations=200, residualThreshold=1e-5,
        )
        return np.clip(np.array(q[:7]), self.lower, self.upper)
