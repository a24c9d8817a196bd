"""Conditions files: parsing, what each condition changes in the world, bad input."""

import json
import math

import numpy as np
import pytest

from aerobat.campaign import conditions_from_dict, load_conditions
from aerobat.sim.params import Airframe
from aerobat.sim.world import WORLD_SENSORS


def test_builtin_robustness_file_parses():
    cs = load_conditions("robustness")
    assert len(cs) >= 10 and cs[0].name == "nominal"
    assert len({c.name for c in cs}) == len(cs)


def test_wind_direction_is_where_it_blows_from():
    (c,) = conditions_from_dict({"format": "aerobat.conditions/1", "conditions": [
        {"name": "n", "wind_mps": 4, "wind_from_deg": 90}]})
    np.testing.assert_allclose(c.wind(0).steady_mps, (0.0, -4.0, 0.0), atol=1e-12)  # to west


def test_random_direction_is_reproducible_and_covers_the_circle():
    (c,) = conditions_from_dict({"format": "aerobat.conditions/1", "conditions": [
        {"name": "r", "wind_mps": 5, "wind_from_deg": "random"}]})
    w = np.array([c.wind(s).steady_mps for s in range(200)])
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), 5.0)
    np.testing.assert_array_equal(w[7], c.wind(7).steady_mps)
    ang = np.degrees(np.arctan2(w[:, 1], w[:, 0])) % 360
    hist, _ = np.histogram(ang, bins=4, range=(0, 360))
    assert hist.min() > 30  # uniform: 50 per quadrant expected


def test_world_config_scales_noise_airframe_and_latency():
    (c,) = conditions_from_dict({"format": "aerobat.conditions/1", "conditions": [
        {"name": "x", "noise_scale": 3, "latency_s": 0.05, "camera_latency_s": 0.1,
         "airframe": {"mass": 1.15, "servo_rate": 0.5}}]})
    wc = c.world_config()
    assert wc.estimate_latency_s == 0.05 and wc.sensors.camera_latency_s == 0.1
    assert math.isclose(wc.sensors.camera_noise_m, 3 * WORLD_SENSORS.camera_noise_m)
    assert math.isclose(wc.sensors.gyro_noise_density, 3 * WORLD_SENSORS.gyro_noise_density)
    assert wc.sensors.gyro_bias_walk == WORLD_SENSORS.gyro_bias_walk  # noise only
    assert math.isclose(wc.airframe.mass, 1.15 * Airframe().mass)
    assert math.isclose(wc.airframe.servo_rate, 0.5 * Airframe().servo_rate)
    assert wc.airframe.ixx == Airframe().ixx


@pytest.mark.parametrize("cond, msg", [
    ({"name": "a", "wnd_mps": 3}, r"unknown key\(s\) \['wnd_mps'\]"),
    ({"name": "a", "wind_mps": -1}, r"wind_mps: -1 outside"),
    ({"name": "a", "wind_mps": float("nan")}, r"wind_mps: nan is not a finite"),
    ({"name": "a", "turbulence": "gale"}, r"turbulence: 'gale' unknown"),
    ({"name": "a", "airframe": {"mas": 1.1}}, r"unknown Airframe field\(s\) \['mas'\]"),
    ({"name": "a", "airframe": {"mass": 3.0}}, r"airframe.mass: 3.0 outside"),
    ({"name": "a", "latency_s": 5}, r"latency_s: 5 outside"),
    ({"name": "a", "gusts": [{"start_s": 1}]}, r"gusts"),
    ({"name": ""}, r"name: expected a non-empty string"),
    ({"wind_mps": 1}, r"name"),
])
def test_bad_condition_names_file_condition_and_field(cond, msg):
    with pytest.raises(ValueError, match=msg) as e:
        conditions_from_dict({"format": "aerobat.conditions/1", "conditions": [cond]}, "f.json")
    assert str(e.value).startswith("f.json: conditions[0]") and "\n" not in str(e.value)


def test_bad_files(tmp_path):
    p = tmp_path / "c.json"
    p.write_text("{not json")
    with pytest.raises(ValueError, match="c.json: not valid JSON"):
        load_conditions(p)
    p.write_text(json.dumps({"format": "aerobat.conditions/9", "conditions": []}))
    with pytest.raises(ValueError, match="format 'aerobat.conditions/9'"):
        load_conditions(p)
    p.write_text(json.dumps({"format": "aerobat.conditions/1",
                             "conditions": [{"name": "a"}, {"name": "a"}]}))
    with pytest.raises(ValueError, match=r"duplicate condition name\(s\) \['a'\]"):
        load_conditions(p)
    with pytest.raises(FileNotFoundError, match="nope.json"):
        load_conditions(tmp_path / "nope.json")
    with pytest.raises(FileNotFoundError):
        load_conditions(tmp_path)  # a directory
