"""Policy of the test session.

The suite builds models at dozens of mode counts.  Compiled for each size (the
default for users: the sizes become compile-time constants), every one of them
would be a separate C module, and a run from an empty kernel cache would spend
most of its time in the compiler.  So the suite uses the size-generic module of
each variant (``ROTPLATE_SPECIALIZE=0``, unless the caller set the variable),
compiled once for every mode count.  What specialization changes is tested
where it is the subject: ``tests/test_schemes.py`` compiles modules for several
sizes of every order, motion and structure and compares them with the generic
ones to 1e-13, and ``tests/test_packaging.py`` runs the installed package in a
clean environment with the default, specialized, build.  ``tools/test.sh``
prebuilds with the same setting.

Which API the tests use: the user-facing behaviour (scenes, runs, files, the
command line, ``runtime.__all__``) through the public API, as a user would
(``tests/test_api.py`` checks that list and its docstrings).  Tests of one
stage's contract (the derivation against an independent evaluation, a
kernel against the reference Lagrangian, the pencil against the float model,
the C integrator's pause/resume) import that stage's module directly: the
contract is the stage's, not the public API's, and testing it only through
``simulate`` would hide which layer broke.  ``tests/test_layers.py`` keeps the
stages' own imports in order.
"""
import os

os.environ.setdefault("ROTPLATE_SPECIALIZE", "0")
