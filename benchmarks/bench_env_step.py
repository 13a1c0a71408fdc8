"""Env control step vs the floor: the same physics substeps and camera render in bare PyBullet.

Replays one expert episode's actions (recorded first, so IK is not timed) through
``TabletopEnv.step`` and through raw PyBullet calls on an identical scene, in
alternating rounds. Prints per-step times and a final JSON line with the ratio
(target: at most 1.15).

    python benchmarks/bench_env_step.py [--image-size 64] [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import pybullet as p

from tfa_lightning.core.commands import COMMANDS
from tfa_lightning.rollout.runner import run_episode
from tfa_lightning.sim.env import TabletopEnv
from tfa_lightning.sim.expert import ScriptedExpert
from tfa_lightning.sim.robot import ARM_JOINTS, FINGER_JOINTS, FINGER_MAX


def time_env(env: TabletopEnv, command, seed: int, actions: np.ndarray) -> float:
    env.reset(seed=seed, options={"command": command})
    t = time.perf_counter()
    for a in actions:
        env.step(a)
    return (time.perf_counter() - t) / len(actions)


def time_bare(env: TabletopEnv, command, seed: int, actions: np.ndarray) -> float:
    """The floor: set the same motor targets, step the same substeps, render the same camera."""
    env.reset(seed=seed, options={"command": command})
    w = env.unwrapped.world
    bc, uid, cam = w.bc, w.robot.uid, w.camera
    renderer = p.ER_BULLET_HARDWARE_OPENGL if cam.renderer == "egl" else p.ER_TINY_RENDERER
    t = time.perf_counter()
    for a in actions:
        bc.setJointMotorControlArray(uid, ARM_JOINTS, p.POSITION_CONTROL, targetPositions=a[:7].tolist())
        bc.setJointMotorControlArray(uid, FINGER_JOINTS, p.POSITION_CONTROL, targetPositions=[a[7] * FINGER_MAX] * 2)
        for _ in range(w.substeps):
            bc.stepSimulation()
        bc.getCameraImage(cam.size, cam.size, cam.view, cam.proj, renderer=renderer, shadow=0)
    return (time.perf_counter() - t) / len(actions)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--image-size", type=int, default=64)
    ap.add_argument("--renderer", default="tiny")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    env = TabletopEnv(sim={"image_size": args.image_size, "renderer": args.renderer})
    command, seed = COMMANDS[0], 0
    actions = run_episode(env, ScriptedExpert(env), command, seed, record=True).actions
    env_t, bare_t = [], []
    for _ in range(args.rounds):  # alternate, so load changes on a shared machine hit both alike
        env_t.append(time_env(env, command, seed, actions))
        bare_t.append(time_bare(env, command, seed, actions))
    e, b = float(np.median(env_t)), float(np.median(bare_t))
    print(f"image {args.image_size}px, renderer {env.unwrapped.world.renderer}, {len(actions)} steps x {args.rounds} rounds")
    print(f"env.step      {e * 1e3:7.2f} ms/step  (rounds: {', '.join(f'{t * 1e3:.2f}' for t in env_t)})")
    print(f"bare pybullet {b * 1e3:7.2f} ms/step  (rounds: {', '.join(f'{t * 1e3:.2f}' for t in bare_t)})")
    print(f"overhead ratio {e / b:.3f} (target <= 1.15)")
    print(json.dumps({"benchmark": "env_step", "image_size": args.image_size, "renderer": env.unwrapped.world.renderer,
                      "env_ms": round(e * 1e3, 3), "bare_ms": round(b * 1e3, 3), "ratio": round(e / b, 3),
                      "target": 1.15, "ok": e / b <= 1.15}))
    env.close()


if __name__ == "__main__":
    main()
