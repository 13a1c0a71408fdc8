"""The tabletop world: scenes in which only the command tells the target, segmentation, camera
direction, strict success, determinism, config errors."""

from __future__ import annotations

import math
import warnings
from collections import Counter

import numpy as np
import pytest

from tfa_lightning.core.commands import COMMANDS, LOOKALIKE, SCENE_OBJECTS, commands_for_task, task_objects
from tfa_lightning.sim.world import PUSH_CLEAR_AHEAD, PUSH_STRIP, TabletopWorld, draw_objects, place_objects


@pytest.fixture(scope="module")
def world():
    w = TabletopWorld(image_size=32)
    yield w
    w.close()


@pytest.mark.slow
def test_scene_holds_target_and_distinct_distractors_all_visible(world):
    for i, command in enumerate(COMMANDS):
        world.reset(command, seed=100 + i)
        names = [(world.target.colour, world.target.name)] + [(d.colour, d.name) for d in world.distractors]
        assert names[0] == (command.colour, command.object)
        assert 1 <= len(world.distractors) <= 3 and len(set(names)) == len(names)
        assert all(n in SCENE_OBJECTS for n in names)
        rgb, seg = world.render()
        assert rgb.shape == (32, 32, 3) and rgb.dtype == np.uint8 and seg.dtype == np.uint8
        for label in [1, 2] + [3 + k for k in range(len(world.distractors))]:
            assert (seg == label).sum() >= 2, f"label {label} not visible in {command.name} seed {100 + i}"


@pytest.mark.slow
def test_objects_differ_in_colour_or_shape_at_32px(world):
    """Same-coloured objects of the vocabulary differ in shape; colours are told apart by their mean RGB."""
    means = {}
    for seed in range(40):
        world.reset(COMMANDS[seed % len(COMMANDS)], seed)
        rgb, seg = world.render()
        for label, o in enumerate([world.target] + world.distractors, start=2):
            pix = rgb[seg == label]
            if len(pix) >= 4:
                means.setdefault(o.colour, []).append(pix.astype(float).mean(0))
    centres = {c: np.mean(v, 0) for c, v in means.items()}
    assert set(centres) == {"red", "white", "blue", "black", "black-and-white"}
    for a in ("red", "white", "blue", "black"):
        for b in centres:
            if a != b:
                assert np.abs(centres[a] - centres[b]).max() > 40, (a, b, centres[a], centres[b])


@pytest.mark.slow
def test_push_strip_holds_rivals_each_with_a_clear_path_and_right_is_image_u(world):
    crowded, target_nearest, target_not_nearest = 0, 0, 0
    for command in commands_for_task("push"):
        for seed in range(8):
            world.reset(command, seed)
            assert world.target in world.candidates
            assert {(c.colour, c.name) for c in world.candidates} <= set(task_objects("push"))
            objects = [world.target] + world.distractors
            for c in world.candidates:  # every candidate could be pushed without touching another object
                assert PUSH_STRIP[1][0] - 0.01 <= c.start[1] <= PUSH_STRIP[1][1] + 0.01
                for o in objects:
                    if o is c:
                        continue
                    along = (o.start - c.start)[:2] @ world.right[:2]
                    across = abs((o.start - c.start)[0])
                    assert not (0 < along < PUSH_CLEAR_AHEAD and across < c.spec.radius + o.spec.radius), (c, o)
            if len(world.candidates) > 1:
                crowded += 1
                depths = [c.start[0] for c in world.candidates]
                assert min(abs(a - b) for i, a in enumerate(depths) for b in depths[i + 1:]) > 0.06  # other depths
                nearest = world.candidates[int(np.argmin(depths))] is world.target
                target_nearest += nearest
                target_not_nearest += not nearest
    assert crowded >= 16, f"only {crowded} of 32 push scenes have a rival in the strip"
    assert target_nearest > 0 and target_not_nearest > target_nearest // 2
    u0, _ = world.camera.pixel([0.5, 0.0, 0.0])
    u1, _ = world.camera.pixel(np.array([0.5, 0.0, 0.0]) + 0.1 * world.right)
    assert u1 > u0 + 2


@pytest.mark.parametrize("task", ["push", "pick"])
def test_the_scene_alone_does_not_tell_which_candidate_is_the_target(task):
    """For every scene make-up (the objects, and on push which stand in the strip), each candidate
    is the target equally often when every command of the task is asked equally often: a policy
    that ignores the command can do no better than guessing among the candidates."""
    counts: dict[tuple, Counter] = {}
    for command in commands_for_task(task):
        for seed in range(6000 if task == "push" else 4000):
            rng = np.random.default_rng(np.random.SeedSequence([seed, 0]))
            keys, n_strip, candidates = draw_objects(command, rng, (1, 3), 0.75, 0.5)
            assert keys[0] == (command.colour, command.object) and keys[0] in candidates
            assert len(set(keys)) == len(keys) and 2 <= len(keys) <= 4
            make_up = (frozenset(keys), frozenset(keys[:n_strip]), frozenset(candidates))
            counts.setdefault(make_up, Counter())[keys[0]] += 1
    tested = 0
    for (_, _, candidates), c in counts.items():
        n, k = sum(c.values()), len(candidates)
        if k < 2 or n < 150:
            continue
        tested += 1
        for obj in candidates:  # each candidate's share within 4.5 standard errors of 1 / k
            assert abs(c[obj] / n - 1 / k) < 4.5 * math.sqrt((1 / k) * (1 - 1 / k) / n), (sorted(candidates), c)
    assert tested >= 10
    lookalikes = sum(n for (objs, _, _), c in counts.items() for n in [sum(c.values())]
                     if any(LOOKALIKE[o] in objs for o in objs))
    assert lookalikes / sum(sum(c.values()) for c in counts.values()) > 0.35  # same-colour pairs are frequent


@pytest.mark.parametrize("task", ["push", "pick"])
def test_layouts_keep_gaps_and_fit_many_distractors(task):
    command = commands_for_task(task)[0]
    for seed in range(30):
        rng = np.random.default_rng(seed)
        keys, n_strip, _ = draw_objects(command, rng, (4, 6), 0.75, 0.5)  # the held-out "distractors" factor
        poses = place_objects(command, keys, n_strip, rng)
        assert len(poses) == len(keys) >= 5
        for i in range(len(keys)):
            for j in range(i):
                assert math.dist(poses[i][:2], poses[j][:2]) > 0.05


def test_reset_is_deterministic_and_independent_of_history(world):
    world.reset(COMMANDS[2], seed=7)
    a = world.render()[0]
    world.reset(COMMANDS[2], seed=8)
    b = world.render()[0]
    world.apply_action(world.home_state + 0.05)
    world.reset(COMMANDS[2], seed=7)
    assert np.array_equal(a, world.render()[0])
    assert not np.array_equal(a, b)


def test_home_state_and_evaluate_at_start(world):
    world.reset(COMMANDS[0], seed=3)
    assert np.allclose(world.state(), world.home_state, atol=1e-3)
    ev = world.evaluate()
    assert ev["at_home"] and not ev["success"] and not ev["task_done"] and not ev["wrong_object"]
    assert ev["phase"] == "approach"


@pytest.mark.slow
def test_egl_request_runs_and_records_the_backend():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        w = TabletopWorld(image_size=16, renderer="egl")
    assert w.renderer == "egl" or any("falling back to TinyRenderer" in str(c.message) for c in caught)
    w.reset(COMMANDS[0], 0)
    rgb, seg = w.render()
    assert rgb.shape == (16, 16, 3) and (seg == 1).any()
    w.close()


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"renderer": "opengl"}, "sim.renderer"),
        ({"physics_hz": 245}, "sim.physics_hz"),
        ({"n_distractors": [2, 9]}, "sim.n_distractors"),
        ({"image_size": 4}, "sim.image_size"),
        ({"push_crowding": 1.5}, "sim.push_crowding"),
        ({"lookalike": -0.1}, "sim.lookalike"),
    ],
)
def test_bad_config_is_named(kwargs, words):
    with pytest.raises(ValueError, match=words.replace(".", r"\.")):
        TabletopWorld(**kwargs)


def test_bad_action_is_rejected(world):
    world.reset(COMMANDS[0], 0)
    with pytest.raises(ValueError, match="8 finite numbers"):
        world.apply_action(np.zeros(7))


def test_moving_a_distractor_counts_as_wrong_object_and_success_is_strict(world):
    world.reset(COMMANDS[0], seed=4)
    d = world.distractors[0]
    world.apply_action(world.home_state)
    assert not world.evaluate()["wrong_object"]
    pos = world.position(d.uid)
    world.bc.resetBasePositionAndOrientation(d.uid, [pos[0], pos[1] + 0.08, pos[2]], [0, 0, 0, 1])
    world.apply_action(world.home_state)
    ev = world.evaluate()
    assert ev["wrong_object"] and ev["moved"] == [f"{d.colour} {d.name}"]
    assert ev["rival_moved"] == any(d is c for c in world.candidates)  # a rival: the command could name it
    world.bc.resetBasePositionAndOrientation(d.uid, pos.tolist(), [0, 0, 0, 1])
    world.apply_action(world.home_state)
    assert world.evaluate()["wrong_object"], "wrong_object is latched for the episode"
    # The target lifted with the arm home: the task is done, but a distractor moved, so only the
    # lenient success holds.
    pos = world.position(world.target.uid)
    world.bc.resetBasePositionAndOrientation(world.target.uid, [pos[0], pos[1], pos[2] + 0.2], [0, 0, 0, 1])
    ev = world.evaluate()
    assert ev["task_done"] and ev["at_home"] and ev["lenient_success"] and not ev["success"]
