"""Plumbing every stage may use: TOML and JSON files, every file read by one
hardened reader per kind (:mod:`~zmpgait.io.readers`), writes that never go
through a link (:mod:`~zmpgait.io.safefs`), the stop signals
(:mod:`~zmpgait.io.signals`), the provenance stamped into every output, the
progress bars.

Owns: reading and writing files, nothing about robots or gaits. May import:
``zmpgait.errors`` and the package's version only.
"""
