"""Everything about fatigue models as FMUs: the project's models as C sources (one folder each, over the shared
shell in ``shell/``), their table (``models.toml``, read by :mod:`.models`), the build (:mod:`.build`), and the
runtime: :mod:`.checks` (refuse or warn about an FMU before any native code runs), :mod:`.unit` (one FMU stepped
through fmpy), :mod:`.isolated` (the same in a child process), :mod:`.interface` (the protocol both provide
and the error both raise) and :mod:`.runtime` (``open_fatigue_unit``, which picks one of the two); and
:mod:`.bound_3ccr`, the certified closed-form upper bound of the 3CC-r model's fatigue over a bundle (the shield's).

Nothing here imports the twin: the twin's scenario set-up (``twin/fatigue_setup.py``) reads this package.
"""
