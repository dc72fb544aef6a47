"""Third-party FMU checks: each rejection has a crafted bad FMU, and map problems are reported all at once."""

from __future__ import annotations

import stat
import zipfile
from pathlib import Path

import pytest

from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.fmus.checks import FMUCheckError, check_archive, open_checked
from fatigue_auction.fmus.unit import FatigueUnit


def problems(path: Path, tmp_path: Path, **kw) -> list[str]:
    with pytest.raises(FMUCheckError) as info:
        open_checked(path, tmp_path / "x", **kw)
    assert str(path) in str(info.value)
    return info.value.problems


def test_project_fmus_pass(tmp_path):
    for fmi in (2, 3):
        checked = open_checked(fmu_path("3ccr", fmi), tmp_path / f"ok{fmi}")
        assert checked.fmi_major == fmi and checked.can_save_state and not checked.built_from_source
        assert (checked.variable_map.load, checked.variable_map.fatigue, checked.variable_map.rest) == (
            "TL",
            "fatigue",
            "rest",
        )


def test_model_exchange_only_is_accepted_and_cs_is_then_refused(tmp_path, me_only_fmu):
    path = me_only_fmu
    checked = open_checked(path, tmp_path / "me")
    assert checked.interface == "me" and checked.advisories == ()
    (p,) = problems(path, tmp_path, interface="cs")
    assert "no Co-Simulation interface (--fmi-interface cs); this FMU has Model Exchange" in p


def test_both_interfaces_default_to_co_simulation(tmp_path):
    assert open_checked(fmu_path("ma"), tmp_path / "a").interface == "cs"
    assert open_checked(fmu_path("ma"), tmp_path / "b", interface="me").interface == "me"


def test_missing_binary_without_sources(tmp_path, craft):
    path = craft("nobin.fmu", fmu_path("linear"), drop=("binaries/", "sources/"))
    (p,) = problems(path, tmp_path)
    assert "missing binary binaries/linux64/fatigue_linear.so" in p and "no sources/" in p


@pytest.mark.parametrize(
    "entry", ["../evil.txt", "resources/../../evil.txt", "/etc/evil.txt", "C:/evil.txt", "resources\\..\\evil.txt"]
)
def test_entries_escaping_the_folder(tmp_path, entry, craft):
    info = zipfile.ZipInfo("placeholder")
    info.filename = entry  # ZipInfo would normalise some of these; keep the hostile name as written
    path = craft("escape.fmu", fmu_path("linear"), add=[(info, b"x")])
    found = problems(path, tmp_path)
    assert any("escapes the extraction folder" in p for p in found)
    assert not (tmp_path / "evil.txt").exists()


def test_symlink_entry(tmp_path, craft):
    info = zipfile.ZipInfo("resources/link")
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    path = craft("link.fmu", fmu_path("linear"), add=[(info, b"/etc/passwd")])
    assert any("symbolic link" in p for p in problems(path, tmp_path))


def test_archive_size_limits(tmp_path, craft):
    path = fmu_path("linear")
    assert any("over the limit of 1000 bytes" in p for p in problems(path, tmp_path, max_bytes=1000))
    bomb = craft("bomb.fmu", path, add=[("resources/zeros.bin", bytes(4 * 2**20))])
    assert bomb.stat().st_size < 2**20
    found = problems(bomb, tmp_path, max_bytes=2**20)
    assert any("expands to" in p and "over the limit of 1048576 bytes" in p for p in found)
    assert not (tmp_path / "x").exists()  # rejected before anything was extracted


def test_missing_and_extra_files(tmp_path, craft):
    src = fmu_path("linear")
    assert problems(craft("noxml.fmu", src, drop=("modelDescription.xml",)), tmp_path) == [
        "missing file modelDescription.xml"
    ]
    # A file outside the layout is extracted safely and never read: advisory, an error only with strict.
    extra = craft("extra.fmu", src, add=[("notes.txt", b"hi")])
    (advisory,) = open_checked(extra, tmp_path / "lenient").advisories
    assert advisory.code == "archive-extra-file" and advisory.message.startswith("extra file 'notes.txt'")
    assert any(p.startswith("extra file 'notes.txt'") for p in problems(extra, tmp_path, strict=True))


def test_not_a_zip_and_no_file(tmp_path):
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    assert any("not a zip archive" in p for p in problems(bad, tmp_path))
    assert problems(tmp_path / "absent.fmu", tmp_path) == ["no such file"]


def test_every_map_problem_at_once(tmp_path):
    found = problems(fmu_path("3ccr"), tmp_path, variable_map={"load": "load", "fatigue": "TL", "rest": "MF"})
    assert len(found) == 4, found
    text = "\n".join(found)
    assert "load variable 'load' does not exist (variables with causality input: TL, rest)" in text
    assert "fatigue variable 'TL' has causality 'input', needs 'output'" in text
    assert "rest variable 'MF' has causality 'output', needs 'input'" in text
    assert "rest variable 'MF' is of type Real, needs Boolean" in text


def test_invalid_model_description_is_reported(tmp_path, craft):
    path = craft("dup.fmu", fmu_path("linear"), edit_xml=lambda x: x.replace('name="working_time"', 'name="fatigue"'))
    assert any("is not unique" in p for p in problems(path, tmp_path))


def test_third_party_map_drives_the_unit(tmp_path, craft):
    """A 'foreign' FMU whose variables are named differently, plugged through the map."""
    rename = {'"TL"': '"u_load"', '"fatigue"': '"y_fatigue"', '"rest"': '"idle"'}

    def edit(xml: str) -> str:
        for a, b in rename.items():
            xml = xml.replace(f"name={a}", f"name={b}")
        return xml

    path = craft("foreign.fmu", fmu_path("linear", 3), edit_xml=edit)
    with FatigueUnit(path, "load=u_load,fatigue=y_fatigue,rest=idle") as unit:
        unit.set_load(0.3)
        unit.step(10.0)
        assert unit.fatigue == pytest.approx(0.25)
    with pytest.raises(FMUCheckError, match="load variable 'TL' does not exist"):
        FatigueUnit(path)


@pytest.mark.parametrize("fmi", [2, pytest.param(3, marks=pytest.mark.slow)])
def test_source_only_fmu_is_built_through_fmpy(tmp_path, fmi, craft):
    path = craft(f"src{fmi}.fmu", fmu_path("3ccr", fmi), drop=("binaries/",))
    assert not any(n.startswith("binaries/") for n in zipfile.ZipFile(path).namelist())
    with (
        FatigueUnit(path, parameters={"region": "shoulder"}) as built,
        FatigueUnit(fmu_path("3ccr", fmi), parameters={"region": "shoulder"}) as ours,
    ):
        assert built._checked.built_from_source
        for unit in (built, ours):
            unit.set_load(0.3)
            unit.step(60.0)
        assert built.fatigue == pytest.approx(ours.fatigue, rel=1e-12)


def test_check_archive_lists_entries():
    names = [i.filename for i in check_archive(fmu_path("ma"))]
    assert "modelDescription.xml" in names and "sources/model.c" in names
