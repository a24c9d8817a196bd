"""Property and fuzz tests of the file formats (issue 9, item 5).

Round trips compare what was loaded with the arrays and values the test generated (not
with another output of the code). Fuzzing: mutated bytes, arrays and JSON values fed to
every loader must either load or raise ValueError (the CLI's exit 2), never another
exception, never hang (each load runs under a 10 s alarm).
"""

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bad_input_cases as B  # noqa: E402

from aerobat.control.reward import HELI_FEATURES, RewardWeights  # noqa: E402
from aerobat.logs import FlightLog  # noqa: E402
from aerobat.logs import load as load_log  # noqa: E402
from aerobat.logs import save as save_log  # noqa: E402
from aerobat.model.features import NL, feature_set  # noqa: E402
from aerobat.model.fit import BodyAccelModel, FitOptions  # noqa: E402
from aerobat.model.io import load_model, model_from_dict, save_model  # noqa: E402
from aerobat.pilot import intended as intended_io  # noqa: E402
from aerobat.pilot.demonstrate import DemoConfig  # noqa: E402
from aerobat.pilot.expert import PilotConfig  # noqa: E402
from aerobat.sim.estimate_noise import EstimateNoiseConfig  # noqa: E402
from aerobat.sim.wind import Gust, WindConfig  # noqa: E402
from aerobat.trajectory import learned  # noqa: E402
from aerobat.trajectory.model import LearnOptions  # noqa: E402

FAST = settings(max_examples=25, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


def _loads_or_value_error(fn, *args, allowed=(ValueError,)):
    """Call ``fn``; success or an ``allowed`` exception is fine, anything else fails."""
    try:
        fn(*args)
    except allowed as exc:
        assert "\n" not in str(exc), f"message of more than one line: {exc!r}"


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8),
    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c, max_size=4),
    max_leaves=8)
weird_values = json_values | st.just(10**400) | st.just(float("nan")) | st.just(float("inf"))


# -- round trips -----------------------------------------------------------------------


def _states(rng, T, t=None):
    """Random 13-states (T, 13); with times ``t`` (T,) the positions are the velocities'
    trapezoid integral (flight logs' reader checks the two agree)."""
    x = np.zeros((T, 13))
    x[:, 0:3] = rng.normal(scale=20.0, size=(T, 3))
    q = Rotation.random(T, random_state=int(rng.integers(1 << 30))).as_quat()
    x[:, 3] = q[:, 3]
    x[:, 4:7] = q[:, 0:3]
    x[:, 7:10] = rng.normal(scale=5.0, size=(T, 3))
    x[:, 10:13] = rng.normal(scale=3.0, size=(T, 3))
    if t is not None:
        steps = 0.5 * (x[1:, 7:10] + x[:-1, 7:10]) * np.diff(t)[:, None]
        x[:, 0:3] = x[0, 0:3] + np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    return x


@FAST
@given(T=st.integers(1, 30), seed=st.integers(0, 2**31), rate=st.floats(1.0, 1000.0),
       maneuver=st.sampled_from(["", "flips", "tic-toc"]), s=st.none() | st.integers(0, 2**40),
       info=st.dictionaries(st.text(max_size=6), json_values, max_size=4),
       n_stream=st.integers(1, 20))
def test_flightlog_round_trip(tmp_path, T, seed, rate, maneuver, s, info, n_stream):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(1e-3, 0.1, T))
    x, u = _states(rng, T, t), rng.uniform(-1, 1, (T, 4))
    extras = {"x_true": _states(rng, T, t), "P_diag": rng.uniform(0, 1, (T, 12)),
              "imu.t": np.cumsum(rng.uniform(1e-3, 0.01, n_stream)),
              "imu.gyro_radps": rng.normal(size=(n_stream, 3)), "w": np.full((T, 2, 2), -0.0)}
    log = FlightLog(t=t, x=x, u=u, rate_hz=rate, source="sim", maneuver=maneuver, seed=s,
                    extras=extras, info=info)
    back = load_log(save_log(log, tmp_path / "f.npz"))
    for name, a in (("t", t), ("x", x), ("u", u)):
        np.testing.assert_array_equal(getattr(back, name), a)
    assert set(back.extras) == set(extras)
    for k, a in extras.items():
        np.testing.assert_array_equal(back.extras[k], a)
        assert back.extras[k].dtype == np.float64
    assert np.signbit(back.extras["w"]).all()  # -0.0 survives
    assert (back.rate_hz, back.source, back.maneuver, back.seed) == (rate, "sim", maneuver, s)
    assert back.info == json.loads(json.dumps(info))


def _model(rng, fs_name):
    fs = feature_set(fs_name)
    mask = fs.mask()
    theta = np.where(mask, rng.normal(scale=10.0, size=(6, NL)), 0.0)
    se = np.where(mask, rng.uniform(0, 1, (6, NL)), 0.0)
    return theta, se, rng.uniform(0.01, 2.0, 6)


@FAST
@given(seed=st.integers(0, 2**31), fs_name=st.sampled_from(["paper", "rich"]),
       dt=st.floats(1e-3, 1.0), fit=st.dictionaries(st.text(max_size=6), json_values,
                                                      max_size=3))
def test_model_json_round_trip(tmp_path, seed, fs_name, dt, fit):
    theta, se, noise = _model(np.random.default_rng(seed), fs_name)
    m = BodyAccelModel(fs_name, dt, theta, se, noise, fit)
    back = load_model(save_model(m, tmp_path / "m.json"))
    np.testing.assert_array_equal(back.theta, theta)
    np.testing.assert_array_equal(back.std_error, se)
    np.testing.assert_array_equal(back.noise_std, noise)
    assert (back.feature_set, back.dt) == (fs_name, dt)
    assert back.fit_info == json.loads(json.dumps(fit))


@FAST
@given(seed=st.integers(0, 2**31))
def test_learned_trajectory_round_trip(tmp_path, seed):
    rng = np.random.default_rng(seed)
    lt = B._learned(rng)
    fields = {f.name: getattr(lt, f.name) for f in dataclasses.fields(lt)}
    back = learned.load(learned.save(lt, tmp_path / "t.npz"))
    for name, v in fields.items():
        got = getattr(back, name)
        if isinstance(v, np.ndarray):
            np.testing.assert_array_equal(got, v)
        elif isinstance(v, list) and v and isinstance(v[0], np.ndarray):
            assert len(got) == len(v)
            for a, b in zip(got, v, strict=True):
                np.testing.assert_array_equal(a, b)
        else:
            assert got == v, name


@FAST
@given(seed=st.integers(0, 2**31), T=st.integers(1, 20), nx=st.integers(13, 30))
def test_intended_round_trip(tmp_path, seed, T, nx):
    rng = np.random.default_rng(seed)
    x = np.concatenate([_states(rng, T + 1), rng.normal(size=(T + 1, nx - 13))], axis=1)
    tr = intended_io.IntendedTrajectory(np.arange(T + 1) * 0.02, x, rng.uniform(-1, 1, (T, 4)),
                                        rng.normal(size=(T, 4, 21)), {"maneuver": "flips"})
    back = intended_io.load(intended_io.save(tr, tmp_path / "i.npz"))
    for name in ("t", "x_full", "u", "K"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name))
    assert back.meta == {"maneuver": "flips"}


pos = st.floats(0.0, 5.0)
vec3 = st.tuples(st.floats(-8, 8), st.floats(-8, 8), st.floats(-2, 2))


def _via_json(d):
    return json.loads(json.dumps(d))


@FAST
@given(steady=vec3, turb=st.floats(0.0, 3.0), alt=st.floats(1.0, 200.0),
       gusts=st.lists(st.tuples(st.floats(0, 10), st.floats(0.1, 3), vec3), max_size=3),
       noise=st.tuples(pos, pos, pos, pos, st.floats(0.0, 2.0), st.floats(0.0, 0.2)),
       delay=st.floats(0.0, 0.5), rate=st.sampled_from([100.0, 50.0, 20.0]),
       dt=st.floats(0.01, 0.2), terminal=st.floats(0.1, 10.0),
       w=st.lists(st.floats(0.0, 100.0), min_size=len(HELI_FEATURES),
                  max_size=len(HELI_FEATURES)))
def test_config_round_trips(steady, turb, alt, gusts, noise, delay, rate, dt, terminal, w):
    wind = WindConfig(steady_mps=steady, turbulence=turb, altitude_m=alt,
                      gusts=tuple(Gust(a, b, c) for a, b, c in gusts))
    assert WindConfig.from_dict(_via_json(wind.to_dict())) == wind
    for g in wind.gusts:
        assert Gust.from_dict(_via_json(g.to_dict())) == g
    est = EstimateNoiseConfig(*noise)
    assert EstimateNoiseConfig.from_dict(_via_json(est.to_dict())) == est
    pilot = PilotConfig(delay_s=delay)
    assert PilotConfig.from_dict(_via_json(pilot.to_dict())) == pilot
    demo = DemoConfig(pilot=pilot, wind=wind, estimate=est, rate_hz=rate)
    assert DemoConfig.from_dict(_via_json(demo.to_dict())) == demo
    fit = FitOptions(dt=dt)
    assert FitOptions.from_dict(_via_json(fit.to_dict())) == fit
    lo = LearnOptions(rate_hz=rate / 5.0)
    assert LearnOptions.from_dict(_via_json(lo.to_dict())) == lo
    rw = RewardWeights(np.array(w), terminal)
    back = RewardWeights.from_dict(_via_json(rw.to_dict()))
    np.testing.assert_array_equal(back.values, np.array(w))
    assert back.terminal_factor == terminal


# -- fuzzing ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    return B.build_valid(tmp_path_factory.mktemp("valid"))


def _mutate_bytes(data: bytes, edits, cut) -> bytes:
    b = bytearray(data)
    for pos, val, kind in edits:
        i = pos % max(len(b), 1)
        if kind == 0 and b:
            b[i] = val
        elif kind == 1:
            b.insert(i, val)
        elif b:
            del b[i]
    if cut is not None:
        b = b[: cut % (len(b) + 1)]
    return bytes(b)


byte_edits = st.lists(st.tuples(st.integers(0, 2**31), st.integers(0, 255),
                                st.integers(0, 2)), min_size=1, max_size=6)
LOADERS = {"log": load_log, "flip": load_log, "model": load_model, "traj": learned.load}


@FAST
@given(which=st.sampled_from(sorted(LOADERS)), edits=byte_edits,
       cut=st.none() | st.integers(0, 2**31))
def test_fuzzed_bytes_raise_value_error(valid, tmp_path, which, edits, cut):
    p = tmp_path / f"fuzz{valid[which].suffix}"
    p.write_bytes(_mutate_bytes(valid[which].read_bytes(), edits, cut))
    _loads_or_value_error(LOADERS[which], p)


@FAST
@given(edits=byte_edits, cut=st.none() | st.integers(0, 2**31))
def test_fuzzed_intended_bytes_raise_value_error(valid, tmp_path, edits, cut):
    src = valid["demos"] / "evaluation_only" / "intended.npz"
    p = tmp_path / "intended.npz"
    p.write_bytes(_mutate_bytes(src.read_bytes(), edits, cut))
    _loads_or_value_error(intended_io.load, p)


def _arrays_of(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


array_values = st.one_of(
    st.builds(lambda s, v: np.full(s, v), st.lists(st.integers(0, 4), max_size=3),
              st.floats(allow_nan=True, allow_infinity=True)),
    st.builds(lambda s: np.zeros(s, dtype=np.int64), st.lists(st.integers(0, 4), max_size=3)),
    st.builds(np.array, st.text(max_size=20)),
    st.builds(lambda s: np.ones(s, dtype=np.float32), st.lists(st.integers(0, 4), max_size=2)))


@FAST
@given(which=st.sampled_from(["log", "traj", "intended"]), data=st.data(),
       value=array_values, drop=st.booleans())
def test_fuzzed_arrays_raise_value_error(valid, tmp_path, which, data, value, drop):
    src = valid["demos"] / "evaluation_only" / "intended.npz" if which == "intended" \
        else valid[which]
    a = _arrays_of(src)
    key = data.draw(st.sampled_from(sorted(a) + ["junk"]))
    if drop and key in a:
        del a[key]
    else:
        a[key] = value
    p = tmp_path / "a.npz"
    with open(p, "wb") as f:
        np.savez(f, **a)
    loader = {"log": load_log, "traj": learned.load, "intended": intended_io.load}[which]
    _loads_or_value_error(loader, p)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


def _replace(obj, path, value, delete):
    if not path:
        return value
    parent = obj
    for k in path[:-1]:
        parent = parent[k]
    if delete:
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    return obj


@FAST
@given(data=st.data(), value=weird_values, delete=st.booleans())
def test_fuzzed_model_json_raises_value_error(valid, tmp_path, data, value, delete):
    d = json.loads(valid["model"].read_text())
    path = data.draw(st.sampled_from(list(_paths(d))))
    d = _replace(d, path, value, delete and bool(path))
    _loads_or_value_error(model_from_dict, d)
    p = tmp_path / "m.json"
    p.write_text(json.dumps(d))
    _loads_or_value_error(load_model, p)


@FAST
@given(edits=byte_edits)
def test_fuzzed_model_text_raises_value_error(valid, tmp_path, edits):
    p = tmp_path / "m.json"
    p.write_bytes(_mutate_bytes(valid["model"].read_bytes(), edits, None))
    _loads_or_value_error(load_model, p)


CONFIGS = {"WindConfig": WindConfig(gusts=(Gust(1.0, 1.0, (1.0, 0.0, 0.0)),)),
           "Gust": Gust(1.0, 2.0, (1.0, 0.0, 0.5)), "EstimateNoiseConfig": EstimateNoiseConfig(),
           "PilotConfig": PilotConfig(), "DemoConfig": DemoConfig(),
           "LearnOptions": LearnOptions(), "FitOptions": FitOptions(),
           "RewardWeights": RewardWeights.from_named({}, 1.0)}


@FAST
@given(name=st.sampled_from(sorted(CONFIGS)), data=st.data(), value=weird_values,
       delete=st.booleans())
def test_fuzzed_configs_raise_value_error(name, data, value, delete):
    cfg = CONFIGS[name]
    d = _via_json(cfg.to_dict())
    path = data.draw(st.sampled_from(list(_paths(d))))
    d = _replace(d, path, value, delete and bool(path))
    _loads_or_value_error(type(cfg).from_dict, d)


@FAST
@given(data=st.data(), value=weird_values, delete=st.booleans())
def test_fuzzed_manifest_raises_value_error(valid, tmp_path, data, value, delete):
    """A demonstrations folder's manifest: ValueError, or FileNotFoundError for a listed
    file that does not exist (the CLI's exit 2 as well)."""
    import shutil

    from aerobat.viz.demos import load_demonstrations_dir

    d = tmp_path / "demos"
    if d.exists():
        shutil.rmtree(d)
    shutil.copytree(valid["demos"], d)
    m = json.loads((d / "manifest.json").read_text())
    path = data.draw(st.sampled_from(list(_paths(m))))
    m = _replace(m, path, value, delete and bool(path))
    (d / "manifest.json").write_text(json.dumps(m))
    _loads_or_value_error(load_demonstrations_dir, d,
                          allowed=(ValueError, FileNotFoundError))


@FAST
@given(value=weird_values)
def test_fuzzed_metrics_raise_value_error(tmp_path, value):
    from aerobat.experiments.all import _reusable
    from aerobat.experiments.results import load_metrics

    d = tmp_path / "runs" / "tic-toc"
    d.mkdir(parents=True, exist_ok=True)
    (d / "metrics.json").write_text(json.dumps(value))
    _loads_or_value_error(load_metrics, tmp_path / "runs", ("tic-toc",))
    _loads_or_value_error(_reusable, d, False, 0, "crude")


def test_fuzz_helpers_change_the_input():
    """The mutations are real: a byte edit changes the data, a cut shortens it."""
    data = bytes(range(50))
    assert _mutate_bytes(data, [(3, 255, 0)], None) != data
    assert len(_mutate_bytes(data, [(3, 7, 1)], 10)) == 10
    d = {"a": [1, {"b": 2}]}
    assert _replace(json.loads(json.dumps(d)), ("a", 1, "b"), "x", False) == {"a": [1, {"b": "x"}]}


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(which=st.sampled_from(["log", "traj"]), data=st.data(), value=array_values,
       command=st.sampled_from(["log info", "plot"]))
def test_fuzzed_files_through_the_cli_exit_0_or_2(valid, tmp_path, which, data, value, command):
    """End to end: a mutated file read by a command exits 0 (still valid) or 2 (one line),
    never with a traceback."""
    import contextlib
    import io

    from aerobat.cli import main

    a = _arrays_of(valid[which])
    a[data.draw(st.sampled_from(sorted(a)))] = value
    p = tmp_path / "f.npz"
    with open(p, "wb") as f:
        np.savez(f, **a)
    out = tmp_path / "out"
    out.mkdir(exist_ok=True)
    argv = ["log", "info", str(p)] if command == "log info" else ["plot", str(p), "--out",
                                                                  str(out) + "/"]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    assert code in (0, 2)
    if code == 2:
        assert len([ln for ln in err.getvalue().splitlines() if ln.strip()]) == 1
