"""Figures in the house style (column or page width, 7-8 pt text, PNG/SVG/PDF that depend only on what is drawn).

Rule: draws result objects and returns figures or bytes; computes nothing
(no integration, no eigenproblem).  Imports ``plumbing``, ``io`` and ``scene``
(the ``[output]`` vocabulary).
"""
