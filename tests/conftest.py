"""Shared fixtures: small synthetic databases of minimum-jerk reaches, and the scenario
scripts loaded as modules."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import drake_dmp as dd

START = np.array([0.05, -0.10, 0.10])


def reach(target, *, start=START, dt=0.002, curve=0.04):
    """A minimum-jerk reach from ``start`` to ``target`` with a smooth upward bump.

    The duration grows with distance, so tau must be generalized too; the bump height grows
    with x, so the shape (weights) must be generalized too.
    """
    target = np.asarray(target, dtype=float)
    duration = 0.8 + 2.0 * np.linalg.norm(target - start)
    t = np.linspace(0.0, duration, int(round(duration / dt)) + 1)
    p, v, a = dd.minimum_jerk(start, target, duration=duration, t=t)
    u = t / duration
    height = curve * (1.0 + 2.0 * target[0])
    bump = np.sin(np.pi * u) ** 2
    bump_d = 2 * np.pi / duration * np.sin(np.pi * u) * np.cos(np.pi * u)
    bump_dd = 2 * (np.pi / duration) ** 2 * np.cos(2 * np.pi * u)
    e = np.array([0.0, 0.0, height])
    return t, p + bump[:, None] * e, v + bump_d[:, None] * e, a + bump_dd[:, None] * e


def grid_targets(spacing=0.03, shape=(3, 3, 3), origin=(0.30, -0.03, 0.15)):
    axes = [origin[i] + spacing * np.arange(shape[i]) for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def make_db(targets, *, with_derivatives=False):
    examples = []
    for q in targets:
        t, y, yd, ydd = reach(q)
        examples.append(dd.Example(query=q, t=t, y=y, yd=yd if with_derivatives else None,
                                   ydd=ydd if with_derivatives else None))
    return dd.TrajectoryDatabase(examples)


@pytest.fixture(scope="session")
def grid_db():
    """27 reaches to a 3 x 3 x 3 grid, 3 cm apart."""
    return make_db(grid_targets())


@pytest.fixture(scope="session")
def cell_centres():
    """Queries at the centres of the grid cells (between all training points)."""
    return grid_targets(shape=(2, 2, 2), origin=(0.315, -0.015, 0.165))


def minjerk_2dof_database():
    """2-DOF minimum-jerk reaches on a 3 x 3 grid of goals q (the query): start 0.1 q[::-1],
    duration 0.8 + 0.5 q0^2, 201 samples."""
    queries, times, ys = [], [], []
    for a in (0.3, 0.5, 0.7):
        for b in (-0.2, 0.0, 0.2):
            q = np.array([a, b])
            duration = 0.8 + 0.5 * a ** 2
            t = np.linspace(0.0, duration, 201)
            y, _, _ = dd.minimum_jerk(0.1 * q[::-1], q, duration=duration, t=t)
            queries.append(q)
            times.append(t)
            ys.append(y)
    return dd.TrajectoryDatabase.from_arrays(queries=queries, t=times, y=ys)


@pytest.fixture(scope="session")
def load_scenario():
    """load_scenario("own_robot") -> the command's module (drake_dmp.cli.own_robot, which
    drake-dmp own-robot runs), a fresh copy per call so that a test's patches stay in it."""
    commands = {"reproduce_paper": "reproduce"}

    def load(name: str, *, module_name: str | None = None):
        origin = importlib.util.find_spec(f"drake_dmp.cli.{commands.get(name, name)}").origin
        spec = importlib.util.spec_from_file_location(module_name or f"scenario_{name}", origin)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load
