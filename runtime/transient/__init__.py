"""One time-domain run: the C system, the integrator drivers, observables, physics checks, :class:`Result`.

Rule: everything between a validated time scene and its result files.
Imports the stages below it (``plumbing`` ... ``plots``).
"""
