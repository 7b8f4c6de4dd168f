"""Emotion and action vocabularies shared by the corpus, the model, the CLI and the GUI."""

from __future__ import annotations

from glove_io.errors import BadInput

EMOTIONS: tuple[str, ...] = ("angry", "happy", "neutral", "sad", "fearful")
ACTIONS: tuple[str, ...] = (
    "crawling", "gripping", "patting", "impatient", "hand_on_mouse", "pointing", "pushing",
)


def check_emotion(name: str, allowed: tuple[str, ...] = EMOTIONS) -> str:
    """Return ``name`` if it is a known emotion, else raise :class:`BadInput` listing the choices."""
    if name not in allowed:
        raise BadInput(f"unknown emotion {name!r}; expected one of: {', '.join(allowed)}")
    return name


def check_action(name: str) -> str:
    """Return ``name`` if it is a known action (``hand-on-mouse`` is accepted for ``hand_on_mouse``)."""
    name = name.replace("-", "_")
    if name not in ACTIONS:
        raise BadInput(f"unknown action {name!r}; expected one of: {', '.join(ACTIONS)}")
    return name
