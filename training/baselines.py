"""Baselines the StarGAN is measured against (all work on the same motion images as the model).

- :class:`IdentityBaseline`: the unchanged input (what you get with no emotion transfer at all).
- :class:`PCABaseline`: emotion transfer by PCA latent interpolation, after Irimia et al. 2019: the
  training images (flattened) span a PCA latent space; each emotion has a mean latent code; a gesture is
  moved from its source emotion's mean toward the target's, ``z' = z + strength * (mu_target - mu_source)``,
  and projected back. Extrapolation beyond the data is avoided by clipping the image to [0, 1].
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class IdentityBaseline:
    name = "identity"

    def transfer(self, images: np.ndarray, source: Sequence[int], target: Sequence[int]) -> np.ndarray:
        return np.array(images, dtype=np.float32, copy=True)


class PCABaseline:
    """PCA over flattened images keeping ``variance`` of the variance (at most ``max_components``)."""

    name = "pca"

    def __init__(self, variance: float = 0.95, max_components: int = 32) -> None:
        self.variance = variance
        self.max_components = max_components
        self.mean: np.ndarray | None = None
        self.components: np.ndarray | None = None
        self.class_means: np.ndarray | None = None

    def fit(self, images: np.ndarray, labels: Sequence[int], n_labels: int) -> PCABaseline:
        x = np.asarray(images, np.float64).reshape(len(images), -1)
        labels = np.asarray(labels)
        self.shape = images.shape[1:]
        self.mean = x.mean(axis=0)
        _, s, vt = np.linalg.svd(x - self.mean, full_matrices=False)
        ratio = np.cumsum(s**2) / np.sum(s**2)
        n = int(min(self.max_components, np.searchsorted(ratio, self.variance) + 1))
        self.components = vt[:n]
        z = (x - self.mean) @ self.components.T
        self.class_means = np.stack([
            z[labels == e].mean(axis=0) if np.any(labels == e) else np.zeros(n) for e in range(n_labels)
        ])
        return self

    @property
    def n_components(self) -> int:
        return 0 if self.components is None else len(self.components)

    def transfer(self, images: np.ndarray, source: Sequence[int], target: Sequence[int],
                 strength: float = 1.0) -> np.ndarray:
        if self.components is None:
            raise RuntimeError("PCABaseline is not fitted")
        x = np.asarray(images, np.float64).reshape(len(images), -1)
        z = (x - self.mean) @ self.components.T
        # the residual outside the latent space is kept, so only the emotion shift changes the image
        residual = x - self.mean - z @ self.components
        z = z + strength * (self.class_means[np.asarray(target)] - self.class_means[np.asarray(source)])
        out = self.mean + z @ self.components + residual
        return np.clip(out, 0.0, 1.0).reshape(len(images), *self.shape).astype(np.float32)
