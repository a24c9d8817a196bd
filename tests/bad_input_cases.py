"""The catalogue of bad inputs (issue 9, item 4): each built from a valid file, fed to the CLI.

Shared by ``tests/test_bad_inputs.py`` and ``benchmarks/bad_inputs.py`` (which imports
this module through a ``sys.path`` insert). :func:`build_valid` writes small valid inputs
(a 1 s World flight log with raw sensors, a synthetic flip-like log with real rates, the
paper-form model of the default crude parameters, a learned trajectory through the
library's own saver, a demonstrations folder, an experiment's metrics.json) in about a
second; each :class:`Case` derives one bad input from them in its own folder and names
the ``aerobat`` command that reads it (configs without a reader on the command line: the
``from_dict`` that parses them). :func:`run_case` runs it in-process and records the exit
code, the message and whether anything was written in the case's folder.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["CASES", "Case", "build_valid", "run_case"]

CODE = "__import__('os').system('touch EVALUATED')"
"""A config value that would leave a file EVALUATED behind if anything evaluated it."""


# -- valid inputs ------------------------------------------------------------------------


def _flip_log():
    """A 2 s synthetic flight with a real flip's rates (5 rad/s pitch) and 5 m/s speed."""
    from aerobat.geometry import quat_exp, quat_mul
    from aerobat.logs import FlightLog

    T, dt = 201, 0.01
    t = np.arange(T) * dt
    x = np.zeros((T, 13))
    q = np.array([1.0, 0.0, 0.0, 0.0])
    w = np.array([0.0, 5.0, 0.0])
    for k in range(T):
        x[k, 0:3] = [5.0 * t[k], 0.0, -10.0]
        x[k, 3:7] = q
        x[k, 7:10] = [5.0, 0.0, 0.0]
        x[k, 10:13] = w
        q = quat_mul(q, quat_exp(w * dt))
        q /= np.linalg.norm(q)
    u = np.zeros((T, 4))
    u[:, 1] = 0.5
    return FlightLog(t=t, x=x, u=u, rate_hz=100.0, source="sim", maneuver="flips", seed=0)


def _learned(rng):
    """A small valid LearnedTrajectory (H = 30 hidden steps, 2 demonstrations)."""
    from aerobat.geometry import hover_state
    from aerobat.model.crude_dynamics import CrudeModelParams
    from aerobat.trajectory.learned import LearnedTrajectory

    H, M = 30, 2
    x = np.tile(hover_state((0, 0, -10)), (H, 1))
    x[:, 0:3] += rng.normal(size=(H, 3))
    x[:, 10:13] = rng.normal(scale=2.0, size=(H, 3))
    q = rng.normal(size=(H, 4))
    x[:, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    taus, dx, du, db, dtt = [], [], [], [], []
    for k in range(M):
        N = 12 + k
        tau = np.concatenate([[0], np.cumsum(rng.integers(1, 3, size=N - 1))]).astype(np.int64)
        taus.append(tau)
        dx.append(x[np.minimum(tau, H - 1)].copy())
        du.append(rng.uniform(-1, 1, size=(N, 4)))
        db.append(rng.normal(size=(N, 6)))
        dtt.append(np.arange(N) * 0.02)
    return LearnedTrajectory(
        t=np.arange(H) * 0.01, x=x, u=rng.uniform(-1, 1, (H, 4)), bias=rng.normal(size=(H, 6)),
        std=rng.uniform(0.01, 1, (H, 22)), drift=rng.normal(size=(M, H, 3)),
        params=CrudeModelParams().to_array(), dt=0.01, taus=taus,
        d=np.array([[0.2, 0.7, 0.1]] * M), weights=np.ones(M), demo_t=dtt, demo_x=dx,
        demo_u=du, demo_b=db, names=[f"d{k}.npz" for k in range(M)],
        obs_var=np.ones(22), proc_var=np.ones(22), drift_walk_var=np.ones(3),
        loglik=np.array([-10.0, -5.0]), changed=np.array([3], np.int64), iterations=1,
        converged=True, messages=[], options={"rate_hz": 50.0}, priors=[])


def build_valid(root: Path) -> dict[str, Path]:
    """Write the valid inputs into ``root`` (created); returns name -> path."""
    import dataclasses

    from aerobat.logs import save
    from aerobat.model.crude_dynamics import CrudeModelParams
    from aerobat.model.fit import BodyAccelModel
    from aerobat.model.io import save_model
    from aerobat.pilot.demonstrate import write_demonstrations
    from aerobat.pilot.intended import IntendedTrajectory
    from aerobat.sim.world import World, WorldConfig
    from aerobat.trajectory import learned

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    world = World(WorldConfig(), seed=0)
    world.reset()
    world.step(world.hover_trim.u, 1.0)
    log = world.to_log(smooth=False)
    flip = _flip_log()
    v = {"log": save(log, root / "log.npz"), "flip": save(flip, root / "flip.npz")}
    v["model"] = save_model(BodyAccelModel.from_crude_params(CrudeModelParams()),
                            root / "model.json")
    v["traj"] = learned.save(_learned(np.random.default_rng(0)), root / "traj.npz")
    T = flip.n_samples
    intended = IntendedTrajectory(t=flip.t, x_full=flip.x.copy(), u=flip.u[:-1],
                                  K=np.zeros((T - 1, 4, 21)), meta={"maneuver": "flips"})
    demos = [flip, dataclasses.replace(flip, seed=1)]
    write_demonstrations(demos, root / "demos", intended=intended)
    v["demos"] = root / "demos"
    d = root / "runs" / "trajectory-learning"
    d.mkdir(parents=True)
    (d / "metrics.json").write_text(json.dumps(
        {"format": "aerobat.experiment/1", "experiment": "trajectory-learning", "quick": True,
         "seed": 0, "settings": {"n_demos": 2, "seeds": [0]}, "maneuvers": {}}))
    v["runs"] = root / "runs"
    return v


# -- mutations ---------------------------------------------------------------------------


def _arrays(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _npz(src: Path, dst: Path, drop=(), **changes) -> Path:
    """``src``'s arrays with ``changes`` (name -> array or callable(array)) and ``drop``."""
    a = _arrays(src)
    for k in drop:
        del a[k]
    for k, c in changes.items():
        a[k] = c(a[k].copy()) if callable(c) else c
    with open(dst, "wb") as f:
        np.savez(f, **a)
    return dst


def _meta(src: Path, dst: Path, key: str, edit: Callable[[dict], None]) -> Path:
    m = json.loads(str(_arrays(src)[key]))
    edit(m)
    return _npz(src, dst, **{key: np.array(json.dumps(m))})


def _set(a, idx, value):
    a[idx] = value
    return a


def _scale(idx, f):
    def g(a):
        a[idx] = a[idx] * f
        return a
    return g


def _swap_t(a):
    a[[3, 4]] = a[[4, 3]]
    return a


def _truncate(src: Path, dst: Path) -> Path:
    b = src.read_bytes()
    dst.write_bytes(b[: len(b) // 2])
    return dst


def _bytes(dst: Path, data: bytes) -> Path:
    dst.write_bytes(data)
    return dst


def _text(dst: Path, text: str) -> Path:
    dst.write_text(text)
    return dst


def _json_edit(src: Path, dst: Path, edit: Callable[[dict], None]) -> Path:
    d = json.loads(src.read_text())
    edit(d)
    dst.write_text(json.dumps(d))
    return dst


def _dir(dst: Path) -> Path:
    dst.mkdir()
    return dst


def _demos(v, dst: Path, edit: Callable[[Path], None]) -> Path:
    shutil.copytree(v["demos"], dst)
    edit(dst)
    return dst


def _manifest(edit: Callable[[dict], None]):
    def e(d: Path) -> None:
        _json_edit(d / "manifest.json", d / "manifest.json", edit)
    return e


def _runs(v, dst: Path, text: str) -> Path:
    shutil.copytree(v["runs"], dst)
    (dst / "trajectory-learning" / "metrics.json").write_text(text)
    return dst


class _Payload:
    """Unpickling this runs ``touch EVALUATED`` (in the case's folder): proof of a load."""

    def __reduce__(self):
        return (os.system, ("touch EVALUATED",))


def _pickled(src: Path, dst: Path, key: str) -> Path:
    """``src``'s arrays with ``key`` replaced by an object array holding :class:`_Payload`."""
    a = _arrays(src)
    a[key] = np.array([_Payload()], dtype=object)
    with open(dst, "wb") as f:
        np.savez(f, allow_pickle=True, **a)
    return dst


def _maneuver_logs(v, dst: Path) -> Path:
    _meta(v["flip"], dst, "metadata", lambda m: m.update(maneuver="no_such_maneuver"))
    shutil.copy(dst, dst.with_name("other.npz"))
    return dst


# -- cases -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One bad input.

    ``make(valid, dir) -> path`` builds it in ``dir``; ``argv(path, out, valid)`` is the
    ``aerobat`` command reading it (``out`` an empty folder inside ``dir``);
    configs without a command-line reader give ``config`` (the class) instead and are
    parsed with its ``from_dict``. ``names`` is what the message must contain (default:
    the bad file's name)."""

    name: str
    kind: str
    what: str
    make: Callable
    argv: Callable | None = None
    config: str | None = None
    names: str | None = None


def _csv(p, out, v):
    return ["log", "csv", str(p), str(out / "log.csv")]


def _learn_model(p, out, v):
    return ["learn-model", str(p), "--out", str(out / "model.json")]


def _plot(p, out, v):
    return ["plot", str(p), "--out", str(out) + "/"]


def _estimate(p, out, v):
    return ["estimate", str(p), "--out", str(out / "est.npz")]


def _evaluate(p, out, v):
    return ["evaluate-model", str(p), str(v["log"]), "--plot", str(out / "pred.png")]


def _learn_traj_model(p, out, v):
    return ["learn-trajectory", str(v["flip"]), str(v["flip"]), "--model", str(p), "--out",
            str(out / "traj.npz"), "--quiet"]


def _learn_traj_prior(p, out, v):
    return ["learn-trajectory", str(p), str(p.with_name("other.npz")), "--model",
            str(v["model"]), "--prior", "maneuver", "--out", str(out / "traj.npz"), "--quiet"]


def _resume(p, out, v):
    return ["experiment", "all", "--resume", "--quick", "--out", str(p)]


L, F, M = "log", "flip", "model"

CASES: tuple[Case, ...] = (
    # flight logs
    Case("log_truncated.npz", "flight log", "NPZ cut in half", lambda v, d: _truncate(
        v[L], d / "log_truncated.npz"), _csv),
    Case("log_empty.npz", "flight log", "empty file", lambda v, d: _bytes(
        d / "log_empty.npz", b""), _learn_model),
    Case("log_garbage.npz", "flight log", "random bytes", lambda v, d: _bytes(
        d / "log_garbage.npz", np.random.default_rng(0).bytes(4096)), _plot),
    Case("log_dir.npz", "flight log", "a directory where the file is expected",
         lambda v, d: _dir(d / "log_dir.npz"), _csv),
    Case("log_missing.npz", "flight log", "file does not exist",
         lambda v, d: d / "log_missing.npz", _csv),
    Case("log_npy.npz", "flight log", "a single .npy array, not an archive",
         lambda v, d: _npy(d / "log_npy.npz"), _csv),
    Case("log_pickle.npz", "flight log", "metadata a pickled object (runs code if loaded)",
         lambda v, d: _pickled(v[L], d / "log_pickle.npz", "metadata"), _csv),
    Case("log_x_shape.npz", "flight log", "x has 12 columns instead of 13",
         lambda v, d: _npz(v[L], d / "log_x_shape.npz", x=lambda a: a[:, :12]), _csv),
    Case("log_x_nan.npz", "flight log", "NaN in x", lambda v, d: _npz(
        v[L], d / "log_x_nan.npz", x=lambda a: _set(a, (5, 8), np.nan)), _estimate),
    Case("log_u_inf.npz", "flight log", "inf in u", lambda v, d: _npz(
        v[L], d / "log_u_inf.npz", u=lambda a: _set(a, (2, 1), np.inf)), _csv),
    Case("log_t_order.npz", "flight log", "time not increasing (two samples swapped)",
         lambda v, d: _npz(v[L], d / "log_t_order.npz", t=_swap_t), _learn_model),
    Case("log_quat.npz", "flight log", "quaternions of norm 1.1", lambda v, d: _npz(
        v[L], d / "log_quat.npz", x=_scale((slice(None), slice(3, 7)), 1.1)), _csv),
    Case("log_rates_deg.npz", "flight log", "body rates in deg/s (a flip's 5 rad/s)",
         lambda v, d: _npz(v[F], d / "log_rates_deg.npz",
                           x=_scale((slice(None), slice(10, 13)), 180 / np.pi)), _csv),
    Case("log_pos_mm.npz", "flight log", "positions and velocities in mm, mm/s",
         lambda v, d: _npz(v[F], d / "log_pos_mm.npz", x=lambda a: _mm(a)), _csv),
    Case("log_t_ms.npz", "flight log", "time in ms (a flight at 5 m/s)", lambda v, d: _npz(
        v[F], d / "log_t_ms.npz", t=lambda a: a * 1000.0), _learn_model),
    Case("log_v_kmh.npz", "flight log", "velocities in km/h", lambda v, d: _npz(
        v[F], d / "log_v_kmh.npz", x=_scale((slice(None), slice(7, 10)), 3.6)), _csv),
    Case("log_truth_deg.npz", "flight log", "extras x_true rates in deg/s",
         lambda v, d: _npz(v[L], d / "log_truth_deg.npz", **{
             "extra.x_true": lambda a: _set(a, (slice(None), slice(10, 13)), 90.0)}), _csv),
    Case("log_stick.npz", "flight log", "stick u1 = 2 (percent or PWM?)", lambda v, d: _npz(
        v[L], d / "log_stick.npz", u=lambda a: _set(a, (0, 0), 2.0)), _csv),
    Case("log_unknown_key.npz", "flight log", "unknown key 'junk'", lambda v, d: _npz(
        v[L], d / "log_unknown_key.npz", junk=np.zeros(3)), _csv),
    Case("log_format_v9.npz", "flight log", "format 'aerobat.flightlog/9'", lambda v, d: _npz(
        v[L], d / "log_format_v9.npz", format=np.array("aerobat.flightlog/9")), _estimate),
    Case("log_format_missing.npz", "flight log", "no format key", lambda v, d: _npz(
        v[L], d / "log_format_missing.npz", drop=("format",)), _csv),
    Case("log_meta_json.npz", "flight log", "metadata is not JSON", lambda v, d: _npz(
        v[L], d / "log_meta_json.npz", metadata=np.array("{'rate_hz': 100")), _csv),
    Case("log_meta_key.npz", "flight log", "metadata has an unknown key", lambda v, d: _meta(
        v[L], d / "log_meta_key.npz", "metadata", lambda m: m.update(pilot="bob")), _csv),
    Case("log_rate_code.npz", "flight log", "rate_hz is a string of Python code",
         lambda v, d: _meta(v[L], d / "log_rate_code.npz", "metadata",
                            lambda m: m.update(rate_hz=CODE)), _csv),
    Case("log_ekf_key.npz", "flight log", "info['ekf'] (EKF config) has an unknown key",
         lambda v, d: _meta(v[L], d / "log_ekf_key.npz", "metadata",
                            lambda m: m["info"]["ekf"].update(bogus=1.0)), _estimate),
    Case("log_ekf_type.npz", "flight log", "info['ekf'] value of the wrong type",
         lambda v, d: _meta(v[L], d / "log_ekf_type.npz", "metadata",
                            lambda m: m["info"]["ekf"].update(gyro_bias_walk="low")), _estimate),
    Case("log_ekf_mag.npz", "flight log", "info['ekf'] mag_ned a number, not 3",
         lambda v, d: _meta(v[L], d / "log_ekf_mag.npz", "metadata",
                            lambda m: m["info"]["ekf"].update(mag_ned=5)), _estimate),
    Case("log_capture_future.npz", "flight log", "camera fixes captured after they arrived",
         lambda v, d: _npz(v[L], d / "log_capture_future.npz", **{
             "extra.vision.t_capture_s": lambda a: a + 100.0}), _estimate),
    Case("log_mag_zero.npz", "flight log", "magnetometer directions all zero",
         lambda v, d: _npz(v[L], d / "log_mag_zero.npz", **{
             "extra.imu.mag_unit": lambda a: 0.0 * a}), _estimate),
    Case("demo_maneuver.npz", "flight log", "unknown maneuver name in the logs",
         lambda v, d: _maneuver_logs(v, d / "demo_maneuver.npz"), _learn_traj_prior),
    # models
    Case("model_truncated.json", "model", "JSON cut in half", lambda v, d: _truncate(
        v[M], d / "model_truncated.json"), _evaluate),
    Case("model_empty.json", "model", "empty file", lambda v, d: _bytes(
        d / "model_empty.json", b""), _learn_traj_model),
    Case("model_list.json", "model", "a JSON list, not an object", lambda v, d: _text(
        d / "model_list.json", "[1, 2, 3]"), _evaluate),
    Case("model_unknown_key.json", "model", "unknown key 'comment'", lambda v, d: _json_edit(
        v[M], d / "model_unknown_key.json", lambda m: m.update(comment="x")), _evaluate),
    Case("model_format_missing.json", "model", "no format", lambda v, d: _json_edit(
        v[M], d / "model_format_missing.json", lambda m: m.pop("format")), _evaluate),
    Case("model_format_v2.json", "model", "format 'aerobat.model/2'", lambda v, d: _json_edit(
        v[M], d / "model_format_v2.json", lambda m: m.update(format="aerobat.model/2")),
        _learn_traj_model),
    Case("model_nan.json", "model", "a coefficient NaN", lambda v, d: _json_edit(
        v[M], d / "model_nan.json", lambda m: m["coefficients"][0].update(value=float("nan"))),
        _evaluate),
    Case("model_huge_int.json", "model", "a coefficient 10^400 (overflows a float)",
         lambda v, d: _json_edit(v[M], d / "model_huge_int.json",
                                 lambda m: m["coefficients"][1].update(value=10**400)),
         _evaluate),
    Case("model_unit.json", "model", "a coefficient's unit in degrees", lambda v, d: _json_edit(
        v[M], d / "model_unit.json", lambda m: m["coefficients"][3].update(unit="deg/s^2")),
        _evaluate),
    Case("model_code.json", "model", "a coefficient is a string of Python code",
         lambda v, d: _json_edit(v[M], d / "model_code.json",
                                 lambda m: m["coefficients"][0].update(value=CODE)), _evaluate),
    Case("model_feature_set.json", "model", "feature_set is a list", lambda v, d: _json_edit(
        v[M], d / "model_feature_set.json", lambda m: m.update(feature_set=["paper"])),
        _evaluate),
    Case("model_huge_coef.json", "model", "a coefficient of 1e200 (finite, not physical)",
         lambda v, d: _json_edit(v[M], d / "model_huge_coef.json",
                                 lambda m: m["coefficients"][2].update(value=1e200)),
         _learn_traj_model),
    Case("model_negative_std.json", "model", "a noise standard deviation of -1",
         lambda v, d: _json_edit(v[M], d / "model_negative_std.json",
                                 lambda m: m["noise_std"]["ax"].update(value=-1.0)),
         _learn_traj_model),
    Case("model_dir.json", "model", "a directory where the file is expected",
         lambda v, d: _dir(d / "model_dir.json"), _evaluate),
    Case("model_missing.json", "model", "file does not exist",
         lambda v, d: d / "model_missing.json", _learn_traj_model),
    # learned trajectories
    Case("traj_truncated.npz", "learned trajectory", "NPZ cut in half",
         lambda v, d: _truncate(v["traj"], d / "traj_truncated.npz"), _plot),
    Case("traj_unknown_key.npz", "learned trajectory", "unknown key 'extra'",
         lambda v, d: _npz(v["traj"], d / "traj_unknown_key.npz", extra=np.ones(2)), _plot),
    Case("traj_format_v0.npz", "learned trajectory", "format 'aerobat.learned_trajectory/0'",
         lambda v, d: _npz(v["traj"], d / "traj_format_v0.npz",
                           format=np.array("aerobat.learned_trajectory/0")), _plot),
    Case("traj_missing_key.npz", "learned trajectory", "key 'bias' missing",
         lambda v, d: _npz(v["traj"], d / "traj_missing_key.npz", drop=("bias",)), _plot),
    Case("traj_x_nan.npz", "learned trajectory", "NaN in x", lambda v, d: _npz(
        v["traj"], d / "traj_x_nan.npz", x=lambda a: _set(a, (3, 0), np.nan)), _plot),
    Case("traj_t_order.npz", "learned trajectory", "time not increasing", lambda v, d: _npz(
        v["traj"], d / "traj_t_order.npz", t=_swap_t), _plot),
    Case("traj_quat.npz", "learned trajectory", "a zero quaternion", lambda v, d: _npz(
        v["traj"], d / "traj_quat.npz", x=lambda a: _set(a, (2, slice(3, 7)), 0.0)), _plot),
    Case("traj_rates_deg.npz", "learned trajectory", "body rates in deg/s", lambda v, d: _npz(
        v["traj"], d / "traj_rates_deg.npz", x=_scale((slice(None), slice(10, 13)),
                                                    180 / np.pi)), _plot),
    Case("traj_u_shape.npz", "learned trajectory", "u has 3 columns", lambda v, d: _npz(
        v["traj"], d / "traj_u_shape.npz", u=lambda a: a[:, :3]), _plot),
    Case("traj_meta_dt.npz", "learned trajectory", "meta dt is a string", lambda v, d: _meta(
        v["traj"], d / "traj_meta_dt.npz", "meta", lambda m: m.update(dt="0.01")), _plot),
    Case("traj_pickle.npz", "learned trajectory", "x a pickled object (runs code if loaded)",
         lambda v, d: _pickled(v["traj"], d / "traj_pickle.npz", "x"), _plot),
    Case("traj_offsets.npz", "learned trajectory", "offsets beyond the alignments",
         lambda v, d: _npz(v["traj"], d / "traj_offsets.npz",
                           offsets=lambda a: _set(a, -1, a[-1] + 5)), _plot),
    # demonstrations folders and their intended trajectory
    Case("demos_manifest_json", "demonstrations", "manifest.json is not JSON",
         lambda v, d: _demos(v, d / "demos_manifest_json", lambda p: _text(
             p / "manifest.json", "{\"format\": ")), _plot, names="manifest.json"),
    Case("demos_manifest_key", "demonstrations", "manifest.json has an unknown key",
         lambda v, d: _demos(v, d / "demos_manifest_key", _manifest(
             lambda m: m.update(pilot="bob"))), _plot, names="manifest.json"),
    Case("demos_manifest_format", "demonstrations", "manifest format version 7",
         lambda v, d: _demos(v, d / "demos_manifest_format", _manifest(
             lambda m: m.update(format="aerobat.demonstrations/7"))), _plot,
         names="manifest.json"),
    Case("demos_traversal", "demonstrations", "manifest lists '../log.npz' (outside)",
         lambda v, d: _demos(v, d / "demos_traversal", _manifest(
             lambda m: m.update(demonstrations=["../log.npz"]))), _plot, names="manifest.json"),
    Case("demos_absolute", "demonstrations", "manifest's intended is an absolute path",
         lambda v, d: _demos(v, d / "demos_absolute", _manifest(
             lambda m: m.update(intended=str(v["demos"].resolve() / "evaluation_only"
                                             / "intended.npz")))), _plot,
         names="manifest.json"),
    Case("demos_bad_log", "demonstrations", "demo_001.npz truncated",
         lambda v, d: _demos(v, d / "demos_bad_log", lambda p: _truncate(
             p / "demo_001.npz", p / "demo_001.npz")), _plot, names="demo_001.npz"),
    Case("demos_none", "demonstrations", "an empty folder (no demonstrations)",
         lambda v, d: _dir(d / "demos_none"), _plot),
    Case("intended_quat", "intended trajectory", "intended.npz quaternions of norm 2",
         lambda v, d: _demos(v, d / "intended_quat", lambda p: _npz(
             p / "evaluation_only/intended.npz", p / "evaluation_only/intended.npz",
             x_full=_scale((slice(None), slice(3, 7)), 2.0))), _plot, names="intended.npz"),
    Case("intended_key", "intended trajectory", "intended.npz has an unknown key",
         lambda v, d: _demos(v, d / "intended_key", lambda p: _npz(
             p / "evaluation_only/intended.npz", p / "evaluation_only/intended.npz",
             junk=np.ones(1))), _plot, names="intended.npz"),
    Case("intended_truncated", "intended trajectory", "intended.npz cut in half",
         lambda v, d: _demos(v, d / "intended_truncated", lambda p: _truncate(
             p / "evaluation_only/intended.npz", p / "evaluation_only/intended.npz")), _plot,
         names="intended.npz"),
    Case("intended_pickle", "intended trajectory", "intended.npz K a pickled object",
         lambda v, d: _demos(v, d / "intended_pickle", lambda p: _pickled(
             p / "evaluation_only/intended.npz", p / "evaluation_only/intended.npz", "K")),
         _plot, names="intended.npz"),
    Case("intended_rates", "intended trajectory", "intended.npz rates in deg/s",
         lambda v, d: _demos(v, d / "intended_rates", lambda p: _npz(
             p / "evaluation_only/intended.npz", p / "evaluation_only/intended.npz",
             x_full=_scale((slice(None), slice(10, 13)), 180 / np.pi))), _plot,
         names="intended.npz"),
    # experiment metrics read by `experiment all --resume`
    Case("runs_metrics_json", "experiment metrics", "metrics.json is not JSON",
         lambda v, d: _runs(v, d / "runs_metrics_json", "{\"experiment\": "), _resume,
         names="metrics.json"),
    Case("runs_metrics_list", "experiment metrics", "metrics.json is a JSON list",
         lambda v, d: _runs(v, d / "runs_metrics_list", "[1, 2]"), _resume,
         names="metrics.json"),
    # names that would build output paths outside --out
    Case("maneuver ../../escape", "output name", "--maneuver with '../' (names outputs)",
         lambda v, d: d / "nothing", lambda p, out, v: [
             "experiment", "model-improvement", "--maneuver", "../../escape", "--out",
             str(out)], names="escape"),
    Case("maneuver /tmp/abs", "output name", "demonstrate an absolute-path maneuver",
         lambda v, d: d / "nothing", lambda p, out, v: [
             "demonstrate", str(p.parent / "abs"), "--n", "1", "--out", str(out)],
         names="abs"),
    Case("maneuver no_such", "maneuver", "an unknown maneuver name",
         lambda v, d: d / "nothing", lambda p, out, v: [
             "demonstrate", "no_such", "--n", "1", "--out", str(out)], names="no_such"),
    # arguments
    Case("--out nodir/model.json", "argument", "learn-model output folder does not exist",
         lambda v, d: d / "nothing", lambda p, out, v: [
             "learn-model", str(v["log"]), "--out", str(out / "nodir" / "model.json")],
         names="nodir"),
    Case("--plot-horizon -1", "argument", "a negative plot horizon",
         lambda v, d: d / "nothing", lambda p, out, v: [
             "evaluate-model", str(v["model"]), str(v["log"]), "--plot-horizon", "-1",
             "--plot", str(out / "pred.png")], names="--plot-horizon"),
    # configs given by JSON (parsed by from_dict; no command-line reader)
    Case("wind.json", "config", "WindConfig steady_mps a string", lambda v, d: _text(
        d / "wind.json", json.dumps({"steady_mps": "north"})), config="WindConfig",
        names="steady_mps"),
    Case("wind_key.json", "config", "WindConfig unknown key", lambda v, d: _text(
        d / "wind_key.json", json.dumps({"gust": []})), config="WindConfig", names="gust"),
    Case("gust.json", "config", "Gust amplitude a number, not 3", lambda v, d: _text(
        d / "gust.json", json.dumps({"start_s": 0, "duration_s": 1, "amplitude_mps": 3})),
        config="Gust", names="amplitude_mps"),
    Case("noise.json", "config", "EstimateNoiseConfig latency 10^400", lambda v, d: _text(
        d / "noise.json", json.dumps({"latency_s": 10**400})), config="EstimateNoiseConfig",
        names="latency_s"),
    Case("pilot.json", "config", "PilotConfig value is Python code", lambda v, d: _text(
        d / "pilot.json", json.dumps({"delay_s": CODE})), config="PilotConfig",
        names="delay_s"),
    Case("demo_config.json", "config", "DemoConfig rate_hz NaN", lambda v, d: _text(
        d / "demo_config.json", json.dumps({"rate_hz": float("nan")})), config="DemoConfig",
        names="rate_hz"),
    Case("learn_options.json", "config", "LearnOptions obs_std a dict", lambda v, d: _text(
        d / "learn_options.json", json.dumps({"obs_std": {"a": 1}})), config="LearnOptions",
        names="obs_std"),
    Case("fit_options.json", "config", "FitOptions unknown key", lambda v, d: _text(
        d / "fit_options.json", json.dumps({"window": 0.1})), config="FitOptions",
        names="window"),
    Case("reward.json", "config", "RewardWeights unknown feature", lambda v, d: _text(
        d / "reward.json", json.dumps({"format": "aerobat.reward_weights/1",
                                       "weights": {"bogus": 1.0}})), config="RewardWeights",
        names="bogus"),
    Case("reward_list.json", "config", "RewardWeights given a JSON list", lambda v, d: _text(
        d / "reward_list.json", "[]"), config="RewardWeights", names="RewardWeights"),
)


def _campaign(p, out, v):
    return ["campaign", "--maneuvers", "flips", "--seeds", "2", "--conditions", str(p),
            "--out", str(out / "campaign")]


def _conditions(dst: Path, *conditions, fmt: str = "aerobat.conditions/1") -> Path:
    dst.write_text(json.dumps({"format": fmt, "conditions": list(conditions)}))
    return dst


CASES = CASES + (
    # campaign conditions files (aerobat campaign --conditions)
    Case("cond_json.json", "conditions", "not JSON", lambda v, d: _text(
        d / "cond_json.json", '{"format": "aerobat.conditions/1", "conditions": ['),
        _campaign),
    Case("cond_format.json", "conditions", "format 'aerobat.conditions/2'",
         lambda v, d: _conditions(d / "cond_format.json", {"name": "a"},
                                  fmt="aerobat.conditions/2"), _campaign),
    Case("cond_key.json", "conditions", "unknown key 'wind_speed'", lambda v, d: _conditions(
        d / "cond_key.json", {"name": "a", "wind_speed": 3}), _campaign),
    Case("cond_wind.json", "conditions", "wind 90 m/s (km/h?)", lambda v, d: _conditions(
        d / "cond_wind.json", {"name": "a", "wind_mps": 90}), _campaign),
    Case("cond_latency.json", "conditions", "latency 50 (ms, not s)", lambda v, d: _conditions(
        d / "cond_latency.json", {"name": "a", "latency_s": 50}), _campaign),
    Case("cond_airframe.json", "conditions", "unknown Airframe field 'weight'",
         lambda v, d: _conditions(d / "cond_airframe.json",
                                  {"name": "a", "airframe": {"weight": 1.1}}), _campaign),
    Case("cond_fault.json", "conditions", "unknown fault kind 'engine_out'",
         lambda v, d: _conditions(d / "cond_fault.json",
                                  {"name": "a", "faults": [{"kind": "engine_out"}]}),
         _campaign),
    Case("cond_dup.json", "conditions", "two conditions named 'a'", lambda v, d: _conditions(
        d / "cond_dup.json", {"name": "a"}, {"name": "a"}), _campaign),
    Case("cond_nan.json", "conditions", "noise_scale NaN", lambda v, d: _text(
        d / "cond_nan.json", '{"format": "aerobat.conditions/1", "conditions": '
        '[{"name": "a", "noise_scale": NaN}]}'), _campaign),
    Case("cond_missing.json", "conditions", "file does not exist",
         lambda v, d: d / "cond_missing.json", _campaign),
)


def _npy(dst: Path) -> Path:
    with open(dst, "wb") as f:
        np.save(f, np.zeros((3, 13)))
    return dst


def _mm(a):
    a[:, 0:3] *= 1000.0
    a[:, 7:10] *= 1000.0
    return a


def _config_class(name: str):
    from aerobat.control.reward import RewardWeights
    from aerobat.model.fit import FitOptions
    from aerobat.pilot.demonstrate import DemoConfig
    from aerobat.pilot.expert import PilotConfig
    from aerobat.sim.estimate_noise import EstimateNoiseConfig
    from aerobat.sim.wind import Gust, WindConfig
    from aerobat.trajectory.model import LearnOptions

    return {c.__name__: c for c in (WindConfig, Gust, EstimateNoiseConfig, PilotConfig,
                                    DemoConfig, LearnOptions, FitOptions, RewardWeights)}[name]


def _snapshot(d: Path) -> dict:
    out = {}
    for p in sorted(d.rglob("*")):
        st = p.lstat()
        out[str(p.relative_to(d))] = (p.is_dir(), st.st_size, st.st_mtime_ns)
    return out


def run_case(case: Case, valid: dict[str, Path], workdir: Path) -> dict:
    """Build ``case`` in ``workdir/<index-free name>/`` and run it; returns a record:
    input, kind, what, command, exit (int, or the exception type for a config), message
    (the first line), lines (how many lines were printed on stderr), names (the message
    names ``case.names``), clean (nothing written or changed under the case's folder,
    nothing evaluated), ok (all of: exit 2, one line, names, clean)."""
    from aerobat.cli import main

    d = Path(workdir) / case.name.replace("/", "_").replace(" ", "_")
    d.mkdir(parents=True)
    bad = case.make(valid, d)
    out = d / "a" / "b" / "out"
    out.mkdir(parents=True)
    before = _snapshot(d)
    err, std = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    os.chdir(d)  # a relative escape or an evaluated config would land here
    try:
        if case.config is not None:
            command = f"{case.config}.from_dict(json.load(open('{bad.name}')))"
            try:
                _config_class(case.config).from_dict(json.loads(bad.read_text()))
                code, lines = "accepted", []
            except ValueError as exc:
                code, lines = "ValueError", str(exc).splitlines()
            except Exception as exc:  # noqa: BLE001 -- recorded as a failure
                code, lines = type(exc).__name__, str(exc).splitlines()
        else:
            argv = case.argv(bad, out, valid)
            vroot = Path(valid["log"]).parent
            command = "aerobat " + " ".join(
                _short(a, d).replace(str(vroot) + "/", "valid/") for a in argv)
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
                try:
                    code = main(argv)
                except SystemExit as exc:
                    code = exc.code
                except Exception as exc:  # noqa: BLE001 -- a traceback: a failure
                    code = f"{type(exc).__name__}"
                    err.write(f"{type(exc).__name__}: {exc}\n")
            lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
    finally:
        os.chdir(cwd)
    after = _snapshot(d)
    msg = lines[0] if lines else ""
    msg = msg.removeprefix("aerobat: error: ")
    expected = 2 if case.config is None else "ValueError"
    clean = before == after and not (d / "EVALUATED").exists()
    names = (case.names or bad.name) in msg
    return {"input": case.name, "kind": case.kind, "what": case.what, "command": command,
            "exit": code, "message": msg.replace(str(d) + "/", ""), "lines": len(lines),
            "names": names, "clean": clean,
            "ok": code == expected and len(lines) == 1 and names and clean}


def _short(arg: str, d: Path) -> str:
    return arg.replace(str(d) + "/", "")
