"""The volume colour field (DESIGN 4.3): exact against the heat equation's solution on a box,
conserving, positive and within the input colours for every D', masked to the liquid of an
upright or tilted container, fed down the plume of its landing rule."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from liquidlab.nodes.colour.diffusion import Diffuser
from liquidlab.nodes.colour.field import to_nearest
from liquidlab.nodes.colour.model import ColourModel
from liquidlab.nodes.colour.reference import exact
from liquidlab.nodes.colour.stepper import ColourStepper
from liquidlab.nodes.colour.volume import PLUNGE_M, VolumeField, colour_bytes
from liquidlab.nodes.liquid.model import LiquidModel
from liquidlab.nodes.world.geometry import cavity, outer, planes, transformed
from liquidlab.nodes.world.scene import ContainerSpec, load_scene

LAB = Path(__file__).resolve().parents[3] / "launch" / "scenes" / "lab.toml"
RED, BLUE = np.array([0.9, 0.1, 0.1, 1.0]), np.array([0.1, 0.2, 0.9, 1.0])
UPRIGHT = np.eye(3)


def box(side: float, height: float) -> VolumeField:
    spec = ContainerSpec(name="box", shape="box", size=(side, side), height=height)
    return VolumeField(cavity(spec), 0.01)


def cup(spacing=0.004) -> VolumeField:
    spec = ContainerSpec(name="cup", shape="frustum", sides=8, radius=0.03, top_radius=0.04, height=0.06)
    return VolumeField(cavity(spec), spacing)


TICKS = 120  # one second of the lab's ticks


@pytest.mark.parametrize("dprime", [0.0, 0.05, 1 / 6, 0.3, 1.0, 2.5, 5.0, 10.0])
@pytest.mark.parametrize("shape", ["box", "tilted cup"])
def test_a_plume_diffuses_as_the_exact_solution_within_1_255_after_a_second(dprime, shape):
    """Against exp(t L) of the voxels' graph Laplacian (``reference.exact``, an expm_multiply),
    the default method at every D' of the lab's range, on a full box (where it is the
    separable DCT solution) and on a tilted cup's masked body."""
    if shape == "box":
        field, turn = box(0.06, 0.05), UPRIGHT  # 6 x 5 x 6 voxels, all active
        level = 1.0
    else:
        field, turn = cup(0.006), Rotation.from_euler("x", 25, degrees=True).as_matrix()
        level = 0.035
    field.set_mask(field.mask_for(turn, np.zeros(3), level))
    assert field.mask.all() == (shape == "box")
    field.fill(200.0, BLUE)
    field.deposit_many(np.array([[0.012, level - 0.005, -0.02]]) @ turn, np.array([60.0]), RED[None])
    start = field.u.copy()
    for _ in range(TICKS):
        field.step(dprime)
        field.resting = False  # the comparison is of the stepper, not of the rest test
    want = exact(start, field.mask, TICKS * dprime)
    wet = field.mask
    colour, expected = field.carried()[wet], (want[1:] / np.where(want[0] > 0, want[0], 1))[:, wet].T
    assert np.abs(colour - expected).max() <= 1 / 255, np.abs(colour - expected).max()
    np.testing.assert_allclose(field.totals(), start.reshape(5, -1).sum(axis=1), rtol=1e-12)


@pytest.mark.parametrize("dprime", [0.1, 1.0, 10.0])
def test_every_operation_conserves_and_keeps_colours_within_the_inputs(dprime):
    field = cup()
    rng = np.random.default_rng(3)
    level, put = 0.03, np.zeros(5)
    field.set_mask(field.mask_for(UPRIGHT, np.zeros(3), level))
    field.fill(300.0, BLUE)
    put += 300.0 * np.concatenate([[1.0], BLUE])
    for tick in range(40):
        turn = Rotation.from_euler("xz", rng.uniform(-35, 35, 2), degrees=True).as_matrix()
        level = float(np.clip(level + rng.uniform(-0.004, 0.006), 0.004, 0.05))
        field.set_mask(field.mask_for(turn, np.zeros(3), level))
        points = np.column_stack([rng.uniform(-0.02, 0.02, 3), np.full(3, level), rng.uniform(-0.02, 0.02, 3)])
        weights = rng.uniform(1.0, 20.0, 3)
        colours = np.where(rng.random(3)[:, None] < 0.5, RED, BLUE)
        field.deposit_many(points @ turn, weights, colours)  # world to body: R^T p
        put += (weights[:, None] * np.column_stack([np.ones(3), colours])).sum(axis=0)
        field.step(dprime)
        assert (field.u >= 0).all(), tick
        wet = field.u[0] > 0
        colour = field.carried()[wet]
        assert (colour >= np.minimum(RED, BLUE) - 1e-12).all() and (colour <= np.maximum(RED, BLUE) + 1e-12).all()
        assert not field.u[:, ~field.mask].any()
    np.testing.assert_allclose(field.totals(), put, rtol=1e-12)


def test_the_mask_is_the_cavity_below_the_level_whatever_the_tilt():
    field = cup(0.003)
    turn = Rotation.from_euler("x", 30, degrees=True).as_matrix()
    base = np.array([0.1, 0.2, -0.05])
    level = 0.2 + 0.025
    mask = field.mask_for(turn, base, level)
    x, y, z = np.meshgrid(*field.axes, indexing="ij")  # (nx, ny, nz), then to (nz, ny, nx)
    centres = np.stack([x, y, z], axis=-1).transpose(2, 1, 0, 3)
    world_y = (centres @ turn.T + base)[..., 1]
    spec = ContainerSpec(name="cup", shape="frustum", sides=8, radius=0.03, top_radius=0.04, height=0.06)
    normals, offsets = planes(cavity(spec))
    inside = (centres @ normals.T <= offsets + 1e-9).all(axis=-1)
    np.testing.assert_array_equal(mask, inside & (world_y <= level))
    assert 0 < mask.sum() < inside.sum()
    film = field.mask_for(turn, base, 0.2 - 0.02)  # below every voxel centre: the lowest one
    assert film.sum() == 1 and world_y[film][0] == world_y[inside].min()


def test_a_deposit_goes_down_its_plume_under_the_landing_point():
    field = box(0.1, 0.1)
    field.set_mask(field.mask_for(UPRIGHT, np.zeros(3), 0.08))
    field.deposit_many(np.array([[0.012, 0.08, -0.031]]), np.array([6.0]), RED[None])
    k, j, i = np.nonzero(field.u[0])
    assert set(i) == {6} and set(k) == {1}  # the column of x = 0.012, z = -0.031 (origin -0.05)
    depths = 0.08 - field.axes[1][j]
    assert depths.min() < field.spacing and depths.max() < PLUNGE_M + field.spacing
    assert field.u[0].sum() == pytest.approx(6.0, rel=1e-15)


def test_a_tick_works_on_the_liquids_box_and_gives_what_the_whole_grid_does():
    """A tank a third full: the diffusion covers the active voxels' box (a third of the rows),
    and the field it gives equals, bit for bit, the step of the whole grid."""
    field = box(0.1, 0.15)
    field.set_mask(field.mask_for(UPRIGHT, np.zeros(3), 0.05))
    field.fill(100.0, BLUE)
    field.deposit_many(np.array([[0.012, 0.05, -0.031]]), np.array([6.0]), RED[None])
    whole = Diffuser(field.mask, len(field.u), field.shape[0], field.u.dtype)
    reference = field.u.copy()
    for _ in range(20):
        field.step(0.1)
        whole.step(reference[:-1], 0.1)  # the opaque field copies its alpha
        reference[-1] = reference[0]
    assert field._diffuser.shape[1:] == (10, 5, 10)  # (z, y, x): 5 of 15 rows
    np.testing.assert_array_equal(field.u, reference)


def test_a_field_at_rest_costs_nothing_until_something_comes():
    field = cup()
    field.set_mask(field.mask_for(UPRIGHT, np.zeros(3), 0.04))
    field.fill(100.0, BLUE)
    assert field.step(0.5) == 0
    field.deposit_many(np.array([[0.0, 0.04, 0.0]]), np.array([1.0]), RED[None])
    steps = [field.step(0.5) for _ in range(2000)]
    assert steps[0] > 0 and steps[-1] == 0 and field.resting


def test_the_rest_check_agrees_with_a_pass_over_every_voxel_through_mixing():
    """The few voxels sampled first only ever say "mixing" where the whole pass would too."""
    field = cup()
    field.set_mask(field.mask_for(UPRIGHT, np.zeros(3), 0.04))
    field.fill(100.0, BLUE)
    field.deposit_many(np.array([[0.01, 0.04, 0.0]]), np.array([1.0]), RED[None])
    seen = set()
    for tick in range(3000):
        if tick % 50 == 0:
            whole = field._flat_everywhere()
            assert field.is_flat() == whole
            seen.add(whole)
        field.resting = False
        field.step(0.5)
    assert seen == {False, True}, "both mixing and flat states were checked"


def test_the_image_bytes_are_the_rounded_colour_of_each_voxel_and_zero_where_dry():
    field = cup()
    field.set_mask(field.mask_for(UPRIGHT, np.zeros(3), 0.04))
    field.fill(100.0, BLUE)
    field.deposit_many(np.array([[0.01, 0.04, 0.0]]), np.array([5.0]), RED[None])
    for _ in range(20):
        field.step(0.5)
    box = field.box()
    for where in ((slice(None),) * 3, box):
        expected = colour_bytes(field.carried(where, last=4))
        np.testing.assert_array_equal(field.rgba(where), expected)
    assert (field.rgba()[~field.mask] == 0).all() and len(np.unique(field.rgba()[field.mask][:, 0])) > 10


def lab_run(sides: str, ticks: int, eye=(0.0, 0.6, 0.9)):
    """The lab scene's liquid and a float64 colour model stepped together, the cup under the
    faucet for the first half, then tipped over the tank: yields (tick, liquid, model). The
    viewer is at ``eye`` (the DCS buffers face it)."""
    scene = load_scene(LAB)
    scene = replace(scene, colour=replace(scene.colour, sides=sides))
    liquid = LiquidModel(scene)
    model = ColourModel(scene, dtype=np.float64)
    model.set_view(np.asarray(eye, dtype=np.float64))
    stepper = ColourStepper(model)
    tipped = Rotation.from_euler("z", 120, degrees=True).as_quat(scalar_first=True)
    for tick in range(1, ticks + 1):
        if tick == 1:
            liquid.set_pose("cup", np.array([0.16, 0.25, 0.0]), np.array([1.0, 0, 0, 0]))
        if tick == ticks // 2:
            liquid.set_pose("cup", np.array([0.05, 0.3, 0.0]), tipped)
        stepper.add_inflow(tick, liquid.step())
        stepper.step({c.name: c for c in liquid.containers()}, tick)
        yield tick, liquid, model


def run_lab(sides: str, ticks: int) -> ColourModel:
    """The model at the end of `lab_run`."""
    *_, (_, _, model) = lab_run(sides, ticks)
    return model


def test_the_volume_holds_what_the_dcs_models_surface_does_for_the_same_inflow():
    volume, dcs = run_lab("volume", 240), run_lab("dcs", 240)
    for name in ("tank", "cup"):
        voxels = volume.fields(name)["volume"].totals()
        booked = dcs.fields(name)["surface"].booked()
        np.testing.assert_allclose(voxels, booked, rtol=1e-9, atol=1e-9 * booked[0])
        assert volume.side(name) is None and "volume" not in dcs.fields(name)
    tank = volume.fields("tank")["volume"]
    assert tank.totals()[0] > dcs.summary()[0].weight - 1e-6 > 0
    red = tank.carried()[tank.mask][:, 0]  # the tank is 0.75 red, what came in 0.9
    assert red.max() > 0.8 and red.min() == pytest.approx(0.75, abs=1e-9)  # a plume, not yet mixed


def test_a_container_dipped_in_is_a_hole_in_the_volume_and_nothing_is_lost():
    field = box(0.2, 0.2)
    field.set_mask(field.mask_for(UPRIGHT, np.zeros(3), 0.15))
    field.fill(500.0, BLUE)
    field.deposit_many(np.array([[0.02, 0.15, 0.0]]), np.array([40.0]), RED[None])
    field.step(1.0)
    before = field.totals()
    spec = ContainerSpec(name="cup", shape="prism", sides=8, radius=0.04, height=0.08, thickness=0.004)
    turn = Rotation.from_euler("z", 25, degrees=True).as_matrix()
    solid = transformed(outer(spec), turn, np.array([0.01, 0.09, -0.02]))  # dipped, tilted
    mask = field.mask_for(UPRIGHT, np.zeros(3), 0.17, solids=[solid])
    x, y, z = np.meshgrid(*field.axes, indexing="ij")
    centres = np.stack([x, y, z], -1).transpose(2, 1, 0, 3)
    normals, offsets = planes(solid)
    in_solid = (centres @ normals.T <= offsets).all(axis=-1)
    assert in_solid.sum() > 20
    np.testing.assert_array_equal(mask, field.mask_for(UPRIGHT, np.zeros(3), 0.17) & ~in_solid)
    field.set_mask(mask)
    np.testing.assert_allclose(field.totals(), before, rtol=1e-13)
    assert not field.u[:, in_solid].any()


def test_a_mask_change_finds_each_voxels_nearest_as_the_whole_grid_would():
    """A level rising by a layer and a dipped cup moving, far apart: the voxels that join and
    those that leave are each searched for their nearest in their own box, at the distance the
    whole grid's search finds."""
    field = box(0.2, 0.2)
    spec = ContainerSpec(name="cup", shape="prism", sides=8, radius=0.04, height=0.08, thickness=0.004)

    def mask(level: float, cup_y: float) -> np.ndarray:
        dipped = transformed(outer(spec), UPRIGHT, np.array([0.03, cup_y, 0.0]))
        return field.mask_for(UPRIGHT, np.zeros(3), level, solids=[dipped])

    old, new = mask(0.15, 0.02), mask(0.17, 0.05)  # the level up two layers, the cup lifted 3 cm
    x, y, z = np.meshgrid(*field.axes, indexing="ij")
    centres = np.stack([x, y, z], -1).transpose(2, 1, 0, 3).reshape(-1, 3)
    for cells, within in ((new & ~old, old), (old & ~new, new)):
        assert cells.any()
        found, whole = field._nearest(cells, within), to_nearest(cells, within)
        np.testing.assert_array_equal(found[0], whole[0])
        reach = np.linalg.norm(centres[found[1]] - centres[found[0]], axis=1)
        np.testing.assert_allclose(reach, np.linalg.norm(centres[whole[1]] - centres[whole[0]], axis=1))


def test_an_opaque_field_copies_its_alpha_and_gives_what_diffusing_it_gives():
    fields = [cup(), cup()]
    for field in fields:
        field.set_mask(field.mask_for(UPRIGHT, np.zeros(3), 0.04))
        field.fill(100.0, BLUE)
        field.deposit_many(np.array([[0.01, 0.04, 0.0]]), np.array([5.0]), RED[None])
    fields[1].opaque = False  # diffused like the other quantities
    for _ in range(30):
        for field in fields:
            field.step(0.4)
    assert fields[0].opaque
    np.testing.assert_array_equal(fields[0].u, fields[1].u)
    fields[0].deposit_many(np.array([[0.0, 0.04, 0.0]]), np.array([1.0]), np.array([[0.2, 0.2, 0.2, 0.5]]))
    assert not fields[0].opaque


def test_a_snapshot_of_the_volume_model_goes_on_as_the_model_itself():
    """The colour node's snapshot pickles its model (DESIGN 2.4): the voxels come back, and the
    copy steps on bit for bit as the original does."""
    import pickle

    model = run_lab("volume", 150)
    copy = pickle.loads(pickle.dumps(model))
    for m in (model, copy):
        for _ in range(30):
            m.step(1 / 120)
    for name in ("tank", "cup"):
        np.testing.assert_array_equal(copy.fields(name)["volume"].u, model.fields(name)["volume"].u)
        np.testing.assert_array_equal(copy.fields(name)["volume"].mask, model.fields(name)["volume"].mask)
