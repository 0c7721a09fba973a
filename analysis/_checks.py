"""Input checks shared by the analysis modules: clear ``ValueError`` messages naming the argument and
its allowed range, raised before any computation."""

from __future__ import annotations

import math

import numpy as np

DEFAULT_N_BOOT = 1000
DEFAULT_SEED = 0


def _as_1d(name: str, x, min_len: int = 1) -> np.ndarray:
    """Finite float64 1-D array with at least ``min_len`` entries, else ValueError."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {a.shape}")
    if a.shape[0] < min_len:
        raise ValueError(f"{name} must have at least {min_len} entries, got {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return a


def _check_same_length(**arrays: np.ndarray) -> None:
    lengths = {k: len(v) for k, v in arrays.items() if v is not None}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"arrays must have equal lengths, got {lengths}")


def _check_int(name: str, v, minimum: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v!r}")
    if v < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v}")
    return int(v)


def _check_positive(name: str, v) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {v!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be finite and > 0, got {v!r}")
    return x


def _check_errors(name: str, err, n: int) -> np.ndarray | None:
    if err is None:
        return None
    e = _as_1d(name, err)
    if e.shape[0] != n:
        raise ValueError(f"{name} must have {n} entries, got {e.shape[0]}")
    if np.any(e <= 0):
        raise ValueError(f"{name} must be > 0 everywhere, got min {e.min()}")
    return e


def _check_n_boot(n_boot) -> int:
    """n_boot: 0 (no bootstrap) or >= 2."""
    n = _check_int("n_boot", n_boot, 0)
    if n == 1:
        raise ValueError("n_boot must be 0 (no bootstrap) or >= 2, got 1")
    return n


def _rng(seed) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def _check_samples(phi: np.ndarray, m_samples) -> list[np.ndarray]:
    if len(m_samples) != phi.shape[0]:
        raise ValueError(
            f"m_samples must hold one array per phi ({phi.shape[0]}), got {len(m_samples)}"
        )
    return [_as_1d(f"m_samples[{i}]", s, min_len=2) for i, s in enumerate(m_samples)]
