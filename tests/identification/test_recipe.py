"""The identification recipe (identification/recipe.py): validation, records, loading, and the
order grid in seconds (identification/order_search.py ``ArxGrid.in_seconds``).

Known answers here are properties true by construction: every bad field is refused naming it,
a record read back is the same recipe with the same key, and the delays of the grid are the
hand-computed ``ceil`` of the seconds at each rate.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from identification.fit_settings import FitSettings
from identification.order_search import ArxGrid
from identification.recipe import (
    RECIPES,
    IdentificationSettings,
    RecipeError,
    load_recipe,
)

# One bad value per field (and several where a field has several ways to be wrong).
BAD_FIELDS = [
    ("name", ""),
    ("name", 3),
    ("methods", ()),
    ("methods", ("fc", "fc")),
    ("methods", ("pem",)),
    ("average", "yes"),
    ("frequencies", "all"),
    ("dense_low", 0.0),
    ("dense_low", "low"),
    ("dense_points", 1),
    ("dense_points", 10.5),
    ("window", "first"),
    ("fc_interpolation", "spline"),
    ("fc_magnitude_variance", "exact"),
    ("fc_epsilon", 0.9),
    ("plant", "triple-integrator"),
    ("Kc", 0.0),
    ("plant_pole", -1.0),
    ("arx_rate", "fast"),
    ("arx_rate", 0.0),
    ("arx_rate", True),
    ("rate_nyquist_ratio", 0.5),
    ("rate_min_samples", -1),
    ("anti_alias_cutoff", 0.5),
    ("arx_orders", (8, 8, 8)),
    ("arx_orders", (8, -1, 8, 3, 2)),
    ("criterion", "bic"),
    ("max_order", 0),
    ("delay_min", -0.1),
    ("delay_max", 11.0),
    ("delay_step", 0.0),
    ("pooling", "mixed"),
    ("selection_runs", 0),
    ("stability", "mostly"),
    ("stability_tries", 0),
    ("fit", "default"),
]


@pytest.mark.parametrize(("field", "value"), BAD_FIELDS)
def test_bad_field_is_refused_naming_it(field: str, value: object) -> None:
    with pytest.raises(RecipeError, match=rf"recipe {field}\b"):
        IdentificationSettings(**{field: value})


@pytest.mark.parametrize(("field", "value"), BAD_FIELDS)
def test_bad_field_in_a_record_names_the_source_and_the_field(field: str, value: object) -> None:
    record = IdentificationSettings.default().to_dict()
    record[field] = list(value) if isinstance(value, tuple) else value
    with pytest.raises(RecipeError, match=rf"^my\.json: .*recipe {field}\b"):
        IdentificationSettings.from_dict(record, source="my.json")


def test_delay_max_below_delay_min_is_refused_naming_both() -> None:
    with pytest.raises(RecipeError, match=r"delay_max \(0\.2 s\).*delay_min \(0\.3 s\)"):
        IdentificationSettings(delay_min=0.3, delay_max=0.2)


def test_every_field_is_covered_by_a_bad_value() -> None:
    # A field added to the recipe without a check would pass silently: keep this list whole.
    fields = {f.name for f in dataclasses.fields(IdentificationSettings)}
    assert fields == {f for f, _ in BAD_FIELDS}


def test_unknown_field_and_non_object_records_are_refused() -> None:
    with pytest.raises(RecipeError, match=r"src: unknown recipe field\(s\) \['rate'\]"):
        IdentificationSettings.from_dict({"rate": 10}, source="src")
    with pytest.raises(RecipeError, match="src: a recipe must be a JSON object; got list"):
        IdentificationSettings.from_dict([1, 2], source="src")  # type: ignore[arg-type]
    with pytest.raises(RecipeError, match=r"unknown fit setting\(s\) \['speed'\]"):
        IdentificationSettings.from_dict({"fit": {"speed": 1}})
    with pytest.raises(RecipeError, match="recipe fit must be a JSON object"):
        IdentificationSettings.from_dict({"fit": 3})


def test_replace_validates() -> None:
    with pytest.raises(RecipeError, match="recipe pooling"):
        IdentificationSettings.default().replace(pooling="x")


def _variants() -> list[IdentificationSettings]:
    base = IdentificationSettings.default()
    return [
        base,
        IdentificationSettings.paper(),
        base.replace(name="mine", methods=("arx",), arx_rate="recorded", pooling="per-run"),
        base.replace(arx_orders=(8, 8, 8, 3, 2), arx_rate=20.0, frequencies="dense"),
        base.replace(fit=FitSettings(n_refine=2)),
    ]


@pytest.mark.parametrize("recipe", _variants(), ids=lambda r: r.name + r.key()[:6])
def test_round_trip_through_json_is_the_same_recipe_and_key(recipe: IdentificationSettings) -> None:
    record = json.loads(json.dumps(recipe.to_dict()))  # strict JSON, no tuples left
    back = IdentificationSettings.from_dict(record)
    assert back == recipe
    assert back.key() == recipe.key()
    assert back.to_dict() == record


def test_missing_fields_take_the_defaults() -> None:
    assert IdentificationSettings.from_dict({}) == IdentificationSettings.default()
    assert IdentificationSettings.from_dict({"arx_rate": 10}).arx_rate == 10.0


def test_key_changes_with_every_field() -> None:
    base = IdentificationSettings.default()
    keys = {base.key()}
    changed = {
        "name": "x",
        "methods": ("fc",),
        "average": True,
        "frequencies": "dense",
        "dense_low": 0.2,
        "dense_points": 50,
        "window": "all" if base.window != "all" else "last-periods",
        "fc_interpolation": "nearest",
        "fc_magnitude_variance": "paper",
        "fc_epsilon": 0.05,
        "plant": "integrator",
        "Kc": 1.5,
        "plant_pole": 2.0,
        "arx_rate": 10.0,
        "rate_nyquist_ratio": 2.5,
        "rate_min_samples": 500,
        "anti_alias_cutoff": 1.0,
        "arx_orders": (8, 8, 8, 3, 2),
        "criterion": "aic",
        "max_order": 6,
        "delay_min": 0.05,
        "delay_max": 0.5,
        "delay_step": 0.05,
        "pooling": "per-run",
        "selection_runs": 20,
        "stability": "any",
        "stability_tries": 10,
        "fit": FitSettings(n_refine=2),
    }
    assert set(changed) == {f.name for f in dataclasses.fields(IdentificationSettings)}
    for name, value in changed.items():
        keys.add(base.replace(**{name: value}).key())
    assert len(keys) == len(changed) + 1


def test_paper_recipe_is_the_studys() -> None:
    # recipe.py: 10 Hz, scipy's filter (cutoff at the new Nyquist), no stability restriction,
    # the record as given (the study's windows are whole measurement windows), FPE pooled
    # over the first runs; the grid and FC the default's.
    paper, default = IdentificationSettings.paper(), IdentificationSettings.default()
    assert (paper.name, paper.window, paper.arx_rate, paper.anti_alias_cutoff) == (
        "paper",
        "all",
        10.0,
        1.0,
    )
    assert (paper.stability, paper.criterion, paper.pooling) == ("any", "fpe", "pooled")
    differ = {k for k, v in paper.to_dict().items() if default.to_dict()[k] != v}
    study = {"name", "window", "arx_rate", "anti_alias_cutoff", "stability", "selection_runs"}
    assert differ <= study


def test_load_recipe_by_name_and_object() -> None:
    assert load_recipe(None) == IdentificationSettings.default()
    assert set(RECIPES) == {"default", "paper"}
    assert load_recipe("default") == IdentificationSettings.default()
    assert load_recipe("paper") == IdentificationSettings.paper()
    mine = IdentificationSettings.default().replace(name="mine")
    assert load_recipe(mine) is mine


def test_load_recipe_from_a_file_and_a_result_file(tmp_path: Path) -> None:
    mine = IdentificationSettings.default().replace(name="mine", arx_rate=20.0)
    f = tmp_path / "recipe.json"
    f.write_text(json.dumps(mine.to_dict()))
    assert load_recipe(str(f)) == mine
    # A result file records its recipe under "recipe" (Identification.to_dict).
    result = tmp_path / "RESULT.JSON"
    result.write_text(json.dumps({"recipe": mine.to_dict(), "recipe_key": mine.key(), "fc": {}}))
    assert load_recipe(str(result)).key() == mine.key()


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("fast", r"recipe 'fast': expected one of \['default', 'paper'\] or a \.json file"),
        ("recipe.txt", r"recipe 'recipe.txt': expected one of"),
        (3, "recipe must be a name or a .json path; got 3"),
    ],
)
def test_load_recipe_refuses_unknown_names(spec: object, match: str) -> None:
    with pytest.raises(RecipeError, match=match):
        load_recipe(spec)  # type: ignore[arg-type]


def test_load_recipe_refuses_bad_files(tmp_path: Path) -> None:
    missing = tmp_path / "missing.json"
    with pytest.raises(RecipeError, match=r"recipe file '.*missing\.json' does not exist"):
        load_recipe(str(missing))
    broken = tmp_path / "broken.json"
    broken.write_text('{"name": ')
    with pytest.raises(RecipeError, match=r"recipe file '.*broken\.json' is not readable JSON"):
        load_recipe(str(broken))
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(RecipeError, match=r"binary\.json' is not readable JSON"):
        load_recipe(str(binary))
    array = tmp_path / "array.json"
    array.write_text("[1, 2]")
    with pytest.raises(RecipeError, match=r"array\.json': a recipe must be a JSON object"):
        load_recipe(str(array))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"pooling": "mixed"}))
    with pytest.raises(RecipeError, match=r"recipe file '.*bad\.json': recipe pooling must be"):
        load_recipe(str(bad))
    folder = tmp_path / "folder.json"
    folder.mkdir()
    with pytest.raises(RecipeError, match=r"folder\.json' is not readable JSON"):
        load_recipe(str(folder))


def test_recipe_error_is_an_input_error() -> None:
    from identification.errors import InputError

    assert issubclass(RecipeError, InputError)


# ArxGrid.in_seconds: delays from ceil(0.10 / dt) to ceil(0.40 / dt) samples, step
# max(1, round(0.03 / dt)) samples -- computed by hand for each rate.
HAND_DELAYS = {
    10.0: (1, 2, 3, 4),  # 0.1 .. 0.4 s, every sample (0.03 s < one 0.1 s sample)
    15.0: (2, 3, 4, 5, 6),  # ceil(1.5) = 2 .. ceil(6) = 6; round(0.45) = 0 -> step 1
    20.0: (2, 3, 4, 5, 6, 7, 8),  # 2 .. 8; round(0.6) = 1
    60.0: tuple(range(6, 25, 2)),  # 6 .. 24; round(1.8) = 2
    100.0: tuple(range(10, 41, 3)),  # 10 .. 40; round(3) = 3
}


@pytest.mark.parametrize("fs", sorted(HAND_DELAYS))
def test_grid_delays_mean_the_same_seconds_at_every_rate(fs: float) -> None:
    dt = 1.0 / fs
    grid = ArxGrid.in_seconds(dt)
    assert grid.nk_e == grid.nk_x == HAND_DELAYS[fs]
    assert grid.na == grid.nb_e == grid.nb_x == tuple(range(1, 9))
    seconds = [k * dt for k in grid.nk_e]
    # ceil: never shorter than delay_min, and less than one sample longer (1e-9: rounding).
    assert seconds[0] >= 0.10 - 1e-9
    assert seconds[0] < 0.10 + dt
    # the last delay reaches delay_max to within one step of the grid
    step_s = max(1, round(0.03 / dt)) * dt
    assert 0.40 - step_s < seconds[-1] < 0.40 + dt


def test_recipe_grid_is_in_seconds() -> None:
    recipe = IdentificationSettings.default().replace(
        max_order=4, delay_min=0.2, delay_max=0.3, delay_step=0.05
    )
    grid = recipe.grid(1 / 60)
    assert grid.na == (1, 2, 3, 4)
    assert grid.nk_e == (12, 15, 18)  # ceil(12) .. ceil(18), step round(3) = 3
    assert grid == ArxGrid.in_seconds(1 / 60, max_order=4, delay_min=0.2, delay_max=0.3,
                                      delay_step=0.05)  # fmt: skip


def test_grid_ceil_rule_at_15_hz_is_two_samples() -> None:
    # The bug the ceil rule fixes (order_search.py): with floor, 0.10 s at 15 Hz became one
    # sample (0.067 s), under the pilot's delay.
    grid = ArxGrid.in_seconds(1 / 15)
    assert min(grid.nk_e) == 2 == math.ceil(0.10 * 15)
