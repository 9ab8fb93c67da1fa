"""Headless renders of small scenes, checked pixel by pixel against what the model predicts."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

from liquidlab.nodes.colour.side import ws_axis
from liquidlab.nodes.render import mesh
from liquidlab.nodes.render.scene import CONFIGS, Scene, config
from liquidlab.nodes.world import geometry

pytestmark = pytest.mark.gl

GLASS = np.array(CONFIGS["glass"].glass_rgb)


def front_centre(y=0.1):
    """The middle of the box's +z face (the one facing the default eye) at height y."""
    return np.array([0.0, y, 0.104])


def test_liquid_is_seen_through_glass_but_not_through_an_opaque_wall(make_scene, h):
    scene = make_scene("glass")
    h.uniform_surface(scene, "tank", h.RED)
    scene.render()
    seen = h.pixel(scene, front_centre())
    assert seen[0] > 200 and seen[0] > seen[1] + 150, seen
    scene.add_container(h.box(transparent=False))
    scene.update_containers([h.state("tank", 0.15)])
    scene.render()
    wall = h.pixel(scene, front_centre())
    assert abs(wall[0] - wall[1]) < 30 and wall[0] < 200, wall


def test_face_on_glass_lets_more_through_than_grazing_glass(make_scene, h):
    # From this eye the +z face is seen nearly face-on and the +x face at a grazing angle.
    scene = make_scene("glass", eye=(0.4, 0.1, 0.7))
    h.uniform_surface(scene, "tank", h.RED)
    scene.render()
    face_on = h.pixel(scene, [0.0, 0.1, 0.104])
    grazing = h.pixel(scene, [0.104, 0.1, 0.02])
    # Both show the red liquid; the grazing face adds much more of the glass's own colour.
    assert face_on[0] > 200 and grazing[0] > 200
    assert grazing[1] > face_on[1] + 25, (face_on, grazing)


def test_front_glass_is_drawn_over_the_liquid(make_scene, h):
    scene = make_scene("glass")
    h.uniform_surface(scene, "tank", h.RED)
    scene.render()
    got = h.pixel(scene, front_centre())
    # The expected blend: front glass (alpha from its view angle) over the opaque red liquid.
    model = scene.containers["tank"]
    _, front, cos = model.shell_faces(scene.camera.eye)
    shell = model.world()[1]
    k = front[np.argmax(geometry.planes(shell)[0][front, 2])]  # the face towards +z
    alpha = mesh.opacity(cos[k], scene.config.opacity_min, scene.config.opacity_max)
    want = 255 * (alpha * GLASS + (1 - alpha) * np.array([1.0, 0.0, 0.0]))
    assert np.abs(got - want).max() < 8, (got, want)
    assert got[1] > 5  # had the liquid been drawn last, no glass colour would show


def test_side_colour_stripe_shows_where_its_fragment_maps(make_scene, h):
    scene = make_scene("full", opacity_min=0.0, opacity_max=0.0)
    h.uniform_surface(scene, "tank", (1.0, 1.0, 1.0, 1.0))
    d = 0.003
    length = np.pi * scene.containers["tank"].radius  # the buffer: pi r wide, n columns
    n = int(np.ceil(length / d))
    side = np.ones((n, n, 4), np.float32)
    side[:, 30:50, 1:3] = 0.0  # a red stripe over columns 30..49
    axis = ws_axis([0.0, 0.1, 0.0], scene.camera.eye)
    scene.update_side("tank", axis, 0.0, 0.2, 0.15, d, side)
    scene.render()
    # Seen straight on, only the +z face is in front: its fragment is the whole buffer, so
    # the stripe's middle (column 40) lies 40 d / (pi r) of the way along WS across it.
    corners = np.array([[0.1, 0.0, 0.1], [-0.1, 0.0, 0.1]])
    left, right = corners[np.argsort(corners @ axis)]
    at = left + (40.5 * d / length) * (right - left) + [0.0, 0.08, 0.0]
    stripe = h.pixel(scene, at)
    other = h.pixel(scene, at * [-1, 1, 1])
    assert stripe[0] > 200 and stripe[1] < 60, stripe
    assert other.min() > 200, other


def test_a_dipped_container_leaves_a_hole_in_the_surface(make_scene, h):
    scene = make_scene("wire", eye=(0.0, 0.6, 0.35), target=(0.0, 0.1, 0.0), floor=True)
    n, d = 80, 0.003
    j, i = np.mgrid[0:n, 0:n]
    cut = np.hypot(i - 39.5, j - 39.5) < 12  # the cup's outer section
    h.uniform_surface(scene, "tank", h.RED, n=n, spacing=d)
    scene.render()
    assert h.pixel(scene, [0.0, 0.15, 0.0])[0] > 200
    h.uniform_surface(scene, "tank", h.RED, n=n, spacing=d, mask=~cut)
    scene.render()
    hole = h.pixel(scene, [0.0, 0.15, 0.0])
    kept = h.pixel(scene, [0.0, 0.15, 0.08])
    assert hole[0] < 150 and abs(hole[0] - hole[1]) < 20, hole  # the grey floor shows
    assert kept[0] > 200 and kept[1] < 50, kept


def test_particles_show_where_published(make_scene, h):
    scene = make_scene("glass", particle_size=0.02)
    scene.update_particles(np.array([[0.2, 0.2, 0.0]]), np.array([[0.0, 1.0, 0.0, 1.0]]))
    scene.render()
    at = h.pixel(scene, [0.2, 0.2, 0.0])
    away = h.pixel(scene, [-0.2, 0.2, 0.0])
    assert at[1] > 200 and at[0] < 50, at
    assert away[1] < 100, away


def test_wire_draws_no_glass_over_the_liquid(make_scene, h):
    scene = make_scene("wire")
    h.uniform_surface(scene, "tank", h.RED)
    scene.render()
    top = h.pixel(scene, [0.0, 0.15, 0.05])
    body = h.pixel(scene, front_centre())
    assert top[0] > 240 and top[1] < 10, top  # surface colour, untinted
    assert body[0] < 100, body  # no side faces: the background shows


def test_nested_order_keeps_a_dipped_cup_inside_the_tank(make_scene, h):
    scene = make_scene("glass", eye=(0.0, 0.5, 0.6))
    scene.add_container(h.box("cup", width=0.08, height=0.12, base=(0.0, 0.1, 0.0)))
    scene.update_containers([h.state("cup", 0.18, base=(0.0, 0.1, 0.0), dipped_in="tank")])
    assert [[m.name for m in g] for g in scene._groups(scene.camera.eye)] == [["tank", "cup"]]
    scene.add_container(h.box("spoon", width=0.02, height=0.1, base=(0.0, 0.12, 0.0)))
    scene.update_containers([h.state("spoon", 0.18, base=(0.0, 0.12, 0.0), dipped_in="cup")])
    assert [[m.name for m in g] for g in scene._groups(scene.camera.eye)] == [["tank", "cup", "spoon"]]
    scene.update_containers([h.state("cup", 0.18, base=(0.0, 0.1, 0.0), dipped_in="spoon")])
    groups = scene._groups(scene.camera.eye)  # bad data, a cycle: nothing is lost
    assert sorted(m.name for g in groups for m in g) == ["cup", "spoon", "tank"]
    scene.update_containers([h.state("cup", 0.18, base=(0.0, 0.1, 0.0)), h.state("spoon", 0.18, base=(0.0, 0.12, 0.0))])
    assert len(scene._groups(scene.camera.eye)) == 3


def test_bad_input_names_the_field_and_keeps_the_last_state(make_scene, h):
    scene = make_scene("full")
    h.uniform_surface(scene, "tank", h.RED)
    with pytest.raises(ValueError, match="/colour/surface/tank mask"):
        scene.update_surface("tank", np.zeros((8, 8, 4)), np.ones((8, 9), bool), [0, 0, 0], 0.003)
    with pytest.raises(ValueError, match="positions: contains NaN"):
        scene.update_particles(np.full((2, 3), np.nan), np.ones((2, 4)))
    with pytest.raises(ValueError, match="spacing"):
        scene.update_side("tank", [1, 0, 0], 0.0, 0.1, 0.1, -1.0, np.ones((4, 4, 4)))
    with pytest.raises(ValueError, match="orientation"):
        scene.update_containers([h.state("tank", 0.1, orientation=[2, 0, 0, 0])])
    scene.render()
    top = h.pixel(scene, [0.0, 0.15, 0.05])
    assert top[0] > 200 and top[1] < 100, top


def test_read_returns_the_frame_top_row_first(ctx):
    scene = Scene(ctx, 32, 24, config("glass", floor=True, background=(0.0, 0.0, 1.0)))
    scene.render()
    rgba = scene.read(components=4)
    assert rgba.shape == (24, 32, 4) and rgba.dtype == np.uint8
    # Camera above the floor, looking slightly down: sky (background) on top, floor below.
    assert rgba[0, 16, 2] > 200 and rgba[-1, 16, 2] < 150
    scene.release()


def test_ripples_lift_the_surface_mesh(make_scene, h):
    scene = make_scene("wire", eye=(0.0, 0.17, 0.8), target=(0.0, 0.15, 0.0))
    origin = h.uniform_surface(scene, "tank", h.RED)
    above = [0.0, 0.172, 0.0]  # above the still level, at the middle of the tank
    scene.render()
    assert h.pixel(scene, above)[0] < 100
    j, i = np.mgrid[0:80, 0:80]
    bump = 0.03 * np.exp(-((i - 39.5) ** 2 + (j - 39.5) ** 2) / (2 * 8.0**2))
    scene.update_ripples("tank", bump - bump.mean(), origin, 0.003)
    scene.render()
    assert h.pixel(scene, above)[0] > 200


def test_the_lab_scene_shows_its_liquid_cup_and_faucet(ctx, h):
    from liquidlab import launch
    from liquidlab.nodes.render.camera import Camera
    from liquidlab.nodes.world.scene import load_scene

    spec = load_scene(pathlib.Path(launch.__file__).with_name("scenes") / "lab.toml")
    scene = Scene(ctx, 160, 120, config("glass", floor=False), Camera(eye=(0.1, 0.45, 0.9), target=(0.1, 0.25, 0.0)))
    scene.update_scene(spec)
    scene.update_containers([h.state("tank", 0.13, base=(0, 0.004, 0), volume=5e-3)])
    scene.render()
    img = scene.read()

    def at(p):
        x, y = scene.camera.project(p, 160, 120)[0]
        return img[int(y), int(x)].astype(int)

    liquid = at([0.0, 0.07, 0.1])
    assert liquid[2] > 200 and liquid[2] > liquid[0] + 20, liquid  # the tank's pale blue water
    faucet = at(np.add(spec.faucets[0].position, [0.0, 0.012, 0.0]))
    np.testing.assert_allclose(faucet, 255 * np.array(scene.config.faucet_rgba[:3]), atol=3)
    cup = at([0.05, 0.35, 0.0])  # the empty cup: glass over the background
    assert 30 < cup[2] < 200, cup
    scene.release()


def test_side_texture_coordinates_agree_with_the_colour_nodes_deposit_columns(ctx):
    from liquidlab.nodes.colour.side import SideBuffer, liquid_side_faces
    from liquidlab.nodes.render.container import ContainerModel
    from liquidlab.nodes.world.scene import ContainerSpec

    spec = ContainerSpec(name="tank", shape="prism", sides=8, radius=0.12, height=0.2, volume_ml=5000.0)
    model = ContainerModel.from_spec(spec)
    model.set_level(0.12)
    eye = np.array([0.35, 0.3, 0.6])
    buffer = SideBuffer(model.radius, 0.003, 1)
    buffer.configure(model.centre, 0.12, eye, *liquid_side_faces(model.liquid()))
    state = buffer.state()
    scene = Scene(ctx, 16, 16, "full")
    scene.update_side("tank", state.axis, state.origin, state.width, state.top_y, state.spacing, state.rgba)
    cos = model.front_sides(eye)[1]
    corners = scene._side_vertices(model, scene.side_layers["tank"], eye, cos).reshape(-1, 3, 6)
    centres = corners.mean(axis=1)  # u is linear over each face, so also over its triangles
    assert len(centres) >= 6  # several front faces of the octagon (and no back ones)
    columns = np.floor(centres[:, 3] * buffer.n).astype(int)
    np.testing.assert_array_equal(columns, [buffer.column_of(p) for p in centres[:, :3]])
    scene.release()


def test_without_a_side_buffer_the_sides_show_the_surfaces_mean_colour(make_scene, h):
    scene = make_scene("full")
    scene.render()
    untouched = h.pixel(scene, front_centre())  # no colour yet: the scene's liquid colour
    assert untouched[2] > 200 and untouched[2] > untouched[0] + 20, untouched
    grid = np.zeros((80, 80, 4), np.float32)
    grid[..., 0], grid[..., 3] = 1.0, 1.0
    grid[:40, :, 1] = 1.0  # half yellow, half red: the mean is orange
    scene.update_surface("tank", grid, np.ones((80, 80), bool), [-0.1185, 0.15, -0.1185], 0.003)
    scene.render()
    side = h.pixel(scene, front_centre())
    assert side[0] > 200 and 80 < side[1] < 180 and side[2] < 60, side


def test_a_glass_in_front_of_the_tank_is_drawn_after_the_tanks_liquid(make_scene, h):
    scene = make_scene("glass", eye=(0.0, 0.1, 1.0))
    h.uniform_surface(scene, "tank", h.RED)
    scene.add_container(h.box("cup", width=0.08, height=0.18, base=(0.0, 0.0, 0.3)))  # empty, nearer
    scene.update_containers([h.state("cup", 0.0, base=(0.0, 0.0, 0.3), volume=0.0)])
    assert [g[0].name for g in scene._groups(scene.camera.eye)] == ["tank", "cup"]
    scene.render()
    through_cup = h.pixel(scene, [0.0, 0.08, 0.344])
    beside = h.pixel(scene, [0.07, 0.08, 0.104])
    # Both show the red liquid; through the cup its two glass walls add their colour.
    assert through_cup[0] > 200 and beside[0] > 200
    assert through_cup[1] > beside[1] + 10, (through_cup, beside)


@pytest.mark.parametrize("preset", ["glass", "full"])
def test_a_brim_full_container_shows_its_liquid(make_scene, h, preset):
    """Level exactly at the mouth (what the liquid model reports for a full container): the
    liquid is drawn, from above and through the front glass, as it is a hair below the brim."""
    for eye in ((0.0, 0.1, 0.8), (0.0, 0.6, 0.6)):
        scene = make_scene(preset, eye=eye)
        brim = scene.containers["tank"].world()[0].vertices[:, 1].max()
        seen = {}
        for level in (brim, brim - 1e-6, None):
            scene.update_containers([h.state("tank", level) if level is not None else h.state("tank", 0.1, volume=0.0)])
            h.uniform_surface(scene, "tank", h.RED)
            scene.render()
            seen[level] = h.pixel(scene, [0.0, brim if eye[1] > 0.5 else 0.1, 0.06 if eye[1] > 0.5 else 0.104])
        full, below, empty = seen[brim], seen[brim - 1e-6], seen[None]
        assert full[0] > full[1] + 100, (eye, full, empty)
        assert np.abs(full - below).max() < 8, (eye, full, below)
        assert np.abs(full - empty).max() > 100, (eye, full, empty)
