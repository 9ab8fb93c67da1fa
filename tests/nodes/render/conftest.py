"""Fixtures for the renderer's tests: one EGL context per session, a lab-like tank scene."""

from __future__ import annotations

import numpy as np
import pytest

from liquidlab.messages import ContainerState
from liquidlab.nodes.render import gl
from liquidlab.nodes.render.camera import Camera
from liquidlab.nodes.render.container import ContainerModel
from liquidlab.nodes.render.scene import Scene, config
from liquidlab.nodes.world.scene import ContainerSpec

W, H = 96, 72
RED = (1.0, 0.0, 0.0, 1.0)


@pytest.fixture(scope="session")
def ctx():
    """A headless GL context; the gl tests skip only when EGL cannot make one."""
    try:
        surface = gl.create("headless")
    except gl.GLUnavailable as exc:
        pytest.skip(str(exc))
    yield surface.ctx
    surface.close()


def box(name="tank", width=0.2, height=0.2, transparent=True, base=(0.0, 0.0, 0.0), thickness=0.004):
    """A box container as a scene would describe it, posed at `base`."""
    spec = ContainerSpec(
        name=name,
        shape="box",
        size=(width, width),
        height=height,
        thickness=thickness,
        base=base,
        transparent=transparent,
        volume_ml=1000.0,
    )
    return ContainerModel.from_spec(spec)


def state(name, level_y, base=(0.0, 0.0, 0.0), dipped_in=None, volume=1e-3, orientation=(1.0, 0.0, 0.0, 0.0)):
    """One `/liquid/containers` entry: upright, holding liquid up to `level_y` (what the
    renderer reads of it; the rest zero)."""
    zero = np.zeros(3)
    return ContainerState(
        name=name,
        base=np.array(base, dtype=float),
        centre=zero,
        orientation=np.array(orientation, dtype=float),
        tilt=zero,
        volume=volume,
        level=0.0,
        level_y=level_y,
        max_volume=0.0,
        outflow_point=zero,
        dipped_in=dipped_in,
    )


@pytest.fixture
def make_scene(ctx):
    """make_scene(preset, eye, target, **config overrides) -> Scene with one 0.2 m box tank."""
    made = []

    def make(preset="glass", eye=(0.0, 0.1, 0.8), target=(0.0, 0.1, 0.0), floor=False, **overrides):
        scene = Scene(ctx, W, H, config(preset, floor=floor, **overrides), Camera(eye=eye, target=target, fov_deg=40.0))
        scene.add_container(box())
        scene.update_containers([state("tank", 0.15)])
        made.append(scene)
        return scene

    yield make
    for scene in made:
        scene.release()


def pixel(scene, point):
    """The rendered colour (3,) int at the projection of a world point."""
    x, y = scene.camera.project(point, scene.width, scene.height)[0]
    return scene.read()[int(y), int(x)].astype(int)


def uniform_surface(scene, name, rgba, n=80, spacing=0.003, centre=(0.0, 0.0), mask=None):
    """Publish a uniform surface colour grid of n x n cells centred at `centre` (x, z)."""
    grid = np.tile(np.asarray(rgba, np.float32), (n, n, 1))
    mask = np.ones((n, n), bool) if mask is None else mask
    origin = [centre[0] - (n - 1) * spacing / 2, 0.15, centre[1] - (n - 1) * spacing / 2]
    scene.update_surface(name, grid, mask, origin, spacing)
    return origin


@pytest.fixture
def h():
    """The helpers above, for tests (conftest modules are not importable by name)."""
    import types

    return types.SimpleNamespace(box=box, state=state, pixel=pixel, uniform_surface=uniform_surface, W=W, H=H, RED=RED)
