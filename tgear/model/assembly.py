"""The linear structure of the transmission: two Timoshenko shafts with their
gear bodies, couplings, thrust springs and lumped inertias (docs/architecture.md §3, §6).

Global DOFs: the pinion shaft's nodes first, then the gear shaft's, 6 per node
(``u_x, u_y, u_z, θ_x, θ_y, θ_z``). The pinion axis passes through O1 = (0, 0),
the gear axis through O2 = (a, 0) with a the centre distance; z runs along both.

``Model`` is plain data (sparse matrices, node coordinates, DOF maps) built by
:func:`build_model` from a :class:`~tgear.config.Config`; solvers consume it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from tgear.blas import one_blas_thread
from tgear.elements.bearing import ShortBearing
from tgear.config import Config
from tgear.elements.geometry import GearPair
from tgear.elements.shaft import DOF_NAMES, Disk, Material, Section, Shaft, Spring, TimoshenkoElement, mesh_nodes

__all__ = ["Model", "build_model", "build_shaft", "SHAFTS", "BearingSite"]

SHAFTS = ("pinion_shaft", "gear_shaft")


def _body_span(config: Config, shaft: str) -> tuple[float, float]:
    s, g = config.shaft(shaft), config.gear
    width = g.face_width_pinion if shaft == "pinion_shaft" else g.face_width_gear
    if g.arrangement == "double_helical":
        width = width + g.double_helical_gap
    return s.body_center - width / 2, s.body_center + width / 2


def _body_mass(config: Config, shaft: str, pair: GearPair) -> tuple[float, float, float]:
    """Body mass beyond the shaft section and its radii (m, r_outer, r_inner).

    Default: a solid annulus from the shaft's outer diameter to the pitch circle
    over the body width (the teeth count as half material: the pitch circle).
    """
    s = config.shaft(shaft)
    r_pitch = pair.pitch_radius1 if shaft == "pinion_shaft" else pair.pitch_radius2
    r_in = s.outer_diameter / 2
    lo, hi = _body_span(config, shaft)
    mass = s.body_mass
    if mass is None:
        mass = config.material.density * np.pi * (r_pitch ** 2 - r_in ** 2) * (hi - lo)
    return mass, r_pitch, r_in


def build_shaft(config: Config, shaft: str, pair: GearPair, with_bodies: bool = True,
                with_springs: bool = True) -> Shaft:
    """One shaft from the config: nodes forced at bearings, couplings and the
    gear-body nodes, elements no longer than ``element_length``; the body
    segments get the body section for stiffness and the shaft section for mass,
    the rest of the body mass is lumped at the body nodes (counted once)."""
    s, c = config.shaft(shaft), config.couplings
    side = "pinion" if shaft == "pinion_shaft" else "gear"
    lo, hi = _body_span(config, shaft)
    body_z = np.linspace(lo, hi, s.body_elements + 1)
    bearings = [b.position for b in config.bearings if b.shaft == side]
    coupling = (c.motor_position if side == "pinion" else
                (c.brake_position if c.brake_position is not None else s.length))
    z = mesh_nodes(s.length, np.concatenate([body_z, bearings, [coupling]]), s.element_length)
    mat = _material(config)
    shaft_sec = Section(s.outer_diameter, s.inner_diameter)
    body_d = s.body_outer_diameter
    if body_d is None:
        body_d = 2 * (pair.root_radius1 if side == "pinion" else pair.root_radius2)
    body_sec = Section(body_d, s.inner_diameter)
    elements = []
    for a, b in zip(z[:-1], z[1:]):
        in_body = with_bodies and lo - 1e-12 <= 0.5 * (a + b) <= hi + 1e-12
        elements.append(TimoshenkoElement(b - a, body_sec if in_body else shaft_sec, mat,
                                          mass_section=shaft_sec, shear=s.shear_deformation))
    body_nodes = tuple(int(np.argmin(np.abs(z - zb))) for zb in body_z)
    disks = []
    if with_bodies:
        mass, ro, ri = _body_mass(config, shaft, pair)
        w = np.ones(len(body_nodes))
        w[[0, -1]] = 0.5
        w /= w.sum()
        for node, wi in zip(body_nodes, w):
            m = mass * wi
            disks.append(Disk(node, m, m * (ro ** 2 + ri ** 2) / 2, m * (ro ** 2 + ri ** 2) / 4))
    inertia = c.motor_inertia if side == "pinion" else c.brake_inertia
    cnode = int(np.argmin(np.abs(z - coupling)))
    if inertia > 0:
        disks.append(Disk(cnode, 0.0, inertia, 0.0))
    springs = []
    if with_springs:
        kr = c.motor_radial_stiffness if side == "pinion" else c.brake_radial_stiffness
        name = "motor coupling" if side == "pinion" else "brake coupling"
        springs += [Spring(cnode, 0, kr, name), Spring(cnode, 1, kr, name)]
        tnode = int(np.argmin(np.abs(z - min(bearings))))
        springs.append(Spring(tnode, 2, c.thrust_stiffness, "thrust bearing"))
    spin = 1.0 if side == "pinion" else -pair.z1 / pair.z2
    axis = (0.0, 0.0) if side == "pinion" else (pair.center_distance, 0.0)
    return Shaft(shaft, z, tuple(elements), tuple(disks), tuple(springs), spin, axis, body_nodes)


def _material(config: Config) -> Material:
    m = config.material
    return Material(m.youngs_modulus, m.poisson_ratio, m.density)


@dataclass(frozen=True)
class BearingSite:
    """A journal bearing at a shaft node: its model, the global DOFs of the
    journal (u_x, u_y, θ_x, θ_y) and the journal speed per unit pinion speed
    (+1 on the pinion shaft, −Z1/Z2 on the gear shaft: the gear turns about −z)."""

    name: str
    bearing: ShortBearing
    shaft: str
    position: float
    dofs: np.ndarray
    spin: float
    tilt: bool = False


@dataclass(frozen=True)
class Model:
    """The assembled linear structure (and, later, mesh and bearings) of one config.

    Attributes
    ----------
    M, K, G : scipy.sparse.csr_matrix (n_dof, n_dof)
        mass; stiffness of shafts and couplings/thrust springs (K_S + K_C);
        gyroscopic matrix per unit pinion speed (Ω1 · G, gear spin included).
    shafts : dict name -> Shaft;  offsets : dict name -> first global DOF.
    """

    config: Config
    gear_pair: GearPair
    shafts: dict
    offsets: dict
    M: sp.csr_matrix = field(repr=False)
    K: sp.csr_matrix = field(repr=False)
    G: sp.csr_matrix = field(repr=False)
    bearings: tuple = ()
    mesh: object = field(default=None, repr=False)

    @cached_property
    def reductions(self) -> dict:
        """Craig–Bampton bases already built for this model, with the structure's
        matrices on them (:class:`tgear.dynamics.setup.ReducedStructure`), by the
        matrices, load pattern, retained DOFs and cutoff they came from
        (:func:`tgear.dynamics.setup.reduce_structure`: with nonlinear mesh and bearings the
        structure, and so its basis, is the same at every speed)."""
        return {}

    @cached_property
    def K_dense(self) -> np.ndarray:
        """K_S + K_C as a dense array (the static Newton works dense: n ≈ 400)."""
        return self.K.toarray()

    @cached_property
    def K_abs(self) -> np.ndarray:
        """|K_S + K_C| entry by entry (dense): the static Newton's round-off floor."""
        return np.abs(self.K_dense)

    @property
    def bearing_dofs(self) -> np.ndarray:
        """(n_bearings, 2) global u_x, u_y DOFs of the journals (tilts: ``site.dofs``)."""
        return np.array([b.dofs[:2] for b in self.bearings], dtype=int)

    @property
    def nonlinear_dofs(self) -> np.ndarray:
        """Sorted global DOFs where nonlinear forces act: mesh body nodes and journals."""
        parts = [self.mesh.dofs] if self.mesh is not None else []
        parts += [b.dofs if b.tilt else b.dofs[:2] for b in self.bearings]
        return np.unique(np.concatenate(parts)).astype(int)

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    def dof(self, shaft: str, z: float, name: str) -> int:
        """Global index of DOF ``name`` (one of DOF_NAMES) at the node at z (m)."""
        sh = self._shaft(shaft)
        if name not in DOF_NAMES:
            raise ValueError(f"dof name {name!r}: allowed {', '.join(DOF_NAMES)}")
        return self.offsets[sh.name] + 6 * sh.node_at(z) + DOF_NAMES.index(name)

    def node_coordinates(self, shaft: str) -> np.ndarray:
        """(n_nodes, 3) coordinates of the shaft's nodes in the global frame (m)."""
        sh = self._shaft(shaft)
        return np.column_stack([np.full(sh.n_nodes, sh.axis[0]), np.full(sh.n_nodes, sh.axis[1]),
                                sh.z])

    def _shaft_key(self, shaft: str) -> str:
        """The key in ``shafts`` of 'pinion'/'pinion_shaft', 'gear'/'gear_shaft'."""
        key = shaft if shaft.endswith("_shaft") else shaft + "_shaft"
        if key not in self.shafts:
            raise ValueError(f"shaft {shaft!r}: allowed 'pinion_shaft', 'gear_shaft'")
        return key

    def _shaft(self, shaft: str) -> Shaft:
        return self.shafts[self._shaft_key(shaft)]

    def body_mass(self, shaft: str) -> float:
        """Mass of the gear body of a shaft: the lumped body plus the shaft
        segments across its face (kg) — the mass that carries the imbalance."""
        return self._body_masses[self._shaft_key(shaft)]

    @cached_property
    def _body_masses(self) -> dict:
        """:meth:`body_mass` of each shaft, computed once (from the element mass
        matrices; read by every dynamic set-up's imbalance)."""
        return {k: self._body_mass(k) for k in self.shafts}

    def _body_mass(self, shaft: str) -> float:
        sh = self.shafts[shaft]
        lumped = sum(d.mass for d in sh.disks if d.node in sh.body_nodes)
        lo, hi = sh.z[sh.body_nodes[0]], sh.z[sh.body_nodes[-1]]
        segs = sum(el.M()[np.ix_([0, 6], [0, 6])].sum() for a, el in zip(sh.z[:-1], sh.elements)
                   if lo - 1e-12 <= a < hi - 1e-12)
        return float(lumped + segs)

    @property
    def masses(self) -> dict:
        """Total mass (kg) of each shaft with its gear body."""
        return {k: s.mass for k, s in self.shafts.items()}

    def imbalance_mass(self, shaft: str) -> float:
        """The mass m whose centre the imbalance eccentricity e offsets (kg):
        :meth:`body_mass` or, with ``operating.imbalance_mass = "rotor"``, the
        whole rotating assembly (shaft plus body, :attr:`masses`)."""
        key = self._shaft_key(shaft)
        if self.config.operating.imbalance_mass == "rotor":
            return float(self.masses[key])
        return self.body_mass(key)

    def shaft_frequencies(self, shaft: str, bearing_stiffness: float | None = None,
                          with_bodies: bool = True) -> np.ndarray:
        """Natural frequencies (Hz, sorted, all modes) of one shaft alone.

        The shaft sits on isotropic radial springs of ``bearing_stiffness`` N/m
        (u_x and u_y) at its bearing positions (None: free-free); couplings and
        thrust springs are left out; ``with_bodies=False`` drops the gear-body
        segments and lumped body masses.
        """
        sh = build_shaft(self.config, self._shaft(shaft).name, self.gear_pair,
                         with_bodies=with_bodies, with_springs=False)
        K = sh.K().toarray()
        if bearing_stiffness is not None:
            side = "pinion" if sh.name == "pinion_shaft" else "gear"
            for b in self.config.bearings:
                if b.shaft == side:
                    n = sh.node_at(b.position)
                    K[6 * n, 6 * n] += bearing_stiffness
                    K[6 * n + 1, 6 * n + 1] += bearing_stiffness
        return natural_frequencies(K, sh.M().toarray())


def natural_frequencies(K: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Undamped natural frequencies (Hz) of K x = ω² M x (generalised symmetric eigenproblem)."""
    w2 = sla.eigh(K, M, eigvals_only=True)
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)


def _block_diag(mats):
    return sp.block_diag(mats, format="csr")


@one_blas_thread()
def build_model(config: Config) -> Model:
    """Assemble the linear structure of ``config`` (see :class:`Model`)."""
    pair = GearPair.from_config(config.gear)
    shafts = {name: build_shaft(config, name, pair) for name in SHAFTS}
    offsets, n = {}, 0
    for name in SHAFTS:
        offsets[name] = n
        n += shafts[name].n_dof
    M = _block_diag([shafts[s].M() for s in SHAFTS])
    K = _block_diag([shafts[s].K() for s in SHAFTS])
    G = _block_diag([shafts[s].spin * shafts[s].G() for s in SHAFTS])
    sites = tuple(_bearing_site(b, shafts, offsets) for b in config.bearings)
    from tgear.elements.mesh import build_mesh

    mesh = build_mesh(config, pair, shafts, offsets)
    return Model(config, pair, shafts, offsets, M, K, G, sites, mesh)


def _bearing_site(section, shafts, offsets) -> BearingSite:
    name = section.shaft + "_shaft"
    sh = shafts[name]
    node = offsets[name] + 6 * sh.node_at(section.position)
    if section.model == "finite":
        from tgear.elements.finite_bearing import FiniteBearing
        bearing = FiniteBearing.from_config(section)
    else:
        bearing = ShortBearing.from_config(section)
    return BearingSite(section.name, bearing, name, section.position,
                       node + np.array([0, 1, 3, 4]), sh.spin, bool(section.tilt))
