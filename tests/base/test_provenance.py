"""Provenance names the checkout the package runs from."""

import subprocess
from pathlib import Path

from zmpgait.io import provenance

ROOT = Path(__file__).resolve().parents[2]


def test_git_commit_is_the_checkouts_head():
    if not (ROOT / ".git").exists():  # an installed copy outside a checkout has none
        assert provenance.git_commit() is None
        return
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True, check=True).stdout.strip()
    assert provenance.git_commit().split("+")[0] == head
