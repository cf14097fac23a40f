"""Plumbing every stage may use: TOML and JSON files (atomic writes), the
provenance stamped into every output, the progress bars.

Owns: reading and writing files, nothing about robots or gaits. May import:
``zmpgait.errors`` and the package's version only.
"""
