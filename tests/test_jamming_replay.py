"""analysis.jamming on synthetic per-step records of known history: the jam rule replayed chunk by chunk stops
where a brute-force reading of the rule says, and what follows (no restart, or one restart of known length) is
counted right."""

import numpy as np
import pytest

from analysis.jamming import after_jam, chunk_series, replay_jam_rule


def _records(rate: np.ndarray, dt: float = 0.01) -> dict:
    n = rate.size
    d = np.full(n, dt)
    strain = np.concatenate([[0.0], np.cumsum(rate * d)[:-1]])  # a record holds the strain its step starts at
    return {"shear_rate": rate, "dt": d, "strain": strain, "n_contacts": np.full(n, 100.0),
            "max_overlap": np.full(n, 0.01)}


def _brute_force_jam(rate, dt, chunk, ratio, window, floor):
    """The rule read literally: after each chunk, the trailing chunks (≥ 5, lasting ≥ window / ref) moved a net
    strain below ratio · ref · their time, ref being the largest chunk-mean rate before this chunk (≥ floor)."""
    means, ref = [], 0.0
    for k in range(rate.size // chunk):
        means.append(rate[k * chunk:(k + 1) * chunk].mean())
        r = max(ref, floor)
        span = moved = 0.0
        used = 0
        for m in reversed(means):
            span, moved, used = span + chunk * dt, moved + m * chunk * dt, used + 1
            if span >= window / r and used >= 5:
                break
        if span >= window / r and used >= 5 and abs(moved) < ratio * r * span:
            return (k + 1) * chunk
        ref = max(ref, means[-1])
    return None


def test_replay_stops_where_the_rule_says_and_counts_no_restart():
    rate = np.concatenate([np.full(3000, 0.5), 0.5 * np.exp(-np.arange(20000) / 300.0)])
    rec = _records(rate)
    rp = replay_jam_rule(rec, sigma=25.0)
    want = _brute_force_jam(rate, 0.01, 50, 1e-4, 0.05, 25.0 / 1000)
    assert rp["jam_step"] == want and rp["ref_rate"] == pytest.approx(0.5)
    assert rp["jam_strain"] == pytest.approx(float(np.sum(rate[:want] * 0.01)), rel=1e-12)
    out = after_jam(rec, 25.0)
    a = out["after_jam"]
    assert a["flow_restarts"] == 0 and a["flowing_chunks"] == 0 and a["chunks"] == (23000 - want) // 50
    assert a["strain"] == pytest.approx(float(np.sum(rate[want:23000] * 0.01)), rel=1e-9)
    assert a["eta_apparent"] == pytest.approx(25.0 * a["time"] / a["strain"])


def test_a_flow_restart_of_known_length_is_counted_once():
    decay = 0.5 * np.exp(-np.arange(6000) / 300.0)
    rate = np.concatenate([np.full(3000, 0.5), decay, np.full(300, 0.3), np.full(4000, 1e-9)])
    out = after_jam(_records(rate), 25.0)
    a = out["after_jam"]
    assert a["flow_restarts"] == 1 and a["flowing_chunks"] == 6  # 300 steps at 0.3 = 6 chunks above 1e-2 ref
    assert a["max_rate_over_ref"] == pytest.approx(0.3 / 0.5)
    ch = chunk_series(_records(rate), 25.0)
    assert ch["rate"].size == rate.size // 50 and ch["eta_app"][0] == pytest.approx(50.0)


def test_a_run_that_never_jams_has_no_after():
    out = after_jam(_records(np.full(5000, 0.4)), 25.0)
    assert out["rule"]["jam_step"] is None and "after_jam" not in out
