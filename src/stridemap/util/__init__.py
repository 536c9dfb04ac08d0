"""Shared utilities of every layer: argument validation, the event sequences a stride can run, and atomic
file output.

Example
-------
>>> from stridemap.util.atomic import partial_path
>>> from stridemap.util.validation import check_real
>>> check_real("k", 20000), partial_path("family.csv").name
(20000.0, 'family.partial.csv')
"""
