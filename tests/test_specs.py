"""Suite files: every shipped spec loads, and bad input gets errors that name the valid choices."""

from pathlib import Path

import pytest

from olive_bench import specs
from olive_bench.sim.terrain import Terrain


def test_shipped_users_and_terrains_load() -> None:
    users = specs.user_names()
    assert {"P1", "P2", "P3", "P4", "P5", "P6"} <= set(users)
    assert {"Older", "Hemiparetic", "HeavyTall"} <= set(users)
    for name in users:
        u = specs.load_user(name)
        assert u.name == name
        assert u.split == ("train" if name.startswith("P") else "heldout")
    assert set(specs.terrain_names()) == {"flat", "slope", "stairs", "uneven", "course"}
    device = specs.load_device()
    assert device.torque_limit_nm == 15.0
    assert abs(device.pelvis_mass_kg + 2 * device.thigh_cuff_mass_kg - 2.4) < 1e-9


def test_paper_participants_are_three_female_three_male_aged_24_to_38() -> None:
    ps = [specs.load_user(f"P{i}") for i in range(1, 7)]
    assert sorted(p.sex for p in ps) == ["female"] * 3 + ["male"] * 3
    assert all(24 <= p.age_years <= 38 for p in ps)


def test_unknown_user_lists_valid_choices() -> None:
    with pytest.raises(specs.SpecError, match=r"unknown user 'P9'; valid choices: .*P1.*P6"):
        specs.load_user("P9")


def test_unknown_terrain_lists_valid_choices() -> None:
    with pytest.raises(specs.SpecError, match=r"unknown terrain 'ice'; valid choices: course, flat"):
        specs.load_terrain("ice")


def _suite(tmp_path: Path, user_toml: str) -> Path:
    for sub in ("users", "terrains", "devices"):
        (tmp_path / sub).mkdir()
    (tmp_path / "users" / "X.toml").write_text(user_toml)
    return tmp_path


def test_out_of_range_value_is_reported_with_the_file_and_key(tmp_path: Path) -> None:
    text = (specs.suite_dir() / "users" / "P1.toml").read_text().replace("height_m = 1.65", "height_m = 3.5")
    folder = _suite(tmp_path, text)
    with pytest.raises(specs.SpecError, match=r"X.toml: 'height_m' = 3.5 is outside \[1.2, 2.2\]"):
        specs.load_user("X", folder)


def test_bad_choice_lists_valid_values(tmp_path: Path) -> None:
    text = (specs.suite_dir() / "users" / "P1.toml").read_text().replace('sex = "female"', 'sex = "f"')
    folder = _suite(tmp_path, text)
    with pytest.raises(specs.SpecError, match=r"'sex' = 'f'; valid choices: female, male"):
        specs.load_user("X", folder)


def test_terrain_that_does_not_close_is_refused(tmp_path: Path) -> None:
    (tmp_path / "users").mkdir()
    (tmp_path / "terrains").mkdir()
    (tmp_path / "terrains" / "up.toml").write_text(
        'name = "up"\nsegments = [{ kind = "flat", length_m = 2.0 }, { kind = "stairs", steps = 3, rise_m = 0.17, tread_m = 0.28 }]\n'
    )
    spec = specs.load_terrain("up", tmp_path)
    with pytest.raises(specs.SpecError, match="does not close"):
        Terrain(spec, 0.1)


@pytest.mark.parametrize("name", ["flat", "slope", "stairs", "uneven", "course"])
def test_terrain_heights_are_periodic_and_match_the_spec(name: str) -> None:
    t = Terrain(specs.load_terrain(name), 0.1)
    for x in (0.37, 5.0, t.lap_m * 0.77):
        for side in (0, 1):
            assert t.height(x, side) == pytest.approx(t.height(x + t.lap_m, side))
    if name == "stairs":
        assert t.heights.max() == pytest.approx(8 * 0.17)
    if name == "uneven":
        cob = t.heights[:, t.kind_code == specs.SEGMENT_KINDS.index("cobbles")]
        assert 0.01 <= cob.max() <= 0.03 + 1e-9
