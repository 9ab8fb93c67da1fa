"""The volume ledger (DESIGN 3.4): initial + poured = in containers + in flight + removed."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from liquidlab import messages


@dataclass
class VolumeLedger:
    """Running totals in m^3; ``poured`` counts liquid entering the scene (faucets, throws)."""

    initial: float = 0.0
    poured: float = 0.0
    in_containers: float = 0.0
    in_flight: float = 0.0
    removed: float = 0.0

    @property
    def imbalance(self) -> float:
        """initial + poured - in_containers - in_flight - removed (0 up to round-off)."""
        return self.initial + self.poured - self.in_containers - self.in_flight - self.removed

    def record(self, tick: int) -> messages.Ledger:
        """The totals as of `tick`, as ``/liquid/ledger`` carries them."""
        return messages.Ledger(**asdict(self), imbalance=self.imbalance, tick=tick)
