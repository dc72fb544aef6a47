"""Safety and fitness checks for a fatigue FMU, ours or a third party's, before any native code runs.

Order matters: the archive is checked before anything is extracted (paths that escape the extraction folder,
links, archives over the size limit), then the model description is validated and every finding about it
and the variable map is collected, so the user sees all of them at once. Each finding is blocking or advisory
(the table in ``fmus.findings``): blocking ones (or, with ``strict``, any) raise :class:`FMUCheckError`,
advisory ones travel with the :class:`CheckedFMU`. A source-only FMU is compiled through fmpy's build path. An
FMU with both interfaces runs as Co-Simulation unless ``interface="me"`` asks for Model Exchange.
"""

from __future__ import annotations

import hashlib
import multiprocessing.util
import shutil
import stat
import tempfile
import threading
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any, Literal

import fmpy
from fmpy import read_model_description
from fmpy.model_description import ModelDescription
from fmpy.validation import validate_fmu

from fatigue_auction.fmus.findings import Finding, blocking, classify_fmpy, finding

# Generous for a physiology model (ours are ~80 kB); stops zip bombs before extraction.
DEFAULT_MAX_BYTES = 64 * 2**20
# Top-level entries the FMI 2.0 / 3.0 standards define for an FMU archive.
FMU_LAYOUT = frozenset(
    {
        "modelDescription.xml",
        "binaries",
        "sources",
        "resources",
        "documentation",
        "model.png",
        "terminalsAndIcons",
        "extra",
    }
)
FLOAT_TYPES = ("Real", "Float64")
MAP_ROLES = ("load", "fatigue", "rest")
Interface = Literal["cs", "me"]
INTERFACES: tuple[Interface, ...] = ("cs", "me")
INTERFACE_NAMES = {"cs": "Co-Simulation", "me": "Model Exchange"}


class FMUCheckError(RuntimeError):
    """An FMU that cannot be used; lists every finding that stops it (``findings``; their messages in
    ``problems``), with the FMU's path and, per finding, its class, code and clause of the standard."""

    def __init__(self, path: str | Path, findings: Sequence[Finding | str]):
        self.path = str(path)
        self.findings = [f if isinstance(f, Finding) else finding("unclassified", f) for f in findings]
        self.problems = [f.message for f in self.findings]
        lines = "\n".join(f"  - {f.severity}: {f}" for f in self.findings)
        super().__init__(f"{self.path}: unusable fatigue FMU ({len(self.problems)} problem(s)):\n{lines}")

    def __reduce__(self):
        return (type(self), (self.path, self.findings))


@dataclass(frozen=True)
class VariableMap:
    """Which FMU variables play the fatigue unit's roles: a load input, a fatigue output, a rest flag."""

    load: str = "TL"
    fatigue: str = "fatigue"
    rest: str | None = None

    @classmethod
    def coerce(cls, value: VariableMap | Mapping[str, Any] | str | None) -> VariableMap | None:
        if value is None or isinstance(value, VariableMap):
            return value
        if isinstance(value, str):
            return parse_fmu_map(value)
        unknown = set(value) - set(MAP_ROLES)
        if unknown:
            raise ValueError(f"FMU variable map: unknown role(s) {sorted(unknown)}; roles are {', '.join(MAP_ROLES)}")
        missing = [r for r in ("load", "fatigue") if not value.get(r)]
        if missing:
            raise ValueError(f"FMU variable map: missing {' and '.join(missing)}")
        return cls(load=value["load"], fatigue=value["fatigue"], rest=value.get("rest") or None)


def parse_fmu_map(text: str) -> VariableMap:
    """Parse ``load=NAME,fatigue=NAME[,rest=NAME]`` (the ``--fmu-map`` option)."""
    roles: dict[str, str] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        role, sep, name = (s.strip() for s in item.partition("="))
        if not sep or not name:
            raise ValueError(f"--fmu-map {text!r}: {item!r} is not ROLE=VARIABLE")
        if role not in MAP_ROLES:
            raise ValueError(f"--fmu-map {text!r}: unknown role {role!r}; roles are {', '.join(MAP_ROLES)}")
        if role in roles:
            raise ValueError(f"--fmu-map {text!r}: role {role!r} given twice")
        roles[role] = name
    vmap = VariableMap.coerce(roles)
    assert vmap is not None  # (a mapping always gives a map)
    return vmap


@dataclass
class CheckedFMU:
    """An FMU that passed every check, extracted into ``unzipdir``."""

    path: Path
    unzipdir: Path
    model_description: ModelDescription
    variable_map: VariableMap
    built_from_source: bool = False
    interface: Interface = "cs"
    advisories: tuple[Finding, ...] = ()  # the findings that did not stop it, to be reported

    @property
    def fmi_major(self) -> int:
        return int(self.model_description.fmiVersion.split(".")[0])

    @property
    def kind(self) -> Any:
        """The model description's element of the interface in use (``coSimulation`` or ``modelExchange``)."""
        return interface_element(self.model_description, self.interface)

    @property
    def can_save_state(self) -> bool:
        return bool(self.kind.canGetAndSetFMUstate)

    def variable(self, name: str):
        return _variables(self.model_description)[name]


def check_archive(path: str | Path, max_bytes: int = DEFAULT_MAX_BYTES) -> list[zipfile.ZipInfo]:
    """The archive's entries, if it is a zip that is safe to extract; raises :class:`FMUCheckError` if not."""
    path = Path(path)
    if not path.is_file():
        raise FMUCheckError(path, [finding("archive-unsafe", "no such file")])
    if path.stat().st_size > max_bytes:
        raise FMUCheckError(
            path,
            [finding("archive-unsafe", f"archive is {path.stat().st_size} bytes, over the limit of {max_bytes} bytes")],
        )
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except zipfile.BadZipFile as exc:
        raise FMUCheckError(path, [finding("archive-unsafe", f"not a zip archive: {exc}")]) from None
    found = archive_findings(infos, max_bytes)
    if blocking(found):
        raise FMUCheckError(path, blocking(found))
    return infos


def archive_findings(infos: Sequence[zipfile.ZipInfo], max_bytes: int = DEFAULT_MAX_BYTES) -> list[Finding]:
    """Findings about a zip archive's entries: unsafe ones (blocking) and files outside the FMU layout."""
    found = []
    total = 0
    names = set()
    for info in infos:
        name = info.filename
        total += info.file_size
        parts = PurePosixPath(name).parts
        if "\\" in name or name.startswith("/") or (len(name) > 1 and name[1] == ":") or ".." in parts:
            found.append(finding("archive-unsafe", f"zip entry {name!r} escapes the extraction folder"))
            continue
        if stat.S_ISLNK(info.external_attr >> 16):
            found.append(finding("archive-unsafe", f"zip entry {name!r} is a symbolic link"))
            continue
        if parts:
            names.add(parts[0])
            if parts[0] not in FMU_LAYOUT:
                found.append(
                    finding(
                        "archive-extra-file",
                        f"extra file {name!r}: not part of the FMU layout ({', '.join(sorted(FMU_LAYOUT))})",
                    )
                )
    if total > max_bytes:
        found.append(
            finding("archive-unsafe", f"archive expands to {total} bytes, over the limit of {max_bytes} bytes")
        )
    if "modelDescription.xml" not in names:
        found.append(finding("archive-no-model-description", "missing file modelDescription.xml"))
    return found


def extract_safely(path: str | Path, dest: str | Path, max_bytes: int = DEFAULT_MAX_BYTES) -> Path:
    """Extract a checked archive into ``dest``, re-checking each target path and the bytes actually written."""
    path, dest = Path(path), Path(dest).resolve()
    infos = check_archive(path, max_bytes)
    written = 0
    with zipfile.ZipFile(path) as zf:
        for info in infos:
            target = (dest / info.filename).resolve()
            if not target.is_relative_to(dest):
                raise FMUCheckError(
                    path, [finding("archive-unsafe", f"zip entry {info.filename!r} escapes the extraction folder")]
                )
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            with zf.open(info) as src, open(target, "wb") as out:
                # Count what is written, not what the header claims: a forged size cannot get past the limit.
                while chunk := src.read(1 << 16):
                    written += len(chunk)
                    if written > max_bytes:
                        raise FMUCheckError(
                            path, [finding("archive-unsafe", f"archive expands beyond the limit of {max_bytes} bytes")]
                        )
                    out.write(chunk)
    return dest


def open_checked(
    path: str | Path,
    unzipdir: str | Path,
    variable_map: VariableMap | Mapping[str, Any] | str | None = None,
    max_bytes: int = DEFAULT_MAX_BYTES,
    *,
    interface: Interface | None = None,
    strict: bool = False,
) -> CheckedFMU:
    """Run every check on the FMU at ``path``, extracting it into ``unzipdir``; raise with every blocking finding
    (with ``strict``: every finding). ``interface`` ("cs" or "me") picks one of an FMU's interfaces; by default
    Co-Simulation where the FMU has it, else Model Exchange."""
    path = Path(path)
    found = archive_findings(check_archive(path, max_bytes), max_bytes)  # advisory ones: the rest raised
    unzipdir = extract_safely(path, unzipdir, max_bytes)
    found += [classify_fmpy(p) for p in validate_fmu(str(unzipdir))]
    try:
        md = read_model_description(str(unzipdir), validate=False)
    except Exception as exc:  # fmpy raises plain exceptions for unreadable XML
        raise FMUCheckError(
            path,
            blocking(found) or [finding("model-description-unreadable", f"model description cannot be read: {exc}")],
        ) from None
    if md.fmiVersion.split(".")[0] not in ("2", "3"):
        found.append(finding("fmi-version", f"FMI version {md.fmiVersion} is not supported (FMI 2.0 or 3.0)"))
        raise FMUCheckError(path, blocking(found))
    chosen = choose_interface(md, interface)
    if isinstance(chosen, Finding):
        raise FMUCheckError(path, [*blocking(found), chosen])
    vmap = VariableMap.coerce(variable_map) or _default_map(md)
    found += check_variable_map(md, vmap)
    built = False
    binary = binary_path(unzipdir, md, chosen)
    if not blocking(found) and not binary.is_file():
        if (unzipdir / "sources").is_dir():
            found += _build_from_source(unzipdir, md, chosen)
            built = not blocking(found)
        else:
            found.append(
                finding(
                    "binary-missing",
                    f"missing binary {binary.relative_to(unzipdir)} for this platform and no sources/ to build it from",
                )
            )
    if blocking(found, strict):
        raise FMUCheckError(path, blocking(found, strict))
    return CheckedFMU(path, unzipdir, md, vmap, built, chosen, tuple(found))


def check_path(path: Path, max_bytes: int) -> Path:
    """``path`` if it is a file within the size limit (raises naming the problem before the file is read)."""
    if not path.is_file() or path.stat().st_size > max_bytes:
        check_archive(path, max_bytes)
    return path


def interface_element(md: ModelDescription, interface: Interface) -> Any:
    """The model description's ``coSimulation`` or ``modelExchange`` element (None if it has none)."""
    return md.coSimulation if interface == "cs" else md.modelExchange


def choose_interface(md: ModelDescription, interface: Interface | None) -> Interface | Finding:
    """The interface to run: the one asked for, else Co-Simulation where there is one; a finding if impossible."""
    offered = [i for i in INTERFACES if interface_element(md, i) is not None]
    if interface is not None and interface not in INTERFACES:
        raise ValueError(f"FMI interface must be one of {', '.join(INTERFACES)}, got {interface!r}")
    if not offered:
        return finding("no-interface", "neither a Co-Simulation nor a Model Exchange interface")
    if interface is None:
        return offered[0]
    if interface not in offered:
        return finding(
            "no-interface",
            f"no {INTERFACE_NAMES[interface]} interface (--fmi-interface {interface}); "
            f"this FMU has {' and '.join(INTERFACE_NAMES[i] for i in offered)}",
        )
    return interface


# Checked FMUs of this process by (path, content, map, limit, interface, strictness), extracted under one
# temporary folder removed at exit: a campaign worker opens the same FMU for every region of every episode,
# and the checks, the extraction (and a source FMU's build) depend on nothing else.
_CHECKED: dict[tuple, CheckedFMU] = {}
_CHECKED_LOCK = threading.Lock()
_EXTRACTED: list[tempfile.TemporaryDirectory] = []


def checked_fmu(
    path: str | Path,
    variable_map: VariableMap | Mapping[str, Any] | str | None = None,
    max_bytes: int = DEFAULT_MAX_BYTES,
    *,
    interface: Interface | None = None,
    strict: bool = False,
) -> CheckedFMU:
    """:func:`open_checked` once per FMU file content (and map, limit, interface and strictness) in this
    process; the extraction is shared by every unit opened from it and kept until the process ends. A file
    changed in place is checked and extracted again; a failed check is not remembered."""
    path = check_path(Path(path), max_bytes)
    vmap = (
        variable_map
        if variable_map is None or isinstance(variable_map, (str, VariableMap))
        else tuple(sorted(variable_map.items()))
    )
    key = (str(path.resolve()), hashlib.sha256(path.read_bytes()).hexdigest(), vmap, max_bytes, interface, strict)
    with _CHECKED_LOCK:
        if key not in _CHECKED:
            if not _EXTRACTED:
                extracted = tempfile.TemporaryDirectory(prefix="fatigue-fmu-")
                # Removed at exit also in a pool's worker, which ends through os._exit (no atexit handlers)
                # after running multiprocessing's own finalizers.
                multiprocessing.util.Finalize(None, extracted.cleanup, exitpriority=0)
                _EXTRACTED.append(extracted)
            folder = Path(tempfile.mkdtemp(dir=_EXTRACTED[0].name))  # a fresh one even after a failed check
            _CHECKED[key] = open_checked(path, folder, variable_map, max_bytes, interface=interface, strict=strict)
        return _CHECKED[key]


def check_variable_map(md: ModelDescription, vmap: VariableMap) -> list[Finding]:
    """Blocking findings about the mapped variables: missing, or of the wrong causality, type or variability."""
    variables = _variables(md)
    wanted: list[tuple[str, str, str, tuple[str, ...]]] = [
        ("load", vmap.load, "input", FLOAT_TYPES),
        ("fatigue", vmap.fatigue, "output", FLOAT_TYPES),
    ]
    if vmap.rest:
        wanted.append(("rest", vmap.rest, "input", ("Boolean",)))
    found = []
    for role, name, causality, types in wanted:
        var = variables.get(name)
        if var is None:
            near = ", ".join(v.name for v in md.modelVariables if v.causality == causality) or "none"
            found.append(
                finding(
                    "map-variable-missing",
                    f"{role} variable {name!r} does not exist (variables with causality {causality}: {near})",
                )
            )
            continue
        if var.causality != causality:
            found.append(
                finding(
                    "map-variable-kind",
                    f"{role} variable {name!r} has causality {var.causality!r}, needs {causality!r}",
                )
            )
        if var.type not in types:
            found.append(
                finding(
                    "map-variable-kind", f"{role} variable {name!r} is of type {var.type}, needs {' or '.join(types)}"
                )
            )
        if var.variability in ("constant", "fixed", "tunable"):  # a load or fatigue that cannot change over time
            found.append(
                finding(
                    "map-variable-kind",
                    f"{role} variable {name!r} has variability {var.variability!r}, needs 'continuous' or 'discrete'",
                )
            )
    return found


def binary_path(unzipdir: Path, md: ModelDescription, interface: Interface = "cs") -> Path:
    platform = fmpy.platform if md.fmiVersion.startswith("2") else fmpy.platform_tuple
    identifier = interface_element(md, interface).modelIdentifier
    return unzipdir / "binaries" / platform / f"{identifier}{fmpy.sharedLibraryExtension}"


def _default_map(md: ModelDescription) -> VariableMap:
    variables = _variables(md)
    rest = variables.get("rest")
    has_rest = rest is not None and rest.causality == "input" and rest.type == "Boolean"
    return VariableMap("TL", "fatigue", "rest" if has_rest else None)


def _variables(md: ModelDescription) -> dict:
    return {v.name: v for v in md.modelVariables}


def _build_from_source(unzipdir: Path, md: ModelDescription, interface: Interface) -> list[Finding]:
    """Compile a source FMU in place through fmpy's build path; findings instead of a binary if it fails."""
    from fmpy.build import build_platform_binary

    if shutil.which("cmake") is None:
        return [finding("source-build-failed", "source-only FMU, but cmake is not on PATH to build it")]
    options = {"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"}
    if md.fmiVersion.startswith("3"):
        options["CMAKE_C_FLAGS:STRING"] = "-DFMI3_OVERRIDE_FUNCTION_PREFIX"
    try:
        build_platform_binary(unzipdir, cmake_options=options)
    except Exception as exc:  # cmake/compiler failures surface as CalledProcessError or plain exceptions
        return [finding("source-build-failed", f"source-only FMU could not be built for this platform: {exc}")]
    binary = binary_path(unzipdir, md, interface)
    if not binary.is_file():
        return [
            finding(
                "source-build-failed", f"source-only FMU built, but {binary.relative_to(unzipdir)} is still missing"
            )
        ]
    return []
