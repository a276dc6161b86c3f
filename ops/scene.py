"""Scene geometry for the FMCW simulator: objects, materials, scattering and occlusion.

A :class:`Scene` is a tuple of objects in the global 2-D frame (SPEC section 1):

* :class:`PointObject` - humans, metal cylinders, trashcans, chairs, pillars,
  bottles...: a circle of radius ``radius`` that scatters from its *glint
  point* (the point of the circumference whose normal bisects the incoming and
  outgoing directions) and occludes every leg that crosses it.
* :class:`Polyline` - boards (``plane``), walls, staircase outlines, curved
  sheets, car bodies: vertices joined by straight segments, cut into facets of
  at most ``facet_length_m``.  Each facet scatters with a coherent physical
  optics term (a specular lobe around the mirror direction) and an incoherent
  diffuse term; each segment occludes the legs that cross it (opaque, or a
  dielectric slab when ``thickness_m`` is set and the material has ``eps_r``).

:func:`build_arrays` turns a scene into flat numpy arrays (:class:`SceneArrays`)
that :func:`scatter` and :func:`leg_transmission` evaluate vectorised over many
legs.  Everything here is geometry and materials; the signal model lives in
:mod:`radarflow.ops.fmcw_sim`.

Scattering amplitude
--------------------
A scatterer has an amplitude reflectivity ``rho`` in metres, ``rho = sqrt(sigma
/ (4 pi))`` for a bistatic radar cross-section ``sigma``, so that a path
``TX -> s1 -> ... -> sk -> RX`` has amplitude ``(lambda / 4 pi) prod(rho_i) /
prod(d_legs)`` (radar equation per leg; the direct path is Friis,
``(lambda / 4 pi) / d``).

Facet of length ``l``, height ``h`` and unit tangent ``t`` (physical optics):
``rho_po = Gamma * (l h_eff / lambda) * sinc((u_i + u_o) . t  l / lambda) * (cos_i + cos_o) / 2``
with ``u_i``, ``u_o`` the unit vectors from the facet to the source and to the
destination, ``cos = n . u`` and ``h_eff = min(h, sqrt(lambda d_i d_o / (d_i +
d_o)))`` (the first Fresnel zone in elevation: a 2-D scene has no elevation
integral, and a plate taller than its Fresnel zone adds nothing coherent in
the near field).  Summing facets coherently with exact path lengths gives the
plate's specular lobe, its PO edge sidelobes, and image-theory amplitude
``(lambda / 4 pi) / (2 R)`` in front of a large flat wall.  The diffuse term is
``rho_d = D sqrt(l h) sqrt(cos_i cos_o) exp(j psi)`` with a frozen random phase
``psi`` per facet (a rough surface drawn once per seed).  A facet reflects
only when source and destination lie on the same side of it.

Circle of radius ``a`` (glint, the 2-D cylinder RCS ``sigma = 2 pi a h^2 cos(beta/2) / lambda``):
``rho_g = Gamma * h_eff * sqrt(a cos(beta / 2) / (2 lambda))`` plus a diffuse
``D sqrt(a h) exp(j psi)``, ``beta`` the bistatic angle.

Notes
-----
Interpretations, all estimates written down because the papers give none:
the material table :data:`MATERIALS` (normal-incidence amplitude reflection
``Gamma``, diffuse coefficient ``D``; Hydra section 5.4 observes plywood and
humans diffuse, whiteboards specular with metallic edges; MULDAR section 3.1
observes drywall/concrete specular), default radii and heights per kind
(:data:`KIND_DEFAULTS`), and the constant phase of the PO term (dropped).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np

DEFAULT_FACET_M = 0.02


@dataclass(frozen=True)
class Material:
    """Scattering and transmission properties at 77 GHz (estimates, see module Notes).

    Attributes
    ----------
    reflection : float
        Normal-incidence amplitude reflection coefficient ``Gamma`` (0..1).
    diffuse : float
        Diffuse amplitude coefficient ``D`` (dimensionless; ``4 pi D^2`` is the
        backscatter coefficient sigma0 at normal incidence, m^2/m^2).
    eps_r : float or None
        Relative permittivity for slab transmission (walls with a thickness).
    loss_db_per_m : float
        One-way attenuation inside the slab, dB/m.
    """

    name: str
    reflection: float
    diffuse: float
    eps_r: float | None = None
    loss_db_per_m: float = 0.0


MATERIALS: dict[str, Material] = {
    m.name: m
    for m in (
        Material("metal", 1.00, 0.010),
        Material("whiteboard", 0.90, 0.020),
        Material("plastic", 0.25, 0.030, 2.5, 20.0),
        Material("wood", 0.35, 0.090, 2.0, 150.0),
        Material("plywood", 0.12, 0.120, 2.0, 150.0),  # rough: Hydra Fig. 16(b) sees it diffuse
        Material("fabric", 0.12, 0.060, 1.5, 30.0),
        Material("drywall", 0.40, 0.040, 2.8, 60.0),
        Material("brick", 0.40, 0.080, 4.0, 250.0),
        Material("concrete", 0.45, 0.070, 5.5, 400.0),
        Material("glass", 0.45, 0.005, 6.0, 100.0),
        Material("human", 0.55, 0.200),
        Material("cardboard", 0.10, 0.050, 1.8, 20.0),
    )
}

KIND_DEFAULTS: dict[str, tuple[str, float, float]] = {
    # kind: (material, radius m, height m) -- estimates
    "human": ("human", 0.15, 1.7),
    "cylinder": ("metal", 0.05, 0.6),
    "trashcan": ("metal", 0.15, 0.6),
    "chair": ("plastic", 0.22, 0.8),
    "pillar": ("brick", 0.20, 2.5),
    "circle": ("metal", 0.10, 0.6),
    "bottle": ("plastic", 0.04, 0.25),
    "tripod": ("metal", 0.02, 1.2),
}


def material(name: str) -> Material:
    """Look a material up by name; raises ``KeyError`` listing the valid ones."""
    try:
        return MATERIALS[name]
    except KeyError:
        raise KeyError(f"unknown material {name!r}; valid: {', '.join(sorted(MATERIALS))}") from None


@dataclass(frozen=True)
class PointObject:
    """A compact object: circle of ``radius`` scattering from its glint point."""

    id: str
    kind: str
    x: float
    y: float
    material: str | None = None
    radius: float | None = None
    height: float | None = None
    role: str = "target"
    truth_kind: str | None = None  # kind written to the manifest truth (default: kind)

    def resolved(self) -> tuple[Material, float, float]:
        mat, r, h = KIND_DEFAULTS.get(self.kind, ("metal", 0.1, 0.6))
        return material(self.material or mat), float(self.radius or r), float(self.height or h)


@dataclass(frozen=True)
class Polyline:
    """An extended object: vertices ``points`` (global, m) joined by straight segments."""

    id: str
    kind: str  # plane | polyline | wall
    points: tuple[tuple[float, float], ...]
    material: str = "metal"
    height: float = 0.6
    role: str = "target"
    closed: bool = False
    thickness_m: float = 0.0

    def vertices(self) -> np.ndarray:
        v = np.asarray(self.points, float)
        return np.vstack([v, v[:1]]) if self.closed else v


@dataclass(frozen=True)
class Scene:
    objects: tuple = ()
    facet_length_m: float = DEFAULT_FACET_M

    def __add__(self, other: Scene) -> Scene:
        return Scene(self.objects + other.objects, self.facet_length_m)

    def without(self, *ids: str) -> Scene:
        return Scene(tuple(o for o in self.objects if o.id not in ids), self.facet_length_m)

    def truth(self, beyond_fov: dict[str, bool] | None = None) -> list[dict]:
        """Manifest truth objects (SPEC section 2) for this scene, global frame."""
        out = []
        for o in self.objects:
            if isinstance(o, PointObject):
                mat, r, _ = o.resolved()
                kind = o.truth_kind or o.kind
                d = {"id": o.id, "kind": kind, "x": round(o.x, 4), "y": round(o.y, 4), "material": mat.name, "role": o.role}
                if kind == "circle" or o.radius is not None:
                    d["radius"] = round(r, 4)
            else:
                pts = [[round(float(a), 4), round(float(b), 4)] for a, b in o.vertices()]
                d = {"id": o.id, "kind": o.kind, "points": pts, "material": o.material, "role": o.role}
            if beyond_fov and beyond_fov.get(o.id):
                d["beyond_fov"] = True
            out.append(d)
        return out


# -- constructors ---------------------------------------------------------------------------
def board(id: str, centre: tuple[float, float], length: float, angle_deg: float, material: str = "metal", *,
          height: float = 0.6, role: str = "target", kind: str = "plane") -> Polyline:
    """A flat board of ``length`` centred on ``centre``, direction ``(cos a, sin a)``."""
    a = np.deg2rad(angle_deg)
    d = 0.5 * length * np.array([np.cos(a), np.sin(a)])
    c = np.asarray(centre, float)
    return Polyline(id, kind, (tuple(c - d), tuple(c + d)), material, height, role)


def arc(id: str, apex: tuple[float, float], radius: float, length: float, *, bulge: float = -1.0,
        material: str = "metal", height: float = 0.6, role: str = "target", n: int = 41) -> Polyline:
    """A circular arc of arc length ``length`` through ``apex``, centre at ``apex + (0, -bulge * radius)``.

    ``bulge = -1`` puts the centre above the apex (ends bending to +y, convex
    toward a radar below); ``bulge = +1`` puts it below (ends bending to -y).
    """
    half = 0.5 * length / radius
    th = np.linspace(-half, half, n)
    cx, cy = apex[0], apex[1] - bulge * radius
    pts = np.stack([cx + radius * np.sin(th), cy + bulge * radius * np.cos(th)], -1)
    return Polyline(id, "polyline", tuple(map(tuple, pts)), material, height, role)


def rectangle(id: str, centre: tuple[float, float], size: tuple[float, float], angle_deg: float = 0.0, *,
              material: str = "metal", height: float = 0.6, role: str = "target", corner_m: float = 0.0) -> Polyline:
    """A closed rectangle (optionally with rounded corners of radius ``corner_m``)."""
    w, h = size[0] / 2, size[1] / 2
    if corner_m > 0:
        pts = []
        for cx, cy, a0 in ((w - corner_m, h - corner_m, 0), (-w + corner_m, h - corner_m, 90),
                           (-w + corner_m, -h + corner_m, 180), (w - corner_m, -h + corner_m, 270)):
            for a in np.deg2rad(a0 + np.linspace(0, 90, 5)):
                pts.append((cx + corner_m * np.cos(a), cy + corner_m * np.sin(a)))
        v = np.asarray(pts)
    else:
        v = np.array([[w, h], [-w, h], [-w, -h], [w, -h]])
    a = np.deg2rad(angle_deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    v = v @ rot.T + np.asarray(centre, float)
    return Polyline(id, "polyline", tuple(map(tuple, v)), material, height, role, closed=True)


# -- flat arrays ------------------------------------------------------------------------------
@dataclass
class SceneArrays:
    """Flat arrays of a scene.  Scatterers: facets first, then circles.

    ``pos`` (S, 2) nominal positions (facet centres / circle centres), ``obj``
    (S,) object index, ``seg`` (S,) occluder segment of a facet (-1 for
    circles), ``circ`` (S,) occluder circle of a circle scatterer (-1 for
    facets).  Occluders: segments ``seg_a``, ``seg_b`` (Q, 2) with per-segment
    one-way amplitude ``seg_trans`` (0 = opaque) and slab ``seg_thick``,
    ``seg_eps``; circles ``circ_c`` (K, 2), ``circ_r`` (K,).
    """

    pos: np.ndarray
    is_facet: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    length: np.ndarray
    height: np.ndarray
    radius: np.ndarray
    gamma: np.ndarray
    diffuse: np.ndarray
    psi: np.ndarray
    obj: np.ndarray
    seg: np.ndarray
    circ: np.ndarray
    seg_a: np.ndarray
    seg_b: np.ndarray
    seg_trans: np.ndarray
    seg_thick: np.ndarray
    seg_eps: np.ndarray
    circ_c: np.ndarray
    circ_r: np.ndarray
    object_ids: list[str] = field(default_factory=list)

    @property
    def n(self) -> int:
        return len(self.pos)

    def rho_max(self, wavelength: float, d: float = 20.0) -> np.ndarray:
        """Upper bound of ``|rho|`` per scatterer (path pruning) for legs up to ``d`` m (``h_eff <= sqrt(lambda d / 2)``)."""
        h_eff = np.minimum(self.height, np.sqrt(wavelength * d / 2))
        po = self.gamma * self.length * h_eff / wavelength
        glint = self.gamma * h_eff * np.sqrt(self.radius / (2 * wavelength))
        spec = np.where(self.is_facet, po, glint)
        dif = self.diffuse * np.sqrt(np.where(self.is_facet, self.length, self.radius) * self.height)
        return spec + dif


def _seed_for(seed: int, key: str) -> np.random.Generator:
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(key.encode())])


def build_arrays(scene: Scene, *, seed: int = 0) -> SceneArrays:
    """Cut the scene into facets and occluders (deterministic for ``seed``).

    Each object's diffuse phases come from a generator keyed by ``(seed,
    object id)``, so adding an object does not change the others' roughness.
    """
    cols: dict[str, list] = {k: [] for k in ("pos", "is_facet", "normal", "tangent", "length", "height", "radius",
                                             "gamma", "diffuse", "psi", "obj", "seg", "circ")}
    seg_a, seg_b, seg_trans, seg_thick, seg_eps, circ_c, circ_r = [], [], [], [], [], [], []
    for oi, o in enumerate(scene.objects):
        rng = _seed_for(seed, o.id)
        if isinstance(o, PointObject):
            mat, r, h = o.resolved()
            k = len(circ_c)
            circ_c.append((o.x, o.y))
            circ_r.append(r)
            for key, val in (("pos", (o.x, o.y)), ("is_facet", False), ("normal", (0.0, 0.0)), ("tangent", (0.0, 0.0)),
                             ("length", 0.0), ("height", h), ("radius", r), ("gamma", mat.reflection),
                             ("diffuse", mat.diffuse), ("psi", rng.uniform(0, 2 * np.pi)), ("obj", oi), ("seg", -1),
                             ("circ", k)):
                cols[key].append(val)
            continue
        if not isinstance(o, Polyline):
            raise TypeError(f"scene object {o!r} is neither a PointObject nor a Polyline")
        mat = material(o.material)
        v = o.vertices()
        if len(v) < 2:
            raise ValueError(f"polyline {o.id!r} needs at least 2 vertices; got {len(v)}")
        for a, b in zip(v[:-1], v[1:]):
            seglen = float(np.hypot(*(b - a)))
            if seglen <= 0:
                continue
            q = len(seg_a)
            seg_a.append(a)
            seg_b.append(b)
            if o.thickness_m > 0 and mat.eps_r:
                g2 = ((np.sqrt(mat.eps_r) - 1) / (np.sqrt(mat.eps_r) + 1)) ** 2
                seg_trans.append((1 - g2) * 10 ** (-mat.loss_db_per_m * o.thickness_m / 20))
                seg_eps.append(mat.eps_r)
            else:
                seg_trans.append(0.0)
                seg_eps.append(1.0)
            seg_thick.append(o.thickness_m)
            t = (b - a) / seglen
            nrm = np.array([-t[1], t[0]])
            nf = max(int(np.ceil(seglen / scene.facet_length_m)), 1)
            fl = seglen / nf
            centres = a + (np.arange(nf)[:, None] + 0.5) * fl * t
            psi = rng.uniform(0, 2 * np.pi, nf)
            for i in range(nf):
                for key, val in (("pos", centres[i]), ("is_facet", True), ("normal", nrm), ("tangent", t),
                                 ("length", fl), ("height", o.height), ("radius", 0.0), ("gamma", mat.reflection),
                                 ("diffuse", mat.diffuse), ("psi", psi[i]), ("obj", oi), ("seg", q), ("circ", -1)):
                    cols[key].append(val)

    def arr(x, shape2=False, dtype=float):
        a = np.asarray(x, dtype)
        return a.reshape(-1, 2) if shape2 else a

    return SceneArrays(
        pos=arr(cols["pos"], True), is_facet=arr(cols["is_facet"], dtype=bool), normal=arr(cols["normal"], True),
        tangent=arr(cols["tangent"], True), length=arr(cols["length"]), height=arr(cols["height"]),
        radius=arr(cols["radius"]), gamma=arr(cols["gamma"]), diffuse=arr(cols["diffuse"]), psi=arr(cols["psi"]),
        obj=arr(cols["obj"], dtype=np.int64), seg=arr(cols["seg"], dtype=np.int64), circ=arr(cols["circ"], dtype=np.int64),
        seg_a=arr(seg_a, True), seg_b=arr(seg_b, True), seg_trans=arr(seg_trans), seg_thick=arr(seg_thick),
        seg_eps=arr(seg_eps), circ_c=arr(circ_c, True), circ_r=arr(circ_r),
        object_ids=[o.id for o in scene.objects],
    )


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.linalg.norm(v, axis=-1)
    return v / np.maximum(d, 1e-12)[..., None], d


def scatter_point(sa: SceneArrays, idx: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Where scatterers ``idx`` (M,) reflect a leg pair ``src -> s -> dst``: (M, 2), global m.

    Facets reflect at their centre; circles at their glint point
    ``c + a (u_src + u_dst) / |u_src + u_dst|`` (``u`` unit vectors from the centre).
    """
    c = sa.pos[idx]
    ui, _ = _unit(src - c)
    uo, _ = _unit(dst - c)
    bis, _ = _unit(ui + uo)
    return np.where(sa.is_facet[idx][:, None], c, c + sa.radius[idx][:, None] * bis)


def scatter(sa: SceneArrays, idx: np.ndarray, src: np.ndarray, dst: np.ndarray, wavelength: float) -> np.ndarray:
    """Bistatic amplitude reflectivity ``rho`` (M,) complex, metres, of scatterers ``idx`` for ``src -> s -> dst``.

    ``src``/``dst`` (M, 2) are the neighbouring path vertices (radar reference
    points or other scatterers' nominal positions).  See the module docstring
    for the physical-optics facet and glint formulas.

    Examples
    --------
    >>> sa = build_arrays(Scene((board("b", (0.0, 2.0), 0.5, 0.0),)))
    >>> idx = np.arange(sa.n)
    >>> src = np.tile([0.0, 0.0], (sa.n, 1))
    >>> bool(abs(scatter(sa, idx, src, src, 3.9e-3).sum()) > 1.0)   # normal incidence: strong
    True
    """
    idx = np.asarray(idx)
    p = scatter_point(sa, idx, src, dst)
    ui, di = _unit(src - p)
    uo, do = _unit(dst - p)
    h = sa.height[idx]
    h_eff = np.minimum(h, np.sqrt(wavelength * di * do / np.maximum(di + do, 1e-12)))
    gamma, dcoef = sa.gamma[idx], sa.diffuse[idx]
    phase = np.exp(1j * sa.psi[idx])
    # facets
    n = sa.normal[idx]
    ci, co = np.sum(n * ui, -1), np.sum(n * uo, -1)
    same_side = ci * co > 0
    ci, co = np.abs(ci), np.abs(co)
    t = sa.tangent[idx]
    ell = sa.length[idx]
    q = np.sum((ui + uo) * t, -1) * ell / wavelength
    po = gamma * (ell * h_eff / wavelength) * np.sinc(q) * (ci + co) / 2
    dif_f = dcoef * np.sqrt(ell * h) * np.sqrt(ci * co) * phase
    facet = np.where(same_side, po + dif_f, 0.0)
    # circles
    a = sa.radius[idx]
    cos_half = np.clip(np.linalg.norm(ui + uo, axis=-1) / 2, 0.0, 1.0)
    glint = gamma * h_eff * np.sqrt(a * cos_half / (2 * wavelength)) + dcoef * np.sqrt(a * h) * phase
    return np.where(sa.is_facet[idx], facet, glint)


def leg_transmission(sa: SceneArrays, a: np.ndarray, b: np.ndarray, *, skip_seg_a=None, skip_seg_b=None,
                     skip_circ_a=None, skip_circ_b=None) -> tuple[np.ndarray, np.ndarray]:
    """Occlusion test of legs ``a -> b`` (M, 2) against every occluder.

    Returns ``(amplitude, extra_length_m)`` (M,): the product of the one-way
    transmission of every segment the leg crosses (0 for opaque ones and for
    any circle it passes through) and the slab excess path
    ``d (sqrt(eps_r - sin^2 theta) - cos theta)`` summed over the crossed
    dielectric walls (``theta`` the incidence angle on the slab).  The
    ``skip_*`` arrays (M,) name the segment / circle of each leg's own end
    scatterers (-1 none), which never occlude their own legs.
    """
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    m = len(a)
    amp = np.ones(m)
    extra = np.zeros(m)
    neg = np.full(m, -1)
    skip_seg_a = neg if skip_seg_a is None else skip_seg_a
    skip_seg_b = neg if skip_seg_b is None else skip_seg_b
    skip_circ_a = neg if skip_circ_a is None else skip_circ_a
    skip_circ_b = neg if skip_circ_b is None else skip_circ_b
    eps = 1e-9
    d = b - a
    if len(sa.seg_a):
        p, r = sa.seg_a[None], (sa.seg_b - sa.seg_a)[None]  # (1, Q, 2)
        q0, s = a[:, None], d[:, None]  # (M, 1, 2)
        rxs = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]
        qp = q0 - p
        with np.errstate(divide="ignore", invalid="ignore"):
            t_seg = (qp[..., 0] * s[..., 1] - qp[..., 1] * s[..., 0]) / rxs
            u_leg = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / rxs
        hit = (np.abs(rxs) > 1e-15) & (t_seg >= -eps) & (t_seg <= 1 + eps) & (u_leg > 1e-6) & (u_leg < 1 - 1e-6)
        qidx = np.arange(len(sa.seg_a))[None]
        hit &= (qidx != skip_seg_a[:, None]) & (qidx != skip_seg_b[:, None])
        if hit.any():
            amp *= np.prod(np.where(hit, sa.seg_trans[None], 1.0), axis=1)
            seg_u = (sa.seg_b - sa.seg_a) / np.linalg.norm(sa.seg_b - sa.seg_a, axis=-1)[:, None]
            leg_u, _ = _unit(d)
            sin_t = np.abs(leg_u[:, None, 0] * seg_u[None, :, 0] + leg_u[:, None, 1] * seg_u[None, :, 1])
            cos_t = np.sqrt(np.clip(1 - sin_t**2, 0, 1))
            slab = sa.seg_thick[None] * (np.sqrt(np.maximum(sa.seg_eps[None] - sin_t**2, 0)) - cos_t)
            extra += np.sum(np.where(hit & (sa.seg_trans[None] > 0), slab, 0.0), axis=1)
    if len(sa.circ_c):
        c = sa.circ_c[None]  # (1, K, 2)
        dd = np.maximum(np.sum(d * d, -1), 1e-24)[:, None]
        t = np.clip(np.sum((c - a[:, None]) * d[:, None], -1) / dd, 0, 1)
        closest = a[:, None] + t[..., None] * d[:, None]
        dist = np.linalg.norm(closest - c, axis=-1)
        kidx = np.arange(len(sa.circ_c))[None]
        blocked = (dist < sa.circ_r[None] * 0.98) & (t > 1e-6) & (t < 1 - 1e-6)
        blocked &= (kidx != skip_circ_a[:, None]) & (kidx != skip_circ_b[:, None])
        amp *= ~blocked.any(axis=1)
    return amp, extra


def slab_excess_length(thickness_m: float, eps_r: float, incidence_deg: float) -> float:
    """Excess one-way path of a dielectric slab over free space: ``d (sqrt(eps_r - sin^2 t) - cos t)`` (m).

    Examples
    --------
    >>> round(slab_excess_length(0.25, 4.0, 0.0), 3)   # a 25 cm brick wall at normal incidence
    0.25
    """
    s = np.sin(np.deg2rad(incidence_deg))
    return float(thickness_m * (np.sqrt(eps_r - s**2) - np.cos(np.deg2rad(incidence_deg))))


__all__ = [
    "DEFAULT_FACET_M", "KIND_DEFAULTS", "MATERIALS", "Material", "PointObject", "Polyline", "Scene", "SceneArrays",
    "arc", "board", "build_arrays", "leg_transmission", "material", "rectangle", "scatter", "scatter_point",
    "slab_excess_length",
]
