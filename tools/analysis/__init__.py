"""Offline analysis of recordings: numpy series per topic (`load`), and on request plots
(`plots`, matplotlib), renders and VTK files (`scene3d`, pyvista) and a report (`report`).

Importing this package imports neither matplotlib nor pyvista; those load when first used.
"""

from .load import Run, Series, open_run

__all__ = ["Run", "Series", "open_run"]
