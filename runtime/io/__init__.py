"""Files: atomic writes, locks, result folders swapped in whole, strict JSON, provenance.

Rule: one of each (one JSON writer, one machine description, one way to write
a result set); no physics.  Imports only ``runtime.plumbing``.
"""
