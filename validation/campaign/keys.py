"""The key of a campaign's pseudonyms: human ids in the results are HMAC-SHA256 of the id under this key.

With ``FATIGUE_AUCTION_PSEUDONYM_KEY`` set, its value is the key. Without it, the campaign uses a random
32-byte key kept outside the results: in ``key_file`` when the caller names one, else in the user's cache
(``$FATIGUE_AUCTION_CACHE/keys/``, else ``$XDG_CACHE_HOME/fatigue-auction/keys/``, else
``~/.cache/fatigue-auction/keys/``), one file per campaign named by the campaign's identity (scenario,
options, seed), created readable by the user only (mode 0600). A rerun of the same campaign finds the same
file, so its results are byte-identical and a resumed campaign keeps its pseudonyms; the manifest records
only the key's fingerprint, from which neither the key nor the ids can be recovered.
"""

from __future__ import annotations

import hashlib
import json
import os
import secrets
from collections.abc import Mapping
from pathlib import Path
from typing import Any

KEY_ENV = "FATIGUE_AUCTION_PSEUDONYM_KEY"
CACHE_ENV = "FATIGUE_AUCTION_CACHE"
KEY_BYTES = 32
_FINGERPRINT_TAG = b"fatigue-auction pseudonym key fingerprint\x00"  # so the fingerprint is no plain hash of the key


def key_dir() -> Path:
    """The folder of the generated keys (see the module docstring)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]) / "keys"
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache) / "fatigue-auction" / "keys"


def fingerprint(key: bytes) -> str:
    """Which key was used, for the manifest: 16 hex digits of a tagged SHA-256 of the key."""
    return "sha256:" + hashlib.sha256(_FINGERPRINT_TAG + key).hexdigest()[:16]


def campaign_id(identity: Mapping[str, Any]) -> str:
    """A stable name for a campaign: 16 hex digits of the SHA-256 of its identity as canonical JSON."""
    text = json.dumps(identity, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def campaign_key(identity: Mapping[str, Any], key_file: str | Path | None = None) -> bytes:
    """The pseudonym key of the campaign ``identity``: the environment's, else the one in ``key_file`` or the
    cache, created there (random, mode 0600) on the campaign's first run."""
    if os.environ.get(KEY_ENV):
        return os.environ[KEY_ENV].encode()
    path = Path(key_file) if key_file is not None else key_dir() / f"{campaign_id(identity)}.key"
    if path.exists():
        return _read_key(path)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    staging = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    fd = os.open(staging, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(secrets.token_hex(KEY_BYTES) + "\n")
    try:
        # A hard link appears whole or not at all and never replaces a key: of two campaigns starting at
        # once, one creates the key and the other reads it.
        os.link(staging, path)
    except FileExistsError:
        pass
    finally:
        staging.unlink()
    return _read_key(path)


def _read_key(path: Path) -> bytes:
    text = path.read_text().strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError(f"{path}: not a pseudonym key (expected {2 * KEY_BYTES} hex digits)") from None
    if not key:
        raise ValueError(f"{path}: empty pseudonym key")
    return key
