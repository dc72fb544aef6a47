"""The pseudonyms of a campaign: not recomputable from the code and the results, reproduced by a rerun."""

from __future__ import annotations

import hashlib
import hmac
import stat
from pathlib import Path

import pytest

from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.validation.campaign import keys
from fatigue_auction.validation.campaign.episode import pseudonym
from fatigue_auction.validation.campaign.results import ResultsError, read_manifest, read_table
from fatigue_auction.validation.campaign.start import start_campaign

OPTIONS = {"cycles": 150, "oracle": "off", "cadence": "event"}
OLD_PUBLIC_KEY = b"fatigue-auction public pseudonym key"  # the constant key the code used to fall back to


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A key cache of this test alone, so the keys found there are this test's campaigns'."""
    monkeypatch.setenv(keys.CACHE_ENV, str(tmp_path / "cache"))


def _run(out: Path, **kwargs) -> None:
    result = start_campaign(
        load_scenario(), ["paper"], 1, 5, out, OPTIONS, workers=1, progress=False, command=["test"], **kwargs
    )
    assert not result.failed


def _humans(out: Path) -> set[str]:
    tasks = read_table(out, "tasks", columns=["agent", "agent_id"])
    return set(tasks.loc[tasks["agent"] == "human", "agent_id"])


def _strings(value) -> list[str]:
    if isinstance(value, dict):
        return [s for k, v in value.items() for s in (str(k), *_strings(v))]
    if isinstance(value, list):
        return [s for v in value for s in _strings(v)]
    return [str(value)]


def test_pseudonyms_cannot_be_recomputed_from_code_and_results(tmp_path):
    out = tmp_path / "a"
    _run(out)
    (human,) = _humans(out)
    (key_file,) = keys.key_dir().glob("*.key")
    key = bytes.fromhex(key_file.read_text())
    assert human == pseudonym("human0", key)
    # The key lives outside the results, readable by the user only; the manifest names its fingerprint.
    assert out.resolve() not in key_file.resolve().parents
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
    manifest = read_manifest(out)
    assert manifest["pseudonym_key"] == keys.fingerprint(key)
    # Nothing in the code or the results reproduces it: not the old constant key, not any string of the
    # manifest used as a key, and the key's hex appears in no results file.
    candidates = [OLD_PUBLIC_KEY, b"", *(s.encode() for s in _strings(manifest))]
    for candidate in candidates:
        for i in range(4):
            made = "op-" + hmac.new(candidate, f"human{i}".encode(), hashlib.sha256).hexdigest()[:12]
            assert made != human
    hex_key = key.hex().encode()
    assert not any(hex_key in p.read_bytes() for p in out.rglob("*") if p.is_file())


@pytest.mark.slow
def test_a_rerun_reproduces_the_pseudonyms_and_a_new_key_does_not(tmp_path):
    _run(tmp_path / "a")
    _run(tmp_path / "b")  # the same campaign elsewhere finds its key in the cache
    assert _humans(tmp_path / "a") == _humans(tmp_path / "b")
    decisions = "decisions/method=paper/episode=00000/part-0.parquet"
    assert (tmp_path / "a" / decisions).read_bytes() == (tmp_path / "b" / decisions).read_bytes()
    # Someone with the code and the results but not the key gets other pseudonyms ...
    for path in keys.key_dir().glob("*.key"):
        path.unlink()
    _run(tmp_path / "c")
    assert _humans(tmp_path / "c").isdisjoint(_humans(tmp_path / "a"))
    # ... and cannot extend the first campaign with a different key.
    with pytest.raises(ResultsError, match="pseudonym_key"):
        _run(tmp_path / "a")


def test_a_named_key_file_or_the_environments_key(tmp_path, monkeypatch):
    named = tmp_path / "private" / "campaign.key"
    _run(tmp_path / "a", key_file=named)
    assert stat.S_IMODE(named.stat().st_mode) == 0o600
    assert _humans(tmp_path / "a") == {pseudonym("human0", bytes.fromhex(named.read_text()))}
    monkeypatch.setenv(keys.KEY_ENV, "a secret of the user's")
    _run(tmp_path / "b")
    assert _humans(tmp_path / "b") == {pseudonym("human0", b"a secret of the user's")}
    assert read_manifest(tmp_path / "b")["pseudonym_key"] == keys.fingerprint(b"a secret of the user's")


def test_one_key_per_campaign_identity():
    a = keys.campaign_key({"seed": 1})
    assert len(a) == keys.KEY_BYTES
    assert keys.campaign_key({"seed": 1}) == a and keys.campaign_key({"seed": 2}) != a
