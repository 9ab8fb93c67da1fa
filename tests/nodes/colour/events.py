"""Inflow events for the colour model's tests, written as the maps of ``/liquid/inflow``."""

from __future__ import annotations

from liquidlab.messages import InflowEvent


def as_event(fields: dict) -> tuple[InflowEvent, str | None]:
    """The model's arguments for an event's fields: the event, and its donor (key ``from``)."""
    fields = dict(fields)
    donor = fields.pop("from", None)
    return InflowEvent(**{"source": "faucet", **fields}), donor
