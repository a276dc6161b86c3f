"""Forward model of the Novelda XeThru X4 IR-UWB pulse radar (SPEC section 1, raw-formats 3.5).

Physics, not the imaging code run backwards: each scatterer's one-way
*electrical* path from the radar's phase centre is computed exactly (straight
line in air, or the Snell ray through a dielectric slab), then the X4 chain
turns the set of echoes into complex baseband range bins.

The X4 chain
------------
The radar transmits a Gaussian-enveloped pulse ``e(t) cos(2 pi f_c t)`` with
``e(t) = exp(-t^2 / (2 sigma_t^2))``; ``sigma_t`` is set so that the -10 dB
power bandwidth is ``bandwidth_hz`` (1.5 GHz):
``sigma_t = sqrt(ln 10) / (pi B)`` (0.32 ns, i.e. a range spread
``sigma_r = c sigma_t / 2`` of 4.8 cm).  The receiver samples the RF echo at
23.328 GS/s (0.643 cm per RF bin), mixes it down with ``2 exp(-j 2 pi f_c t)``,
low-pass filters and decimates by 8, giving baseband bins of
``8 c / (2 * 23.328e9) = 0.05140 m``.  An echo of amplitude ``a`` from one-way
electrical range ``d`` (delay ``tau = 2 d / c``) therefore becomes

``y[k] = a e(t_k - tau) exp(-j 2 pi f_c tau)``,  ``t_k = 2 (r_0 + k dr) / c``,

which carries SPEC section 1's phase ``exp(-j 4 pi f_c d / c)``.  The fast path
(:func:`baseband_frames`) evaluates this closed form; the exact twin
(:func:`rf_chain_frames`) samples the RF signal, mixes, filters and decimates,
and the tests check the two agree.

Scene model
-----------
* People: one point scatterer at the chest, radar cross-section ``rcs_m2``,
  moving with breathing (a few mm at 0.15-0.5 Hz along the facing direction,
  per-person phase, a small second harmonic and slow rate wander) plus body sway
  (a few mm, < 0.1 Hz, both axes).
* Static clutter: point scatterers with fixed amplitude, the TX-RX leakage at
  ``leakage_range_m`` and the wall's front-face specular return.
* Multipath: each room surface (:class:`Reflector`) adds, per person, the
  first-order bounce ``radar -> person -> surface -> radar`` and its reverse
  (image method, :func:`multipath_echo`): breathing-modulated echoes at longer
  ranges, the "multipath" the paper's 99th-percentile threshold is meant to
  suppress.  Higher orders and clutter multipath are left out (static clutter
  multipath is removed by eq. 2 anyway).
* Antenna: one-way amplitude pattern ``exp(-(ln 2 / 2) (theta / (bw / 2))^2)``,
  i.e. -3 dB (power) at +-32.5 deg for the ~65 deg beamwidth, floored at the
  back-lobe level.  2-D only (elevation ignored).
* Spreading: amplitude ``sqrt(rcs) / R^2`` (two-way), ``R`` the straight-line
  distance (the slab's lens effect on spreading, < 10 %, is ignored).
* Wall: an infinite slab of thickness ``d`` and relative permittivity
  ``eps_r`` (non-magnetic, non-dispersive: phase and group index
  ``n = sqrt(eps_r)``).  The ray obeys Snell's law at both faces; its one-way
  electrical length is ``(h_1 + h_2) / cos(theta_i) + n d / cos(theta_t)``
  (``h_1``, ``h_2`` the perpendicular distances radar-to-front and
  back-to-target).  At normal incidence the extra range is ``(n - 1) d``.  The
  field is attenuated by the two TE Fresnel transmission coefficients and by
  ``exp(-alpha d / cos(theta_t))`` with the low-loss
  ``alpha = pi f_c sqrt(eps_r) tan(delta) / c`` (Np/m); internal multiple
  reflections inside the slab are ignored.
* Noise: circular complex Gaussian, level set by ``snr_db``: the per-frame,
  per-bin SNR of a 0.5 m^2 reflector at 3 m on boresight in line of sight.
* Output scale: that reference echo has amplitude ``reference_amplitude``
  (0.01) in the frames, like the normalised floats of real XEP recordings.

Everything is vectorised over frames and scatterers; the random numbers come
from one ``numpy.random.Generator`` so a seed fixes the output.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from radarflow.schemas.conventions import X4_CARRIER_HZ, X4_FPS_HZ, X4_RANGE_OFFSET_M, C

X4_RF_SAMPLE_RATE_HZ = 23.328e9
X4_DECIMATION = 8
X4_BANDWIDTH_HZ = 1.5e9
X4_BEAMWIDTH_DEG = 65.0
X4_N_BINS = 188
"""Baseband bins of a full X4 frame: 1536 RF bins / 8 = 192, minus 4 for filter start-up."""

REFERENCE_RCS_M2 = 0.5
REFERENCE_RANGE_M = 3.0


@dataclass(frozen=True)
class X4Config:
    """The radar's settings (defaults: raw-formats section 3.5)."""

    carrier_hz: float = X4_CARRIER_HZ
    bandwidth_hz: float = X4_BANDWIDTH_HZ
    rf_sample_rate_hz: float = X4_RF_SAMPLE_RATE_HZ
    decimation: int = X4_DECIMATION
    n_bins: int = X4_N_BINS
    range_offset_m: float = X4_RANGE_OFFSET_M
    fps_hz: float = X4_FPS_HZ
    beamwidth_deg: float = X4_BEAMWIDTH_DEG
    back_lobe_db: float = -20.0
    leakage_range_m: float = 0.25
    leakage_amplitude: float = 3.0
    """TX-RX leakage relative to the reference reflector's echo."""
    reference_amplitude: float = 0.01
    """File value of the reference echo: XEP float frames are normalised (|x| <= ~0.07 in real files)."""

    @property
    def bin_length_m(self) -> float:
        """Baseband bin length, ``decimation * c / (2 f_s,RF)`` = 0.05140 m."""
        return self.decimation * C / (2.0 * self.rf_sample_rate_hz)

    @property
    def sigma_t_s(self) -> float:
        """Pulse envelope ``sigma_t`` for a -10 dB power bandwidth ``bandwidth_hz``."""
        return float(np.sqrt(np.log(10.0)) / (np.pi * self.bandwidth_hz))

    @property
    def sigma_range_m(self) -> float:
        return C * self.sigma_t_s / 2.0

    def bin_ranges_m(self) -> np.ndarray:
        return self.range_offset_m + np.arange(self.n_bins) * self.bin_length_m


@dataclass(frozen=True)
class Wall:
    """A dielectric slab between the planes ``n . x = offset_m`` and ``n . x = offset_m + thickness_m``.

    ``normal_deg`` is the direction of the unit normal ``n`` (global frame, from
    +x counter-clockwise), pointing from the radar side into the room behind.
    Defaults: a 25 cm brick wall with effective ``eps_r = 3.0`` (cored brick with
    mortar; normal-incidence extra range ``(sqrt(3) - 1) 0.25 = 18.3 cm``, inside
    the 10-20 cm the project specifies; solid brick, eps_r 4-5, would give
    25-31 cm) and ``tan(delta) = 0.02`` (5.7 dB one-way absorption at 7.29 GHz).
    """

    offset_m: float
    thickness_m: float = 0.25
    eps_r: float = 3.0
    loss_tangent: float = 0.02
    normal_deg: float = 90.0

    def __post_init__(self) -> None:
        if not self.eps_r >= 1.0:
            raise ValueError(f"wall eps_r={self.eps_r!r} must be >= 1 (relative permittivity)")
        if not self.thickness_m > 0:
            raise ValueError(f"wall thickness_m={self.thickness_m!r} must be > 0")

    @property
    def n(self) -> float:
        return float(np.sqrt(self.eps_r))

    @property
    def alpha_np_per_m(self) -> float:
        """Low-loss field attenuation constant at the X4 carrier (Np/m)."""
        return float(np.pi * X4_CARRIER_HZ * np.sqrt(self.eps_r) * self.loss_tangent / C)

    def unit_vectors(self) -> tuple[np.ndarray, np.ndarray]:
        a = np.deg2rad(self.normal_deg)
        return np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])


@dataclass
class Person:
    """A breathing person: chest point scatterer, global frame (m), breathing along ``facing``."""

    x: float
    y: float
    breath_amp_m: float = 0.004
    breath_hz: float = 0.25
    breath_phase: float = 0.0
    rcs_m2: float = 0.5
    facing_deg: float = -90.0
    sway_amp_m: float = 0.002
    sway_hz: tuple[float, float] = (0.03, 0.05)
    sway_phase: tuple[float, float] = (0.0, 0.0)
    harmonic: float = 0.25
    wander: float = 0.3
    wander_hz: float = 0.015


@dataclass(frozen=True)
class Reflector:
    """A flat room surface (infinite line through ``point`` with normal ``normal_deg``) that
    reflects specularly with field coefficient ``gamma``: the people's first-order multipath."""

    point: tuple[float, float]
    normal_deg: float
    gamma: float = 0.4

    def unit_normal(self) -> np.ndarray:
        a = np.deg2rad(self.normal_deg)
        return np.array([np.cos(a), np.sin(a)])

    def mirror(self, xy: np.ndarray) -> np.ndarray:
        """Mirror points ``(..., 2)`` across the line."""
        m = self.unit_normal()
        xy = np.asarray(xy, float)
        return xy - 2 * ((xy - np.asarray(self.point)) @ m)[..., None] * m

    def mirror_wall(self, wall: Wall) -> Wall:
        """The image of a slab: normal ``n' = n - 2 (n.m) m``, offset ``o - 2 (n.m)(q.m)``."""
        m = self.unit_normal()
        n, _ = wall.unit_vectors()
        nm = float(n @ m)
        n2 = n - 2 * nm * m
        off = wall.offset_m - 2 * nm * float(np.asarray(self.point) @ m)
        return Wall(off, wall.thickness_m, wall.eps_r, wall.loss_tangent, float(np.rad2deg(np.arctan2(n2[1], n2[0]))))


@dataclass
class Scene:
    """People, static point clutter ``(m, 2)`` with radar cross-sections ``(m,)`` (m^2), an
    optional wall, and room surfaces that give the people's first-order multipath."""

    people: list[Person]
    clutter_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    clutter_rcs_m2: np.ndarray = field(default_factory=lambda: np.zeros(0))
    wall: Wall | None = None
    reflectors: tuple[Reflector, ...] = ()


def slab_path(radar_xy: np.ndarray, target_xy: np.ndarray, wall: Wall | None) -> dict[str, np.ndarray]:
    """One-way ray from ``radar_xy`` (2,) to targets ``(..., 2)`` through ``wall`` (exact Snell ray).

    Returns
    -------
    dict of ndarray (...,)
        ``electrical_m``: one-way electrical length ``L_air + n L_slab`` (m);
        ``straight_m``: straight-line distance (m); ``amplitude``: one-way field
        transmission (Fresnel TE at both faces times absorption; 1 without a
        crossing); ``departure``: ``(..., 2)`` unit vector of the ray leaving the
        radar; ``crosses``: bool, the ray passes through the slab.

    Notes
    -----
    With ``h = h_1 + h_2`` (perpendicular air distances on both sides), ``d`` the
    thickness and ``D`` the lateral offset, the incidence angle solves
    ``h tan(theta_i) + d tan(theta_t) = D`` with ``sin(theta_t) = sin(theta_i) / n``
    (Snell); the left side is monotonic in ``sin(theta_i)``, so bisection on it
    converges unconditionally (45 halvings: < 3e-14 in ``sin``).
    Targets inside the slab or on the radar's side see no wall.

    Examples
    --------
    >>> w = Wall(offset_m=1.0, thickness_m=0.25, eps_r=3.0)
    >>> p = slab_path(np.zeros(2), np.array([0.0, 3.0]), w)
    >>> round(float(p["electrical_m"] - 3.0), 4)   # (sqrt(3) - 1) * 0.25
    0.183
    """
    radar_xy = np.asarray(radar_xy, float)
    target_xy = np.asarray(target_xy, float)
    delta = target_xy - radar_xy
    straight = np.linalg.norm(delta, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        los_dir = delta / straight[..., None]
    out = {
        "electrical_m": straight.copy(),
        "straight_m": straight,
        "amplitude": np.ones_like(straight),
        "departure": np.nan_to_num(los_dir),
        "crosses": np.zeros(straight.shape, bool),
    }
    if wall is None:
        return out
    nrm, tan = wall.unit_vectors()
    h1 = wall.offset_m - radar_xy @ nrm
    h2 = target_xy @ nrm - wall.offset_m - wall.thickness_m
    crosses = (h1 > 0) & (h2 > 0)
    if not np.any(crosses):
        return out
    lateral = delta @ tan
    big_d = np.abs(lateral)
    h = h1 + np.where(crosses, h2, 0.0)
    n, d = wall.n, wall.thickness_m
    lo = np.zeros(straight.shape)
    hi = np.ones(straight.shape)
    for _ in range(45):
        u = 0.5 * (lo + hi)
        ut = u / n
        f = h * u / np.sqrt(1 - u * u) + d * ut / np.sqrt(1 - ut * ut) - big_d
        lo = np.where(f < 0, u, lo)
        hi = np.where(f < 0, hi, u)
    sin_i = 0.5 * (lo + hi)
    cos_i = np.sqrt(1 - sin_i**2)
    sin_t = sin_i / n
    cos_t = np.sqrt(1 - sin_t**2)
    electrical = h / cos_i + n * d / cos_t
    t12 = 2 * cos_i / (cos_i + n * cos_t)
    t21 = 2 * n * cos_t / (n * cos_t + cos_i)
    amp = t12 * t21 * np.exp(-wall.alpha_np_per_m * d / cos_t)
    sign = np.sign(lateral)[..., None]
    dep = cos_i[..., None] * nrm + sign * sin_i[..., None] * tan
    out["electrical_m"] = np.where(crosses, electrical, straight)
    out["amplitude"] = np.where(crosses, amp, 1.0)
    out["departure"] = np.where(crosses[..., None], dep, out["departure"])
    out["crosses"] = crosses
    return out


def antenna_amplitude(azimuth_rad: np.ndarray, cfg: X4Config) -> np.ndarray:
    """One-way field pattern: Gaussian with -3 dB (power) at +-beamwidth/2, floored at the back lobe."""
    half = np.deg2rad(cfg.beamwidth_deg) / 2
    g = np.exp(-(np.log(2.0) / 2) * (np.asarray(azimuth_rad) / half) ** 2)
    return np.maximum(g, 10 ** (cfg.back_lobe_db / 20))


def _azimuth(direction: np.ndarray, yaw_deg: float) -> np.ndarray:
    yaw = np.deg2rad(yaw_deg)
    ang = np.arctan2(direction[..., 1], direction[..., 0]) - yaw
    return np.angle(np.exp(1j * ang))


def echo_amplitude(radar_xy: np.ndarray, yaw_deg: float, xy: np.ndarray, rcs_m2: np.ndarray, wall: Wall | None,
                   cfg: X4Config) -> tuple[np.ndarray, np.ndarray]:
    """Two-way echo ``(amplitude, one-way electrical range)`` of point scatterers ``xy (..., 2)``.

    Amplitude ``sqrt(rcs) G(theta)^2 T^2 / R^2`` relative to the reference
    reflector (0.5 m^2 at 3 m, boresight, LOS), which has amplitude 1.
    """
    path = slab_path(radar_xy, xy, wall)
    g = antenna_amplitude(_azimuth(path["departure"], yaw_deg), cfg)
    r = np.maximum(path["straight_m"], 0.05)
    amp = np.sqrt(np.asarray(rcs_m2, float)) * g**2 * path["amplitude"] ** 2 / r**2
    ref = np.sqrt(REFERENCE_RCS_M2) / REFERENCE_RANGE_M**2
    return amp / ref, path["electrical_m"]


def multipath_echo(radar_xy: np.ndarray, yaw_deg: float, xy: np.ndarray, rcs_m2: np.ndarray, wall: Wall | None,
                   refl: Reflector, cfg: X4Config) -> tuple[np.ndarray, np.ndarray]:
    """First-order multipath ``radar -> target -> surface -> radar`` and its reverse (image method).

    The surface leg is unfolded into a straight ray from the radar's mirror image
    (through the mirrored slab); both orders have the same length, so they add
    coherently (factor 2).  Returns ``(amplitude, one-way equivalent electrical
    range (L_1 + L_2) / 2)``; amplitude
    ``2 gamma sqrt(rcs) b(beta) G_1 G_2 T_1 T_2 / (R_1 R_2)`` relative to the
    reference, with the body's bistatic factor ``b = ((1 + cos beta) / 2)^2``
    (assumption: 1 for backscatter, 1/4 at a right angle, 0 for forward
    scattering through the body, so a wall behind a person returns nothing).
    Targets on the far side of the surface (from the radar) give nothing.
    """
    m = refl.unit_normal()
    q = np.asarray(refl.point, float)
    side_r = (np.asarray(radar_xy) - q) @ m
    side_t = (np.asarray(xy, float) - q) @ m
    img = refl.mirror(radar_xy)
    leg1 = slab_path(radar_xy, xy, wall)
    leg2 = slab_path(img, xy, None if wall is None else refl.mirror_wall(wall))
    # the image ray's departure, mirrored back: the direction in which the real radar sees the bounce
    dep2 = leg2["departure"] - 2 * (leg2["departure"] @ m)[..., None] * m
    g1 = antenna_amplitude(_azimuth(leg1["departure"], yaw_deg), cfg)
    g2 = antenna_amplitude(_azimuth(dep2, yaw_deg), cfg)
    r1 = np.maximum(leg1["straight_m"], 0.05)
    r2 = np.maximum(leg2["straight_m"], 0.05)
    # bistatic angle at the person between the two legs (straight-line directions)
    u1 = np.asarray(radar_xy, float) - np.asarray(xy, float)
    u2 = img - np.asarray(xy, float)
    cos_b = np.sum(u1 * u2, -1) / (np.linalg.norm(u1, axis=-1) * np.linalg.norm(u2, axis=-1))
    bistatic = ((1 + cos_b) / 2) ** 2
    amp = (2 * refl.gamma * np.sqrt(np.asarray(rcs_m2, float)) * bistatic * g1 * g2
           * leg1["amplitude"] * leg2["amplitude"] / (r1 * r2))
    amp = np.where(np.sign(side_t) == np.sign(side_r), amp, 0.0)
    ref = np.sqrt(REFERENCE_RCS_M2) / REFERENCE_RANGE_M**2
    return amp / ref, 0.5 * (leg1["electrical_m"] + leg2["electrical_m"])


def baseband_frames(ranges_m: np.ndarray, amplitudes: np.ndarray, cfg: X4Config) -> np.ndarray:
    """Closed-form X4 baseband for echoes at one-way electrical ranges ``(..., n_echo)``.

    Returns ``(..., n_bins)`` complex128:
    ``sum_e a_e exp(-(r_k - d_e)^2 / (2 sigma_r^2)) exp(-j 4 pi f_c d_e / c)``.
    """
    rk = cfg.bin_ranges_m()
    d = np.asarray(ranges_m, float)[..., None, :]
    env = np.exp(-((rk[:, None] - d) ** 2) / (2 * cfg.sigma_range_m**2))
    ph = np.asarray(amplitudes)[..., None, :] * np.exp(-4j * np.pi * cfg.carrier_hz * d / C)
    return np.sum(env * ph, axis=-1)


def rf_chain_frames(ranges_m: np.ndarray, amplitudes: np.ndarray, cfg: X4Config, *, taps: int = 129) -> np.ndarray:
    """Exact twin of :func:`baseband_frames`: RF sampling, down-conversion, low-pass, decimation by 8.

    The real RF echo ``sum a e(t - tau) cos(2 pi f_c (t - tau) + arg a)`` is
    sampled at ``rf_sample_rate_hz`` from the frame start, mixed with
    ``2 exp(-j 2 pi f_c t)``, filtered by a Hamming-windowed sinc (cut-off
    ``bandwidth_hz``, unit DC gain; it removes the ``2 f_c`` image) and every
    ``decimation``-th sample is kept.  Slow: for tests of the chain.
    ``ranges_m``, ``amplitudes``: ``(n_frames, n_echo)``; returns ``(n_frames, n_bins)``.
    """
    fs = cfg.rf_sample_rate_hz
    n_rf = cfg.n_bins * cfg.decimation
    half = taps // 2
    t = 2 * cfg.range_offset_m / C + (np.arange(n_rf + 2 * half) - half) / fs
    tau = 2 * np.asarray(ranges_m, float)[..., None, :] / C
    a = np.asarray(amplitudes)[..., None, :]
    env = np.exp(-((t[:, None] - tau) ** 2) / (2 * cfg.sigma_t_s**2))
    rf = np.sum(np.abs(a) * env * np.cos(2 * np.pi * cfg.carrier_hz * (t[:, None] - tau) + np.angle(a)), axis=-1)
    mixed = 2 * rf * np.exp(-2j * np.pi * cfg.carrier_hz * t)
    k = np.arange(taps) - half
    h = 2 * cfg.bandwidth_hz / fs * np.sinc(2 * cfg.bandwidth_hz / fs * k) * np.hamming(taps)
    h /= h.sum()
    filt = np.apply_along_axis(lambda v: np.convolve(v, h, mode="valid"), -1, mixed)
    return filt[..., :: cfg.decimation][..., : cfg.n_bins]


def person_positions(p: Person, t_s: np.ndarray, toward_xy: np.ndarray | None = None) -> np.ndarray:
    """Chest position ``(n_t, 2)`` at times ``t_s``: rest position + sway + breathing along the facing direction."""
    t = np.asarray(t_s, float)
    phase = 2 * np.pi * p.breath_hz * t + p.breath_phase + p.wander * np.sin(2 * np.pi * p.wander_hz * t + p.breath_phase)
    breath = p.breath_amp_m * (np.sin(phase) + p.harmonic * np.sin(2 * phase + 0.7)) / (1 + p.harmonic)
    fa = np.deg2rad(p.facing_deg)
    u = np.array([np.cos(fa), np.sin(fa)])
    sway = np.stack([p.sway_amp_m * np.sin(2 * np.pi * p.sway_hz[i] * t + p.sway_phase[i]) for i in range(2)], -1)
    return np.array([p.x, p.y]) + sway + breath[:, None] * u


def noise_sigma(snr_db: float) -> float:
    """Complex noise standard deviation per bin for ``snr_db`` against the unit reference echo."""
    return float(10 ** (-snr_db / 20))


def simulate_capture(
    scene: Scene,
    radar_xy: np.ndarray,
    yaw_deg: float,
    n_frames: int,
    *,
    rng: np.random.Generator,
    t0_s: float = 0.0,
    snr_db: float = 30.0,
    cfg: X4Config = X4Config(),
    method: str = "fast",
) -> np.ndarray:
    """Simulate one X4 capture: ``(n_frames, n_bins)`` complex128 baseband frames.

    Values are in file units: the reference echo (0.5 m^2 at 3 m, boresight, LOS)
    has amplitude ``cfg.reference_amplitude``.

    Parameters
    ----------
    scene : Scene
        People, clutter and wall in the global frame (m).
    radar_xy : ndarray (2,)
        Radar phase centre, global frame (m).
    yaw_deg : float
        Boresight heading (pose yaw + orientation), degrees CCW from +x.
    n_frames : int
        Frames at ``cfg.fps_hz`` starting at ``t0_s`` (s, on the experiment's clock,
        so people keep breathing coherently across captures).
    rng : numpy.random.Generator
        Noise and the capture's unknown constant phase.
    snr_db : float
        Per-bin SNR of the reference reflector (module docstring).
    method : {"fast", "exact"}
        Closed-form baseband or the sampled RF chain (:func:`rf_chain_frames`).
    """
    if method not in ("fast", "exact"):
        raise ValueError(f"method={method!r}; valid: 'fast', 'exact'")
    radar_xy = np.asarray(radar_xy, float)
    t = t0_s + np.arange(n_frames) / cfg.fps_hz
    # dynamic echoes: people, (n_frames, K)
    if scene.people:
        pos = np.stack([person_positions(p, t) for p in scene.people], axis=1)
        rcs = np.array([p.rcs_m2 for p in scene.people])
        amp_d, rng_d = echo_amplitude(radar_xy, yaw_deg, pos, rcs[None, :], scene.wall, cfg)
        for refl in scene.reflectors:
            a_m, r_m = multipath_echo(radar_xy, yaw_deg, pos, rcs[None, :], scene.wall, refl, cfg)
            amp_d = np.concatenate([amp_d, a_m], axis=1)
            rng_d = np.concatenate([rng_d, r_m], axis=1)
    else:
        amp_d = rng_d = np.zeros((n_frames, 0))
    # static echoes: clutter, leakage, wall face
    st_xy = np.asarray(scene.clutter_xy, float).reshape(-1, 2)
    amp_s, rng_s = echo_amplitude(radar_xy, yaw_deg, st_xy, np.asarray(scene.clutter_rcs_m2, float), scene.wall, cfg)
    amp_s = list(amp_s)
    rng_s = list(rng_s)
    amp_s.append(cfg.leakage_amplitude)
    rng_s.append(cfg.leakage_range_m)
    if scene.wall is not None:
        amp_w, rng_w = _wall_face_echo(radar_xy, yaw_deg, scene.wall, cfg)
        if amp_w > 0:
            amp_s.append(amp_w)
            rng_s.append(rng_w)
    amp_s = np.asarray(amp_s)
    rng_s = np.asarray(rng_s)
    if method == "fast":
        frames = baseband_frames(rng_d, amp_d, cfg) + baseband_frames(rng_s, amp_s, cfg)[None, :]
    else:
        all_r = np.concatenate([rng_d, np.broadcast_to(rng_s, (n_frames, len(rng_s)))], axis=1)
        all_a = np.concatenate([amp_d, np.broadcast_to(amp_s, (n_frames, len(amp_s)))], axis=1)
        frames = rf_chain_frames(all_r, all_a, cfg)
    phase0 = np.exp(1j * rng.uniform(0, 2 * np.pi))
    sig = noise_sigma(snr_db) / np.sqrt(2)
    noise = rng.normal(0, sig, (n_frames, cfg.n_bins)) + 1j * rng.normal(0, sig, (n_frames, cfg.n_bins))
    return cfg.reference_amplitude * (frames * phase0 + noise)


def _wall_face_echo(radar_xy: np.ndarray, yaw_deg: float, wall: Wall, cfg: X4Config) -> tuple[float, float]:
    """Specular return of the wall's front face: image source at twice the normal distance.

    A flat face returns energy only along its normal (monostatic), so the echo
    sits at the perpendicular range ``h_1`` with amplitude
    ``|Gamma| G(theta_n)^2 / (2 h_1)`` against a point's ``sqrt(rcs / (4 pi)) / R^2``; normal-incidence
    ``Gamma = (1 - n) / (1 + n)``.
    """
    nrm, _ = wall.unit_vectors()
    h1 = wall.offset_m - radar_xy @ nrm
    if h1 <= 0:
        return 0.0, 0.0
    g = antenna_amplitude(_azimuth(nrm[None], yaw_deg), cfg)[0]
    gamma = abs((1 - wall.n) / (1 + wall.n))
    ref = np.sqrt(REFERENCE_RCS_M2 / (4 * np.pi)) / REFERENCE_RANGE_M**2
    amp = gamma * g**2 / (2 * h1) / ref
    return float(amp), float(h1)
