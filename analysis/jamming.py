"""What a stress-controlled run does after the jam rule would have stopped it: the rule replayed on the
recorded steps, and the statistics of what follows (issue 28's question "does a jammed run flow again?").

The run is one made with the rule off (``jaxsusp.run(..., jam_ratio=0)``); :func:`replay_jam_rule` feeds its
per-step records, chunk by chunk, to the same rule :func:`jaxsusp.run` applies (``jaxsusp.runner.JamWatch``
with its floor), and :func:`after_jam` measures the rest: strain and time advanced, the mean rate against the
reference rate, chunks that flow again (mean rate above ``excursion`` × the reference) and how many times
flow restarts. Rates are in the internal unit, where the solvent alone shears at γ̇ = σ: σ / γ̇ is the
apparent relative viscosity. Used by ``scripts/jam_continuation.py``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CHUNK", "EXCURSION", "chunk_series", "replay_jam_rule", "after_jam"]

CHUNK = 50  # steps per chunk: the runner's default host-check interval in the campaigns
EXCURSION = 1e-2  # a chunk "flows again" when its mean rate exceeds this fraction of the reference rate


def chunk_series(rheology: dict, sigma: float, chunk: int = CHUNK) -> dict:
    """Per chunk of ``chunk`` recorded steps: cumulative time, strain at its end, mean (net) rate, apparent
    viscosity σ/γ̇, mean contacts, largest overlap, mean dt (a trailing partial chunk is left out)."""
    g, dt = np.asarray(rheology["shear_rate"], float), np.asarray(rheology["dt"], float)
    n = g.size // chunk
    sl = slice(0, n * chunk)
    t = dt[sl].reshape(n, chunk).sum(1)
    rate = (g[sl] * dt[sl]).reshape(n, chunk).sum(1) / t
    last = slice(chunk - 1, n * chunk, chunk)
    with np.errstate(divide="ignore"):
        eta = np.where(rate != 0, sigma / rate, np.inf)
    return {"time": np.cumsum(t), "strain": np.asarray(rheology["strain"], float)[last] + g[last] * dt[last],
            "rate": rate, "eta_app": eta,
            "n_contacts": np.asarray(rheology["n_contacts"], float)[sl].reshape(n, chunk).mean(1),
            "max_overlap": np.asarray(rheology["max_overlap"], float)[sl].reshape(n, chunk).max(1),
            "dt": t / chunk}


def replay_jam_rule(rheology: dict, sigma: float, *, chunk: int = CHUNK, ratio: float = 1e-4,
                    window: float = 0.05) -> dict:
    """Where ``jaxsusp.run``'s jam rule (ratio, strain window, the floor σ/1000) would have stopped the run:
    ``jam_step`` (steps done), ``jam_strain``, ``jam_time``, the reference rate and the reason; ``jam_step``
    None if it never fires."""
    from jaxsusp.runner import JAM_FLOOR_ETA_R, JamWatch

    jam = JamWatch(ratio, window, None, floor=sigma / JAM_FLOOR_ETA_R)
    g, dt, s = (np.asarray(rheology[k], float) for k in ("shear_rate", "dt", "strain"))
    for k in range(0, g.size - chunk + 1, chunk):
        end = k + chunk
        strain_after = float(s[end - 1] + g[end - 1] * dt[end - 1])
        if jam.update(g[k:end], dt[k:end], strain_after):
            return {"jam_step": end, "jam_strain": strain_after, "jam_time": float(np.sum(dt[:end])),
                    "ref_rate": jam.ref, "reason": jam.reason}
    return {"jam_step": None, "ref_rate": jam.ref}


def after_jam(rheology: dict, sigma: float, *, chunk: int = CHUNK, excursion: float = EXCURSION) -> dict:
    """The rule's replay and, where it fires, what the run did afterwards (``after_jam``): chunks, time,
    strain, that time × the reference rate, the mean rate over the reference, the apparent viscosity,
    chunks flowing above ``excursion`` × the reference, flow restarts (a flowing chunk after a non-flowing
    one, or first), the largest rate over the reference, overlaps, contacts, dt."""
    rule = replay_jam_rule(rheology, sigma, chunk=chunk)
    ch = chunk_series(rheology, sigma, chunk)
    out = {"rule": rule, "excursion_fraction_of_ref": excursion,
           "strain_end": float(ch["strain"][-1]) if ch["strain"].size else 0.0,
           "time_end": float(ch["time"][-1]) if ch["time"].size else 0.0}
    if rule["jam_step"] is None:
        return out
    k0 = rule["jam_step"] // chunk
    after = {k: v[k0:] for k, v in ch.items()}
    if after["rate"].size == 0:
        out["after_jam"] = {"chunks": 0}
        return out
    ref = rule["ref_rate"]
    flowing = after["rate"] > excursion * ref
    starts = int(np.sum(flowing[1:] & ~flowing[:-1]) + int(flowing[0]))
    t_after = float(after["time"][-1] - ch["time"][k0 - 1])
    s_after = float(after["strain"][-1] - rule["jam_strain"])
    out["after_jam"] = {
        "chunks": int(flowing.size), "time": t_after, "strain": s_after,
        "time_in_ref_units": t_after * ref,  # the strain the reference rate would have given meanwhile
        "mean_rate_over_ref": (s_after / t_after) / ref if t_after > 0 else float("nan"),
        "eta_apparent": float(sigma) * t_after / s_after if s_after > 0 else float("inf"),
        "flowing_chunks": int(flowing.sum()), "flow_restarts": starts,
        "max_rate_over_ref": float(np.max(after["rate"]) / ref), "min_rate": float(np.min(after["rate"])),
        "max_overlap": float(np.max(after["max_overlap"])), "mean_contacts": float(np.mean(after["n_contacts"])),
        "dt_mean": float(np.mean(after["dt"])),
    }
    return out
