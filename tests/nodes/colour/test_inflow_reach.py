"""Inflows that reach the surface from over the cavity (a transfer at the donor's rim, a drop
through a flared cup's mouth) are kept, not rejected: no pigment is lost."""

from pathlib import Path

import numpy as np
import pytest

from liquidlab.nodes.colour.checks import Outline, convex_hull
from liquidlab.nodes.colour.model import ColourModel, InflowError
from liquidlab.nodes.world import geometry as geo
from liquidlab.nodes.world.rotation import quat_to_matrix
from liquidlab.nodes.world.scene import load_scene

from .events import as_event

LAB = Path(__file__).resolve().parents[3] / "launch" / "scenes" / "lab.toml"
RED = [0.9, 0.1, 0.1, 1.0]


def placed_cup(cavity: bool):
    """The lab with its flared cup upright at the origin, 1 cm of liquid in it (the tank as
    the scene has it): (model, cup's world cavity, level)."""
    scene = load_scene(LAB)
    model = ColourModel(scene, dtype=np.float64)
    for spec in scene.containers:
        world = geo.transformed(geo.cavity(spec), np.eye(3), np.array(spec.base))
        centre, radius = geo.enclosing_sphere(spec)
        low = float(world.vertices[:, 1].min())
        level = low + (0.01 if spec.name == "cup" else 0.05)
        model.update_container(
            spec.name,
            geo.section(world, level),
            level,
            centre + spec.base,
            radius,
            volume=geo.volume_below(world, level),
            cavity=world.vertices if cavity else None,
        )
        if spec.name == "cup":
            cup, cup_level = world, level
    return model, cup, cup_level


def totals(model):
    return {s.name: (s.weight, np.array(s.pigment)) for s in model.summary()}


def rim_transfer(cup):
    """A transfer into the cup at its outflow point F, as ``nodes/liquid/dipping.py`` makes it."""
    return dict(
        container="cup",
        position=geo.outflow_point(cup).tolist(),
        volume=2e-6,
        colour=RED,
        source="transfer",
        **{"from": "tank"},
    )


def test_a_transfer_at_the_rim_of_a_flared_cup_lands_and_keeps_the_pigment():
    model, cup, level = placed_cup(cavity=True)
    rim = Outline(geo.section(cup, level)[:, [0, 2]]).distance(*geo.outflow_point(cup)[[0, 2]])
    assert rim > 2 * model.spacing  # farther from the section than the old slack
    before = totals(model)
    model.inflow(*as_event(rim_transfer(cup)))
    after = totals(model)
    moved = 2e-6 * model.per_m3
    assert after["cup"][0] - before["cup"][0] == pytest.approx(moved, rel=1e-9)
    assert after["tank"][0] - before["tank"][0] == pytest.approx(-moved, rel=1e-9)
    assert np.allclose(after["cup"][1] + after["tank"][1], before["cup"][1] + before["tank"][1], rtol=1e-12, atol=0)
    assert model.fields("cup")["surface"].u[..., model.fields("cup")["surface"].mask].min() >= 0


def test_without_the_cavity_the_rim_point_is_rejected_as_before():
    """The old behaviour (the section alone): the same event is lost, so the test above fails on it."""
    model, cup, _ = placed_cup(cavity=False)
    with pytest.raises(InflowError, match="outside the liquid surface"):
        model.inflow(*as_event(rim_transfer(cup)))


def test_a_point_beside_the_cavity_is_still_rejected():
    model, cup, _ = placed_cup(cavity=True)
    centre = cup.vertices.mean(axis=0)
    top = float(np.ptp(cup.vertices[:, 0])) / 2
    beside = centre + [top + 3 * model.spacing, 0.0, 0.0]  # past the mouth, inside the sphere
    with pytest.raises(InflowError, match="outside the liquid surface"):
        model.inflow(
            *as_event(dict(container="cup", position=beside.tolist(), volume=1e-6, colour=RED, source="faucet"))
        )


@pytest.mark.parametrize("seed", range(5))
def test_convex_hull_holds_every_point_with_its_vertices_on_the_boundary(seed):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(40, 2))
    hull = convex_hull(pts)
    edges = np.roll(hull, -1, axis=0) - hull
    # counter-clockwise and convex: every point on the left of (or on) every edge
    side = edges[:, None, 0] * (pts[None, :, 1] - hull[:, None, 1]) - edges[:, None, 1] * (
        pts[None, :, 0] - hull[:, None, 0]
    )
    assert (side >= -1e-12).all()
    assert {tuple(p) for p in hull} <= {tuple(p) for p in pts}


def test_points_that_span_no_area_have_no_hull():
    assert convex_hull(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])).shape == (0, 2)
    assert convex_hull(np.zeros((2, 2))).shape == (0, 2)


def test_an_events_own_arrays_are_read_not_changed():
    """The node hands the model an event's fields as they are (no ``to_plain`` copy): taking a
    rounded alpha as 1 must not write into the caller's colour."""
    model, cup, level = placed_cup(cavity=True)
    colour = np.array([0.2, 0.3, 0.4, 1.0 - 3e-16])
    position = cup.vertices.mean(axis=0)
    position[1] = level
    kept = colour.copy(), position.copy()
    model.inflow(*as_event(dict(container="cup", position=position, volume=1e-6, colour=colour, source="faucet")))
    model.flush()
    assert np.array_equal(colour, kept[0]) and np.array_equal(position, kept[1])
    assert model.fields("cup")["surface"].opaque


def test_the_node_geometry_hands_the_cavity_to_the_model():
    """Through ``ContainerGeometry`` (what the node runs): a rim transfer into the lab's cup,
    upright with 1 cm of liquid, is deposited, not rejected."""
    from msgspec.structs import replace

    from liquidlab.nodes.colour.placement import ContainerGeometry
    from liquidlab.nodes.liquid.model import LiquidModel

    scene = load_scene(LAB)
    model = ColourModel(scene, dtype=np.float64)
    states = {c.name: c for c in LiquidModel(scene).containers()}
    geometry = ContainerGeometry(scene)
    cup = states["cup"]
    world = geo.transformed(geometry.cavities["cup"], quat_to_matrix(cup.orientation), cup.base)
    level = float(world.vertices[:, 1].min()) + 0.01
    states["cup"] = replace(cup, level_y=level, volume=geo.volume_below(world, level))
    geometry.update(model, states)
    before = totals(model)["cup"][0]
    model.inflow(*as_event(dict(rim_transfer(world), colour=RED, **{"from": None})))
    assert totals(model)["cup"][0] - before == pytest.approx(2e-6 * model.per_m3, rel=1e-9)


def test_the_world_solids_kept_per_pose_follow_a_move():
    from msgspec.structs import replace

    from liquidlab.nodes.colour.placement import ContainerGeometry
    from liquidlab.nodes.liquid.model import LiquidModel

    scene = load_scene(LAB)
    cup = {c.name: c for c in LiquidModel(scene).containers()}["cup"]
    geometry = ContainerGeometry(scene)
    for state in (
        cup,
        replace(cup, level_y=cup.level_y + 0.01),
        replace(cup, base=[0.1, 0.2, 0.3]),
        replace(cup, orientation=[0.0, 1.0, 0.0, 0.0]),
    ):
        for solid, local in (("cavity", geometry.cavities), ("outer", geometry.outers)):
            fresh = geo.transformed(local["cup"], quat_to_matrix(state.orientation), state.base)
            assert np.array_equal(geometry._placed("cup", state, solid).vertices, fresh.vertices)
