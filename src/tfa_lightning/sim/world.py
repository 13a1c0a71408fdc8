"""The tabletop world: a Panda beside a table with the command's target and 1..3 distractors.

Scenes are built so that only the command tells which object is meant (``draw_objects``):
a push target starts in the left strip, and in most scenes (``push_crowding``) one or two
other push objects start there too, each with a clear path to the right, at other depths;
pick objects all stand in one area. Same-colour look-alikes are frequent (``lookalike``).
The objects that could be the target (``world.candidates``) are treated exactly alike, so
an expert that picks one of them at random (the command-blind floor) succeeds in about
1 / len(candidates) of the scenes.

One physics client per world (several worlds can live in one process). Every
reset rebuilds the simulation from scratch, so a scene and everything that
happens in it depend only on (command, seed, actions), never on earlier
episodes. Grasps are real friction grasps by default (``grasp_mode ==
"friction"``: the expert succeeds on every pick object this way). A documented
assist (``grasp_assist: true``, ``grasp_mode == "assist"``) adds a fixed
constraint between hand and object once both fingers pinch it while the gripper
is told to close, dropped when it is told to open, for policies whose grasps
are too sloppy for friction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet as p
import pybullet_data
from pybullet_utils.bullet_client import BulletClient

from tfa_lightning.core.commands import LOOKALIKE, SCENE_OBJECTS, Command, task_objects
from tfa_lightning.sim.camera import Camera
from tfa_lightning.sim.factors import DISTRACTORS, TABLE_RGBA, SceneFactors
from tfa_lightning.sim.objects import SPECS, ObjectSpec, make_object
from tfa_lightning.sim.robot import FINGER_JOINTS, Panda

TABLE_Z = 0.0  # table top height; the robot base stands level with it
TABLE_CENTER = (0.35, 0.0)
TABLE_HALF = (0.7, 0.7)  # the robot stands on it too: no floor in view
HAND_LINK = 8
# Where objects may stand (x, y ranges in m): inside the camera's view and the arm's reach.
AREA = ((0.34, 0.68), (-0.23, 0.23))  # pick scenes: every object (nearer the base, grasps squeeze flat ones out)
PICK_AREA = ((0.40, 0.58), (-0.12, 0.12))  # where the "take" disturbance puts a pick target back
# Push scenes: the target and its rivals start in the left strip (deep enough for three paths
# side by side); everything else stands right of it, off every path.
PUSH_STRIP = ((0.34, 0.66), (-0.20, -0.12))
PUSH_REST = ((0.28, 0.68), (-0.04, 0.28))
PUSH_CLEAR_BEHIND = 0.09  # room left of a push object for the gripper
PUSH_CLEAR_AHEAD = 0.30  # room right of a push object for its path
PUSH_STRIP_MAX = 3  # objects in the strip at most (three paths fill its depth)
OBJECT_GAP = 0.05  # free space between any two objects: room for open fingers around either
LIFT_HEIGHT = 0.10  # pick success: target this far above the table
PUSH_DISTANCE = 0.15  # push success: target moved this far to the right
REACH_DISTANCE = 0.02  # "reached": some part of the hand this close to the target
MIN_PINCH_OPENING = 0.12  # gripper opening (of 1) that an object held between the fingers keeps
WRONG_MOVE = 0.05  # a distractor moved this far counts as acting on the wrong object


@dataclass
class SceneObject:
    colour: str
    name: str
    uid: int
    spec: ObjectSpec
    start: np.ndarray  # initial (x, y, z)


class TabletopWorld:
    """The simulated tabletop; API per docs/ARCHITECTURE.md ("The world and env")."""

    def __init__(
        self,
        image_size: int = 128,
        renderer: str = "tiny",
        gui: bool = False,
        control_hz: int = 10,
        physics_hz: int = 240,
        max_steps: int = 200,
        n_distractors: tuple[int, int] | list[int] = (1, 3),
        home_tolerance: float = 0.05,
        grasp_assist: bool = False,
        factors: list[str] | tuple[str, ...] = (),
        push_crowding: float = 0.75,
        lookalike: float = 0.5,
    ) -> None:
        if physics_hz % control_hz:
            raise ValueError(f"sim.physics_hz={physics_hz} must be a multiple of sim.control_hz={control_hz}")
        lo, hi = (int(v) for v in n_distractors)
        self.factors = SceneFactors(factors)  # held-out scene factors (sim/factors.py); none in training
        if "distractors" in self.factors.names:
            lo, hi = DISTRACTORS
        if not 0 <= lo <= hi <= len(SCENE_OBJECTS) - 1:
            raise ValueError(f"sim.n_distractors={list(n_distractors)}: use [lo, hi] with 0 <= lo <= hi <= 7")
        self.image_size = int(image_size)
        self.requested_renderer = renderer
        self.control_hz, self.physics_hz = int(control_hz), int(physics_hz)
        self.substeps = self.physics_hz // self.control_hz
        self.max_steps = int(max_steps)
        self.n_distractors = (lo, hi)
        for key, value in (("push_crowding", push_crowding), ("lookalike", lookalike)):
            if not 0.0 <= float(value) <= 1.0:
                raise ValueError(f"sim.{key}={value!r}: use a probability in [0, 1]")
        self.push_crowding, self.lookalike = float(push_crowding), float(lookalike)
        self.home_tolerance = float(home_tolerance)
        self.grasp_mode = "assist" if grasp_assist else "friction"
        self.bc = BulletClient(p.GUI if gui else p.DIRECT)
        self.bc.setAdditionalSearchPath(pybullet_data.getDataPath())
        probe = Panda(self.bc)
        self._limits = (probe.lower.copy(), probe.upper.copy())
        self.bc.resetSimulation()
        self.camera = Camera(self.bc, self.image_size, renderer)
        self.renderer = self.camera.renderer  # the backend that actually renders (record it)
        self.right = self.camera.right  # world direction of the image's +u ("to the right")
        self.command: Command | None = None
        self.robot: Panda | None = None
        self.target: SceneObject | None = None
        self.distractors: list[SceneObject] = []
        self.candidates: list[SceneObject] = []  # the objects that could be the target (target included)
        self.ghosts: set[int] = set()
        self._grasp: tuple[int, int] | None = None  # (constraint id, object uid)
        # Others moved so far (latched): "colour name" -> a candidate (a rival)? Non-empty = wrong_object.
        self._moved: dict[str, bool] = {}
        self.steps = 0

    # ----------------------------------------------------------------- scene
    def reset(self, command: Command, seed: int) -> None:
        """Build the scene of (command, seed): arm at home, target and distractors on the table."""
        if (command.colour, command.object) not in SPECS:
            raise ValueError(f"command {command.sentence!r} names no scene object")
        bc = self.bc
        bc.resetSimulation()
        bc.setPhysicsEngineParameter(fixedTimeStep=1.0 / self.physics_hz, numSolverIterations=50,
                                     deterministicOverlappingPairs=1)
        bc.setGravity(0, 0, -9.81)
        bc.loadURDF("plane.urdf", [0, 0, TABLE_Z - 0.6])
        half = [TABLE_HALF[0], TABLE_HALF[1], 0.3]
        table = bc.createMultiBody(
            0, bc.createCollisionShape(p.GEOM_BOX, halfExtents=half),
            bc.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=TABLE_RGBA),
            basePosition=[TABLE_CENTER[0], TABLE_CENTER[1], TABLE_Z - 0.3],
        )
        bc.changeDynamics(table, -1, lateralFriction=0.5)
        self.factor_values = self.factors.draw(seed)  # {} without factors: the nominal view, light and table
        self.factors.apply_view(self, table, self.factor_values)
        self.robot = Panda(bc, (0.0, 0.0, TABLE_Z))
        self.robot.reset()
        self.command, self.seed = command, int(seed)
        self._grasp, self._moved, self.ghosts, self.steps = None, {}, set(), 0
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0]))
        keys, n_strip, candidates = draw_objects(command, rng, self.n_distractors, self.push_crowding, self.lookalike)
        poses = place_objects(command, keys, n_strip, rng)
        objs = [
            SceneObject(c, o, make_object(bc, c, o, [x, y, TABLE_Z], yaw), SPECS[(c, o)], np.array([x, y, TABLE_Z]))
            for (c, o), (x, y, yaw) in zip(keys, poses)
        ]
        self.target, self.distractors = objs[0], objs[1:]
        self.candidates = [o for o in objs if (o.colour, o.name) in candidates]
        for _ in range(self.substeps):  # let contacts settle before the first frame
            bc.stepSimulation()
        for o in objs:
            o.start = self.position(o.uid)
        self.home_ee = self.robot.ee_pose()[0]
        self._labels: dict[int, int] = {self.robot.uid: 1, self.target.uid: 2}
        self._labels.update({d.uid: 3 + i for i, d in enumerate(self.distractors)})

    # --------------------------------------------------------------- control
    def apply_action(self, action: np.ndarray) -> None:
        """Set the 8-vector as joint targets and advance the physics by one control period."""
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        if action.shape != (8,) or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be 8 finite numbers (7 joints, gripper), got {action!r}")
        self.robot.set_targets(action)
        closing = action[7] < 0.5
        if self._grasp is not None and not closing:
            self.release_grasp()
        for _ in range(self.substeps):
            self.bc.stepSimulation()
        if closing and self._grasp is None and self.grasp_mode == "assist":
            self._attach_if_pinched()
        self._note_moved_others()
        self.steps += 1

    def _pinched(self, uid: int) -> bool:
        """Both fingers touch ``uid`` with something between them (closed fingers pushing do not pinch)."""
        if self.robot.state()[7] < MIN_PINCH_OPENING:
            return False
        return all(self.bc.getContactPoints(self.robot.uid, uid, f, -1) for f in FINGER_JOINTS)

    def _attach_if_pinched(self) -> None:
        for o in [self.target] + self.distractors:
            if self._pinched(o.uid):
                hand_pos, hand_orn = self.bc.getLinkState(self.robot.uid, HAND_LINK)[4:6]
                obj_pos, obj_orn = self.bc.getBasePositionAndOrientation(o.uid)
                inv_pos, inv_orn = self.bc.invertTransform(hand_pos, hand_orn)
                rel_pos, rel_orn = self.bc.multiplyTransforms(inv_pos, inv_orn, obj_pos, obj_orn)
                cid = self.bc.createConstraint(
                    self.robot.uid, HAND_LINK, o.uid, -1, p.JOINT_FIXED, [0, 0, 0],
                    parentFramePosition=rel_pos, childFramePosition=[0, 0, 0],
                    parentFrameOrientation=rel_orn, childFrameOrientation=[0, 0, 0, 1],
                )
                self.bc.changeConstraint(cid, maxForce=200)
                self._grasp = (cid, o.uid)
                return

    def release_grasp(self) -> None:
        """Drop the grasp constraint, if any (the gripper opens, or a disturbance takes the object)."""
        if self._grasp is not None:
            self.bc.removeConstraint(self._grasp[0])
            self._grasp = None

    def held(self, uid: int) -> bool:
        if self.grasp_mode == "assist":
            return self._grasp is not None and self._grasp[1] == uid
        return self._pinched(uid) and self.position(uid)[2] > TABLE_Z + 0.01

    def _note_moved_others(self) -> None:
        """Remember in ``_moved`` each other object moved more than ``WRONG_MOVE`` (or held), with whether
        the command could have named it (a rival) or not (a bystander)."""
        for d in self.distractors:
            key = f"{d.colour} {d.name}"
            if key not in self._moved and (
                np.linalg.norm(self.position(d.uid)[:2] - d.start[:2]) > WRONG_MOVE or self.held(d.uid)
            ):
                self._moved[key] = any(d is c for c in self.candidates)

    # ---------------------------------------------------------- observation
    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """RGB uint8 [S,S,3] and labels uint8 [S,S]: 0 bg, 1 robot, 2 target, 3.. distractors, 255 ghosts."""
        rgb, raw = self.camera.render()
        lut = np.zeros(max([raw.max(initial=0), *self._labels, *self.ghosts, 0]) + 2, dtype=np.uint8)
        for uid, label in self._labels.items():
            lut[uid + 1] = label
        for uid in self.ghosts:
            lut[uid + 1] = 255
        return rgb, lut[raw + 1]

    def state(self) -> np.ndarray:
        return self.robot.state()

    @property
    def home_state(self) -> np.ndarray:
        return self.robot.home_state.copy()

    def robot_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper limits of the 7 arm joints (rad)."""
        return self._limits

    def position(self, uid: int) -> np.ndarray:
        return np.array(self.bc.getBasePositionAndOrientation(uid)[0])

    def yaw(self, uid: int) -> float:
        return float(p.getEulerFromQuaternion(self.bc.getBasePositionAndOrientation(uid)[1])[2])

    def finger_positions(self) -> list[np.ndarray]:
        return [np.array(self.bc.getLinkState(self.robot.uid, f)[4]) for f in FINGER_JOINTS]

    def ee_position(self) -> np.ndarray:
        return self.robot.ee_pose()[0]

    def push_progress(self) -> float:
        """How far (m) the target moved along the camera's right."""
        return float((self.position(self.target.uid) - self.target.start)[:2] @ self.right[:2])

    def lift_height(self) -> float:
        """Lowest point of the target above the table (m)."""
        return float(self.bc.getAABB(self.target.uid)[0][2] - TABLE_Z)

    def reached(self) -> bool:
        return any(
            self.bc.getClosestPoints(self.robot.uid, self.target.uid, REACH_DISTANCE, linkIndexA=link)
            for link in (HAND_LINK, *FINGER_JOINTS)
        )

    def evaluate(self) -> dict[str, Any]:
        """The success test and the task's phase, read from the true state.

        ``success`` is strict: the named object's task done, the arm home and no other
        object moved more than ``WRONG_MOVE`` (or held) so far in the episode;
        ``lenient_success`` ignores the other objects (the paper's rule).
        """
        task = self.command.task
        amount, bar = (self.lift_height(), LIFT_HEIGHT) if task == "pick" else (self.push_progress(), PUSH_DISTANCE)
        done = amount >= bar
        at_home = bool(np.linalg.norm(self.ee_position() - self.home_ee) <= self.home_tolerance)
        reached = self.reached()
        if done:
            phase = "done" if at_home else "return"
        elif task == "pick":
            phase = "lift" if self.held(self.target.uid) else ("grasp" if reached else "approach")
        else:
            phase = "push" if reached or self.push_progress() > 0.02 else "approach"
        return {
            "success": bool(done and at_home and not self._moved),
            "lenient_success": bool(done and at_home),
            "task_done": bool(done),
            "at_home": at_home,
            "reached": bool(reached),
            "wrong_object": bool(self._moved),
            "moved": sorted(self._moved),  # the other objects moved so far
            "rival_moved": any(self._moved.values()),  # one of them could have been the named object
            "phase": phase,
            "progress": amount / bar,  # the target's lift or push now, as a fraction of what success needs
        }

    # --------------------------------------------------- disturbance support
    def move_target(self, xy, yaw: float) -> None:
        """Teleport the target to (x, y, yaw) standing on the table, at rest."""
        self.bc.resetBasePositionAndOrientation(
            self.target.uid, [float(xy[0]), float(xy[1]), TABLE_Z], p.getQuaternionFromEuler([0, 0, yaw])
        )
        self.bc.resetBaseVelocity(self.target.uid, [0, 0, 0], [0, 0, 0])

    def add_ghost(self, visual_shape: int, position, orientation=(0, 0, 0, 1)) -> int:
        """A visual-only body (no collision shape, no mass): it can never touch the physics."""
        uid = self.bc.createMultiBody(0, -1, visual_shape, basePosition=position, baseOrientation=orientation)
        self.ghosts.add(uid)
        return uid

    def remove_ghost(self, uid: int) -> None:
        self.bc.removeBody(uid)
        self.ghosts.discard(uid)

    def close(self) -> None:
        self.camera.close()
        self.bc.disconnect()


# ------------------------------------------------------------------- scenes
def draw_objects(command: Command, rng: np.random.Generator, n_distractors: tuple[int, int],
                 push_crowding: float, lookalike: float) -> tuple[list[tuple[str, str]], int, set[tuple[str, str]]]:
    """(objects, n_strip, candidates): the scene's (colour, object) pairs, target first; push:
    the first ``n_strip`` stand in the start strip; candidates: those a command could have named.

    Every step treats the target like the other candidates, so the scene alone never says
    which of them the command names. Push: in ``push_crowding`` of the scenes one or two
    rivals, other push objects drawn uniformly, share the strip; the look-alike is the
    partner of a uniformly drawn strip object (never a push object itself). Pick: a scene is
    drawn without looking at the command (a uniform set of objects, plus the partner of one
    of them with probability ``lookalike``) until it holds the target; since the look-alike
    pairs are one matching, every object is equally likely to be in a drawn scene.
    """
    target = (command.colour, command.object)
    lo, hi = n_distractors
    n = int(rng.integers(lo, hi + 1))
    if command.task == "push":
        named = [o for o in task_objects("push") if o != target]
        n_rivals = min(int(rng.integers(1, 3)) if rng.random() < push_crowding else 0, hi)
        strip = [target] + [named[i] for i in rng.choice(len(named), size=n_rivals, replace=False)]
        candidates = set(strip)
        others: list[tuple[str, str]] = []
        if rng.random() < lookalike and len(strip) - 1 < hi:
            partner = LOOKALIKE[strip[int(rng.integers(len(strip)))]]
            (strip if len(strip) < PUSH_STRIP_MAX else others).append(partner)
        used = len(strip) - 1 + len(others)
        free = [o for o in SCENE_OBJECTS if o not in strip + others]
        others += [free[i] for i in rng.choice(len(free), size=max(0, n - used), replace=False)]
        return strip + others, len(strip), candidates
    while True:  # each draw holds the target with probability >= 1/8
        size = 1 + n
        drawn = [SCENE_OBJECTS[i] for i in rng.choice(len(SCENE_OBJECTS), size=size, replace=False)]
        if rng.random() < lookalike and size < 1 + hi:
            partner = LOOKALIKE[drawn[int(rng.integers(size))]]
            if partner not in drawn:
                drawn.append(partner)
        if target in drawn:
            break
        n = int(rng.integers(lo, hi + 1))
    drawn.remove(target)
    keys = [target] + drawn
    return keys, 0, {o for o in keys if o in task_objects("pick")}


def place_objects(command: Command, keys: list[tuple[str, str]], n_strip: int,
                  rng: np.random.Generator) -> list[tuple[float, float, float]]:
    """Non-overlapping (x, y, yaw) for ``keys``; push: the strip's objects each with a clear path.

    Objects are placed in a random order (the target is not always the first, freest one);
    a layout that does not fit is drawn again from the next random numbers.
    """
    push = command.task == "push"
    radii = [SPECS[k].radius for k in keys]
    for _ in range(200):
        poses: dict[int, tuple[float, float, float]] = {}
        order = [int(i) for i in rng.permutation(n_strip)] + [int(i) for i in rng.permutation(range(n_strip, len(keys)))]
        for i in order:
            (x0, x1), (y0, y1) = (PUSH_STRIP if i < n_strip else PUSH_REST) if push else AREA
            for _ in range(300):
                x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
                if placement_clear(poses, radii, n_strip, i, x, y):
                    poses[i] = (x, y, rng.uniform(-np.pi, np.pi))
                    break
            else:
                break
        if len(poses) == len(keys):
            return [poses[i] for i in range(len(keys))]
    raise RuntimeError(f"could not place {len(keys)} objects for {command.sentence!r}: "
                       "use fewer distractors (sim.n_distractors)")


def placement_clear(poses, radii, n_strip: int, i: int, x: float, y: float) -> bool:
    """Object ``i`` at (x, y) keeps its gap to every placed object and stays off every strip object's path."""
    for j, (px, py, _) in poses.items():
        if np.hypot(x - px, y - py) < radii[i] + radii[j] + OBJECT_GAP:
            return False
        # A strip object's path runs along +y (the camera's right, see camera.py): the corridor
        # it is pushed through and the gripper's room behind it.
        for (ax, ay, a), (bx, by, b) in (((px, py, j), (x, y, i)), ((x, y, i), (px, py, j))):
            if a < n_strip and (-radii[a] - PUSH_CLEAR_BEHIND - radii[b] < by - ay < PUSH_CLEAR_AHEAD + radii[b]
                                and abs(bx - ax) < max(radii[a], 0.035) + radii[b] + 0.025):
                return False
    return True
