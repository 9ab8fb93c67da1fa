"""The liquid model: ledger over long runs, scooping, poses, pouring, fixed stepping."""

import numpy as np
import pytest

from liquidlab.nodes.liquid.model import FixedStepper, InputError, LiquidModel
from liquidlab.nodes.world import geometry as g
from liquidlab.nodes.world.scene import load_scene

CONTAINER_FIELDS = {
    "name",
    "base",
    "centre",
    "orientation",
    "tilt",
    "volume",
    "level",
    "level_y",
    "max_volume",
    "outflow_point",
    "displaced_volume",
    "dipped_in",
}


def run_loop(model, ticks, cup_pose):
    total_in = model.ledger().initial
    seen, worst, dipped = set(), 0.0, False
    for tick in range(ticks):
        model.set_pose("cup", *cup_pose(tick))
        seen |= {e.source for e in model.step()}
        led = model.ledger()
        worst = max(worst, abs(led.imbalance) / (total_in + led.poured))
        dipped |= model.containers()[1].dipped_in == "tank"
    return seen, worst, dipped


def test_ledger_balances_through_fill_pour_dip_scoop_and_spill(scene_file, cup_pose):
    model = LiquidModel(load_scene(scene_file("lab")))
    seen, worst, dipped = run_loop(model, 5000, cup_pose)
    led = model.ledger()
    assert worst <= 1e-9
    assert seen == {"faucet", "pour", "transfer"} and dipped
    assert led.removed > 0 and led.poured == pytest.approx(5000 * 1e-6, rel=1e-9)
    assert led.in_containers == pytest.approx(sum(c.volume for c in model.containers()))


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_ledger_balances_over_1e5_ticks(scene_file, cup_pose):
    model = LiquidModel(load_scene(scene_file("lab")))
    seen, worst, dipped = run_loop(model, 100_000, cup_pose)
    assert worst <= 1e-9 and dipped and seen == {"faucet", "pour", "transfer"}
    assert np.isfinite(model.particles()[0]).all()


@pytest.mark.parametrize(
    "target, position, orientation, field",
    [
        ("cup", [0, np.nan, 0], [1, 0, 0, 0], "/input/pose.position"),
        ("cup", [0, np.inf, 0], [1, 0, 0, 0], "/input/pose.position"),
        ("cup", [0, 0.3, 0], [1, 0, 0, np.nan], "/input/pose.orientation"),
        ("cup", [0, 0.3, 0], [1.1, 0, 0, 0], "/input/pose.orientation"),
        ("cup", [0, 0.3, 0], [0, 0, 0, 0], "/input/pose.orientation"),
        ("cup", [0, 0.3], [1, 0, 0, 0], "/input/pose.position"),
        ("mug", [0, 0.3, 0], [1, 0, 0, 0], "/input/pose.target"),
        ("tank", [0, 0.3, 0], [1, 0, 0, 0], "/input/pose.target"),
    ],
)
def test_bad_poses_are_rejected_and_the_last_good_pose_is_kept(lab_with, states, target, position, orientation, field):
    model = lab_with()
    model.set_pose("cup", [0.01, 0.31, 0.0], [1, 0, 0, 0])
    model.step()
    with pytest.raises(InputError) as info:
        model.set_pose(target, position, orientation)
    assert info.value.field == field and info.value.reason
    model.step()
    assert states(model)["cup"].base.tolist() == [0.01, 0.31, 0.0]


def test_a_nearly_unit_quaternion_is_normalised(lab_with, states):
    model = lab_with()
    model.set_pose("cup", [0.0, 0.3, 0.0], np.array([1.0, 0, 0, 0]) * (1 + 5e-4))
    model.step()
    assert states(model)["cup"].orientation == pytest.approx([1, 0, 0, 0], abs=1e-15)


def test_teleports_and_upside_down_poses_keep_the_ledger(scene_file, quat, states):
    model = LiquidModel(load_scene(scene_file("lab")))
    model.set_pose("cup", [0.2, 0.3, 0.0], [1, 0, 0, 0])
    for _ in range(200):  # catch 200 mL
        model.step()
    poses = [
        ([5.0, 3.0, -2.0], [1, 0, 0, 0]),
        ([0.0, 0.05, 0.0], quat(phi=180)),
        ([0.0, 0.3, 0.0], quat(phi=180)),
        ([0.2, 0.3, 0.0], quat(theta=-90, psi=33)),
    ]
    for pos, q in poses * 3:
        model.set_pose("cup", pos, q)
        for _ in range(20):
            model.step()
            assert abs(model.ledger().imbalance) <= 1e-9 * 5.2e-3
    assert np.isfinite(model.particles()[0]).all()
    upside = LiquidModel(load_scene(scene_file("lab")))
    upside._by_name["cup"].volume = 0.0
    upside.set_pose("cup", [0.3, 0.3, 0.0], quat(phi=180))
    upside.step()
    assert states(upside)["cup"].max_volume == pytest.approx(0.0, abs=1e-18)


def test_containers_report_exactly_the_contract_fields(scene_file, states):
    model = LiquidModel(load_scene(scene_file("lab")))
    model.step()
    for c in model.containers():
        assert set(c.__struct_fields__) == CONTAINER_FIELDS
        assert len(c.base) == 3 and len(c.orientation) == 4 and len(c.tilt) == 3
        assert c.level == pytest.approx(c.level_y - c.centre[1])
    tank = states(model)["tank"]
    assert tank.volume == pytest.approx(5000e-6) and tank.dipped_in is None
    pos, col = model.particles()
    assert pos.dtype == np.float32 and col.dtype == np.float32 and pos.shape[1] == 3


def test_same_seed_same_inputs_same_run(scene_file, cup_pose):
    runs = []
    for _ in range(2):
        model = LiquidModel(load_scene(scene_file("lab")))
        for tick in range(300):
            model.set_pose("cup", *cup_pose(tick + 400))
            model.step()
        runs.append(model.particles()[0])
    assert len(runs[0]) > 0 and np.array_equal(runs[0], runs[1])


def test_an_idle_scene_does_no_work(scene_file):
    model = LiquidModel(load_scene(scene_file("prism")))
    model.step()
    for _ in range(10):
        model.step()
        assert model.stats == {"level_solves": 0, "particles": 0, "ripple_substeps": 0}
        assert model.ripples("prism") is None


def test_landings_do_not_depend_on_the_frame_pattern(scene_file):
    """Through FixedStepper, steady, jittered and stalled frames give the same landings."""
    rng = np.random.default_rng(5)
    patterns = {
        "steady": np.full(200, 1 / 60),
        "jitter": rng.uniform(0.008, 0.033, 400),
        "stall": np.concatenate([np.full(20, 1 / 60), [0.1], np.full(200, 1 / 60)]),
    }
    landings = {}
    for name, frames in patterns.items():
        model = LiquidModel(load_scene(scene_file("box")))
        stepper = FixedStepper(model.scene.world.rate_hz, max_catch_up_ticks=30)
        now, events = 0.0, []
        stepper.due(now)
        for dt in frames:
            now += dt
            for _ in range(stepper.due(now)):
                events += [e.position for e in model.step()]
        landings[name] = np.array(events[:400])
    assert len(landings["steady"]) == 400
    for name in ("jitter", "stall"):
        assert np.abs(landings[name] - landings["steady"]).max() <= 1e-4


def test_fixed_stepper_catches_up_with_bounded_ticks():
    s = FixedStepper(120.0, max_catch_up_ticks=12)
    assert s.due(10.0) == 0
    assert sum(s.due(10.0 + k / 60) for k in range(1, 61)) == 120  # 1 s of 60 Hz frames
    assert s.due(11.0 + 0.5) == 12  # a 0.5 s stall: capped
    assert s.due(11.5 + 1 / 120) == 1  # then back to steady
    assert s.due(11.5 + 1 / 120) == 0
    with pytest.raises(ValueError):
        FixedStepper(0.0)


def test_random_poses_never_break_the_model(scene_file):
    """Fuzz: jumps, spins and dives of the cup, in and out of the tank, under the tap."""
    model = LiquidModel(load_scene(scene_file("lab")))
    rng = np.random.default_rng(11)
    pos, q = np.array([0.16, 0.3, 0.0]), np.array([1.0, 0, 0, 0])
    for tick in range(1500):
        if tick % 7 == 0:
            pos = pos + rng.normal(0, 0.03, 3) if rng.random() < 0.9 else rng.uniform(-0.3, 0.5, 3)
            q = q + rng.normal(0, 0.2, 4)
            q /= np.linalg.norm(q)
        model.set_pose("cup", pos, q)
        model.step()
        led = model.ledger()
        assert abs(led.imbalance) <= 1e-9 * (led.initial + led.poured)
    for c in model.containers():
        assert 0 <= c.volume <= c.max_volume * (1 + 1e-12) + 1e-15
        assert np.isfinite(c.level_y) and np.isfinite(c.outflow_point).all()
    assert np.isfinite(model.particles()[0]).all()


def test_a_scene_without_containers_runs(scene_file):
    from dataclasses import replace

    scene = load_scene(scene_file("lab"))
    model = LiquidModel(replace(scene, containers=()))
    for _ in range(100):
        assert model.step() == []
    led = model.ledger()
    assert led.removed > 0 and abs(led.imbalance) < 1e-15 and model.containers() == []


def _landed_by_section(c, points):
    """The oracle for where captured drops land: always through the section polygon."""
    ring = g.section(c.cavity(), c.level_y)
    out = np.array(points, dtype=np.float64)
    if len(ring) >= 3:
        out[:, [0, 2]] = g.clamp_into(ring[:, [0, 2]], out[:, [0, 2]])
        out[:, 1] = c.level_y
    return out


# partly filled and brim-full at each tilt, and empty upright (tilted, its section is a point)
@pytest.mark.parametrize(
    "theta, cup_ml", [(th, ml) for th in (0.0, 25.0, 70.0) for ml in (150.0, 900.0)] + [(0.0, 0.0)]
)
def test_landing_points_skip_the_section_only_when_that_changes_nothing(lab_with, quat, theta, cup_ml):
    model = lab_with(cup_ml=cup_ml)
    model.set_pose("cup", [0.1, 0.3, 0.0], quat(theta=theta))
    model.step()
    model.step()  # the excess has left
    cup = model._by_name["cup"]
    sections = []
    section = model._section
    model._section = lambda *a, **k: (sections.append(a), section(*a, **k))[1]
    ring = g.section(cup.cavity(), cup.level_y)
    rng = np.random.default_rng(int(theta))
    centre = ring.mean(0)
    corners = ring[rng.integers(0, len(ring), 200)]
    inner = centre + 0.6 * (corners - centre) * rng.uniform(0, 1, (200, 1))
    edge = ring + 1e-12 * (centre - ring)  # on the boundary, within round-off
    outer = centre + 1.5 * (ring - centre)
    just_out = centre + (1 + 1e-5) * (ring - centre)  # about 1e-6 m outside
    for pts in (
        inner,
        np.concatenate([inner, edge]),
        np.concatenate([inner, outer]),
        np.concatenate([inner, just_out]),
    ):
        pts = pts + [0.0, 0.01, 0.0]  # caught a little above the level
        assert np.array_equal(model._on_surface(cup, pts), _landed_by_section(cup, pts))
    if theta == 0.0:
        # a level just beyond a horizontal face has no section: the points are not moved
        lo, hi = cup.bounds_y()
        level = cup.level_y
        for y in (hi + 1e-6, lo - 1e-6):
            cup.level_y = y
            assert np.array_equal(model._on_surface(cup, inner), _landed_by_section(cup, inner))
        cup.level_y = level
    # drops well inside skip the section, also with the level on a horizontal face (the
    # bottom of the empty cup, the mouth of the full one); those at the edge do not
    sections.clear()
    model._on_surface(cup, inner)
    assert sections == []
    model._on_surface(cup, np.concatenate([inner, outer]))
    assert len(sections) == 1


def test_a_pickled_lab_model_mid_pour_steps_on_bit_for_bit_ripples_included(scene_file, cup_pose):
    """The liquid node's snapshot (DESIGN 2.4): what the containers' specs fix, the stacked
    planes and the ripples' work arrays are made again on reading, and the copy goes on
    exactly as the original (particles, volumes and the waves)."""
    import pickle

    model = LiquidModel(load_scene(scene_file("lab")))
    run_loop(model, 1500, cup_pose)
    copy = pickle.loads(pickle.dumps(model))
    assert any(not r.still for r in model._ripples.values()), "nothing moves: the test shows nothing"
    for tick in range(1500, 1800):
        for m in (model, copy):
            m.set_pose("cup", *cup_pose(tick))
            m.step()

    def state(m):
        waves = [(r.u.tolist(), r.v.tolist()) for r in m._ripples.values()]
        return [c.volume for c in m._list], m._particles.pos.tolist(), waves

    assert state(model) == state(copy)
