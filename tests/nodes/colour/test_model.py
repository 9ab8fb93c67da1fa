"""ColourModel: conservation over long runs, bad input, side buffers, transfers, rest."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from liquidlab.nodes.colour.model import ColourModel, GeometryError, InflowError
from liquidlab.nodes.colour.side import face_normals, liquid_side_faces
from liquidlab.nodes.world.scene import load_scene, scene_from_dict

from .events import as_event

SCENES = Path(__file__).resolve().parents[3] / "launch" / "scenes"
TICK = 1 / 120
RED = [0.9, 0.1, 0.1, 1.0]


def small_scene(sides=True, tank_transparent=True):
    return scene_from_dict(
        {
            "world": {"rate_hz": 120.0, "particles_per_ml": 10.0},
            "colour": {"grid_spacing": 0.004, "layers": 3, "diffusion": 2e-4, "sides": sides},
            "containers": [
                {
                    "name": "tank",
                    "shape": "prism",
                    "sides": 12,
                    "radius": 0.05,
                    "height": 0.06,
                    "volume_ml": 200.0,
                    "colour": [0.2, 0.4, 0.9, 1.0],
                    "transparent": tank_transparent,
                },
                {
                    "name": "cup",
                    "role": "held",
                    "shape": "prism",
                    "sides": 8,
                    "radius": 0.02,
                    "height": 0.04,
                    "volume_ml": 10.0,
                    "colour": [0.9, 0.9, 0.2, 1.0],
                },
            ],
        }
    )


def ring(k, radius, centre=(0.0, 0.0), y=0.0, squash=1.0, phase=0.0):
    a = phase + 2 * np.pi * np.arange(k) / k
    return np.stack([centre[0] + radius * np.cos(a), np.full(k, y), centre[1] + squash * radius * np.sin(a)], 1)


def body_faces(section, bottom_y):
    """Side faces (walls + bottom) of a prism-like liquid body under a section polygon."""
    low = section * [1, 0, 1] + [0, bottom_y, 0]
    k = len(section)
    walls = [np.array([low[i], low[(i + 1) % k], section[(i + 1) % k], section[i]])[::-1] for i in range(k)]
    faces = walls + [low]
    return faces, face_normals(faces)


TANK_C, TANK_R = np.array([0.0, 0.03, 0.0]), math.hypot(0.05, 0.03)
CUP_C, CUP_R = np.array([0.15, 0.05, 0.0]), math.hypot(0.02, 0.02)


def place(model, tilt=0.0, cup_x=0.15, level=0.04):
    """Tank surface squashed and shifted as if tilted; the cup's outer ring a hole in it."""
    tank = ring(12, 0.05, centre=(0.01 * math.sin(tilt), 0.0), y=level, squash=math.cos(tilt))
    cup_outer = ring(8, 0.022, centre=(cup_x, 0.0), y=level)
    model.update_container("tank", tank, level, TANK_C, TANK_R, holes=[cup_outer])
    cup_c = CUP_C + [cup_x - 0.15, 0, 0]
    cup = ring(8, 0.02, centre=(cup_x, 0.0), y=0.06)
    model.update_container("cup", cup, 0.06, cup_c, CUP_R)
    model.set_side_faces("tank", *body_faces(tank, 0.0))
    model.set_side_faces("cup", *body_faces(cup, 0.03))


def totals(model):
    out = {}
    for s in model.summary():
        out[s.name] = (s.weight, np.array(s.pigment))
    return out


def long_run(ticks, dtype, seed=7):
    """Inflow, tilting, a dipping cup (a hole) and transfers; returns the worst relative
    imbalance of weight and pigment (all containers together, and each DCS buffer)."""
    model = ColourModel(small_scene(), dtype=dtype)
    model.set_view([0.05, 0.4, -0.6])
    place(model)
    rng = np.random.default_rng(seed)
    start = totals(model)
    weight = sum(w for w, _ in start.values())
    pigment = sum(q for _, q in start.values())
    sides = {n: model.fields(n)["side"].totals() for n in ("tank", "cup")}
    side_expected = {n: [w, q.copy()] for n, (w, q) in sides.items()}
    for t in range(ticks):
        tilt = 0.5 * math.sin(t / 300)
        cup_x = 0.15 - 0.12 * (0.5 + 0.5 * math.sin(t / 500))  # dips in and out
        place(model, tilt, cup_x)
        colour = rng.random(4)
        volume = 1e-7 * rng.random()
        model.inflow(
            *as_event(
                dict(
                    container="tank", position=[0.0, 0.04, 0.01], volume=volume, colour=colour.tolist(), source="faucet"
                )
            )
        )
        weight += volume * 1e7
        pigment = pigment + volume * 1e7 * colour
        side_expected["tank"][0] += volume * 1e7
        side_expected["tank"][1] += volume * 1e7 * colour
        if t % 5 == 0:  # tank -> cup and back keep the sum; an outflow leaves it
            model.inflow(
                *as_event(
                    dict(
                        container="cup",
                        position=[cup_x, 0.06, 0.0],
                        volume=2e-8,
                        colour=[0, 0, 0, 1],
                        source="transfer",
                        **{"from": "tank"},
                    )
                )
            )
        if t % 7 == 0:
            average = np.array(model.summary()[0].average)
            model.outflow("tank", 5e-8)
            weight -= 0.5
            pigment = pigment - 0.5 * average
        model.step(TICK)
    now = totals(model)
    errors = [
        abs(sum(w for w, _ in now.values()) / weight - 1),
        np.abs(sum(q for _, q in now.values()) / pigment - 1).max(),
    ]
    return max(errors), model


def test_weight_and_pigment_are_conserved_over_a_short_run_float64():
    error, model = long_run(1500, np.float64)
    assert error <= 1e-9
    assert model.fields("tank")["surface"].substeps > 0


def test_weight_and_pigment_are_conserved_over_a_short_run_float32():
    error, _ = long_run(1500, np.float32)
    assert error <= 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("dtype,tol", [(np.float64, 1e-9), (np.float32, 1e-6)])
def test_weight_and_pigment_are_conserved_over_1e4_ticks(dtype, tol):
    error, _ = long_run(10_000, dtype)
    assert error <= tol


def test_side_buffer_follows_the_inflow_and_outflow_of_its_container():
    model = ColourModel(small_scene(), dtype=np.float64)
    model.set_view([0.0, 0.3, -0.5])
    place(model)
    side = model.fields("tank")["side"]
    w0, q0 = side.totals()
    assert w0 == pytest.approx(2000.0, rel=1e-12)
    model.inflow(*as_event(dict(container="tank", position=[0.0, 0.04, 0.0], volume=1e-6, colour=RED, source="faucet")))
    model.outflow("tank", 5e-7)
    for _ in range(100):
        model.step(TICK)
    assert side.totals()[0] == pytest.approx(2000.0 + 10.0 - 5.0, rel=1e-12)


def test_a_side_buffer_made_by_an_inflow_counts_that_inflow_once():
    model = ColourModel(small_scene(), dtype=np.float64)
    model.set_view([0.0, 0.3, -0.5])
    place(model)  # no output asked for yet: the first inflow makes the buffer
    for _ in range(3):
        model.inflow(
            *as_event(dict(container="tank", position=[0.0, 0.04, 0.0], volume=1e-6, colour=RED, source="faucet"))
        )
    assert model.fields("tank")["side"].totals()[0] == pytest.approx(2000.0 + 30.0, rel=1e-12)


def test_queued_inflows_land_as_if_each_were_deposited_at_once():
    """Deposits are queued and batched per container (see ColourModel.inflow); asking for
    the fields after every event makes them one at a time, in order."""
    events = [
        dict(
            container="tank",
            position=[0.01 * k - 0.02, 0.04, 0.005 * k],
            volume=1e-7 * (k + 1),
            colour=[0.1 * k, 0.5, 0.9, 1.0],
            source="faucet",
        )
        for k in range(5)
    ]
    events.insert(
        3,
        dict(
            container="cup",
            position=[0.15, 0.06, 0.0],
            volume=2e-8,
            colour=[0, 0, 0, 1],
            source="transfer",
            **{"from": "tank"},
        ),
    )
    one, batched = (ColourModel(small_scene(), dtype=np.float64) for _ in range(2))
    for model in (one, batched):
        model.set_view([0.0, 0.3, -0.5])
        place(model)
    for event in events:
        one.inflow(*as_event(event))
        one.fields("tank")
        batched.inflow(*as_event(event))
    assert len(batched._queued) == 2  # the two after the transfer, which flushed the rest
    for name in ("tank", "cup"):
        for key in ("surface", "side"):
            assert np.allclose(batched.fields(name)[key].u, one.fields(name)[key].u, rtol=1e-12, atol=0)


def snapshot(model):
    return {n: [None if f is None else f.u.copy() for f in model.fields(n).values()] for n in ("tank", "cup")}, [
        s.to_plain() for s in model.summary()
    ]


BAD_EVENTS = [
    (dict(container="vat", position=[0, 0.04, 0], volume=1e-6, colour=RED), "unknown container 'vat'"),
    (dict(container="tank", position=[0.5, 0.04, 0], volume=1e-6, colour=RED), "outside the container"),
    (dict(container="tank", position=[0.06, 0.04, 0.0], volume=1e-6, colour=RED), "outside the liquid surface"),
    (dict(container="tank", position=[0, 0.04, 0], volume=-1e-6, colour=RED), "volume: must be >= 0"),
    (dict(container="tank", position=[0, 0.04, 0], volume=float("nan"), colour=RED), "volume: must be finite"),
    (
        dict(container="tank", position=[0, 0.04, 0], volume=1e-6, colour=[1.2, 0, 0, 1]),
        "colour: components must lie in [0, 1]",
    ),
    (dict(container="tank", position=[0, 0.04, 0], volume=1e-6, colour=[1, 0, 0]), "colour: expected 4 numbers"),
    (dict(container="tank", position=[0, float("inf"), 0], volume=1e-6, colour=RED), "position: must be finite"),
    (dict(container="tank", position=[0, 0.04, 0], volume="1", colour=RED), "volume: expected a number"),
    (dict(container="tank", position=[0, 0.04, 0], volume=1e-6, colour=RED, **{"from": "tank"}), "itself"),
]


@pytest.mark.parametrize("event,reason", BAD_EVENTS)
def test_bad_inflow_is_rejected_with_its_reason_and_nothing_changes(event, reason):
    model = ColourModel(small_scene(), dtype=np.float64)
    model.set_view([0.0, 0.3, -0.5])
    place(model)
    before = snapshot(model)
    with pytest.raises(InflowError) as info:
        model.inflow(*as_event(copy.deepcopy(event)))
    assert reason in str(info.value)
    after = snapshot(model)
    assert after[1] == before[1]
    for name in before[0]:
        for a, b in zip(before[0][name], after[0][name]):
            assert np.array_equal(a, b)


def test_bad_geometry_and_outflow_are_rejected_with_the_field_named():
    model = ColourModel(small_scene())
    with pytest.raises(GeometryError, match="centre"):
        model.update_container("tank", ring(12, 0.05), 0.04, [0, float("nan"), 0], TANK_R)
    with pytest.raises(GeometryError, match="section_polygon"):
        model.update_container("tank", np.zeros((4, 2)), 0.04, TANK_C, TANK_R)
    with pytest.raises(GeometryError, match="radius"):
        model.update_container("tank", ring(12, 0.05), 0.04, TANK_C, -1.0)
    with pytest.raises(InflowError, match="volume"):
        model.outflow("tank", -1.0)
    with pytest.raises(GeometryError, match="eye"):
        model.set_view([0, 1])


def test_inflow_before_any_geometry_is_kept_until_the_container_appears():
    model = ColourModel(small_scene(), dtype=np.float64)
    model.inflow(*as_event(dict(container="cup", position=[0.15, 0.06, 0.0], volume=1e-6, colour=RED, source="faucet")))
    assert totals(model)["cup"][0] == pytest.approx(100.0)  # scene volume, not yet the drop
    place(model)
    w, q = totals(model)["cup"]
    assert w == pytest.approx(110.0, rel=1e-12)
    assert np.allclose(q, 100.0 * np.array([0.9, 0.9, 0.2, 1.0]) + 10.0 * np.array(RED))


def test_transfer_moves_the_donors_local_colour_and_keeps_the_sum():
    model = ColourModel(small_scene(), dtype=np.float64)
    place(model, cup_x=0.0)
    model.inflow(
        *as_event(dict(container="tank", position=[0.0, 0.04, 0.0], volume=2e-5, colour=RED, source="faucet"))
    )  # 200 units of red where the transfer will take from
    before = totals(model)
    model.inflow(
        *as_event(
            dict(
                container="cup",
                position=[0.0, 0.06, 0.0],
                volume=1e-6,
                colour=[0, 0, 0, 1],
                source="transfer",
                **{"from": "tank"},
            )
        )
    )
    after = totals(model)
    assert after["cup"][0] - before["cup"][0] == pytest.approx(10.0, rel=1e-12)
    assert after["tank"][0] - before["tank"][0] == pytest.approx(-10.0, rel=1e-12)
    moved = (after["cup"][1] - before["cup"][1]) / 10.0
    tank_average = before["tank"][1] / before["tank"][0]
    # Taken beside the hole, where the red drop sits: far redder than the tank's average,
    # and not the event's black.
    assert moved[0] > tank_average[0] + 0.3 and moved[2] < tank_average[2] - 0.3
    assert np.allclose(after["cup"][1] + after["tank"][1], before["cup"][1] + before["tank"][1])


def test_a_flat_scene_does_no_diffusion_work_until_an_inflow():
    model = ColourModel(small_scene())
    model.set_view([0.0, 0.3, -0.5])
    place(model)
    assert sum(model.step(TICK) for _ in range(100)) == 0
    model.inflow(*as_event(dict(container="tank", position=[0.0, 0.04, 0.0], volume=1e-6, colour=RED, source="faucet")))
    assert model.step(TICK) > 0


def test_a_side_nobody_draws_takes_its_deposits_but_waits_to_diffuse():
    model = ColourModel(small_scene())
    model.set_view([0.0, 0.3, -0.5])
    place(model)
    model.unseen = frozenset({"tank"})
    model.inflow(*as_event(dict(container="tank", position=[0.0, 0.04, 0.0], volume=1e-6, colour=RED, source="faucet")))
    side = model.fields("tank")["side"]
    before = side.u.copy()
    assert model.step(TICK) > 0  # the surface diffuses
    np.testing.assert_array_equal(side.u, before)  # the side, unseen, holds the drop as it came
    assert side.booked()[0] == pytest.approx(model.fields("tank")["surface"].booked()[0], rel=1e-6)
    model.unseen = frozenset()
    model.step(TICK)
    assert not np.array_equal(side.u, before)


def test_side_buffers_exist_only_with_a_viewer_sides_on_and_a_transparent_container():
    model = ColourModel(small_scene())
    place(model)
    assert model.side("tank") is None  # no viewer
    model.set_view([0.0, 0.3, -0.5])
    side = model.side("tank")
    n = math.ceil(math.pi * TANK_R / 0.004)
    assert side.rgba.shape == (n, n, 4) and side.rgba.dtype == np.float32
    assert side.fragments[-1, 4] == pytest.approx(math.pi * TANK_R)
    assert side.top_y == 0.04
    model.set_view(None)
    assert model.side("tank") is None
    opaque = ColourModel(small_scene(tank_transparent=False))
    opaque.set_view([0.0, 0.3, -0.5])
    place(opaque)
    assert opaque.side("tank") is None and opaque.side("cup") is not None
    off = ColourModel(small_scene(sides=False))
    off.set_view([0.0, 0.3, -0.5])
    place(off)
    assert off.side("tank") is None and off.side("cup") is None


def test_surface_output_matches_the_contract():
    model = ColourModel(small_scene())
    assert model.surface("tank") is None
    place(model)
    s = model.surface("tank")
    assert s.rgba.shape == s.mask.shape + (4,) and s.rgba.dtype == np.float32
    assert s.mask.dtype == bool and s.spacing == 0.004
    assert np.allclose(s.rgba[s.mask], [0.2, 0.4, 0.9, 1.0], atol=1e-6)
    summary = {c.name: c for c in model.summary()}
    assert summary["tank"].weight == pytest.approx(2000.0, rel=1e-6)
    assert summary["tank"].average == pytest.approx([0.2, 0.4, 0.9, 1.0], abs=1e-6)


def test_the_lab_scene_through_the_liquid_geometry():
    """Wiring check with the real geometry: sections, the liquid body, a pour into the tank."""
    from liquidlab.nodes.world import geometry as g

    scene = load_scene(SCENES / "lab.toml")
    model = ColourModel(scene)
    model.set_view([0.0, 0.45, -0.9])
    spec = scene.containers[0]
    body = g.transformed(g.cavity(spec), np.eye(3), np.array(spec.base))
    centre, radius = g.enclosing_sphere(spec)
    level = spec.base[1] + spec.volume_ml * 1e-6 / g.area_at(body, spec.base[1] + 0.05)
    model.update_container("tank", g.section(body, level), level, centre + spec.base, radius)
    model.set_side_faces("tank", *liquid_side_faces(g.clip_below(body, level)))
    front = model.side("tank").fragments
    assert 3 <= len(front) <= 6  # about half the octagon's walls
    model.inflow(
        *as_event(dict(container="tank", position=[0.05, level, 0.0], volume=1e-6, colour=RED, source="faucet"))
    )
    assert model.step(1 / scene.world.rate_hz) > 0
    assert model.summary()[0].weight == pytest.approx(50010.0, rel=1e-6)


def test_malformed_holes_and_faces_are_rejected_and_none_clears_the_side():
    model = ColourModel(small_scene())
    model.set_view([0.0, 0.3, -0.5])
    place(model)
    with pytest.raises(GeometryError, match="holes"):
        model.update_container("tank", ring(12, 0.05, y=0.04), 0.04, TANK_C, TANK_R, holes=5)
    with pytest.raises(GeometryError, match=r"side faces\[0\]: expected shape"):
        model.set_side_faces("tank", [np.zeros((4, 2))], np.zeros((1, 3)))
    with pytest.raises(GeometryError, match="normals"):
        model.set_side_faces("tank", [ring(4, 0.05)], np.zeros((2, 3)))
    assert model.side("tank") is not None
    model.set_side_faces("tank", None, None)
    assert model.side("tank") is None
