"""Shared test set-up. Tests live in one folder per package (``tests/<package>/``) and run against the
installed ``fatigue_auction`` (editable in development). This folder is on ``sys.path`` during the run, so
helpers shared across folders (``wdp_strategies``) import by name."""

import re
import subprocess
import sys
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.fixture(autouse=True, scope="session")
def _pseudonym_key_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Campaigns keep their generated pseudonym keys in a cache of the test session, never the user's, and
    no key from the environment leaks into a test (session-wide, so module fixtures see it too)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("FATIGUE_AUCTION_CACHE", str(tmp_path_factory.mktemp("cache")))
        patch.delenv("FATIGUE_AUCTION_PSEUDONYM_KEY", raising=False)
        yield


def readme_block(marker: str, name: str) -> str:
    """The code block of the README marked ``<!-- MARKER: NAME -->`` (a worked example the tests run)."""
    if not README.is_file():
        pytest.skip("not run from a checkout")
    found = re.search(rf"<!-- {re.escape(marker)}: {re.escape(name)} -->\n```\w*\n(.*?)```", README.read_text(), re.S)
    assert found, f"README: no example marked {marker}: {name}"
    return found.group(1)


@pytest.fixture(scope="session")
def readme() -> Callable[[str, str], str]:
    """:func:`readme_block`, for test modules (which cannot import the conftest)."""
    return readme_block


@pytest.fixture(scope="session")
def vendor_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A third-party FMU as a user makes it: the README's worked example built by ``python -m pythonfmu build``
    (pythonfmu 0.7: foreign names, Outputs listed but InitialUnknowns left out)."""
    folder = tmp_path_factory.mktemp("vendor")
    (folder / "vendor_fatigue.py").write_text(readme_block("plugging-example", "vendor_fatigue.py"))
    subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", "vendor_fatigue.py"],
        cwd=folder,
        check=True,
        capture_output=True,
    )
    return folder / "VendorFatigue.fmu"


def without_co_simulation(xml: str) -> str:
    """A model description with its Co-Simulation interface taken out: a Model-Exchange-only FMU."""
    return re.sub(r"\s*<CoSimulation\b[^>]*?(/>|>.*?</CoSimulation>)", "", xml, count=1, flags=re.S)


@pytest.fixture(scope="session")
def me_only_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The project's linear model as a Model-Exchange-only FMU (as many Modelica and Simulink exports are)."""
    from fatigue_auction.fmus.build import fmu_path

    out = tmp_path_factory.mktemp("me-only") / "linear-me.fmu"
    with zipfile.ZipFile(fmu_path("linear")) as zi, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zo:
        for info in zi.infolist():
            data = zi.read(info)
            if info.filename == "modelDescription.xml":
                data = without_co_simulation(data.decode()).encode()
            zo.writestr(info, data)
    return out
