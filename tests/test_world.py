"""The tabletop world: scenes, segmentation, camera direction, determinism, config errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from tfa_lightning.core.commands import COMMANDS, SCENE_OBJECTS, commands_for_task
from tfa_lightning.sim.world import PUSH_CLEAR_AHEAD, TabletopWorld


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
def test_push_path_to_the_right_is_clear_and_right_is_image_u(world):
    for command in commands_for_task("push"):
        for seed in range(5):
            world.reset(command, seed)
            t = world.target.start
            for d in world.distractors:
                along = (d.start - t)[:2] @ world.right[:2]
                across = abs((d.start - t)[0])
                assert not (0 < along < PUSH_CLEAR_AHEAD and across < world.target.spec.radius + d.spec.radius), d
    u0, _ = world.camera.pixel([0.5, 0.0, 0.0])
    u1, _ = world.camera.pixel(np.array([0.5, 0.0, 0.0]) + 0.1 * world.right)
    assert u1 > u0 + 2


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
    ],
)
def test_bad_config_is_named(kwargs, words):
    with pytest.raises(ValueError, match=words.replace(".", r"\.")):
        TabletopWorld(**kwargs)


def test_bad_action_is_rejected(world):
    world.reset(COMMANDS[0], 0)
    with pytest.raises(ValueError, match="8 finite numbers"):
        world.apply_action(np.zeros(7))


def test_moving_a_distractor_counts_as_wrong_object(world):
    world.reset(COMMANDS[0], seed=4)
    d = world.distractors[0]
    world.apply_action(world.home_state)
    assert not world.evaluate()["wrong_object"]
    pos = world.position(d.uid)
    world.bc.resetBasePositionAndOrientation(d.uid, [pos[0], pos[1] + 0.08, pos[2]], [0, 0, 0, 1])
    world.apply_action(world.home_state)
    assert world.evaluate()["wrong_object"]
    world.bc.resetBasePositionAndOrientation(d.uid, pos.tolist(), [0, 0, 0, 1])
    world.apply_action(world.home_state)
    assert world.evaluate()["wrong_object"], "wrong_object is latched for the episode"
