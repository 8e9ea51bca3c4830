"""Shared fixtures: one thread for torch, registered ids."""

from __future__ import annotations

import pytest

IDS = ["quadgain/Track-v0", "quadgain/Step-v0", "quadgain/UrbanCanyon-v0"]


@pytest.fixture(autouse=True, scope="session")
def _torch_threads():
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
