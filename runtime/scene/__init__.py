"""Scenes: TOML scene and sweep files to validated values and back.

Rule: reads, validates (one-line :class:`SceneError` naming the field and the
accepted range) and writes scenes; computes nothing.  Imports ``plumbing``,
``io`` and ``model`` (whose parts a scene's sections are read into).
"""
