import pydantic
import pytest

from sitl.config.scenario import SCENARIO_DIR, load_scenario, parse_scenario, shipped_scenarios
from sitl.errors import InputError


def _write(tmp_path, text):
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


def test_defaults_fill_in():
    sc = parse_scenario({"airport": "EGFD", "runway": "17"})
    assert sc.approach.glideslope_deg == 6.0
    assert sc.wind.turbulence == "none"
    assert sc.camera.width_px == 1280 and sc.camera.hfov_deg == 60.0


def test_scenario_is_immutable():
    sc = parse_scenario({"airport": "EGFD", "runway": "17"})
    with pytest.raises(pydantic.ValidationError):
        sc.approach.glideslope_deg = 8.0  # type: ignore[misc]


def test_unknown_key_names_the_field_and_the_allowed_keys(tmp_path):
    p = _write(tmp_path, "airport: EGFD\nrunway: '17'\napproach:\n  glidslope_deg: 6\n")
    with pytest.raises(InputError) as exc:
        load_scenario(p)
    msg = exc.value.one_line()
    assert str(p) in msg and "approach.glidslope_deg" in msg and "glideslope_deg" in msg.split("allowed:")[1]


def test_out_of_range_glideslope(tmp_path):
    p = _write(tmp_path, "airport: EGFD\nrunway: '17'\napproach: {glideslope_deg: 13}\n")
    with pytest.raises(InputError, match=r"approach\.glideslope_deg: must be less than or equal to 12 \(got 13\)"):
        load_scenario(p)


def test_wrong_type_and_bad_literal(tmp_path):
    with pytest.raises(InputError, match=r"wind\.speed_kt"):
        load_scenario(_write(tmp_path, "airport: EGFD\nrunway: '17'\nwind: {speed_kt: strong}\n"))
    with pytest.raises(InputError, match=r"expected one of 'none', 'light', 'moderate' or 'severe'"):
        load_scenario(_write(tmp_path, "airport: EGFD\nrunway: '17'\nwind: {turbulence: extreme}\n"))


def test_invalid_yaml_names_line(tmp_path):
    with pytest.raises(InputError, match=r"line \d+, column \d+: invalid YAML"):
        load_scenario(_write(tmp_path, "airport: [EGFD\n"))


def test_runway_must_be_named_once():
    with pytest.raises(InputError, match="airport and runway go together"):
        parse_scenario({"airport": "EGFD"})
    with pytest.raises(InputError, match="name a runway"):
        parse_scenario({})
    with pytest.raises(InputError, match="either speed_kt/from_deg or crosswind_kt"):
        parse_scenario({"airport": "EGFD", "runway": "17", "wind": {"speed_kt": 5, "crosswind_kt": 5}})


def test_overrides_apply_before_validation(tmp_path):
    p = _write(tmp_path, "airport: EGFD\nrunway: '17'\n")
    assert load_scenario(p, {"approach.glideslope_deg": 9.0}).approach.glideslope_deg == 9.0
    with pytest.raises(InputError, match="approach.glideslope_deg"):
        load_scenario(p, {"approach.glideslope_deg": 2.0})


def test_every_shipped_scenario_validates(data_dir):
    names = [n for n, _ in shipped_scenarios()]
    assert "default" in names
    for name in names:
        load_scenario(SCENARIO_DIR / f"{name}.yaml")
    # A shipped scenario can be named without its path.
    assert load_scenario("default").name == "default"
