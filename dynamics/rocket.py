"""The rocket as plain, frozen data: geometry, mass, motor and aerodynamic options.

Stations (``x``) are metres from the nose tip, positive aft. Every length is SI.
These types are built and validated by ``hil.config``; ``dynamics`` only reads them.

Equation and errata numbers: docs/equations.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

NOSE_SHAPES = ("cone", "ogive", "vonkarman", "haack", "parabolic", "power", "elliptical")
FIN_PROFILES = ("square", "rounded", "airfoil")
FIN_CONTROLS = ("fixed", "all-moving", "flap")

Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class BodySection:
    """One axisymmetric body component between stations ``x_fore`` and ``x_fore + length``.

    ``kind`` is ``nose``, ``tube`` or ``transition``. ``shape`` is the generator: one of
    ``NOSE_SHAPES`` for a nose; tubes and transitions are ``cone`` (straight). ``param``
    is the shape parameter: the exponent n for ``power``, K' for ``parabolic`` (1 = full
    parabola), C for ``haack`` (1/3 LV-Haack; ``vonkarman`` is C = 0).
    """

    kind: str
    shape: str
    x_fore: float
    length: float
    d_fore: float
    d_aft: float
    param: float = 0.0

    @property
    def x_aft(self) -> float:
        """Station of the section's aft end from the nose tip, m."""
        return self.x_fore + self.length


@dataclass(frozen=True)
class FinSet:
    """A set of ``count`` identical trapezoidal fins equally spaced in roll.

    ``span`` is the exposed semi-span (body surface to tip); ``sweep_length`` the axial
    distance from root leading edge to tip leading edge; ``position`` the station of the
    root leading edge; ``body_radius`` the body radius r_t at the fin (set by the loader
    from the body profile). Fin k (0-based) sits at azimuth
    ``roll_offset_deg + 360 k / count``, measured from body +y toward body +z (FRD).
    """

    name: str
    count: int
    root_chord: float
    tip_chord: float
    span: float
    sweep_length: float
    thickness: float
    position: float
    body_radius: float
    profile: str = "square"
    roll_offset_deg: float = 0.0
    cant_deg: float = 0.0
    dihedral_deg: float = 0.0
    control: str = "fixed"
    flap_chord_ratio: float = 0.25
    hinge: float = 0.5
    max_deflection_deg: float = 15.0

    @property
    def area(self) -> float:
        """Planform area of one fin, eq (31)."""
        return 0.5 * self.span * (self.root_chord + self.tip_chord)

    @property
    def x_trailing_root(self) -> float:
        """Station of the root chord's trailing edge, m."""
        return self.position + self.root_chord

    @property
    def movable(self) -> bool:
        """Whether the set is a control surface (not fixed)."""
        return self.control != "fixed"


@dataclass(frozen=True)
class AeroOptions:
    """Choices in the aerodynamic model (see the README for each)."""

    drag: str = "buildup"  # "buildup" | "table"
    cd_table: tuple[tuple[float, float], ...] = ()
    roughness: float = 60e-6
    fin_slope: str = "diederich"  # "diederich" (errata 7a) | "global-beta" (text eq 32)
    roll_damping_slope: str = "finite-span"  # "finite-span" (text) | "2d" (OpenRocket)
    body_pitch_damping: float = 0.0  # K_q of eq (67); 0 leaves the body term out
    vortex_lift: float = 0.0  # K_v of eq (107); 0 leaves vortex lift out
    mach_lo: float = 0.9  # transonic blend, errata 10
    mach_hi: float = 1.5
    fin_stall_deg: float = 20.0  # local fin incidence where the fin-stall saturation bites
    drag_scale: float = 1.0  # multiplies C_D0 (buildup or table), e.g. for dispersions


@dataclass(frozen=True)
class LaunchLug:
    """``count`` launch lugs side by side: short tubes on the body surface, fore end at
    station ``position``. ``inner_diameter`` 0 is a solid rail guide. Drag only (no normal
    force, as in OpenRocket); see ``dynamics.aero.drag``."""

    name: str
    length: float
    outer_diameter: float
    inner_diameter: float
    position: float
    count: int = 1

    @property
    def frontal_area(self) -> float:
        """Annulus the lug's wall shows to the flow, one lug, m^2."""
        import math

        return math.pi / 4.0 * (self.outer_diameter**2 - self.inner_diameter**2)


@dataclass(frozen=True)
class RailButtons:
    """Identical rail buttons at ``stations`` (m from the nose tip): a flange of
    ``outer_diameter`` on a web of ``inner_diameter``, standing ``height`` off the body,
    the web (the notch the rail runs in) ``inner_height`` of it. Drag only."""

    stations: tuple[float, ...]
    outer_diameter: float
    inner_diameter: float
    height: float
    inner_height: float

    @property
    def frontal_area(self) -> float:
        """Side profile of one button: its height times the flange diameter, less the
        notch beside the web, m^2."""
        return (
            self.height * self.outer_diameter
            - (self.outer_diameter - self.inner_diameter) * self.inner_height
        )


@dataclass(frozen=True)
class Airframe:
    """The outer shape: reference diameter, body sections (nose first), fin sets, and the
    protuberances that add drag only (launch lugs, rail buttons)."""

    name: str
    diameter: float
    body: tuple[BodySection, ...]
    fins: tuple[FinSet, ...]
    aero: AeroOptions = field(default_factory=AeroOptions)
    lugs: tuple[LaunchLug, ...] = ()
    rail_buttons: RailButtons | None = None

    @property
    def length(self) -> float:
        """Body length, nose tip to the aft end, m."""
        return self.body[-1].x_aft

    @property
    def reference_area(self) -> float:
        """S = pi d^2 / 4, eq (4)."""
        import math

        return math.pi * self.diameter**2 / 4.0


@dataclass(frozen=True)
class StructureMass:
    """Structure without the motor: mass, CG station, inertia tensor about that CG (body axes)."""

    mass: float
    cg: float
    inertia: Matrix3


@dataclass(frozen=True)
class MotorSpec:
    """A solid motor: thrust curve points (t s, F N), masses, placement.

    ``position`` is the motor centre station; the grain is a hollow cylinder of
    ``diameter`` and ``length`` burning from the inside out (see ``dynamics.motor``).
    """

    name: str
    thrust: tuple[tuple[float, float], ...]
    propellant_mass: float
    dry_mass: float
    position: float
    length: float
    diameter: float
    nozzle_position: float
    ignition_delay: float = 0.0


@dataclass(frozen=True)
class MotorCluster:
    """``count`` identical motors ``motor`` (stations in the stack's), their centres on a
    circle of ``radial_position`` m about the body axis, motor k (0-based) at azimuth
    ``roll_offset_deg + 360 k / count`` from body +y toward +z (as fins). ``cant_deg``
    tilts each thrust line in its radial plane, positive toward the axis ahead of the
    nozzle (the nozzle points outward). ``failed``: motors that do not light (their
    propellant stays; thrust misalignment from the asymmetry)."""

    motor: MotorSpec
    count: int = 1
    radial_position: float = 0.0
    roll_offset_deg: float = 0.0
    cant_deg: float = 0.0
    failed: tuple[int, ...] = ()


@dataclass(frozen=True)
class Stage:
    """One stage of a stack (stations in the stack's, from the nose tip): its body
    sections, fins, structure, motor clusters and chutes. ``separation_delay`` s after
    its burnout it separates from the stage above, with ``separation_impulse`` N s
    pushing the two apart along the axis; ``ignition_delay`` s after the stage below
    has separated its own motors light (the bottom stage lights at 0)."""

    name: str
    body: tuple[BodySection, ...]
    fins: tuple[FinSet, ...]
    structure: StructureMass
    motors: tuple[MotorCluster, ...]
    recovery: object = None  # dynamics.recovery.Recovery (None: no chutes)
    separation_delay: float = 0.0
    separation_impulse: float = 0.0
    ignition_delay: float = 0.0

    @property
    def x_fore(self) -> float:
        """Station of the stage's fore end in the stack, m."""
        return self.body[0].x_fore

    @property
    def x_aft(self) -> float:
        """Station of the stage's aft end in the stack, m."""
        return self.body[-1].x_aft
