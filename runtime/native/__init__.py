"""Compiled kernels: the cffi build, the kernel cache, the hand-written C, the bound :class:`Model`.

Rule: the only stage that imports cffi or compiles C.  Imports the stages
below it (``plumbing``, ``io``, ``model``).
"""
