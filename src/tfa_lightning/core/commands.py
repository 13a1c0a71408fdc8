"""The paper's ten commands (Table 1), their vocabulary and their tags.

Everything that turns a sentence into numbers lives here, so the world, the
dataset, the teacher and the policy all agree on one vocabulary:

- ``VOCAB``: the words of all command sentences (the paper's |V| = 20; we have
  21 because "black-and-white" contributes "and"); token ids start at 1, 0 is
  padding for the teacher's text LSTM.
- ``bag_of_words``: the paper's I_c in {0,1}^|V| (index i = word VOCAB[i]).
- object and colour tags: the discriminator's classes (|s| objects, |c|
  colours; the fake class is index |s| resp. |c|, the "+1" of the paper).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

TASKS = ("pick", "push")

# (task, colour, object) exactly as Table 1 lists them.
_TABLE1 = (
    ("pick", "red", "bowl"),
    ("pick", "white", "towel"),
    ("pick", "blue", "ring"),
    ("pick", "black", "dumbbell"),
    ("pick", "white", "plate"),
    ("pick", "red", "bubbles"),
    ("push", "red", "bowl"),
    ("push", "white", "plate"),
    ("push", "blue", "box"),
    ("push", "black-and-white", "qr box"),
)

TEMPLATES = {
    "pick": "pick up the {colour} {object}",
    "push": "push the {colour} {object} from left to right",
}

OBJECT_CLASSES: tuple[str, ...] = tuple(sorted({o for _, _, o in _TABLE1}))
COLOUR_CLASSES: tuple[str, ...] = tuple(sorted({c for _, c, _ in _TABLE1}))

# Every scene object of the vocabulary: (colour, object) pairs, task-agnostic.
SCENE_OBJECTS: tuple[tuple[str, str], ...] = tuple(sorted({(c, o) for _, c, o in _TABLE1}))

# Look-alikes: every scene object's same-colour partner (the dumbbell and the QR box share
# "black"), one perfect matching, so that adding "the partner of a random object" treats every
# object alike and a scene never hints at which object its command names.
_PARTNERS = (
    (("red", "bowl"), ("red", "bubbles")),
    (("white", "plate"), ("white", "towel")),
    (("blue", "box"), ("blue", "ring")),
    (("black", "dumbbell"), ("black-and-white", "qr box")),
)
LOOKALIKE: dict[tuple[str, str], tuple[str, str]] = {
    **{a: b for a, b in _PARTNERS}, **{b: a for a, b in _PARTNERS}
}


def words(sentence: str) -> list[str]:
    """Lower-case words of a sentence; hyphens split words ("black-and-white")."""
    return [w for w in re.split(r"[\s\-]+", sentence.strip().lower()) if w]


def _vocab() -> tuple[str, ...]:
    seen: list[str] = []
    for task, colour, obj in _TABLE1:
        for w in words(TEMPLATES[task].format(colour=colour, object=obj)):
            if w not in seen:
                seen.append(w)
    return tuple(seen)


VOCAB: tuple[str, ...] = _vocab()
WORD_INDEX = {w: i for i, w in enumerate(VOCAB)}
PAD = 0  # token id 0 is padding; word VOCAB[i] has token id i + 1
MAX_TOKENS = max(len(words(TEMPLATES[t].format(colour=c, object=o))) for t, c, o in _TABLE1)


@dataclass(frozen=True)
class Command:
    """One command of Table 1: a sentence plus the tags the networks use."""

    task: str
    colour: str
    object: str

    @property
    def sentence(self) -> str:
        return TEMPLATES[self.task].format(colour=self.colour, object=self.object)

    @property
    def object_id(self) -> int:
        return OBJECT_CLASSES.index(self.object)

    @property
    def colour_id(self) -> int:
        return COLOUR_CLASSES.index(self.colour)

    @property
    def name(self) -> str:
        """File-system friendly id, e.g. ``push_blue_box``."""
        return re.sub(r"[^a-z0-9]+", "_", f"{self.task} {self.colour} {self.object}").strip("_")

    def tokens(self) -> np.ndarray:
        return tokenize(self.sentence)

    def bag_of_words(self) -> np.ndarray:
        return bag_of_words(self.sentence)

    def __str__(self) -> str:  # pragma: no cover - convenience
        return self.sentence


COMMANDS: tuple[Command, ...] = tuple(Command(t, c, o) for t, c, o in _TABLE1)

# Object and colour words, in VOCAB order, and their indices: the words that say where to look
# (the attention metrics' word retrieval leaves out words every command shares).
CONTENT_WORDS: tuple[str, ...] = tuple(
    w for w in VOCAB if any(w in words(c.object) + words(c.colour) for c in COMMANDS)
)
CONTENT_INDEX: tuple[int, ...] = tuple(WORD_INDEX[w] for w in CONTENT_WORDS)


def commands_for_task(task: str) -> tuple[Command, ...]:
    """Commands of ``pick``, ``push`` or ``all``."""
    if task == "all":
        return COMMANDS
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}: use one of {', '.join(TASKS)} or 'all'")
    return tuple(c for c in COMMANDS if c.task == task)


def task_objects(task: str) -> tuple[tuple[str, str], ...]:
    """The (colour, object) pairs that commands of ``task`` (or ``all``) name, in SCENE_OBJECTS order."""
    named = {(c.colour, c.object) for c in commands_for_task(task)}
    return tuple(o for o in SCENE_OBJECTS if o in named)


def tokenize(sentence: str, length: int = MAX_TOKENS) -> np.ndarray:
    """Token ids (1-based, 0 = padding) of a sentence, padded to ``length``.

    Raises a ValueError naming every word that is not in the vocabulary.
    """
    ws = words(sentence)
    unknown = [w for w in ws if w not in WORD_INDEX]
    if unknown:
        raise ValueError(
            f"command {sentence!r} has words outside the vocabulary: {unknown}; "
            f"known words: {' '.join(VOCAB)}"
        )
    if len(ws) > length:
        raise ValueError(f"command {sentence!r} has {len(ws)} words, more than {length}")
    out = np.zeros(length, dtype=np.int64)
    out[: len(ws)] = [WORD_INDEX[w] + 1 for w in ws]
    return out


def bag_of_words(sentence: str) -> np.ndarray:
    """The paper's I_c: 1 for each vocabulary word in the sentence."""
    bow = np.zeros(len(VOCAB), dtype=np.float32)
    for t in tokenize(sentence):
        if t != PAD:
            bow[t - 1] = 1.0
    return bow


# The white Panda arm, in every frame. Counted among a scene's objects (the teacher's
# ``robot_in_labels: true``), it makes "white" said in every scene, so nothing ever teaches the
# teacher that the gripper is not what "white" means; left out (the default), the scenes without a
# white object (82 of task=all's 600) say "white" is not there, gripper or not.
ROBOT: tuple[str, str] = ("white", "robot")


def scene_object(name: str) -> tuple[str, str]:
    """The (colour, object) of a scene object named like an episode's meta ("black dumbbell")."""
    for c, o in SCENE_OBJECTS:
        if name == f"{c} {o}":
            return c, o
    raise ValueError(f"{name!r} is not a scene object; known: {', '.join(f'{c} {o}' for c, o in SCENE_OBJECTS)}")


def absent_target(command: Command, present: list[tuple[str, str]]) -> tuple[np.ndarray, np.ndarray]:
    """The teacher's word target and weight [|V|] for a command whose object is *not* in the scene.

    The command's colour and object words are 0 (nothing in view can say them) unless some
    present object is also described by that word (a red distractor may say "red"; ``present``
    may hold :data:`ROBOT`, which says "white"): then, like every other word, they get weight 0.
    Only scene-level labels (which objects were placed) are used, never pixels. This is what breaks "attention as a code": a teacher
    that names the words from a fixed region (the robot arm) whatever the scene gets them
    wrong here, so only looking at the object itself remains.
    """
    said = {w for c, o in present for w in words(c) + words(o)}
    target = np.zeros(len(VOCAB), dtype=np.float32)
    weight = np.zeros(len(VOCAB), dtype=np.float32)
    for w in words(command.colour) + words(command.object):
        if w not in said:
            weight[WORD_INDEX[w]] = 1.0
    return target, weight


def scene_words(present: list[tuple[str, str]]) -> tuple[np.ndarray, np.ndarray]:
    """Which content words some object of the scene says: target and weight [|V|] for the teacher's
    region detector (multiple-instance learning: some region says each of these words, none says
    the others). Scene-level labels only (which objects were placed), never pixels; words shared by
    every command ("push", "the", ...) get weight 0."""
    said = {w for c, o in present for w in words(c) + words(o)}
    target = np.zeros(len(VOCAB), dtype=np.float32)
    weight = np.zeros(len(VOCAB), dtype=np.float32)
    for i in CONTENT_INDEX:
        weight[i] = 1.0
        target[i] = float(VOCAB[i] in said)
    return target, weight


def parse_command(text: str) -> Command:
    """The Command whose sentence (or name) is ``text``; a clear error otherwise."""
    key = " ".join(words(text))
    for c in COMMANDS:
        if key == " ".join(words(c.sentence)) or text == c.name:
            return c
    tokenize(text)  # raises for out-of-vocabulary words first: the more useful message
    raise ValueError(
        f"{text!r} is not one of the paper's commands; use one of: "
        + "; ".join(c.sentence for c in COMMANDS)
    )
