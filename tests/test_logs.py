"""Flight logs: exact NPZ round trip, every rejection, corrupted files, CSV, atomic writes."""

import json
import os
import stat

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from aerobat.io_utils import atomic_write, atomic_write_json, atomic_write_text
from aerobat.logs import CSV_COLUMNS, FORMAT, FlightLog, LogError, load, save, to_csv


def make_arrays(T, seed=0):
    r = np.random.default_rng(seed)
    t = np.cumsum(r.uniform(0.001, 0.02, T)) + r.normal()
    x = np.empty((T, 13))
    q = Rotation.random(T, random_state=seed).as_quat()
    x[:, 3] = q[:, 3]
    x[:, 4:7] = q[:, 0:3]
    x[:, 7:13] = r.normal(size=(T, 6))
    # positions the velocities' trapezoid integral (the reader checks the two agree)
    steps = 0.5 * (x[1:, 7:10] + x[:-1, 7:10]) * np.diff(t)[:, None]
    x[:, 0:3] = r.normal(size=3) + np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    u = r.uniform(-1, 1, (T, 4))
    u[0] = [1.0, -1.0, 0.0, -0.0]
    return t, x, u


def make_log(T=30, seed=0, **kw):
    t, x, u = make_arrays(T, seed)
    r = np.random.default_rng(seed + 1)
    args = dict(
        t=t, x=x, u=u, rate_hz=100.0, source="sim", maneuver="flip", seed=seed,
        extras={
            "x_true": x + 0.0,
            "P_diag": r.uniform(0, 1, (T, 12)),
            "imu.t": np.arange(3 * T) / 333.0,
            "imu.gyro_radps": r.normal(size=(3 * T, 3)),
            "vision.t": np.array([0.1, 0.2]),
            "vision.var_m2": np.array([1e-4, 1000.0]),
        },
        info={"events": [{"t": 0.5, "kind": "fallback"}], "status": "ok", "ü": [1, 2.5, None]},
    )
    args.update(kw)
    return FlightLog(**args)


def assert_same_log(a, b):
    for name in ("t", "x", "u"):
        pa, pb = getattr(a, name), getattr(b, name)
        assert pa.dtype == pb.dtype == np.float64
        assert pa.shape == pb.shape
        assert np.array_equal(pa.view(np.uint64), pb.view(np.uint64))  # bit-identical
    assert list(a.extras) == list(b.extras)
    for k in a.extras:
        assert a.extras[k].shape == b.extras[k].shape
        assert np.array_equal(a.extras[k].view(np.uint64), b.extras[k].view(np.uint64))
    assert a.metadata() == b.metadata()
    assert json.dumps(a.metadata()) == json.dumps(b.metadata())
    assert a.format == b.format == FORMAT


# -- round trip ----------------------------------------------------------------------


def test_npz_round_trip_exact(tmp_path):
    log = make_log()
    p = save(log, tmp_path / "flight.npz")
    back = load(p)
    assert_same_log(log, back)
    assert back.info["ü"] == [1, 2.5, None] and back.seed == 0 and back.maneuver == "flip"
    with np.load(p, allow_pickle=False) as f:
        assert sorted(f.keys()) == sorted(
            ["format", "metadata", "t", "x", "u"] + [f"extra.{k}" for k in log.extras]
        )
        assert f["format"].shape == () and str(f["format"]) == "aerobat.flightlog/1"
        assert f["metadata"].dtype.kind == "U" and f["metadata"].shape == ()


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(T=st.integers(1, 40), seed=st.integers(0, 10_000), rate=st.floats(0.1, 1e4),
       s=st.none() | st.integers(0, 2**63))
def test_npz_round_trip_property(tmp_path, T, seed, rate, s):
    t, x, u = make_arrays(T, seed)
    log = FlightLog(t=t, x=x, u=u, rate_hz=rate, source="pilot", seed=s,
                    extras={"w": np.full((T, 2, 2), -0.0)})
    back = load(save(log, tmp_path / "p.npz"))
    assert_same_log(log, back)


def test_pickle_round_trip_exact():
    """Logs travel to and from worker processes (aerobat.experiments.parallel)."""
    import pickle

    a = make_log()
    b = pickle.loads(pickle.dumps(a))
    assert_same_log(a, b)
    assert not b.x.flags.writeable and not b.extras["x_true"].flags.writeable
    with pytest.raises(TypeError):
        b.extras["new"] = np.zeros(3)


def test_minimal_log_and_helpers():
    t, x, u = make_arrays(1)
    log = FlightLog(t=t, x=x, u=u, rate_hz=50, source="real")
    assert log.n_samples == 1 and log.duration == 0.0 and log.rate_hz == 50.0
    assert isinstance(log.rate_hz, float) and log.seed is None and dict(log.extras) == {}


def test_arrays_read_only_and_copied():
    t, x, u = make_arrays(5)
    log = FlightLog(t=t, x=x, u=u, rate_hz=10.0, source="sim", extras={"a": x.copy()})
    x[0, 0] = 123.0
    assert log.x[0, 0] != 123.0
    with pytest.raises(ValueError):
        log.x[0, 0] = 1.0
    with pytest.raises(ValueError):
        log.extras["a"][0, 0] = 1.0
    with pytest.raises(TypeError):
        log.extras["b"] = x  # type: ignore[index]


def test_euler_matches_scipy():
    log = make_log(T=20, seed=3)
    q = log.x[:, 3:7]
    ref = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_euler("ZYX")[:, ::-1]  # roll, pitch, yaw
    np.testing.assert_allclose(log.euler(), ref, atol=1e-9)
    assert log.euler().shape == (20, 3)


def test_duration_and_slice_time():
    log = make_log(T=50, seed=2)
    assert log.duration == pytest.approx(log.t[-1] - log.t[0])
    t0, t1 = log.t[10], log.t[30]
    s = log.slice_time(t0, t1)
    assert np.array_equal(s.t, log.t[10:31]) and np.array_equal(s.x, log.x[10:31])
    assert np.array_equal(s.u, log.u[10:31])
    assert np.array_equal(s.extras["P_diag"], log.extras["P_diag"][10:31])
    imu_t = log.extras["imu.t"]
    keep = (imu_t >= t0) & (imu_t <= t1)
    assert np.array_equal(s.extras["imu.t"], imu_t[keep])
    assert np.array_equal(s.extras["imu.gyro_radps"], log.extras["imu.gyro_radps"][keep])
    assert s.metadata() == log.metadata()
    with pytest.raises(LogError, match="slice_time"):
        log.slice_time(1e6, 2e6)
    with pytest.raises(LogError, match="slice_time"):
        log.slice_time(t1, t0)


# -- rejection -----------------------------------------------------------------------


def rejects(field_name, **changes):
    t, x, u = make_arrays(10)
    args = dict(t=t, x=x, u=u, rate_hz=100.0, source="sim")
    args.update(changes)
    with pytest.raises(LogError) as exc:
        FlightLog(**args)
    msg = str(exc.value)
    assert "\n" not in msg
    assert f"field '{field_name}" in msg or f"field \"{field_name}" in msg, msg
    return msg


def test_rejects_shapes_and_dtypes():
    t, x, u = make_arrays(10)
    msg = rejects("x", x=x[:, :12].copy())
    assert msg == "field 'x': shape (10, 12), expected (T, 13)"
    rejects("u", u=u[:, :3].copy())
    rejects("x", x=x[:9].copy())
    rejects("u", u=u[:8].copy())
    rejects("t", t=t[None, :])
    rejects("t", t=np.zeros(0))
    rejects("x", x=x.astype(np.float32))
    rejects("t", t=np.arange(10))
    rejects("u", u=u.tolist())
    rejects("x", x=x[None])


@settings(max_examples=30, deadline=None)
@given(which=st.sampled_from(["t", "x", "u"]), idx=st.integers(0, 10_000),
       bad=st.sampled_from([np.nan, np.inf, -np.inf]))
def test_rejects_non_finite(which, idx, bad):
    arrays = dict(zip(("t", "x", "u"), make_arrays(10), strict=True))
    a = arrays[which]
    a.flat[idx % a.size] = bad
    msg = rejects(which, **arrays)
    assert "non-finite" in msg


@settings(max_examples=30, deadline=None)
@given(k=st.integers(1, 9), step=st.sampled_from([0.0, -1e-12, -1.0]))
def test_rejects_non_increasing_time(k, step):
    t, _, _ = make_arrays(10)
    t[k] = t[k - 1] + step
    msg = rejects("t", t=t)
    assert "strictly increasing" in msg


def test_quaternion_norm_tolerance():
    t, x, u = make_arrays(10)
    x[4, 3:7] *= 1.0 + 2e-6
    assert "quaternion" in rejects("x", x=x)
    x[4, 3:7] *= (1.0 + 5e-7) / (1.0 + 2e-6)
    FlightLog(t=t, x=x, u=u, rate_hz=1.0, source="sim")


@settings(max_examples=30, deadline=None)
@given(k=st.integers(0, 9), j=st.integers(0, 3), sign=st.sampled_from([-1.0, 1.0]),
       excess=st.floats(2e-9, 1e3))
def test_rejects_sticks_out_of_range(k, j, sign, excess):
    t, x, u = make_arrays(10)
    u[k, j] = sign * (1.0 + excess)
    assert f"u{j + 1}" in rejects("u", u=u)


def test_stick_tolerance_accepts_rounding():
    t, x, u = make_arrays(10)
    u[3, 2] = 1.0 + 5e-10
    FlightLog(t=t, x=x, u=u, rate_hz=1.0, source="sim")


def test_rejects_metadata():
    assert "unknown format version" in rejects("format", format="aerobat.flightlog/2")
    rejects("rate_hz", rate_hz=0.0)
    rejects("rate_hz", rate_hz=float("nan"))
    rejects("rate_hz", rate_hz="100")
    rejects("rate_hz", rate_hz=True)
    rejects("source", source="")
    rejects("source", source=3)
    rejects("maneuver", maneuver="a\nb")
    rejects("seed", seed=-1)
    rejects("seed", seed=1.5)
    rejects("seed", seed=True)
    rejects("info", info={"a": np.zeros(2)})
    rejects("info", info={"a": float("nan")})
    rejects("info", info=[1, 2])


def test_rejects_extras():
    t, x, u = make_arrays(10)
    rejects("extras", extras={"bad name": x})
    rejects("extras", extras={"a.b.c": x})
    rejects("extras", extras=[("a", x)])
    rejects("extras['a']", extras={"a": x[:9]})
    rejects("extras['a']", extras={"a": x.astype(np.float32)})
    rejects("extras['a']", extras={"a": np.array(1.0)})
    bad = x.copy()
    bad[2, 2] = np.nan
    rejects("extras['a']", extras={"a": bad})
    rejects("extras['imu.g']", extras={"imu.g": np.zeros((5, 3))})
    rejects("extras['imu.g']", extras={"imu.t": np.arange(4.0), "imu.g": np.zeros((5, 3))})
    rejects("extras['imu.t']", extras={"imu.t": np.array([0.0, 0.0])})
    rejects("extras['imu.t']", extras={"imu.t": np.zeros((2, 2))})


# -- files ---------------------------------------------------------------------------


def write_npz(path, **arrays):
    with open(path, "wb") as f:
        np.savez(f, **arrays)


def good_arrays(log):
    return {
        "format": np.array(FORMAT),
        "metadata": np.array(json.dumps(log.metadata())),
        "t": log.t, "x": log.x, "u": log.u,
    }


def test_load_errors_name_the_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    log = make_log(T=10, extras={})
    a = good_arrays(log)
    write_npz("flight.npz", **{**a, "x": np.zeros((10, 12))})
    with pytest.raises(LogError) as exc:
        load("flight.npz")
    assert str(exc.value) == "flight.npz: field 'x': shape (10, 12), expected (T, 13)"

    cases = {
        "unknown.npz": ({**a, "y": log.t}, "unknown key"),
        "missing.npz": ({k: v for k, v in a.items() if k != "u"}, "missing key"),
        "version.npz": ({**a, "format": np.array("aerobat.flightlog/9")}, "format version"),
        "fmt_type.npz": ({**a, "format": np.array([1.0])}, "'format'"),
        "meta_key.npz": ({**a, "metadata": np.array(json.dumps({**log.metadata(), "z": 1}))},
                         "'metadata'"),
        "meta_json.npz": ({**a, "metadata": np.array("{not json")}, "'metadata'"),
        "meta_list.npz": ({**a, "metadata": np.array("[1, 2]")}, "'metadata'"),
        "seed.npz": ({**a, "metadata": np.array(json.dumps({**log.metadata(), "seed": "7"}))},
                     "'seed'"),
        "int_t.npz": ({**a, "t": np.arange(10)}, "'t'"),
        "pickled.npz": ({**a, "x": np.array([{"a": 1}], dtype=object)}, "flight log"),
    }
    for name, (arrays, msg) in cases.items():
        write_npz(name, **arrays)
        with pytest.raises(LogError) as exc:
            load(name)
        text = str(exc.value)
        assert text.startswith(f"{name}: ") and msg in text and "\n" not in text, text
    with pytest.raises(FileNotFoundError):
        load("absent.npz")


def test_truncated_and_corrupted_files(tmp_path):
    log = make_log(T=40)
    p = save(log, tmp_path / "f.npz")
    raw = p.read_bytes()
    variants = {
        "half.npz": raw[: len(raw) // 2],
        "head.npz": raw[:100],
        "empty.npz": b"",
        "garbage.npz": bytes(range(256)) * 10,
        "text.npz": b"t,px\n0,1\n",
    }
    # flip a byte inside the stored x array (its data, not the zip structure)
    with np.load(p) as f:
        xbytes = f["x"].tobytes()
    i = raw.find(xbytes[:64])
    assert i > 0
    flipped = bytearray(raw)
    flipped[i + 200] ^= 0x40
    variants["flipped.npz"] = bytes(flipped)
    np.save(tmp_path / "single.npy", log.x)
    variants["single.npz"] = (tmp_path / "single.npy").read_bytes()
    for name, content in variants.items():
        q = tmp_path / name
        q.write_bytes(content)
        with pytest.raises(LogError) as exc:
            load(q)
        assert str(exc.value).startswith(f"{q}: ") and "\n" not in str(exc.value), name


def test_csv_export_reads_back_exactly(tmp_path):
    log = make_log(T=25, seed=4)
    p = to_csv(log, tmp_path / "f.csv")
    lines = p.read_text().splitlines()
    assert lines[0] == "t,px,py,pz,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz,u1,u2,u3,u4"
    assert tuple(lines[0].split(",")) == CSV_COLUMNS and len(lines) == 26
    data = np.loadtxt(p, delimiter=",", skiprows=1)
    assert np.array_equal(data, np.column_stack([log.t, log.x, log.u]))


# -- atomic writes -------------------------------------------------------------------


def test_failing_write_leaves_nothing(tmp_path):
    dest = tmp_path / "out.npz"

    def bad_writer(f):
        f.write(b"partial content")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        atomic_write(dest, bad_writer)
    assert list(tmp_path.iterdir()) == []


def test_failing_write_keeps_old_file(tmp_path):
    dest = tmp_path / "old.txt"
    dest.write_text("old")

    def bad_writer(f):
        f.write("new but incomplete")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(dest, bad_writer, text=True)
    assert dest.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.txt"]


def test_failing_save_and_csv_leave_nothing(tmp_path, monkeypatch):
    log = make_log(T=10)

    def boom(f, *args, **kwargs):
        f.write(b"PK\x03\x04 half a zip" if "b" in f.mode else "t,px\n0.0,")
        raise OSError("no space left on device")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(OSError, match="no space"):
        save(log, tmp_path / "f.npz")
    monkeypatch.setattr(np, "savetxt", boom)
    with pytest.raises(OSError):
        to_csv(log, tmp_path / "f.csv")
    assert list(tmp_path.iterdir()) == []


def test_unserialisable_json_leaves_nothing(tmp_path):
    with pytest.raises(TypeError):
        atomic_write_json(tmp_path / "m.json", {"a": object()})
    with pytest.raises(ValueError):
        atomic_write_json(tmp_path / "m.json", {"a": float("nan")})
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_helpers_and_permissions(tmp_path):
    p = atomic_write_json(tmp_path / "m.json", {"format": "x/1", "v": [1, 2]})
    assert json.loads(p.read_text()) == {"format": "x/1", "v": [1, 2]}
    q = atomic_write_text(tmp_path / "a.txt", "héllo\n")
    assert q.read_text(encoding="utf-8") == "héllo\n"
    mask = os.umask(0o022)
    os.umask(mask)
    assert stat.S_IMODE(os.stat(p).st_mode) == 0o666 & ~mask
    # overwrite replaces
    atomic_write_text(q, "second")
    assert q.read_text() == "second"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.txt", "m.json"]
    with pytest.raises(OSError):
        atomic_write_text(tmp_path / "no_such_dir" / "x.txt", "x")


def test_kinematic_check_catches_time_and_speed_units_and_passes_noisy_real_logs(tmp_path):
    """A 20 s flight at 3 m/s along a circle: saved with time in ms, velocities in km/h or
    positions in cm it is refused naming the likely mistake; the same flight with 5 cm
    position noise and 0.2 m/s velocity noise (an estimate's) loads, and so does a noisy
    hover that moves less than the 5 m the check needs."""
    r = np.random.default_rng(3)
    t = np.arange(2001) * 0.01
    w = 3.0 / 20.0  # rad/s: a 20 m radius at 3 m/s
    x = np.zeros((t.size, 13))
    x[:, 3] = 1.0
    x[:, 0], x[:, 1], x[:, 2] = 20 * np.cos(w * t), 20 * np.sin(w * t), -10.0
    x[:, 7], x[:, 8] = -3.0 * np.sin(w * t), 3.0 * np.cos(w * t)
    u = np.zeros((t.size, 4))

    def saved(tt, xx, name):
        return save(FlightLog(t=tt, x=xx, u=u, rate_hz=100.0, source="sim"), tmp_path / name)

    noisy = x.copy()
    noisy[:, 0:3] += r.normal(0, 0.05, (t.size, 3))
    noisy[:, 7:10] += r.normal(0, 0.2, (t.size, 3))
    load(saved(t, noisy, "ok.npz"))
    hover = np.zeros_like(x)
    hover[:, 3], hover[:, 2] = 1.0, -10.0
    hover[:, 0:3] += r.normal(0, 0.05, (t.size, 3))
    hover[:, 7:10] += r.normal(0, 0.2, (t.size, 3))
    load(saved(t, hover, "hover.npz"))
    kmh = x.copy()
    kmh[:, 7:10] *= 3.6
    cm = x.copy()
    cm[:, 0:3] *= 100.0
    for tt, xx, hint in ((t * 1000.0, x, "time in ms"), (t, kmh, "km/h"), (t, cm, "mm or cm")):
        with pytest.raises(LogError, match="field 'x'.*" + hint):
            load(saved(tt, xx, "bad.npz"))
