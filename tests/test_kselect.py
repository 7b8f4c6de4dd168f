"""Choosing k by reconstruction error: the library functions and the `emoglove keyframes` command."""

import numpy as np
import pytest

from emoglove.cli import main
from realtime.kselect import choose_k, error_table, reconstruction_error


def polyline(corners, n=200, channels=6, seed=0):
    rng = np.random.default_rng(seed)
    knots = np.array([0, *corners, n - 1])
    pts = rng.uniform(-40, 40, (len(knots), channels))
    t = np.arange(n) / 120.0
    return t, np.stack([np.interp(np.arange(n), knots, pts[:, c]) for c in range(channels)], axis=1)


def test_error_vanishes_once_k_covers_the_corners():
    t, x = polyline([50, 90, 150])
    errors = [reconstruction_error(t, x, k, spline="linear") for k in range(2, 8)]
    assert errors[3] < 1e-9  # k = 5 = 3 corners + 2 endpoints
    assert all(e > 0.1 for e in errors[:3])


def test_spline_error_falls_with_k_on_a_smooth_motion():
    t = np.linspace(0, 2, 241)
    x = 30 * np.sin(2 * np.pi * np.outer(t, [0.7, 1.1, 1.6]))
    errors = [reconstruction_error(t, x, k) for k in (3, 6, 12, 24)]
    assert errors == sorted(errors, reverse=True) and errors[-1] < 0.1 * errors[0]


def test_choose_k():
    assert choose_k([3, 4, 5, 6], [3.0, 1.5, 0.9, 0.5], tolerance=1.0) == 5
    assert choose_k([3, 4, 5], [3.0, 2.0, 2.5], tolerance=1.0) == 4  # never reached: lowest error


def test_error_table_per_type_and_overall():
    motions = [("a", *polyline([60], seed=s)) for s in range(2)] + [("b", *polyline([40, 80, 120], seed=9))]
    table = error_table(motions, range(2, 7), tolerance=1e-6, spline="linear")
    assert table.groups == ["a", "b", "all"] and table.errors.shape == (3, 5)
    assert table.chosen == {"a": 3, "b": 5, "all": 5}
    assert table.counts == {"a": 2, "b": 1, "all": 3}
    md = table.to_markdown()
    assert md.splitlines()[0] == "| k | a | b | all |" and "**k chosen**" in md


def test_short_motions_skip_large_k():
    motions = [("short", *polyline([3], n=6)), ("short", *polyline([40], n=100))]
    table = error_table(motions, [2, 5, 8], spline="linear")
    assert np.isfinite(table.errors).all()  # k = 8 measured on the long motion only


def test_keyframes_command_on_the_synthetic_corpus(capsys):
    pytest.importorskip("glove_io.synth")
    assert main(["keyframes", "--kmin", "4", "--kmax", "6", "--performers", "1"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].startswith("| k | crawling | gripping |") and lines[0].endswith("| all |")
    assert [ln.split("|")[1].strip() for ln in lines[2:5]] == ["4", "5", "6"]
    assert "k chosen for the hand (all actions):" in out


def test_keyframes_command_bad_arguments(capsys):
    assert main(["keyframes", "--kmin", "9", "--kmax", "4"]) == 2
    assert "kmin" in capsys.readouterr().err


def test_the_optimal_error_never_rises_with_k_per_gesture():
    """The default measure is the selection's own objective, so more keys never rebuild worse (the
    PCHIP measure rose for pointing from k = 3 to 4 before); gestures of 111-488 frames, the coarse-to-
    fine search included."""
    from glove_io.synth import generate_gesture

    for action, emotion in (("pointing", "neutral"), ("crawling", "sad"), ("gripping", "angry"),
                            ("impatient", "fearful"), ("pushing", "happy")):
        m = generate_gesture(action, emotion, performer=1, seed=0)
        errors = [reconstruction_error(m.times, m.angles, k) for k in range(3, 13)]
        assert (np.diff(errors) <= 1e-9).all(), (action, emotion, errors)
