"""Sequences: continuity at the joins (position, attitude incl. quaternion sign, velocity),
airshow order, priors moved with their segments."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aerobat import maneuvers as M


def _jumps(sk):
    dt = sk.dt
    x = sk.x
    dp = np.linalg.norm(np.diff(x[:, 0:3], axis=0), axis=1) / dt
    dq = np.einsum("ti,ti->t", x[1:, 3:7], x[:-1, 3:7])
    dv = np.linalg.norm(np.diff(x[:, 7:10], axis=0), axis=1) / dt
    return dp, dq, dv


@pytest.fixture(scope="module")
def airshow():
    return M.get("airshow").sketch(100.0)


def test_airshow_order_and_segments(airshow):
    names = [s.name.split(":", 1)[1] for s in airshow.segments if s.name != "transition"]
    assert names == list(M.AIRSHOW_ORDER)
    ends = [s.t_end for s in airshow.segments]
    starts = [s.t_start for s in airshow.segments]
    np.testing.assert_allclose(starts[1:], ends[:-1], atol=1e-9)
    assert starts[0] == 0.0 and ends[-1] == pytest.approx(M.get("airshow").duration)


def test_airshow_is_continuous(airshow):
    dp, dq, dv = _jumps(airshow)
    assert dp.max() < 12.0 * 1.01  # never faster than the fastest maneuver (12 m/s)
    assert dq.min() > np.cos(0.5 * 13.0 * airshow.dt)  # no sign flip, |ω| ≤ 13 rad/s
    assert dv.max() < 30.0  # accelerations bounded: no velocity jump
    # at each join the step is no larger than the steps right before and after it
    for s in airshow.segments[1:]:
        k = int(round(s.t_start * airshow.rate_hz))
        for arr in (dp, dv):
            around = np.r_[arr[max(k - 4, 0):k - 1], arr[k + 1:k + 4]]
            assert arr[k - 1:k + 1].max() <= around.max() + 0.05 * max(1.0, around.max())
        assert dq[k - 1:k + 1].min() > 0.999


def test_airshow_stays_above_start_and_finishes_inverted_hover(airshow):
    assert airshow.x[:, 2].max() <= airshow.start_position[2] + 1e-6
    last = airshow.segments[-1]
    assert last.name.endswith("inverted_hover")
    inv = [a for a in airshow.annotations if isinstance(a.prior, M.Inverted)
           and "inverted_hover" in a.label][0]
    mask = inv.active(airshow.t)
    R = Rotation.from_quat(airshow.x[mask][:, [4, 5, 6, 3]]).as_matrix()
    np.testing.assert_allclose(R[:, 2, 2], -1.0, atol=1e-9)


def test_sequence_places_parts_end_to_start():
    parts = [M.get("split_s"), M.get("hurricane"), M.get("loop")]
    seq = M.sequence(parts, name="mini", gap_s=0.5)
    start = ((10.0, 20.0, -40.0), 0.3)
    sk = seq.sketch(50.0, start=start)
    dp, dq, dv = _jumps(sk)
    assert dq.min() > 0.99 and dv.max() < 30.0 and dp.max() < 10.0 * 1.01
    segs = [s for s in sk.segments if s.name != "transition"]
    assert [s.name for s in segs] == ["0:split_s", "1:hurricane", "2:loop"]
    # the hurricane starts where the split-S left off, heading reversed (split-S exits
    # flying the other way): its circle prior lies beside its own start position
    hur = segs[1]
    k = int(round(hur.t_start * 50))
    circ = [a.prior for a in sk.annotations if isinstance(a.prior, M.Circle)][0]
    d = np.hypot(*(sk.x[k, 0:2] - np.array(circ.center[:2])))
    assert d == pytest.approx(M.get("hurricane").params.radius, abs=1e-9)
    yaw_h = Rotation.from_quat(sk.x[k, [4, 5, 6, 3]]).as_euler("ZYX")[0]
    assert np.cos(yaw_h - (0.3 + np.pi)) == pytest.approx(1.0, abs=1e-9)
    # each part's priors hold in their windows, in world coordinates
    for a, mask in zip(sk.annotations, sk.prior_masks(), strict=True):
        if mask.any():
            np.testing.assert_allclose(a.residual(sk.x[mask]), 0.0, atol=1e-9)


def test_sequence_rejects_bad_parts():
    with pytest.raises(ValueError, match="^SequenceParams.parts"):
        M.sequence([])
    with pytest.raises(ValueError, match="^SequenceParams.parts"):
        M.sequence(["loop"])
    with pytest.raises(ValueError, match="^SequenceParams.gap_s"):
        M.sequence([M.get("loop")], gap_s=0.0)
