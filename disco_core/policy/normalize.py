"""Per-dimension min-max normalisation to [-1, 1] (as Chi et al. normalise states and actions)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class Normalizer:
    """x_n = 2 (x - lo) / (hi - lo) - 1 per dimension; a constant dimension maps to x - lo.

    lo, hi: (D,) float arrays."""

    lo: np.ndarray
    hi: np.ndarray

    @staticmethod
    def fit(x: np.ndarray) -> "Normalizer":
        """x: (N, D) samples (any leading shape is flattened) -> the normaliser of their range."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim < 2 or x.shape[0] == 0 or not np.all(np.isfinite(x)):
            raise ValueError(f"x: need finite samples of shape (N, D), got shape {x.shape}")
        flat = x.reshape(-1, x.shape[-1])
        return Normalizer(flat.min(0), flat.max(0))

    def _scale(self) -> np.ndarray:
        span = self.hi - self.lo
        return np.where(span > 1e-9, 2.0 / np.maximum(span, 1e-9), 1.0)

    def _offset(self) -> np.ndarray:
        return np.where(self.hi - self.lo > 1e-9, -1.0, 0.0)

    def normalize(self, x):
        """(..., D) env units -> (..., D) in [-1, 1] over the fitted range (numpy or torch in, same out)."""
        return self._apply(x, lambda v, s, o, lo: (v - lo) * s + o)

    def unnormalize(self, x):
        """(..., D) normalised -> env units; the inverse of :meth:`normalize`."""
        return self._apply(x, lambda v, s, o, lo: (v - o) / s + lo)

    def _apply(self, x, fn):
        if isinstance(x, torch.Tensor):
            as_t = lambda a: torch.as_tensor(a, dtype=x.dtype, device=x.device)
            return fn(x, as_t(self._scale()), as_t(self._offset()), as_t(self.lo))
        return fn(np.asarray(x, dtype=np.float64), self._scale(), self._offset(), self.lo)

    def state(self) -> dict:
        return {"lo": [float(v) for v in self.lo], "hi": [float(v) for v in self.hi]}

    @staticmethod
    def from_state(state: dict) -> "Normalizer":
        return Normalizer(np.asarray(state["lo"], float), np.asarray(state["hi"], float))
