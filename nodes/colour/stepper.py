"""Stepping the colour model on the simulation's ticks: what one `/liquid/containers` does to it.

The colour model steps when a container state says the simulation advanced (by its `tick`),
not on a clock, so it stays in step with the liquid node live and in replays. Inflow events of
a tick arrive before that tick's container states (the liquid node publishes them first) and
are applied once the geometry of the tick is known; liquid that left a container without an
event (pouring, spilling) is found from the volumes and leaves its colour too.

Pure (numpy and the colour model): states are the messages' `ContainerState`s (or anything
with their fields), volumes m^3; nothing is logged, refused inflow is returned with its reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from liquidlab.nodes.colour.model import ColourModel
from liquidlab.nodes.colour.placement import ContainerGeometry

VOLUME_EPS = 1e-12  # m^3: volume changes below this are round-off, not outflow


@dataclass
class Stepped:
    """What one tick did to the colour model."""

    moved: bool = False  # a container's geometry changed
    inflow: dict[str, float] = field(default_factory=dict)  # m^3 gained (or given) by events
    poured: bool = False  # some liquid left without an event
    substeps: int = 0  # diffusion substeps taken
    refused: list[str] = field(default_factory=list)  # why inflow events were rejected

    @property
    def changed(self) -> bool:
        """Whether the colour field may look different (a new message is worth sending)."""
        return bool(self.moved or self.inflow or self.poured or self.substeps)


class ColourStepper:
    """Feeds a scene's colour model the liquid's ticks: geometry, inflow, outflow, diffusion."""

    def __init__(self, model: ColourModel):
        self.model = model
        self.geometry = ContainerGeometry(model.scene)
        self.rate_hz = model.scene.world.rate_hz  # ticks per simulated second
        self.tick: int | None = None  # the last tick stepped to, None before the first
        self.volumes: dict[str, float] = {}  # m^3 per container at that tick
        self.pending: list = []  # (tick, InflowEvent) not applied yet

    def step(self, states: dict, tick: int) -> Stepped:
        """Step to ``tick`` given its states (name -> ContainerState): place the containers,
        apply the inflow due, take out the outflow and diffuse over the ticks since the last
        (one for the first state). ValueError, before any change, for malformed states."""
        done = Stepped(moved=self.geometry.update(self.model, states))
        done.inflow = self.apply_inflow(states, tick, done.refused)
        done.poured = self.account_outflow(states, done.inflow)
        ticks = 1 if self.tick is None else max(0, tick - self.tick)
        self.tick = tick
        done.substeps = self.model.step(ticks / self.rate_hz) if ticks else 0
        return done

    def apply_inflow(self, states: dict, tick: int, refused: list[str]) -> dict[str, float]:
        """Deposit the events of ticks up to `tick`; the volume (m^3) each container gained (or
        gave). The reason of each event the model rejects is added to ``refused``.

        Events of later ticks wait: a burst of catch-up ticks delivers several ticks' inflow
        before their container states, and each must be matched with its own tick's volumes.
        """
        moved: dict[str, float] = {}
        due = [e for t, e in self.pending if t <= tick]
        self.pending = [(t, e) for t, e in self.pending if t > tick]
        if self.tick is None:
            return moved  # the first state's volumes already hold what these events brought
        for event in due:
            donor = self.geometry.donor(event.container, states) if event.source == "transfer" else None
            try:
                self.model.inflow(event, donor)
            except ValueError as exc:
                refused.append(str(exc))
                continue
            moved[event.container] = moved.get(event.container, 0.0) + event.volume
            if donor:
                moved[donor] = moved.get(donor, 0.0) - event.volume
        return moved

    def account_outflow(self, states: dict, moved: dict[str, float]) -> bool:
        """Liquid that left a container without an event (pouring, spilling) leaves its colour
        too: a volume below the last tick's plus ``moved`` (m^3) by more than `VOLUME_EPS`.
        The first state of a container only records its volume; an empty one keeps no colour
        (see ColourModel.empty). Returns whether any left."""
        poured = False
        for name, state in states.items():
            before = self.volumes.get(name)
            self.volumes[name] = state.volume
            if before is None:
                continue
            lost = before + moved.get(name, 0.0) - state.volume
            if lost > VOLUME_EPS:
                self.model.outflow(name, lost, position=state.outflow_point)
                poured = True
            if state.volume <= 0 and self.model.empty(name):
                poured = True
        return poured
