"""What the FMU checks find, and whether a finding stops a run: one table, :data:`RULES`.

Exporters in the field (pythonfmu, OpenModelica, Simulink, Dymola) each deviate from the standard somewhere.
A plugging tool that refuses them all is not usable and one that hides them is not honest, so every finding of
the checks (the project's own in ``fmus.checks`` and fmpy's ``validate_fmu``) is sorted into one of two classes:

- *blocking*: a run could not be right (an unsafe or unparsable archive, no binary, a mapped variable that is
  missing or of the wrong kind, a failed instantiation or initialisation, an output out of range);
- *advisory*: a deviation from the standard that this use does not depend on (the ``InitialUnknowns`` list,
  units, naming conventions). Advisory findings are printed as warnings with the clause of the standard they
  concern and written into a campaign's manifest; ``--strict`` turns them into errors.

A message of fmpy's that no rule knows is blocking: an unknown deviation is not assumed harmless.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

__all__ = ["ADVISORY", "BLOCKING", "RULES", "Finding", "Rule", "blocking", "classify_fmpy", "finding", "rule"]

Severity = Literal["blocking", "advisory"]
BLOCKING: Severity = "blocking"
ADVISORY: Severity = "advisory"


@dataclass(frozen=True)
class Rule:
    """One kind of finding: its code, its class, the clause of the standard, and (for fmpy's findings) the
    pattern of fmpy's message."""

    code: str
    severity: Severity
    clause: str
    why: str
    pattern: str | None = None  # a regular expression on fmpy's message; None for the project's own checks


@dataclass(frozen=True)
class Finding:
    """One finding about one FMU."""

    code: str
    severity: Severity
    clause: str
    message: str

    def __str__(self) -> str:
        return f"{self.message} [{self.code}; {self.clause}]"

    def as_record(self) -> dict[str, str]:
        """The finding as plain data, for a run's manifest."""
        return {"code": self.code, "severity": self.severity, "clause": self.clause, "message": self.message}


# FMI 2.0 by section number; FMI 3.0 by the title of its section.
_MD = "FMI 2.0 §2.2; FMI 3.0 FMI Description Schema"
_VARS = "FMI 2.0 §2.2.7; FMI 3.0 Model Variables"
_STRUCT = "FMI 2.0 §2.2.8; FMI 3.0 Model Structure"
_UNITS = "FMI 2.0 §2.2.2; FMI 3.0 Unit Definitions"
_NAMES = "FMI 2.0 §2.2.9; FMI 3.0 Variable Naming Conventions"
_ARCHIVE = "FMI 2.0 §2.3; FMI 3.0 FMU Distribution"
_API = "FMI 2.0 §2.1; FMI 3.0 Application Programming Interface"

# The classification. Blocking first where a message could match two patterns; the tests have one case per entry
# and the README lists the table (tests/fmus/test_findings.py checks that it lists every code).
RULES: tuple[Rule, ...] = (
    # --- the archive (fmus.checks.check_archive) ---------------------------------------------------------------
    Rule(
        "archive-unsafe",
        BLOCKING,
        _ARCHIVE,
        "not a zip, over the size limit, an entry escaping the folder, a link, a backslash in a path",
    ),
    Rule(
        "archive-backslash",
        BLOCKING,
        _ARCHIVE,
        "a backslash in an entry's path (fmpy's check)",
        r"^The file path .* contains a backslash",
    ),
    Rule("archive-no-model-description", BLOCKING, _ARCHIVE, "no modelDescription.xml at the top"),
    Rule(
        "archive-extra-file",
        ADVISORY,
        _ARCHIVE,
        "a top-level entry the standard does not define (extracted safely, never read)",
    ),
    # --- the model description ----------------------------------------------------------------------------------
    Rule("model-description-unreadable", BLOCKING, _MD, "the XML cannot be parsed"),
    Rule(
        "schema",
        BLOCKING,
        _MD,
        "the XML does not validate against the standard's schema",
        r"^(ERROR|FATAL|WARNING) \(line \d+, column \d+\)",
    ),
    Rule("fmi-version", BLOCKING, _MD, "not FMI 2.0 or 3.0"),
    Rule(
        "no-interface",
        BLOCKING,
        _MD,
        "neither Co-Simulation nor Model Exchange, or not the interface --fmi-interface asks for",
    ),
    Rule(
        "variable-name-not-unique",
        BLOCKING,
        _VARS,
        "two variables of one name: the map could pick either",
        r"^The variable name .* is not unique",
    ),
    Rule(
        "value-reference-not-unique",
        BLOCKING,
        _VARS,
        "two variables share a value reference: reading one may read the other",
        r"has the same value reference as variable",
    ),
    Rule(
        "derivative-reference",
        BLOCKING,
        _STRUCT,
        "a state derivative that names no variable or lacks the derivative attribute (Model Exchange "
        "integrates exactly these)",
        r"(^The derivative attribute of model variable|must have the attribute \"derivative\")",
    ),
    Rule(
        "start-value-missing",
        ADVISORY,
        _VARS,
        "an input or exact/approx variable without a start value (the unit sets the load before the first step)",
        r"has no start value\.$",
    ),
    Rule(
        "causality-variability",
        ADVISORY,
        _VARS,
        "an illegal causality/variability/initial combination on a variable the map does not use (the "
        "mapped ones are checked separately)",
        r"^The combination causality=.* is not allowed\.$",
    ),
    Rule(
        "variability-of-type",
        ADVISORY,
        _VARS,
        "a non-real variable declared continuous",
        r"must have variability != \"continuous\"\.$",
    ),
    Rule(
        "start-on-calculated",
        ADVISORY,
        _VARS,
        "a start value on a calculated or independent variable (ignored by the importer)",
        r"(has initial=\"calculated\"|has causality=\"independent\") but provides a start value\.$",
    ),
    Rule(
        "independent-variable",
        ADVISORY,
        _VARS,
        "not exactly one independent variable (the unit keeps time)",
        r"^Exactly one independent variable must be defined\.$",
    ),
    Rule(
        "unit-undefined",
        ADVISORY,
        _UNITS,
        "a unit or display unit that UnitDefinitions does not define",
        r"^The (display )?unit .* is not defined\.$",
    ),
    Rule(
        "outputs-list",
        ADVISORY,
        _STRUCT,
        "ModelStructure/Outputs does not list every output (the unit reads outputs by value reference)",
        r"^ModelStructure/Outputs must have exactly one entry",
    ),
    Rule(
        "initial-unknowns",
        ADVISORY,
        _STRUCT,
        "ModelStructure/InitialUnknowns lists other variables than the standard expects (pythonfmu 0.7 omits "
        "its outputs; nothing here uses the list)",
        r"^ModelStructure/InitialUnknowns does not contain the expected set",
    ),
    Rule(
        "dependencies",
        ADVISORY,
        _STRUCT,
        "dependencies and dependenciesKind do not match (unused here)",
        r"(dependenciesKind|dependencies and dependenciesKind)",
    ),
    Rule(
        "variable-name",
        ADVISORY,
        _NAMES,
        "a name illegal under the declared naming convention",
        r"(is not a legal variable name for naming convention|contains an illegal .* character)",
    ),
    # --- the variable map and the binary (fmus.checks) ----------------------------------------------------------
    Rule("map-variable-missing", BLOCKING, _VARS, "a mapped variable (load, fatigue, rest) does not exist"),
    Rule("map-variable-kind", BLOCKING, _VARS, "a mapped variable of the wrong causality, type or variability"),
    Rule("binary-missing", BLOCKING, _ARCHIVE, "no binary for this platform and no sources/ to build it from"),
    Rule("source-build-failed", BLOCKING, _ARCHIVE, "a source FMU that does not build on this machine"),
    # --- running it (fmus.unit, fmus.exchange, fatigue-auction fmu check) ---------------------------------------
    Rule(
        "parameter",
        BLOCKING,
        _VARS,
        "a parameter that does not exist, is of another type, cannot be set before initialisation, or is "
        "overridden by the model's preset",
    ),
    Rule(
        "parameter-ignored",
        BLOCKING,
        _API,
        "a parameter that was set, but which the FMU's log at initialisation says it ignores (or overrides, or "
        "does not use), or which reads back changed after initialisation",
    ),
    Rule(
        "initialisation-warning",
        ADVISORY,
        _API,
        "any other warning of the FMU's while it is set up (its log, or a Warning status from "
        "ExitInitializationMode), quoted",
    ),
    Rule("instantiation", BLOCKING, _API, "instantiation or initialisation fails"),
    Rule("trial-output", BLOCKING, _API, "an error status, or a fatigue that is NaN or outside [0, 1], in the trial"),
    Rule("unclassified", BLOCKING, _MD, "a finding of fmpy's that no entry above knows (not assumed harmless)"),
)
_BY_CODE = {r.code: r for r in RULES}
_PATTERNS = [(re.compile(r.pattern), r) for r in RULES if r.pattern]


def rule(code: str) -> Rule:
    """The entry of :data:`RULES` for ``code``."""
    return _BY_CODE[code]


def finding(code: str, message: str) -> Finding:
    """A finding of the project's own checks, of the kind ``code``."""
    r = _BY_CODE[code]
    return Finding(r.code, r.severity, r.clause, message)


def classify_fmpy(message: str) -> Finding:
    """One of fmpy's ``validate_fmu`` messages as a finding (``unclassified``, blocking, if no rule knows it)."""
    for pattern, r in _PATTERNS:
        if pattern.search(message):
            return Finding(r.code, r.severity, r.clause, message)
    return finding("unclassified", message)


def blocking(findings: Sequence[Finding], strict: bool = False) -> list[Finding]:
    """The findings that stop a run: the blocking ones, and with ``strict`` the advisory ones too."""
    return [f for f in findings if strict or f.severity == BLOCKING]


def markdown_table() -> str:
    """The classification as the README's table (``python -m fatigue_auction.fmus.findings`` prints it)."""
    lines = ["| finding | class | clause of the standard | what it is |", "|---|---|---|---|"]
    lines += [f"| `{r.code}` | {r.severity} | {r.clause} | {r.why} |" for r in RULES]
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown_table())
