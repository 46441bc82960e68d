"""Plumbing: errors, stop signals, threads and cores, progress bars, package data, the environment.

Rule: what every stage needs and no stage owns.  Imports nothing of rotplate
(the standard library and small pure-Python helpers only).
"""
