"""Free vibration at constant spin: the exact pencil, spin grids, MAC tracking, veering, modal results.

Rule: everything between a validated modal scene and its result files.
Imports the stages below it (``plumbing`` ... ``plots``; not ``transient``).
"""
