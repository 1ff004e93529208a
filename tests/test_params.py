import math

import pytest

import r4pin
from r4pin import InvalidParameterError, ModelFileError, R4Params


def test_defaults_are_the_papers_tables(params):
    # Table 1
    assert (params.base_radius, params.plate_radius, params.arm_length, params.forearm_length) == (
        0.135, 0.05, 0.2, 0.53)
    # Table 2 and the torque limit
    assert (params.plate_mass, params.forearm_mass, params.actuator_inertia, params.arm_inertia) == (
        0.2, 0.065, 0.003, 0.005)
    assert params.torque_limit == 127.0
    # Table 3 and the 10 kHz sampling
    assert (params.kp, params.ki, params.kd, params.kffc, params.kffa) == (8000, 600, 40, 0.33, 0.012)
    assert params.sample_time == 1e-4
    assert params.home == (0.0, 0.0, -0.55)


def test_derived_masses_follow_spec_section_2(params):
    assert params.mtot == pytest.approx(0.2 + 4 * 0.065 / 2, rel=1e-15)
    assert params.mtot == pytest.approx(0.33)
    assert params.itot_table2 == pytest.approx(0.003 + 0.005 + 0.2**2 * 0.065 / 2, rel=1e-15)
    assert params.itot_table2 == pytest.approx(0.0093)
    assert r4pin.PAPER_ITOT == 0.012
    # a uniform rod of inertia Iarm about its end: m·l²/3 = Iarm
    assert params.arm_mass * params.arm_length**2 / 3 == pytest.approx(params.arm_inertia)
    assert params.leg_azimuths == pytest.approx((0, math.pi / 2, math.pi, 3 * math.pi / 2))


@pytest.mark.parametrize(
    "field, value",
    [("arm_length", -0.2), ("forearm_length", 0.0), ("plate_mass", float("nan")), ("sample_time", -1e-4),
     ("kp", -1.0), ("torque_limit", float("inf")), ("plate_radius", 0.2), ("gravity", -9.81)],
)
def test_invalid_values_name_the_field(field, value):
    with pytest.raises(InvalidParameterError) as info:
        R4Params(**{field: value})
    assert info.value.field == field
    assert field in str(info.value)


def test_unreachable_home_is_rejected():
    with pytest.raises(InvalidParameterError, match="home"):
        R4Params(home=(0.0, 0.0, -2.0))
    with pytest.raises(InvalidParameterError, match="home"):
        R4Params(home=(0.0, 0.0))


def test_save_load_round_trip(tmp_path, params):
    path = params.save(tmp_path / "r4.toml")
    assert R4Params.load(path) == params
    custom = params.replace(kp=5000.0, leg_arm_length_errors=(1e-4, 0.0, -2e-4, 0.0),
                            leg_shoulder_errors=((0.0, 1e-4, 0.0),) + ((0.0, 0.0, 0.0),) * 3)
    assert R4Params.load(custom.save(tmp_path / "custom.toml")) == custom
    assert "arm_length = 0.2" in path.read_text()


def _edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


def test_bad_files_name_the_bad_field(tmp_path, params):
    path = params.save(tmp_path / "r4.toml")
    _edit(path, "arm_length = 0.2\n", "")
    with pytest.raises(ModelFileError, match="missing.*arm_length"):
        R4Params.load(path)

    path = params.save(tmp_path / "r4.toml")
    _edit(path, "kd = 40.0", 'kd = "forty"')
    with pytest.raises(ModelFileError, match="'kd'"):
        R4Params.load(path)

    path = params.save(tmp_path / "r4.toml")
    _edit(path, "kd = 40.0", "kd = 40.0\nkdd = 1.0")
    with pytest.raises(ModelFileError, match="unknown.*kdd"):
        R4Params.load(path)

    path = params.save(tmp_path / "r4.toml")
    _edit(path, "plate_mass = 0.2", "plate_mass = -0.2")
    with pytest.raises(ModelFileError, match="plate_mass"):
        R4Params.load(path)

    path.write_text("this is [not toml")
    with pytest.raises(ModelFileError, match="TOML"):
        R4Params.load(path)
    with pytest.raises(ModelFileError, match="no such"):
        R4Params.load(tmp_path / "absent.toml")


def test_save_is_atomic_and_leaves_no_temp_files(tmp_path, params):
    params.save(tmp_path / "r4.toml")
    params.save(tmp_path / "r4.toml")
    assert [p.name for p in tmp_path.iterdir()] == ["r4.toml"]
