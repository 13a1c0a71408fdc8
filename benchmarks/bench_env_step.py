"""The env's control step vs its floor: the same motor commands, physics substeps and render in bare PyBullet.

    python benchmarks/bench_env_step.py             # the measurement (cpu scale frames, 6 rounds)
    python benchmarks/bench_env_step.py --quick     # smoke run (20 steps, 2 rounds)

One expert episode's actions are recorded first (IK is not timed), then replayed on the
same scene (same command and seed) through ``TabletopEnv.step`` and through raw PyBullet
calls. Like with like: the bare side sends what ``Panda.set_targets`` sends (arm targets
clipped to the joint limits, forces = the URDF's max forces, position gain 0.3; finger
targets with force 40), steps the same substeps and renders the same camera (view,
projection, renderer) with the same light (``Camera.light``, what ``Camera.render`` passes). The script checks it: both sides
must end in the same joint state and the same last frame, or it stops and says which
differs (the env changed: update the bare side). The env's extra work is what the ratio
measures: action checks, grasp and distractor bookkeeping, success evaluation, joint
state, segmentation labels. Rounds alternate which side runs first; the ratio (env / bare
per step) is taken per round; the median with min/max and IQR is reported. Target (issue
1): <= 1.15. Last line: JSON.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pybullet as p
from _bench import finish, machine, paired_rounds, ratio_line, spread
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from tfa_lightning.core.commands import COMMANDS
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.env import TabletopEnv
from tfa_lightning.sim.expert import ScriptedExpert
from tfa_lightning.sim.robot import ARM_JOINTS, FINGER_JOINTS, FINGER_MAX

CONF = Path(__file__).resolve().parents[1] / "conf"
# What Panda.set_targets passes besides the targets (checked by the end-state test below).
ARM_GAIN, FINGER_FORCE = 0.3, 40.0


def sim_config(scale: str, overrides: list[str]) -> dict:
    """conf/sim/default.yaml at ``scale``, as collect.py and eval.py compose it."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("collect", overrides=[f"scale={scale}", *[f"sim.{o}" for o in overrides]])
    return OmegaConf.to_container(cfg.sim, resolve=True)


def time_env(env: TabletopEnv, command, seed: int, actions: np.ndarray) -> dict:
    env.reset(seed=seed, options={"command": command})
    t = time.perf_counter()
    for a in actions:
        obs, *_ = env.step(a)
    elapsed = (time.perf_counter() - t) / len(actions)
    return {"per_step": elapsed, "state": env.unwrapped.world.state(), "frame": obs}


def time_bare(env: TabletopEnv, command, seed: int, actions: np.ndarray) -> dict:
    """The floor: the same motor commands, the same substeps, the same camera and light; nothing else."""
    env.reset(seed=seed, options={"command": command})
    w = env.unwrapped.world
    bc, robot, cam, substeps = w.bc, w.robot, w.camera, w.substeps
    uid, lower, upper = robot.uid, robot.lower, robot.upper
    forces, gains = robot.max_force.tolist(), [ARM_GAIN] * len(ARM_JOINTS)
    renderer = p.ER_BULLET_HARDWARE_OPENGL if cam.renderer == "egl" else p.ER_TINY_RENDERER
    rgba = None
    t = time.perf_counter()
    for a in actions:
        a = np.asarray(a, dtype=np.float64)
        bc.setJointMotorControlArray(uid, ARM_JOINTS, p.POSITION_CONTROL, targetPositions=np.clip(a[:7], lower, upper).tolist(),
                                     forces=forces, positionGains=gains)
        finger = float(np.clip(a[7], 0.0, 1.0)) * FINGER_MAX
        bc.setJointMotorControlArray(uid, FINGER_JOINTS, p.POSITION_CONTROL, targetPositions=[finger, finger],
                                     forces=[FINGER_FORCE, FINGER_FORCE])
        for _ in range(substeps):
            bc.stepSimulation()
        _, _, rgba, _, _ = bc.getCameraImage(cam.size, cam.size, cam.view, cam.proj, renderer=renderer, shadow=0, **cam.light)
    elapsed = (time.perf_counter() - t) / len(actions)
    frame = np.asarray(rgba, dtype=np.uint8).reshape(cam.size, cam.size, 4)[..., :3]
    return {"per_step": elapsed, "state": robot.state(), "frame": frame}


def check_same(env_run: dict, bare_run: dict) -> None:
    """Both sides did the same physics and the same render, or the comparison is not like with like."""
    ds = float(np.abs(env_run["state"] - bare_run["state"]).max())
    df = int(np.abs(env_run["frame"].astype(int) - bare_run["frame"].astype(int)).max())
    if ds > 0 or df > 0:
        raise SystemExit(f"bare PyBullet and the env diverged (last joint state differs by {ds:.2e}, last frame by "
                         f"{df} grey levels): the env's motor commands or lighting changed; update this script's "
                         "ARM_GAIN, FINGER_FORCE and getCameraImage call to match sim/robot.py and sim/camera.py")


def main() -> None:
    started, before = time.perf_counter(), machine()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", default="cpu", help="conf/scale/*: the frames' size (sim.image_size)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a conf/sim override, e.g. renderer=egl or image_size=128")
    ap.add_argument("--rounds", type=int, default=None, help="paired rounds (default 6; 2 with --quick)")
    ap.add_argument("--steps", type=int, default=None, help="replayed steps (default: the whole episode; 20 with --quick)")
    ap.add_argument("--quick", action="store_true", help="smoke run: 20 steps, 2 rounds")
    args = ap.parse_args()
    rounds = args.rounds or (2 if args.quick else 6)
    sim = sim_config(args.scale, args.set)
    env = TabletopEnv(sim=sim)
    command, seed = COMMANDS[0], 0
    actions = run_episode(env, ScriptedExpert(env), command, seed, record=True).actions
    actions = actions[: args.steps or (20 if args.quick else None)]
    sides = {"env": lambda: time_env(env, command, seed, actions), "bare": lambda: time_bare(env, command, seed, actions)}
    runs, orders = paired_rounds(sides, rounds, lambda r, name, v: f"{name:4s}: {1e3 * v['per_step']:7.2f} ms/step")
    for e, b in zip(runs["env"], runs["bare"]):
        check_same(e, b)
    ratios = spread([e["per_step"] / b["per_step"] for e, b in zip(runs["env"], runs["bare"])])
    env_ms = float(np.median([1e3 * r["per_step"] for r in runs["env"]]))
    bare_ms = float(np.median([1e3 * r["per_step"] for r in runs["bare"]]))
    world = env.unwrapped.world
    print(f"{command.sentence!r} seed {seed}: {len(actions)} expert steps, image {world.image_size}px, renderer "
          f"{world.renderer}, {world.substeps} substeps per step; both sides end in the same joint state and frame")
    print(f"per step (median of rounds): env.step {env_ms:.2f} ms, bare PyBullet {bare_ms:.2f} ms")
    print(ratio_line("env / bare per step", ratios, "<= 1.15"))
    finish({
        "benchmark": "env_step", "quick": args.quick, "scale": args.scale, "sim_overrides": args.set,
        "image_size": world.image_size, "renderer": world.renderer, "substeps": world.substeps, "steps": len(actions),
        "rounds": rounds, "order": orders, "same_end_state": True, "env_ms": round(env_ms, 3), "bare_ms": round(bare_ms, 3),
        "ratio": {"what": "env / bare per step", **ratios}, "target": {"max": 1.15}, "meets_target": ratios["median"] <= 1.15,
    }, before, started)  # fmt: skip
    env.close()


if __name__ == "__main__":
    main()
