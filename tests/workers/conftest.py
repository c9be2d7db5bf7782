"""Shared helpers for the workers tests."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import workers.context as context


@pytest.fixture(autouse=True, scope="session")
def _one_thread():
    torch.set_num_threads(1)


class FakePlant:
    """A smooth first-order servo per hinge (for controller maths, not physics)."""

    def __init__(self, k: int, dt: float = 0.125, tau: float = 0.15) -> None:
        self.k = k
        self.a = 1.0 - np.exp(-dt / tau)
        self.dt = dt
        self.reset()

    def reset(self) -> None:
        self.phi = np.zeros(self.k)
        self.phidot = np.zeros(self.k)

    def step(self, u: np.ndarray) -> None:
        target = np.clip(u, -1.0, 1.0) * 0.25 * np.pi
        new = self.phi + self.a * (target - self.phi)
        self.phidot = (new - self.phi) / self.dt
        self.phi = new

    def y(self) -> np.ndarray:
        return np.concatenate([self.phi / (0.25 * np.pi), self.phidot / 5.24])


@pytest.fixture
def fake_plant():
    return FakePlant


@pytest.fixture
def built(monkeypatch):
    """The controllers ``run_experiment`` builds, in order."""
    made: list = []
    make = context.make_controller

    def recording(*args, **kwargs):
        made.append(make(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(context, "make_controller", recording)
    return made

