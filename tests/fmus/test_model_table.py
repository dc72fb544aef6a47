"""The model table (fmus/models.toml) agrees with the models' FMI2.xml and FMI3.xml, and drives the set-up."""

from __future__ import annotations

import shutil

import pytest
from fmpy import read_model_description

from fatigue_auction.fmus import build
from fatigue_auction.fmus.models import MODELS, load_models
from fatigue_auction.twin.fatigue_setup import human_fatigue
from fatigue_auction.twin.human import ALL_REGIONS
from fatigue_auction.twin.scenario import load_scenario

# The table's parameter types as the FMI 2 and FMI 3 model descriptions spell them.
FMI_TYPES = {
    "float": {"Real", "Float64"},
    "enum": {"Enumeration"},
    "bool": {"Boolean"},
    "int": {"Integer", "Int32", "Int64"},
}


def _description(folder, fmi, tmp_path):
    # fmpy reads an extracted FMU: a folder whose modelDescription.xml is the model's FMI<v>.xml.
    unpacked = tmp_path / f"{folder.name}-fmi{fmi}"
    unpacked.mkdir()
    shutil.copy(folder / f"FMI{fmi}.xml", unpacked / "modelDescription.xml")
    return read_model_description(str(unpacked), validate=False)


@pytest.mark.parametrize("name", list(MODELS))
def test_table_matches_the_model_descriptions(name, tmp_path):
    spec = MODELS[name]
    assert spec.folder.is_dir() and spec.fmi == (2, 3)
    for fmi in spec.fmi:
        md = _description(spec.folder, fmi, tmp_path)
        assert md.fmiVersion.startswith(str(fmi))
        declared = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
        # Every parameter the table names exists with its type, and the table misses none of the model's.
        assert set(spec.parameters) == set(declared), (name, fmi)
        for param, kind in spec.parameters.items():
            assert declared[param].type in FMI_TYPES[kind], (name, fmi, param, declared[param].type)
        if spec.region_parameter:
            items = [item.name for item in declared[spec.region_parameter].declaredType.items]
            assert list(spec.presets) == items, (name, fmi)


def test_table_by_hand():
    assert list(MODELS) == list(build.MODELS) == ["linear", "3ccr", "ma"]
    assert [m for m in MODELS if MODELS[m].per_region] == ["3ccr", "ma"]
    assert MODELS["3ccr"].unit_parameters("grip", 0.1, 2.0) == {
        "region": "grip",
        "fatigue_offset": 0.1,
        "rate_scale": 2.0,
    }
    assert MODELS["ma"].unit_parameters("grip", 0.1, 2.0) == {"fatigue_offset": 0.1, "rate_scale": 2.0}
    assert MODELS["linear"].unit_parameters(ALL_REGIONS, 0.2, 1.0) == {"fatigue_start": 0.2, "rate_scale": 1.0}
    assert build.model_dir("ma") == MODELS["ma"].folder


def test_a_broken_table_is_refused(tmp_path):
    path = tmp_path / "models.toml"
    path.write_text(
        '[m]\nfolder = "m"\nfmi = [2]\nper_region = false\nregion_parameter = ""\npresets = []\n'
        'start_parameter = "f0"\nrate_parameter = "scale"\nparameters = { f0 = "float" }\n'
    )
    with pytest.raises(ValueError, match=r"\[m\]: scale not among its parameters"):
        load_models(path)
    path.write_text(path.read_text().replace('{ f0 = "float" }', '{ f0 = "float", scale = "double" }'))
    with pytest.raises(ValueError, match=r"\[m\]: parameter types must be one of"):
        load_models(path)


@pytest.mark.parametrize("model", list(MODELS))
def test_setup_follows_the_table(model, tmp_path):
    after = {}
    for scale in (1.0, 3.0):
        path = tmp_path / f"s{scale}.toml"
        path.write_text(f'[fatigue]\nmodel = "{model}"\nrate_scale = {scale}\n')
        human = human_fatigue(load_scenario(path), ["grip", "shoulder"], 0.25, None, None, False, "human0")
        try:
            assert list(human.units) == (["grip", "shoulder"] if MODELS[model].per_region else [ALL_REGIONS])
            # Every unit starts at the scenario's fatigue_start through the table's start parameter.
            assert all(u.fatigue == pytest.approx(0.25) for u in human.units.values())
            human.set_loads({"grip": 0.4})
            human.step(30.0)
            after[scale] = human.fatigue
        finally:
            human.close()
    # The table's rate parameter receives the scenario's rate_scale: a faster rate, more fatigue.
    assert 0.25 < after[1.0] < after[3.0]
