"""What the renderer knows of one container: its shape, pose, level and liquid body (pure).

Geometry comes from `liquidlab.nodes.world.geometry` (cavity, outer, transformed,
clip_below); this module only caches it per pose and level and splits faces by the view.
"""

from __future__ import annotations

import numpy as np

from liquidlab.messages import ContainerState
from liquidlab.nodes.world import geometry
from liquidlab.nodes.world.checks import vector
from liquidlab.nodes.world.geometry import Polyhedron
from liquidlab.nodes.world.rotation import quat_to_matrix, rotation_from_tilt

from . import mesh


class ContainerModel:
    """One container as drawn.

    Parameters
    ----------
    name : str
    cavity : Polyhedron
        The cavity in the body frame (origin at the bottom centre, +y the axis), with a mouth.
    shell : Polyhedron
        The solid drawn as the container's surface (the outer solid), body frame. Faces whose
        normal is body +y (the rim plane over the mouth) are not drawn.
    transparent : bool
        Glass (view-dependent opacity) or opaque.
    colour : sequence of 4 float
        The liquid's initial colour (RGBA), shown until the colour node reports one.
    radius : float, optional
        r of the cavity's enclosing sphere (m): the DCS buffer is pi r wide. When not given,
        the buffer is taken to be as wide as its columns times its spacing.
    """

    def __init__(
        self,
        name: str,
        cavity: Polyhedron,
        shell: Polyhedron,
        transparent: bool = True,
        colour=(0.75, 0.85, 1.0, 1.0),
        radius: float | None = None,
    ) -> None:
        self.name, self.cavity, self.transparent, self.radius = name, cavity, bool(transparent), radius
        self.colour = tuple(float(c) for c in colour)
        normals = geometry.planes(shell)[0]
        self.shell = Polyhedron(shell.vertices, tuple(f for f, n in zip(shell.faces, normals) if n[1] < 1.0 - 1e-9))
        self.rotation, self.translation = np.identity(3), np.zeros(3)
        self.level_y: float | None = None
        self.dipped_in: str | None = None
        self._world: tuple[Polyhedron, Polyhedron] | None = None
        self._liquid: Polyhedron | None = None
        self._liquid_key: float | None = None
        self._orientation = np.array([1.0, 0.0, 0.0, 0.0]), np.identity(3)  # the last quaternion and its matrix

    @classmethod
    def from_spec(cls, spec) -> ContainerModel:
        """From a `launch.scene.ContainerSpec`, posed as the scene file places it."""
        model = cls(
            spec.name,
            geometry.cavity(spec),
            geometry.outer(spec),
            spec.transparent,
            spec.colour,
            geometry.enclosing_sphere(spec)[1],
        )
        model.set_pose(rotation_from_tilt(*np.radians(spec.tilt_deg)), spec.base)
        return model

    def set_pose(self, rotation: np.ndarray, translation) -> None:
        """Place the body frame: x_world = rotation @ x_body + translation (m)."""
        rotation = np.asarray(rotation, dtype=np.float64)
        translation = vector(translation, 3, f"container {self.name} base")
        if np.array_equal(rotation, self.rotation) and np.array_equal(translation, self.translation):
            return
        self.rotation, self.translation = rotation, translation
        self._world, self._liquid_key = None, None

    def set_state(self, state: ContainerState) -> None:
        """Take one entry of `/liquid/containers`: base, orientation, level_y, volume, dipped_in."""
        q = vector(state.orientation, 4, f"container {self.name} orientation")
        if not np.array_equal(q, self._orientation[0]):  # a held container turns; the others rarely do
            if not abs(np.linalg.norm(q) - 1.0) < 1e-3:
                raise ValueError(f"container {self.name} orientation: not a unit quaternion: {q.tolist()}")
            self._orientation = q, quat_to_matrix(q)
        self.set_pose(self._orientation[1], state.base)
        volume, level_y = state.volume, state.level_y
        empty = level_y is None or not np.isfinite(level_y) or not volume or volume <= 0.0
        self.set_level(None if empty else float(level_y))
        self.dipped_in = state.dipped_in

    def set_level(self, level_y: float | None) -> None:
        """The liquid level plane (world y, m), or None for an empty container."""
        if level_y != self.level_y:
            self.level_y, self._liquid_key = level_y, None

    def world(self) -> tuple[Polyhedron, Polyhedron]:
        """The cavity and the shell in the world frame (cached per pose)."""
        if self._world is None:
            shell = geometry.transformed(self.shell, self.rotation, self.translation)
            self._world = (geometry.transformed(self.cavity, self.rotation, self.translation), shell)
            self._shell_frame = _frames(shell)
        return self._world

    @property
    def centre(self) -> np.ndarray:
        """World position (3,) of the cavity's vertex centroid: the depth the container sorts by."""
        return self.world()[0].vertices.mean(axis=0)

    def liquid(self) -> Polyhedron | None:
        """The liquid body: the world cavity clipped at the level; None when empty."""
        if self.level_y is None:
            return None
        if self._liquid_key != self.level_y:
            body = geometry.clip_below(self.world()[0], self.level_y)
            self._liquid = body if len(body.faces) else None  # its cap is the surface
            self._liquid_key = self.level_y
            if self._liquid is not None:  # (read only while there is a body)
                self._liquid_frame = _frames(body)
        return self._liquid

    def body_planes(self, eye: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The liquid body seen from ``eye`` (call once `liquid()` has a body): its front faces'
        indices, and every face's plane: unit outward normals (F, 3) and offsets (F,), inside
        is n . x <= d (from the frame kept for its pose and level)."""
        normals, centroids = self._liquid_frame
        front = np.flatnonzero(mesh.view_cosines(normals, centroids, eye) < 0.0)
        return front, normals, np.einsum("ij,ij->i", normals, centroids)

    def shell_planes(self) -> tuple[np.ndarray, np.ndarray]:
        """The outer solid's face planes in the world: unit outward normals (F, 3) and offsets
        (F,), inside is n . x <= d (the rim plane over the mouth included: a closed solid)."""
        self.world()
        normals, centroids = self._shell_frame
        return normals, np.einsum("ij,ij->i", normals, centroids)

    def shell_faces(self, eye: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The shell's faces split by the view.

        Returns
        -------
        back, front : ndarray of int
            Face indices of back and front faces, each sorted far to near.
        cos : ndarray, shape (F,)
            cos theta_i per face (negative for front faces).
        """
        self.world()
        normals, centroids = self._shell_frame
        cos = mesh.view_cosines(normals, centroids, eye)
        return (*_split(centroids, cos, eye, range(len(centroids))), cos)

    def side_faces(self) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
        """The liquid body's side faces: every face but the surface (and a surviving mouth).

        Returns
        -------
        index : ndarray of int
            Their indices in the body's faces.
        faces : list of ndarray, shape (k, 3)
            Their corners (world, m).
        normals : ndarray, shape (F, 3)
            Their outward unit normals.
        """
        body = self.liquid()
        if body is None:
            return np.zeros(0, int), [], np.zeros((0, 3))
        index = np.array([k for k in range(len(body.faces)) if k not in (body.cap, body.mouth)], int)
        return index, [body.vertices[body.faces[k]] for k in index], self._liquid_frame[0][index]

    def front_sides(self, eye: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The side faces seen from the front (through the glass).

        Returns
        -------
        front : ndarray of int
            Body face indices, far to near.
        cos : ndarray, shape (F,)
            cos theta_i of every face of the body.
        """
        _, front, cos = self._sides(eye)
        return front, cos

    def back_sides(self, eye: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The side faces seen from behind (the bottom among them from above): body face
        indices far to near, and cos theta_i of every face of the body."""
        back, _, cos = self._sides(eye)
        return back, cos

    def _sides(self, eye: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The side faces split by the view: back, front (body face indices, far to near), cos."""
        index = self.side_faces()[0]
        if not len(index):
            return index, index, np.zeros(0)
        normals, centroids = self._liquid_frame
        cos = mesh.view_cosines(normals, centroids, eye)
        return (*_split(centroids, cos, eye, index), cos)


def _frames(poly: Polyhedron) -> tuple[np.ndarray, np.ndarray]:
    """Face normals and centroids (F, 3): fixed for a pose and level, so computed once."""
    return geometry.planes(poly)[0], geometry.face_centroids(poly)


def _split(centroids: np.ndarray, cos: np.ndarray, eye: np.ndarray, faces) -> tuple[np.ndarray, np.ndarray]:
    """The faces listed, far to near, split into back (cos >= 0) and front (cos < 0)."""
    faces = np.asarray(list(faces), dtype=int)
    order = faces[mesh.far_to_near(centroids[faces].reshape(-1, 3), eye)]
    return order[cos[order] >= 0.0], order[cos[order] < 0.0]
