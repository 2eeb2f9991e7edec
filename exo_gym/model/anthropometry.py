"""Segment masses, lengths and inertias of the wearer plus exoskeleton.

Human segments follow Winter's table 4.1 (Biomechanics and Motor Control of Human
Movement, 4th ed., 2009): fractions of body mass and height, CoM from the proximal
joint, radius of gyration about the CoM. Exoskeleton link masses and the few
geometric quantities that Winter does not give are marked *assumed* and exposed as
parameters.

All lengths in metres, masses in kilograms, inertias in kg m^2 (about the segment's
CoM, about the sagittal axis y). A segment's geometry is given along its own long
axis: ``com_from_proximal_m`` is the distance from the proximal joint to the CoM.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

SEGMENTS: tuple[str, ...] = (
    "pelvis",
    "trunk",
    "thigh_r",
    "shank_r",
    "foot_r",
    "thigh_l",
    "shank_l",
    "foot_l",
)
"""Body names of the model (MuJoCo bodies carry these names)."""


SUBJECT_MASS_KG: tuple[float, float] = (30.0, 150.0)
"""Allowed wearer body mass (kg)."""
SUBJECT_HEIGHT_M: tuple[float, float] = (1.2, 2.1)
"""Allowed wearer standing height (m)."""


@dataclass(frozen=True)
class Subject:
    """The wearer.

    Parameters
    ----------
    mass_kg : float
        Body mass (kg), allowed 30-150.
    height_m : float
        Standing height (m), allowed 1.2-2.1.
    """

    mass_kg: float = 75.0
    height_m: float = 1.75

    def __post_init__(self) -> None:
        (m_lo, m_hi), (h_lo, h_hi) = SUBJECT_MASS_KG, SUBJECT_HEIGHT_M
        if not m_lo <= float(self.mass_kg) <= m_hi:
            raise ValueError(f"subject.mass_kg must be in [{m_lo:g}, {m_hi:g}] kg, "
                             f"got {self.mass_kg}")
        if not h_lo <= float(self.height_m) <= h_hi:
            raise ValueError(f"subject.height_m must be in [{h_lo:g}, {h_hi:g}] m, "
                             f"got {self.height_m}")


@dataclass(frozen=True)
class ExoHardware:
    """Exoskeleton link masses (kg, *assumed*) added to the human segments.

    The frame of each link is modelled as a uniform rod along the segment with its
    CoM at mid-length. About 23 kg in total with the defaults, the order of a
    3-DOF-per-leg exoskeleton.
    """

    pelvis_kg: float = 6.0
    trunk_kg: float = 4.0
    thigh_kg: float = 3.0
    shank_kg: float = 2.5
    foot_kg: float = 1.0

    def __post_init__(self) -> None:
        for name in ("pelvis_kg", "trunk_kg", "thigh_kg", "shank_kg", "foot_kg"):
            v = float(getattr(self, name))
            if not 0.0 <= v <= 30.0:
                raise ValueError(f"exo.{name} must be in [0, 30] kg, got {v}")

    @property
    def total_kg(self) -> float:
        """Total exoskeleton mass (kg)."""
        return self.pelvis_kg + self.trunk_kg + 2 * (self.thigh_kg + self.shank_kg + self.foot_kg)


@dataclass(frozen=True)
class Geometry:
    """Fractions of height not in Winter's table (*assumed*).

    Parameters
    ----------
    waist_above_hip : float
        Waist (lumbosacral) joint height above the hip joints, fraction of height.
    pelvis_com_above_hip : float
        Pelvis CoM height above the hip joints, fraction of height.
    heel_behind_ankle : float
        Heel distance behind the ankle, fraction of foot length.
    foot_width_m : float
        Sole width (m), for drawing only: the model is planar.
    """

    waist_above_hip: float = 0.05
    pelvis_com_above_hip: float = 0.03
    heel_behind_ankle: float = 0.25
    foot_width_m: float = 0.09


@dataclass(frozen=True)
class Segment:
    """One rigid body of the planar model.

    Attributes
    ----------
    name : str
        Body name.
    mass_kg : float
        Mass (kg).
    length_m : float
        Distance from the proximal to the distal joint (m); for the foot, the sole
        length; for trunk and pelvis, the height used for drawing.
    com_from_proximal_m : float
        CoM distance from the proximal joint along the segment (m). For the foot it is
        the forward offset of the CoM from the ankle.
    inertia_kgm2 : float
        Moment of inertia about the CoM, sagittal axis (kg m^2).
    """

    name: str
    mass_kg: float
    length_m: float
    com_from_proximal_m: float
    inertia_kgm2: float


@dataclass(frozen=True)
class BodyModel:
    """Everything the MJCF builder needs: segments and foot geometry.

    Attributes
    ----------
    segments : dict of str to Segment
        Keyed by :data:`SEGMENTS`.
    thigh_m, shank_m : float
        Hip-knee and knee-ankle distances (m).
    ankle_height_m : float
        Ankle joint height above the sole (m).
    heel_m, toe_m : float
        Heel (behind, positive number) and toe (ahead) distances from the ankle's
        ground projection (m).
    waist_above_hip_m : float
        Waist joint height above the hips (m) in the standing posture.
    """

    segments: dict[str, Segment]
    thigh_m: float
    shank_m: float
    ankle_height_m: float
    heel_m: float
    toe_m: float
    waist_above_hip_m: float
    foot_width_m: float = 0.09
    subject: Subject = field(default_factory=Subject)

    @property
    def total_mass_kg(self) -> float:
        """Mass of wearer plus exoskeleton (kg)."""
        return float(sum(s.mass_kg for s in self.segments.values()))

    def scaled(self, name: str, *, mass: float = 1.0, inertia: float = 1.0,
               com: float = 1.0) -> BodyModel:
        """Copy with one segment's mass, inertia and CoM distance multiplied.

        Parameters
        ----------
        name : str
            Segment name.
        mass, inertia, com : float
            Multipliers (dimensionless, > 0).

        Returns
        -------
        BodyModel
            The modified copy; ``self`` is unchanged.
        """
        seg = self.segments[name]
        new = replace(seg, mass_kg=seg.mass_kg * mass, inertia_kgm2=seg.inertia_kgm2 * inertia,
                      com_from_proximal_m=seg.com_from_proximal_m * com)
        segs = dict(self.segments)
        segs[name] = new
        return replace(self, segments=segs)


def _combine(m_h: float, c_h: float, i_h: float, m_e: float, c_e: float,
             i_e: float) -> tuple[float, float, float]:
    """Lump two bodies on one axis into one: mass, CoM, inertia about the new CoM."""
    m = m_h + m_e
    if m <= 0:
        return 0.0, 0.0, 0.0
    c = (m_h * c_h + m_e * c_e) / m
    i = i_h + m_h * (c_h - c) ** 2 + i_e + m_e * (c_e - c) ** 2
    return m, c, i


def body_model(subject: Subject | None = None, exo: ExoHardware | None = None,
               geometry: Geometry | None = None) -> BodyModel:
    """Segment parameters of wearer plus exoskeleton.

    Parameters
    ----------
    subject : Subject, optional
        Wearer (default 75 kg, 1.75 m).
    exo : ExoHardware, optional
        Exoskeleton link masses.
    geometry : Geometry, optional
        The assumed fractions.

    Returns
    -------
    BodyModel
        Masses (kg), lengths (m), CoMs (m) and inertias (kg m^2) per segment.
    """
    subject = subject or Subject()
    exo = exo or ExoHardware()
    geometry = geometry or Geometry()
    M, H = float(subject.mass_kg), float(subject.height_m)

    segs: dict[str, Segment] = {}
    # Legs (Winter): thigh 0.100 M, 0.245 H, CoM 0.433, rg 0.323;
    # shank 0.0465 M, 0.246 H, CoM 0.433, rg 0.302; foot 0.0145 M, rg 0.475 (of length).
    for side in ("r", "l"):
        for name, mf, lf, cf, rg, exo_kg in (
            ("thigh", 0.100, 0.245, 0.433, 0.323, exo.thigh_kg),
            ("shank", 0.0465, 0.246, 0.433, 0.302, exo.shank_kg),
        ):
            L = lf * H
            m_h, c_h, i_h = mf * M, cf * L, mf * M * (rg * L) ** 2
            m, c, i = _combine(m_h, c_h, i_h, exo_kg, 0.5 * L, exo_kg * L**2 / 12.0)
            segs[f"{name}_{side}"] = Segment(f"{name}_{side}", m, L, c, i)
        foot_len = 0.152 * H
        heel = geometry.heel_behind_ankle * foot_len
        # Foot CoM at mid-sole (Winter: 0.50 of the heel-toe length).
        c_h = 0.5 * foot_len - heel
        m_h = 0.0145 * M
        i_h = m_h * (0.475 * foot_len) ** 2
        m, c, i = _combine(m_h, c_h, i_h, exo.foot_kg, c_h, exo.foot_kg * foot_len**2 / 12.0)
        segs[f"foot_{side}"] = Segment(f"foot_{side}", m, foot_len, c, i)

    # HAT (Winter 0.678 M, 0.288 H hip-to-shoulder, CoM 0.626 from the hip, rg 0.496),
    # split into pelvis (0.142 M) and trunk so that the HAT CoM stays where Winter puts it.
    hat_len = 0.288 * H
    hat_m = 0.678 * M
    hat_com = 0.626 * hat_len
    pelvis_m = 0.142 * M
    pelvis_com = geometry.pelvis_com_above_hip * H
    waist = geometry.waist_above_hip * H
    trunk_m = hat_m - pelvis_m
    trunk_com_from_hip = (hat_m * hat_com - pelvis_m * pelvis_com) / trunk_m
    hat_i = hat_m * (0.496 * hat_len) ** 2
    # Pelvis: a compact body (rg 0.3 of its height, assumed); the trunk gets the rest of
    # the HAT inertia about the HAT CoM, moved to the trunk CoM (parallel axes).
    pelvis_i = pelvis_m * (0.3 * 2 * waist) ** 2
    trunk_i = (hat_i - pelvis_i - pelvis_m * (pelvis_com - hat_com) ** 2
               - trunk_m * (trunk_com_from_hip - hat_com) ** 2)
    trunk_i = max(trunk_i, 0.02 * trunk_m * hat_len**2)
    m, c, i = _combine(pelvis_m, pelvis_com, pelvis_i, exo.pelvis_kg, 0.0,
                       exo.pelvis_kg * (2 * waist) ** 2 / 12.0)
    segs["pelvis"] = Segment("pelvis", m, 2 * waist, c, i)
    trunk_len = hat_len - waist
    m, c, i = _combine(trunk_m, trunk_com_from_hip - waist, trunk_i, exo.trunk_kg,
                       0.5 * trunk_len, exo.trunk_kg * trunk_len**2 / 12.0)
    segs["trunk"] = Segment("trunk", m, trunk_len, c, i)

    foot_len = 0.152 * H
    heel = geometry.heel_behind_ankle * foot_len
    return BodyModel(
        segments=segs,
        thigh_m=0.245 * H,
        shank_m=0.246 * H,
        ankle_height_m=0.039 * H,
        heel_m=heel,
        toe_m=foot_len - heel,
        waist_above_hip_m=waist,
        foot_width_m=geometry.foot_width_m,
        subject=subject,
    )
