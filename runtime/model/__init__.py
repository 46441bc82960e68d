"""The physical model as data: parts, the configuration, derived equations, coefficient arrays, the linear model.

Rule: what a configuration evaluates (structure, effects, parameter values)
and the exact arrays of its equations, in NumPy; nothing compiled, no scene
files.  Imports ``derive`` (its SymPy-free modules), ``runtime.plumbing`` and
``runtime.io``.
"""
