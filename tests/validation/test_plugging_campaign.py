"""The plugging guide's worked example end to end: a pythonfmu FMU and a Model-Exchange-only FMU run campaigns;
parameters from the command line and the scenario are checked before any episode and recorded in the manifest."""

from __future__ import annotations

import json

import pytest

SHORT = ["--episodes", "1", "--cycles", "40", "--methods", "paper", "--workers", "1", "--no-progress", "--no-report"]
VENDOR = ["--fmu-map", "load=effort,fatigue=strain"]


def manifest(out) -> dict:
    return json.loads((out / "manifest.json").read_text())


def test_the_worked_example_runs_a_campaign(cli, vendor_fmu, tmp_path):
    out = tmp_path / "vendor"
    with pytest.warns(UserWarning, match=r"advisory: ModelStructure/InitialUnknowns.*initial-unknowns"):
        code, text, err = cli(
            "run", *SHORT, "--out", out, "--fatigue-fmu", vendor_fmu, *VENDOR, "--fmu-param", "gain=0.02"
        )
    assert code == 0, err
    assert "1 episodes run" in text
    record = manifest(out)
    assert record["options"]["fmu_params"] == {"gain": 0.02}
    ((name, found),) = record["fmu_findings"].items()
    assert name == "VendorFatigue.fmu" and [f["code"] for f in found] == ["initial-unknowns"]
    assert found[0]["severity"] == "advisory" and found[0]["clause"].startswith("FMI 2.0 §2.2.8")
    from fatigue_auction.validation.cli.cmd_report import write_report

    html = next(p for p in write_report(out) if p.suffix == ".html").read_text()
    assert ">FMU findings<" in html and "initial-unknowns" in html


def test_strict_refuses_it_before_any_episode(cli, vendor_fmu, tmp_path):
    code, _, err = cli("run", *SHORT, "--out", tmp_path / "o", "--fatigue-fmu", vendor_fmu, *VENDOR, "--strict")
    assert code == 2 and "advisory: ModelStructure/InitialUnknowns" in err
    assert not (tmp_path / "o").exists()


def test_scenario_parameters_are_checked_and_recorded(cli, vendor_fmu, scenario_file, tmp_path):
    bad = scenario_file("[fatigue.parameters]\ngian = 0.02\n", "bad.toml")
    code, _, err = cli("run", bad, *SHORT, "--out", tmp_path / "o", "--fatigue-fmu", vendor_fmu, *VENDOR)
    assert code == 2 and "no settable parameter(s) 'gian' (parameters: gain, recovery)" in err
    assert not (tmp_path / "o").exists()
    good = scenario_file("[fatigue.parameters]\nrecovery = 0.01\n", "good.toml")
    out = tmp_path / "good"
    with pytest.warns(UserWarning):
        assert cli("run", good, *SHORT, "--out", out, "--fatigue-fmu", vendor_fmu, *VENDOR)[0] == 0
    assert manifest(out)["scenario"]["fatigue"]["parameters"]["recovery"] == 0.01


def test_the_3ccr_trap_in_a_scenario_names_the_file_key_and_fix(cli, scenario_file, tmp_path):
    path = scenario_file("[fatigue.parameters]\nF = 0.02\n")
    code, _, err = cli("run", path, *SHORT, "--out", tmp_path / "o")
    assert code == 2
    assert f"{path}: fatigue.parameters: F of model '3ccr' count only with region = 'custom'" in err
    code, _, err = cli("run", *SHORT, "--out", tmp_path / "o", "--fmu-param", "r=20")
    assert code == 2 and "--fmu-param: r of model '3ccr'" in err
    assert cli("scenario", scenario_file('[fatigue.parameters]\nF = 0.02\nregion = "custom"\n', "ok.toml"))[0] == 0


def test_a_model_exchange_only_fmu_runs_a_campaign(cli, me_only_fmu, tmp_path):
    out = tmp_path / "me"
    code, text, err = cli(
        "run", *SHORT, "--out", out, "--fatigue-fmu", me_only_fmu, "--fmu-map", "load=TL,fatigue=fatigue,rest=rest"
    )
    assert code == 0, err
    assert "1 episodes run" in text and manifest(out)["fmu_findings"] == {}


@pytest.mark.slow
def test_fmi_interface_me_on_the_project_model_gives_the_co_simulation_result(cli, scenario_file, tmp_path):
    from fatigue_auction.validation.campaign.results import read_episodes

    linear = scenario_file('[fatigue]\nmodel = "linear"\n')
    for interface in ("cs", "me"):
        assert cli("run", linear, *SHORT, "--out", tmp_path / interface, "--fmi-interface", interface)[0] == 0
    cs, me = (read_episodes(tmp_path / i) for i in ("cs", "me"))
    assert me["mean_fatigue"].iloc[0] == pytest.approx(cs["mean_fatigue"].iloc[0], abs=1e-9)


def test_the_3ccr_trap_in_a_file_fmu_stops_the_run_before_any_episode(cli, tmp_path):
    from fatigue_auction.fmus.build import fmu_path

    path = fmu_path("3ccr")  # the bundled model as a file, as `fatigue-auction fmu build` writes it
    out = tmp_path / "o"
    code, _, err = cli(
        "run",
        *SHORT,
        "--out",
        out,
        "--fatigue-fmu",
        path,
        "--fmu-map",
        "load=TL,fatigue=fatigue",
        "--fmu-param",
        "F=0.02",
    )
    assert code == 2
    assert f"fatigue-auction run: error: {path}: parameter 'F' was set but the FMU ignores it" in err
    assert not out.exists()
