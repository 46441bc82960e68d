"""Studies of many runs: what accuracy costs (``cost``), parameter sweeps (``sweep``), overlays (``compare``), the paper (``paper``).

Rule: a study is a function of plain values (scenes, numbers) returning a
report object with ``.write(folder)`` (the report's files, as one set) and
``.summary()``; it prints nothing (a ``log`` callable receives progress
lines) and never sees command-line options.  Many runs on one machine go
through :mod:`runtime.studies.execution`; sweeps run on Dask.  Imports every
stage below it (``plumbing`` ... ``vibration``).
"""
