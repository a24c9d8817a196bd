"""The flight corpus: coverage of the flight regimes, stick spectrum, seeding, signals.

References: SciPy's logarithmic chirp, Welch spectra of the same corpus flown without
excitation, the trim speed of the forward-flight segments.
"""

import dataclasses

import numpy as np
import pytest
from scipy.signal import chirp as scipy_chirp
from scipy.signal import welch

from aerobat.pilot import corpus as C

CFG = C.CorpusConfig(segment_s=15.0, use_planner=False)
BANDS = ((0.1, 0.3), (0.3, 1.0), (1.0, 3.0), (3.0, 5.0))


@pytest.fixture(scope="module")
def small_corpus():
    return C.corpus(1.0, seed=0, config=CFG)


@pytest.fixture(scope="module")
def unexcited():
    quiet = dataclasses.replace(CFG, sweep_amplitude=(0, 0, 0, 0), multisine_rms=(0, 0, 0, 0),
                                excursion_amplitude=0.0)
    return C.corpus(1.0, seed=0, config=quiet)


def _band_power(logs):
    """Mean Welch PSD of each stick (4,) in each band, averaged over the segments."""
    out = np.zeros((len(BANDS), 4))
    for lg in logs:
        f, P = welch(lg.u - lg.u.mean(0), fs=lg.rate_hz, nperseg=512, axis=0)
        for b, (lo, hi) in enumerate(BANDS):
            m = (f >= lo) & (f <= hi)
            out[b] += P[m].mean(0)
    return out / len(logs)


def test_schedule_covers_the_regimes(small_corpus):
    kinds = [lg.info["corpus"]["kind"] for lg in small_corpus]
    assert kinds == ["hover_sweep", "forward", "hover_sweep", "aerobatic"]
    assert sum(lg.duration for lg in small_corpus) == pytest.approx(60.0, abs=0.1)
    long = C.segment_schedule(8.0)
    sticks = {k for k, _ in long if k.startswith("hover_sweep")}
    assert sticks == {f"hover_sweep:{i}" for i in range(4)}
    assert sum(d for _, d in long) == pytest.approx(480.0)
    for lg in small_corpus:
        assert lg.info["status"] == "OK" and lg.source == "corpus"
        assert lg.extras["excitation"].shape == (lg.t.size, 4)


def test_every_stick_excited_over_a_wide_band(small_corpus, unexcited):
    P = _band_power(small_corpus)
    P0 = _band_power(unexcited)
    # every stick, every band 0.1-5 Hz: the excitation at least doubles the stick power of
    # the same flights flown without it (the pilot's own corrections and stick noise) ...
    assert np.all(P > 2.0 * P0), (P / P0).round(1)
    # ... and no band is starved: PSD >= 5e-5 /Hz (rms >= 0.007 per Hz of band)
    assert np.all(P > 5e-5), P


def test_forward_segments_fly_at_their_speed(small_corpus):
    for lg in small_corpus:
        if lg.info["corpus"]["kind"] == "forward":
            v = lg.extras["x_true"][:, 7:10]
            speed = np.linalg.norm(v, axis=1).mean()
            assert speed == pytest.approx(lg.info["corpus"]["speed_mps"], rel=0.15)


def test_same_seed_identical_and_prefix_stable(small_corpus):
    short = C.corpus(0.5, seed=0, config=CFG)  # the first two segments of the same corpus
    for a, b in zip(short, small_corpus[:2], strict=True):
        np.testing.assert_array_equal(a.u, b.u)
        np.testing.assert_array_equal(a.x, b.x)
    other = C.corpus(0.25, seed=1, config=CFG)
    assert not np.array_equal(other[0].u, small_corpus[0].u)


def test_chirp_matches_scipy():
    n, dt = 1500, 0.01
    t = np.arange(n) * dt
    mine = C.chirp(n, dt, 0.1, 5.0, 0.3, up=True, phase=0.7, taper_s=0.0)
    ref = 0.3 * scipy_chirp(t, f0=0.1, t1=t[-1], f1=5.0, method="logarithmic",
                            phi=np.degrees(0.7 - np.pi / 2))
    np.testing.assert_allclose(mine, ref, atol=1e-9)
    down = C.chirp(n, dt, 0.1, 5.0, 0.3, up=False, phase=0.7, taper_s=0.0)
    ref = 0.3 * scipy_chirp(t, f0=5.0, t1=t[-1], f1=0.1, method="logarithmic",
                            phi=np.degrees(0.7 - np.pi / 2))
    np.testing.assert_allclose(down, ref, atol=1e-9)


def test_multisine_rms_and_band():
    rng = np.random.default_rng(0)
    x = C.multisine(20000, 0.01, 0.1, 5.0, 0.05, 12, rng, taper_s=0.0)
    assert np.sqrt(np.mean(x ** 2)) == pytest.approx(0.05, rel=0.1)
    f, P = welch(x, fs=100.0, nperseg=4096)
    assert P[(f > 6.0)].sum() < 1e-3 * P.sum()


def test_write_corpus(tmp_path, small_corpus):
    from aerobat.logs import load

    paths = C.write_corpus(small_corpus[:2], tmp_path)
    assert [p.name for p in paths] == ["segment_000.npz", "segment_001.npz", "manifest.json"]
    np.testing.assert_array_equal(load(paths[1]).u, small_corpus[1].u)


def test_bad_inputs():
    with pytest.raises(ValueError, match="minutes"):
        C.corpus(0.0)
    with pytest.raises(ValueError, match="seed"):
        C.corpus(1.0, seed=-2)
    with pytest.raises(ValueError, match="sweep_amplitude"):
        C.CorpusConfig(sweep_amplitude=(0.1, 0.1))
    with pytest.raises(ValueError, match="f_max_hz"):
        C.CorpusConfig(f_min_hz=5.0, f_max_hz=1.0)
