"""A researcher's first hour (issue 26): versions, help, cost, warnings, seeds, listings."""
from __future__ import annotations

import pytest

from lmpgran import provenance


@pytest.mark.parametrize("version, state", [
    ("0.1.1.dev3+g1a2b3c4", {"commit": "1a2b3c4", "dirty": False}),
    ("0.1.1.dev129+g25cf9a708.d20261218", {"commit": "25cf9a708", "dirty": True}),
    ("0.2.0", {"commit": None, "dirty": None}),
    ("0+unknown", {"commit": None, "dirty": None}),
    (None, {"commit": None, "dirty": None}),
])
def test_commit_from_version(version, state):
    assert provenance.commit_from_version(version) == state


def test_installed_copy_reports_its_build_commit(monkeypatch):
    # Outside a checkout, the commit comes from what setuptools-scm wrote at build time.
    monkeypatch.setattr(provenance, "git_state", lambda directory: {"commit": None, "dirty": None})
    monkeypatch.setattr(provenance, "_built_state", lambda: {"commit": "abc1234", "dirty": False})
    assert provenance.code_state() == {"commit": "abc1234", "dirty": False}
