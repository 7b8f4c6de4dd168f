"""Eq. 6 in torch: keyframe durations of a batch of motion images, for the generator's timing prior.

Why: a per-pixel fit (the generator's affine prior, and the L1 pair loss) predicts each velocity pixel
toward its conditional mean. Where an emotion shifts the fingers in phase (fearful's per-finger lags),
the velocity pixels correlate less with the input's than the angle pixels do, and Eq. 6 then divides
sample-specific angle steps by near-mean velocities: the intervals at the start and end of a gesture
come out several times too long for some takes. Fearful came out 1.22 x its input before any training
against a true 1.02 x, and was judged sad. The timing prior (``StarGANConfig.timing_prior``) instead
builds the output's velocity pixels from its own angle steps and the input's durations warped per
emotion and interval, so Eq. 6 gives those durations back by construction.

:func:`image_durations` is :func:`realtime.timing.durations_from_velocities` (least squares over
channels, without the runtime's guards) as a differentiable function of the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


def image_durations(images: torch.Tensor, p_min: torch.Tensor, p_max: torch.Tensor, n_values: int,
                    min_duration_s: float = 1e-3) -> torch.Tensor:
    """(B, 3, k, W) images in [0, 1] -> (B, k-1) seconds: dt_i = sum_c v_c dk_c / sum_c v_c^2.

    ``p_min``/``p_max`` (3, W): the codec's ranges; the first ``n_values`` columns are angles, the rest
    their Eq. 3 velocities (row 0 holds none).
    """
    span = (p_max - p_min)[None, :, None, :]
    p = images * span + p_min[None, :, None, :]  # Eq. 5
    values, vel = p[..., :n_values], p[..., n_values:]
    dk = (values[:, :, 1:] - values[:, :, :-1]).transpose(1, 2).flatten(2)  # (B, k-1, 3J)
    v = vel[:, :, 1:].transpose(1, 2).flatten(2)
    dt = (v * dk).sum(-1) / ((v * v).sum(-1) + 1e-9)
    return dt.clamp_min(min_duration_s)


@dataclass
class ImageTiming:
    """The codec's p_min/p_max ((3, W), W = 2J: J angle columns, then J velocity columns)."""

    p_min: torch.Tensor
    p_max: torch.Tensor
    n_values: int

    @classmethod
    def from_codec(cls, codec) -> ImageTiming | None:
        """None for a layout without velocity columns (no timing in the image)."""
        if not getattr(codec, "has_velocity", False) or getattr(codec, "normalization", None) is None:
            return None
        norm = codec.normalization
        return cls(torch.as_tensor(norm.p_min, dtype=torch.float32),
                   torch.as_tensor(norm.p_max, dtype=torch.float32), int(codec.n_joints))

    def durations(self, images: torch.Tensor) -> torch.Tensor:
        return image_durations(images, self.p_min, self.p_max, self.n_values)
