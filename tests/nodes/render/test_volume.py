"""The liquid body ray-marched through its volume colour field (DESIGN 4.3), against a CPU
reference ray-marcher written here in numpy: the same rays, steps and absorption, trilinear
samples by scipy. Views from above, below, level and at 45 degrees, the tank upright and
tilted; a plume at a known point is drawn at its projection from every view."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial.transform import Rotation

from liquidlab.messages import VolumeColour
from liquidlab.nodes.colour.volume import VolumeField
from liquidlab.nodes.render.camera import Camera
from liquidlab.nodes.render.container import ContainerModel
from liquidlab.nodes.render.layers import texels
from liquidlab.nodes.render.scene import VOLUME_MAX_STEPS, Scene, config
from liquidlab.nodes.world.geometry import cavity, planes
from liquidlab.nodes.world.scene import ContainerSpec, load_scene

from ..colour.test_volume import LAB, lab_run

pytestmark = pytest.mark.gl

BACKGROUND = (0.1, 0.11, 0.14)
BLUE, RED = np.array([0.2, 0.35, 0.9, 1.0]), np.array([0.95, 0.1, 0.05, 1.0])
LEVEL = 0.15
PLUME = np.array([0.03, 0.08, -0.02])  # body frame, m: where the dye is
VIEWS = {  # eye, target
    "above": ((0.02, 0.75, 0.12), (0.0, 0.08, 0.0)),
    "below": ((0.05, -0.45, 0.35), (0.0, 0.08, 0.0)),
    "level": ((0.1, 0.08, 0.8), (0.0, 0.08, 0.0)),
    "45 degrees": ((0.0, 0.62, 0.55), (0.0, 0.08, 0.0)),
}
TILTS = {"upright": np.array([1.0, 0.0, 0.0, 0.0]), "tilted": Rotation.from_euler("xz", [20, -15], degrees=True)}


def orientation(tilt) -> np.ndarray:
    return tilt if isinstance(tilt, np.ndarray) else tilt.as_quat(scalar_first=True)


def tank_field(rotation: np.ndarray, level: float, spacing: float = 0.01, radius: float = 0.03) -> VolumeField:
    """The conftest tank's volume field at a pose: blue, with a red plume around `PLUME`."""
    spec = ContainerSpec(name="tank", shape="box", size=(0.2, 0.2), height=0.2)
    field = VolumeField(cavity(spec), spacing)
    field.set_mask(field.mask_for(rotation, np.zeros(3), level))
    field.fill(1000.0, BLUE)
    x, y, z = np.meshgrid(*field.axes, indexing="ij")
    near = (np.stack([x, y, z], -1).transpose(2, 1, 0, 3) - PLUME) ** 2
    plume = field.mask & (near.sum(-1) <= radius**2)
    field.u[1:, plume] = field.u[0, plume] * RED[:, None]
    return field


def reference(scene, model, volume, sigma: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """(frame (h, w, 3) in [0, 1], pixels whose centre's ray meets the body) as the shader
    would draw the body over the background, marched here in float64 through ``volume`` (a
    `VolumeColour`: rgba, mask, origin, spacing)."""
    w, h = scene.width, scene.height
    inverse = np.linalg.inv(scene.camera.matrix(w / h))
    px, py = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    far = np.stack([2 * px / w - 1, 1 - 2 * py / h, np.ones_like(px), np.ones_like(px)], -1) @ inverse.T
    eye = scene.camera.eye
    d = far[..., :3] / far[..., 3:] - eye
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    normals, offsets = planes(model.liquid())
    along = d @ normals.T  # (h, w, F)
    reach = (offsets - normals @ eye) / np.where(np.abs(along) > 1e-12, along, np.nan)
    t_in = np.nanmax(np.where(along < 0, reach, -np.inf), axis=-1)
    t_out = np.nanmin(np.where(along > 0, reach, np.inf), axis=-1)
    hit = (t_in < t_out) & (t_in > 0)
    entry = eye + t_in[hit][:, None] * d[hit]
    rays = d[hit]
    ahead = rays @ normals.T
    length = np.where(ahead > 1e-6, (offsets - entry @ normals.T) / np.where(ahead > 1e-6, ahead, 1), np.inf).min(-1)
    length = np.clip(length, 0.0, step * VOLUME_MAX_STEPS)
    steps = np.maximum(1, np.ceil(length / step)).astype(int)
    dt = length / steps
    data = texels(volume.rgba, volume.mask) / 255.0  # the texture's 8-bit texels
    colour = np.zeros((len(rays), 3))
    seen, covered = np.zeros((len(rays), 3)), np.zeros(len(rays))
    rotation, base = model.rotation, model.translation
    for k in range(int(steps.max())):
        live = (k < steps) & (covered <= 0.996)
        if not live.any():
            break
        p = entry[live] + rays[live] * ((k + 0.5) * dt[live])[:, None]
        body = (p - base) @ rotation  # R^T (p - base)
        index = (body - volume.origin) / volume.spacing - 0.5  # voxel index space (x, y, z)
        texel = np.stack(
            [ndimage.map_coordinates(data[..., c], index[:, ::-1].T, order=1, mode="nearest") for c in range(4)], -1
        )
        some = texel[:, 3] > 1e-4
        c = colour[live]
        c[some] = texel[some, :3] / texel[some, 3:]
        colour[live] = c
        a = (1 - np.exp(-sigma * dt[live])) * texel[:, 3]
        seen[live] += ((1 - covered[live]) * a)[:, None] * c
        covered[live] += (1 - covered[live]) * a
    frame = np.tile(np.asarray(BACKGROUND), (h, w, 1))
    frame[hit] = seen + (1 - covered)[:, None] * frame[hit]
    return frame, hit


@pytest.fixture
def drawn(make_scene, h):
    """draw(view, tilt, sigma) -> (rendered frame (h, w, 3) int, reference frame, hit mask)."""

    def draw(view: str, tilt: str, sigma: float = 40.0, radius: float = 0.03):
        eye, target = VIEWS[view]
        scene = make_scene("full", eye=eye, target=target, opacity_min=0.0, opacity_max=0.0, background=BACKGROUND)
        scene.width, scene.height = h.W, h.H
        q = orientation(TILTS[tilt])
        scene.update_containers([h.state("tank", LEVEL, orientation=q)])
        model = scene.containers["tank"]
        field = tank_field(model.rotation, LEVEL, radius=radius)
        volume = VolumeColour(origin=field.origin, spacing=field.spacing, rgba=field.rgba(), mask=field.mask)
        scene.update_volume("tank", volume.rgba, volume.mask, volume.origin, volume.spacing)
        scene.config = replace(scene.config, volume_sigma=sigma)
        scene.render()
        frame, hit = reference(scene, model, volume, sigma, scene.config.volume_step * field.spacing)
        return scene.read().astype(int), np.rint(frame * 255).astype(int), hit, scene, model

    return draw


@pytest.mark.parametrize("tilt", TILTS)
@pytest.mark.parametrize("view", VIEWS)
def test_the_shader_draws_what_the_cpu_reference_marches_within_2_255_on_average(drawn, view, tilt):
    got, want, hit, _, _ = drawn(view, tilt)
    inner = ndimage.binary_erosion(hit, iterations=1)  # the silhouette's pixels are the rasteriser's
    assert inner.sum() > 200, "the body covers too little of the frame to compare"
    error = np.abs(got - want)[inner]
    assert error.mean() <= 2.0 and error.max() <= 8, (error.mean(), error.max())
    assert (np.abs(got - want)[~ndimage.binary_dilation(hit, iterations=1)] <= 1).all()  # the background


@pytest.mark.parametrize("tilt", TILTS)
@pytest.mark.parametrize("view", VIEWS)
def test_a_plume_appears_at_its_projection_from_every_view(drawn, view, tilt):
    """A small plume in clear-ish liquid (sigma 4/m): the rays through its centre are the
    reddest, wherever the eye is; their centroid is within 2 pixels (1 cm) of its projection."""
    got, _, hit, scene, model = drawn(view, tilt, sigma=4.0, radius=0.015)
    clear = drawn(view, tilt, sigma=4.0, radius=0.0)[0]  # the same liquid without the plume
    excess = np.clip((got[..., 0] - got[..., 2]) - (clear[..., 0] - clear[..., 2]), 0, None).astype(float)
    assert excess.max() > 12, "no plume shows"
    rows, cols = np.nonzero(excess >= 0.5 * excess.max())
    weights = excess[rows, cols]
    centroid = np.array([cols @ weights, rows @ weights]) / weights.sum() + 0.5  # pixel centres
    plume = model.rotation @ PLUME + model.translation
    projected = scene.camera.project(plume, scene.width, scene.height)[0]
    assert np.hypot(*(centroid - projected)) <= 2.0, (centroid, projected)


def test_a_whole_run_is_drawn_as_the_colour_model_holds_it(ctx):
    """The lab in volume mode, the cup filled and tipped over the tank: every half second the
    tank drawn from its /colour/volume message is the CPU reference's marching of it."""
    scene = Scene(ctx, 96, 72, config("full", floor=False, opacity_min=0.0, opacity_max=0.0, background=BACKGROUND))
    scene.camera = Camera(eye=(0.3, 0.55, 0.45), target=(0.0, 0.08, 0.0), fov_deg=40.0)
    spec = next(c for c in load_scene(LAB).containers if c.name == "tank")
    scene.add_container(ContainerModel.from_spec(spec))
    compared, plume = 0, False
    for tick, liquid, model in lab_run("volume", 480):
        if tick % 60:
            continue
        scene.update_containers(liquid.containers())
        message = model.volume("tank")
        scene.update_volume("tank", message.rgba, message.mask, message.origin, message.spacing)
        scene.render()
        want, hit = reference(scene, scene.containers["tank"], message, 40.0, message.spacing)
        inner = ndimage.binary_erosion(hit, iterations=1)
        error = np.abs(scene.read().astype(int) - np.rint(want * 255))[inner]
        assert error.mean() <= 2.0 and error.max() <= 8, (tick, error.mean(), error.max())
        compared += 1
        plume |= bool(message.rgba[message.mask][:, 0].max() > 0.8)
    scene.release()
    assert compared == 8 and plume, "the run never showed the cup's red in the tank"


def red_centroid(frame: np.ndarray) -> np.ndarray:
    """Pixel (x, y) of the red-weighted centroid of the reddest half of the liquid's pixels."""
    red = frame[..., 0] - frame[..., 2]
    body = frame.sum(axis=-1) > 150  # the pale liquid, not the dark background
    excess = np.clip(red - np.median(red[body]), 0, None) * body
    rows, cols = np.nonzero(excess >= 0.5 * excess.max())
    weights = excess[rows, cols]
    return np.array([cols @ weights, rows @ weights]) / weights.sum() + 0.5


@pytest.mark.parametrize("eye", [(0.0, 0.55, 0.45), (0.35, 0.5, 0.0)], ids=["45 degrees front", "45 degrees side"])
def test_from_45_degrees_the_volume_shows_the_plume_where_it_is_and_the_dcs_buffer_does_not(ctx, eye):
    """The cup's red poured into the tank, drawn both ways from 45 degrees above: the volume's
    red is at the projection of the plume's centre (its voxels' red-weighted centroid); the
    DCS buffer's is a sheet on the front faces, far from it (the seed's method is right only
    for a viewer level with the container)."""
    spec = next(c for c in load_scene(LAB).containers if c.name == "tank")
    found = {}
    for sides in ("volume", "dcs"):
        *_, (_, liquid, model) = lab_run(sides, 480, eye=eye)
        scene = Scene(ctx, 160, 120, config("full", floor=False, opacity_min=0.0, opacity_max=0.0))
        scene.camera = Camera(eye=eye, target=(0.0, 0.08, 0.0), fov_deg=40.0)
        scene.add_container(ContainerModel.from_spec(spec))
        scene.update_containers(liquid.containers())
        surface = model.surface("tank")
        scene.update_surface("tank", surface.rgba, surface.mask, surface.origin, surface.spacing)
        if sides == "volume":
            m = model.volume("tank")
            scene.update_volume("tank", m.rgba, m.mask, m.origin, m.spacing)
            field = model.fields("tank")["volume"]
            red = np.clip(field.carried()[..., 0] - spec.colour[0], 0, None) * field.mask  # the dye's share
            k, j, i = np.nonzero(red)
            weights = red[k, j, i]
            at = np.array([field.axes[0][i], field.axes[1][j], field.axes[2][k]]) @ weights / weights.sum()
            plume = scene.camera.project(at + np.array(spec.base), 160, 120)[0]
        else:
            s = model.side("tank")
            scene.update_side("tank", s.axis, s.origin, s.width, s.top_y, s.spacing, s.rgba)
        scene.render()
        found[sides] = red_centroid(scene.read().astype(int))
        scene.release()
    assert np.hypot(*(found["volume"] - plume)) <= 4.0, (found, plume)
    assert np.hypot(*(found["dcs"] - plume)) >= 12.0, (found, plume)


def test_a_dipped_guest_shows_through_the_liquid_in_front_of_it_not_the_liquid_behind_it(make_scene, h):
    """A cup dipped in the tank (level view, clear glass): the tank's rays stop where they enter
    the cup's outer solid, so the cup's pixel is the tank's liquid over the cup by the coverage
    of the liquid in front, 1 - exp(-sigma d). Marched on through the hole in the voxels, the
    liquid behind the cup covered it too (0.73 here instead of 0.48)."""
    sigma, level = 10.0, 0.15
    scene = make_scene("full", eye=(0.0, 0.06, 0.8), target=(0.0, 0.06, 0.0), opacity_min=0.0, opacity_max=0.0)
    scene.config = replace(scene.config, volume_sigma=sigma, background=BACKGROUND)
    scene.add_container(h.box("cup", width=0.06, height=0.12))
    scene.update_containers([h.state("tank", level), h.state("cup", 0.1, dipped_in="tank")])
    uniform = ContainerSpec(name="tank", shape="box", size=(0.2, 0.2), height=0.2)
    field = VolumeField(cavity(uniform), 0.004)
    cup = scene.containers["cup"].world()[1]
    field.set_mask(field.mask_for(np.identity(3), np.zeros(3), level, solids=[cup]))

    def drawn(rgba_mask) -> np.ndarray:
        field.fill(1000.0, BLUE)
        scene.update_volume("tank", field.rgba(), rgba_mask, field.origin, field.spacing)
        scene.render()
        return h.pixel(scene, np.array([0.0, 0.06, 0.0]))

    guest = drawn(np.zeros_like(field.mask))  # no voxel of liquid: the cup as nothing covers it
    final = drawn(field.mask)
    liquid = np.rint(BLUE[:3] * 255)
    channel = int(np.argmax(np.abs(liquid - guest)))
    covered = (final[channel] - guest[channel]) / (liquid[channel] - guest[channel])
    in_front = 0.1 - (0.03 + 0.004)  # the tank's front face to the cup's outer front face, m
    assert abs(liquid[channel] - guest[channel]) > 60, (liquid, guest)  # the test can tell
    # trilinear samples fade the liquid over the voxel next to the hole
    assert 1 - np.exp(-sigma * (in_front - 0.008)) - 0.02 <= covered <= 1 - np.exp(-sigma * in_front) + 0.02, covered


def test_an_empty_cup_dipped_in_shows_the_liquid_below_it_not_the_floor(make_scene, h):
    """Seen from above through an empty cup dipped in the tank: the ray leaves the cup's outer
    solid through its bottom and goes on through the tank's liquid below, drawn before the cup
    (its glass clear here). The pixel is that liquid over the background by its coverage,
    1 - exp(-sigma d), d from the cup's outer bottom to the tank's floor."""
    sigma, level, cup_bottom = 10.0, 0.15, 0.06
    scene = make_scene("full", eye=(0.0, 0.8, 0.001), target=(0.0, 0.0, 0.0), opacity_min=0.0, opacity_max=0.0)
    scene.config = replace(scene.config, volume_sigma=sigma, background=BACKGROUND)
    scene.add_container(h.box("cup", width=0.06, height=0.12, base=(0.0, cup_bottom, 0.0)))
    scene.update_containers([h.state("tank", level), h.state("cup", None, base=(0.0, cup_bottom, 0.0), volume=0.0,
                                                                 dipped_in="tank")])  # fmt: skip
    uniform = ContainerSpec(name="tank", shape="box", size=(0.2, 0.2), height=0.2)
    field = VolumeField(cavity(uniform), 0.004)
    cup = scene.containers["cup"].world()[1]
    field.set_mask(field.mask_for(np.identity(3), np.zeros(3), level, solids=[cup]))
    field.fill(1000.0, BLUE)
    scene.update_volume("tank", field.rgba(), field.mask, field.origin, field.spacing)
    scene.render()
    seen = h.pixel(scene, np.array([0.0, cup_bottom, 0.0]))
    below = cup_bottom - 0.004  # the cup's outer bottom to the tank's floor, m
    covered = 1 - np.exp(-sigma * below)
    expected = covered * np.rint(BLUE[:3] * 255) + (1 - covered) * np.rint(np.array(BACKGROUND) * 255)
    assert np.abs(seen - expected).max() <= 8, (seen, expected)


def test_an_empty_cup_dipped_in_shows_the_liquid_below_it_with_dcs_sides_too(make_scene, h):
    """The same view with the seed's DCS sides: through the hole the cup cuts in the surface,
    the body's back faces (its floor, from above: turned away, shaded as if turned to the eye)
    show in the liquid's plain colour, not the background."""
    level, cup_bottom, n, spacing = 0.15, 0.06, 80, 0.003
    scene = make_scene("full", eye=(0.0, 0.8, 0.001), target=(0.0, 0.0, 0.0), opacity_min=0.0, opacity_max=0.0)
    scene.config = replace(scene.config, background=BACKGROUND)
    scene.add_container(h.box("cup", width=0.06, height=0.12, base=(0.0, cup_bottom, 0.0)))
    scene.update_containers([h.state("tank", level), h.state("cup", None, base=(0.0, cup_bottom, 0.0), volume=0.0,
                                                                 dipped_in="tank")])  # fmt: skip
    centres = (np.arange(n) - (n - 1) / 2) * spacing
    outside_cup = np.maximum(*np.abs(np.meshgrid(centres, centres))) > 0.03 + 0.004
    h.uniform_surface(scene, "tank", BLUE, n=n, spacing=spacing, mask=outside_cup)  # the hole, as colour cuts it
    scene.render()
    seen = h.pixel(scene, np.array([0.0, cup_bottom, 0.0]))
    assert np.abs(seen - np.rint(BLUE[:3] * 255)).max() <= 3, (seen, np.rint(np.array(BACKGROUND) * 255))
