"""The synthetic emotional hand-motion corpus (paper Table 1) and the performer behind ``sim://``."""

from glove_io.synth.generate import (
    GENERATOR_VERSION,
    REST_RANGE_S,
    GestureTruth,
    generate_gesture,
    generate_session,
    render_clean,
)

__all__ = [
    "GENERATOR_VERSION",
    "REST_RANGE_S",
    "GestureTruth",
    "generate_gesture",
    "generate_session",
    "render_clean",
]
