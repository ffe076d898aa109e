"""Free-motion model of the bending moment Γ^p along the beam, for impact detection (paper
IV-A): the base moment Γ1^p at the clamp, and the moment at any other position (the
second gauge).

Derivation and assumptions
--------------------------
The beam is clamped to a hub whose absolute angle is θu(t) = θl(t) + θm(t). In the frame
rotating with the hub, with small deflection w(x, t) from the rigid line (beam hypotheses
1–5 of the paper), a point at x has transverse absolute acceleration x θ̈u + ẅ (Coriolis
and the axial centrifugal term are second order in w and are dropped). The Euler–Bernoulli
equation with the inertial and gravity loads reads

    EI w'''' + ρ ẅ = −ρ x θ̈u − ρ g cos θu,     w(0) = w'(0) = 0,  w''(L) = w'''(L) = 0.

Moment equilibrium of the part of the beam beyond x gives the bending moment there exactly:

    Γ(x, t) = EI w''(x, t) = −∫ₓᴸ ρ (s − x) (s θ̈u + g cos θu + ẅ(s, t)) ds
            = −A(x) θ̈u − B(x) g cos θu − ∫ₓᴸ ρ (s − x) ẅ ds,

with A(x) = ρ∫ₓᴸ s (s − x) ds = ρ[(L − x)³/3 + x (L − x)²/2] and B(x) = ρ(L − x)²/2; at
the clamp A(0) = ρL³/3 and B(0) = ρL²/2 give the base moment Γ1.

Expanding w = Σ φ_j q_j in mass-normalised cantilever modes (∫ρφ_j² = 1) gives
q̈_j + 2ζ_j ω_j q̇_j + ω_j² q_j = −P_j θ̈u − G_j g cos θu with P_j = ∫ρ x φ_j dx and
G_j = ∫ρ φ_j dx, and the inertia integral becomes Σ R_j(x) q̈_j with
R_j(x) = ∫ₓᴸ ρ (s − x) φ_j(s) ds (R_j(0) = P_j; R_j(x) = ρ φ_j''(x)/β_j⁴ = EI φ_j''(x)/ω_j²,
the modal moment at x). Keeping the first mode dynamically and the others quasi-statically
(hypothesis 5: the first mode dominates; q̈_j ≈ 0 for j ≥ 2 — the mode-acceleration
method, which keeps the exact quasi-static moment of all modes), the prediction is

    Γ^p(x) = −(A(x) − R₁(x) P₁) θ̈u − (B(x) − R₁(x) G₁) g cos θu
             + R₁(x) (2ζω₁ q̇₁ + ω₁² q₁),

and at the clamp Γ1^p = −(ρL³/3 − P₁²) θ̈u − (ρL²/2 − P₁G₁) g cos θu + P₁ (2ζω₁ q̇₁ + ω₁² q₁).
It is exact in steady state (Γ^p(x) = −ρ g cos θu (L − x)²/2) and for the rigid-body
inertia (Γ^p(x) → −A(x) θ̈u for a stiff beam).

θ̈u is not measured. The first-mode response is driven by θu itself (q₁ = −P₁ θu + m), so
only the small residual inertia A − R₁P₁ (at the clamp ρL³/3 − P₁², 3 % of ρL³/3 for a
uniform beam) and the damping terms need derivatives; they take them from a critically
damped second-order state-variable filter of θu with bandwidth ω_a
(``acceleration_filter_rad_s``), θ̈_f = ω_a²(θu − θ_f) − 2ω_a θ̇_f, which rejects encoder
quantisation.

The four states (θ_f, θ̇_f, m, ṁ) with q₁ = −P₁ θu + m (see
:meth:`FreeMotionModel.continuous_state_space`) and the inputs (θu, g cos θu) form a linear
system, discretised exactly for inputs interpolated linearly between samples (first-order
hold, ``scipy.signal.cont2discrete(method="foh")``): the encoder samples a smooth angle, and
a zero-order hold would turn a constant velocity into a staircase whose steps the model
would read as accelerations. The output position x only changes the output row (C, D).
The streaming predictor steps it with plain floats; the batch predictor applies the
equivalent transfer functions with ``scipy.signal.lfilter``. Each free-motion segment
starts at static equilibrium for its first sample.

The model's SciPy results (the modal integrals, the discretisation, the transfer
functions) are computed once per set of inputs and then read from the disk cache
(:mod:`beaksense.cache`), so building a streaming pipeline does not import SciPy; the
array twins import ``scipy.signal`` on their first call.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import NDArray

from beaksense.cache import cached, float_array
from beaksense.config import SensorConfig
from beaksense.errors import ModelError
from beaksense.model.modes import free_cantilever_roots


def cantilever_mode_shape(
    x_m: NDArray[np.float64] | float, length_m: float, root: float
) -> NDArray[np.float64]:
    """Cantilever mode φ(x) = cosh βx − cos βx − σ (sinh βx − sin βx), with ∫₀ᴸ φ² dx = L."""
    beta = root / length_m
    sigma = (math.cosh(root) + math.cos(root)) / (math.sinh(root) + math.sin(root))
    bx = np.asarray(x_m, dtype=float) * beta
    return np.cosh(bx) - np.cos(bx) - sigma * (np.sinh(bx) - np.sin(bx))


@dataclass(frozen=True)
class FreeMotionModel:
    """Constants of the first-mode free-motion model (see module docstring).

    The output is the bending moment Γ^p at ``output_position_m`` (x); at the default
    x = 0 it is the base moment Γ1^p.

    Attributes
    ----------
    rigid_inertia_kg_m2 : float
        A(x) = ρ∫ₓᴸ s (s − x) ds [kg·m²]: moment at x per unit hub acceleration of the
        rigid beam (at x = 0, ρL³/3, the beam's moment of inertia about the clamp).
    mode_inertia_kg_m2 : float
        R₁(x) P₁ [kg·m²], the part of it carried by the first mode (P₁² at x = 0).
    gravity_arm_kg : float
        B(x) = ρ(L − x)²/2 [kg]: moment at x per unit transverse gravity (the static moment
        is −B(x) g cos θu; ρL²/2 at the clamp).
    p1, g1 : float
        Modal participations P₁ [kg^½·m] and G₁ [kg^½].
    omega1_rad_s, damping_ratio : float
        First free-cantilever frequency and its damping ratio.
    accel_filter_rad_s : float
        ω_a of the acceleration filter.
    gravity_m_s2 : float
    r1 : float or None
        R₁(x) = ∫ₓᴸ ρ (s − x) φ₁(s) ds [kg^½·m], the first mode's moment arm at x;
        None (default) means P₁, the clamp.
    output_position_m : float
        x [m], the position of the predicted moment (default 0, the clamp). It labels the
        model; the constants above define it.
    """

    rigid_inertia_kg_m2: float
    mode_inertia_kg_m2: float
    gravity_arm_kg: float
    p1: float
    g1: float
    omega1_rad_s: float
    damping_ratio: float
    accel_filter_rad_s: float
    gravity_m_s2: float
    r1: float | None = None
    output_position_m: float = 0.0

    def __post_init__(self) -> None:
        if self.r1 is None:  # the clamp: the moment arm of the first mode is P₁
            object.__setattr__(self, "r1", self.p1)

    @classmethod
    def from_config(cls, cfg: SensorConfig, position_m: float = 0.0) -> FreeMotionModel:
        """Modal constants for ``cfg`` (quadrature of the first cantilever mode).

        Parameters
        ----------
        cfg : SensorConfig
        position_m : float
            Position x [m] along the beam of the predicted moment, in [0, L) (default 0,
            the base moment Γ1^p; ``cfg.gauges.x2_m`` for the second gauge).

        Raises
        ------
        ModelError
            ``position_m`` outside [0, L).
        """
        L = cfg.length_m
        x = float(position_m) + 0.0  # (−0.0 → 0.0)
        if not (math.isfinite(x) and 0.0 <= x < L):
            raise ModelError(
                f"free-motion output position {position_m!r} m must lie in [0, L = {L}) m "
                "(the moment is predicted between the clamp and the tip)"
            )
        rho = cfg.linear_density_kg_m
        root = float(free_cantilever_roots(1)[0])
        p1, r1, g1 = _mode_integrals(L, rho, x)
        omega1 = root**2 * math.sqrt(cfg.flexural_rigidity_nm2 / rho) / L**2
        return cls(
            rigid_inertia_kg_m2=rho * (L - x) ** 3 / 3.0 + x * rho * (L - x) ** 2 / 2.0,
            mode_inertia_kg_m2=r1 * p1,
            gravity_arm_kg=rho * (L - x) ** 2 / 2.0,
            p1=p1,
            g1=g1,
            omega1_rad_s=omega1,
            damping_ratio=cfg.estimator.modal_damping_ratio,
            accel_filter_rad_s=cfg.estimator.acceleration_filter_rad_s,
            gravity_m_s2=cfg.environment.gravity_m_s2,
            r1=r1,
            output_position_m=x,
        )

    def continuous_state_space(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(A, B, C, D) with states (θ_f, θ̇_f, m, ṁ), inputs (θu, g cos θu), output Γ^p(x).

        The modal coordinate is split as q₁ = −P₁ θu + m, so that the dominant first-mode
        response is driven by θu itself, m̈ + 2ζω ṁ + ω² m = ω² P₁ θu + 2ζω P₁ θ̇ − G₁ g cos θu,
        and only the small terms −(A(x) − R₁P₁) θ̈ and the damping terms use the filtered
        derivatives θ̇_f, θ̈_f. Output: Γ^p = −(A(x) − R₁P₁) θ̈_f − (B(x) − R₁G₁) g cos θu
        + (R₁/P₁) [−2ζω P₁² θ̇_f − ω² P₁² θu + P₁ (2ζω ṁ + ω² m)]: the first mode enters
        the moment at x with R₁(x)/P₁ times its share of the base moment (1 at the clamp,
        where this is Γ1^p with A = ρL³/3, B = ρL²/2).
        """
        wa, w, z = self.accel_filter_rad_s, self.omega1_rad_s, self.damping_ratio
        p1, g1, r1 = self.p1, self.g1, cast(float, self.r1)  # r1: set by __post_init__
        A = np.zeros((4, 4))
        B = np.zeros((4, 2))
        # θ̈_f = wa² (θ − θ_f) − 2 wa θ̇_f  (state-variable derivative filter)
        acc_x = np.array([-(wa**2), -2.0 * wa, 0.0, 0.0])
        acc_u = np.array([wa**2, 0.0])
        A[0, 1] = 1.0
        A[1], B[1] = acc_x, acc_u
        # m̈ = −ω² m − 2ζω ṁ + 2ζω P₁ θ̇_f + ω² P₁ θ − G₁ g cos θ
        A[2, 3] = 1.0
        A[3] = [0.0, 2.0 * z * w * p1, -(w**2), -2.0 * z * w]
        B[3] = [w**2 * p1, -g1]
        j_flex = self.rigid_inertia_kg_m2 - self.mode_inertia_kg_m2
        share = r1 / p1  # R₁(x)/P₁, exactly 1 at the clamp
        modal = np.array([0.0, -2.0 * z * w * p1**2, p1 * w**2, 2.0 * z * w * p1])
        C = -j_flex * acc_x + share * modal
        D = -j_flex * acc_u + np.array(
            [share * (-(w**2) * p1**2), -(self.gravity_arm_kg - r1 * g1)]
        )
        return A, B, C.reshape(1, 4), D.reshape(1, 2)

    def discrete_state_space(self, sample_period_s: float) -> tuple[NDArray[np.float64], ...]:
        """Exact first-order-hold discretisation (Φ, Γ, C, D) for period ``sample_period_s``."""
        return discretise_foh(*self.continuous_state_space(), sample_period_s)


#: Format version of the cached results of this module (bump it when their computation
#: changes; :mod:`beaksense.cache`).
_CACHE_VERSION = 1


def _mode_integrals(length_m: float, density_kg_m: float, position_m: float) -> tuple[float, ...]:
    """(P₁, R₁(x), G₁) of the first mass-normalised cantilever mode of a uniform beam of
    length L and density ρ, with x = ``position_m`` (quadrature; cached on disk)."""

    def build() -> dict[str, NDArray[np.float64]]:
        from scipy import integrate

        L, rho, x = length_m, density_kg_m, position_m
        root = float(free_cantilever_roots(1)[0])
        norm = 1.0 / math.sqrt(rho * L)  # mass normalisation: ∫ρ (norm φ)² = 1

        def phi(s: float) -> float:
            return norm * float(cantilever_mode_shape(s, L, root))

        def arm(x0: float) -> float:  # R₁(x0) = ρ∫ (s − x0) φ₁ ds, with R₁(0) = P₁
            return (
                rho * integrate.quad(lambda s: (s - x0) * phi(s), x0, L, epsabs=0, epsrel=1e-12)[0]
            )

        p1 = arm(0.0)
        r1 = p1 if x == 0.0 else arm(x)
        g1 = rho * integrate.quad(phi, 0.0, L, epsabs=0, epsrel=1e-12)[0]
        return {"integrals": np.array([p1, r1, g1])}

    def decode(z: Mapping[str, NDArray[np.float64]]) -> tuple[float, ...]:
        return tuple(float_array(z["integrals"], (3,)).tolist())

    inputs = (float(length_m), float(density_kg_m), float(position_m))
    return cached("free-mode-integrals", _CACHE_VERSION, inputs, build, decode)


def discretise_foh(
    A: NDArray[np.float64],
    B: NDArray[np.float64],
    C: NDArray[np.float64],
    D: NDArray[np.float64],
    sample_period_s: float,
) -> tuple[NDArray[np.float64], ...]:
    """(Φ, Γ, C_d, D_d): the exact first-order-hold discretisation of the continuous system
    (A, B, C, D) for period ``sample_period_s`` [s] (``scipy.signal.cont2discrete``,
    ``method="foh"``), computed once per system and then read from the disk cache."""
    A, B, C, D = (np.asarray(m, dtype=float) for m in (A, B, C, D))
    n, m = B.shape
    shapes = ((n, n), (n, m), (C.shape[0], n), (C.shape[0], m))

    def build() -> dict[str, NDArray[np.float64]]:
        from scipy import signal

        Phi, Gam, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), sample_period_s, method="foh")
        return {"phi": Phi, "gamma": Gam, "c": Cd, "d": Dd}

    def decode(z: Mapping[str, NDArray[np.float64]]) -> tuple[NDArray[np.float64], ...]:
        names = ("phi", "gamma", "c", "d")
        return tuple(float_array(z[k], s) for k, s in zip(names, shapes, strict=True))

    inputs = (A, B, C, D, float(sample_period_s))
    return cached("foh-discretisation", _CACHE_VERSION, inputs, build, decode)


def transfer_functions(
    model: FreeMotionModel, sample_period_s: float
) -> tuple[tuple[NDArray[np.float64], NDArray[np.float64]], ...]:
    """Discrete transfer functions (b, a) from θu and from g cos θu to Γ^p at the model's
    output position (Γ1^p at the clamp); ``scipy.signal.ss2tf`` once per discrete model,
    then read from the disk cache."""
    Phi, Gam, C, D = model.discrete_state_space(sample_period_s)
    n = Phi.shape[0]

    def build() -> dict[str, NDArray[np.float64]]:
        from scipy import signal

        out = {}
        for k in range(2):
            b, a = signal.ss2tf(Phi, Gam[:, k : k + 1], C, D[:, k : k + 1])
            out[f"b{k}"] = np.asarray(b[0], dtype=float)
            out[f"a{k}"] = np.asarray(a, dtype=float)
        return out

    def decode(z: Mapping[str, NDArray[np.float64]]) -> tuple:
        return tuple(
            (float_array(z[f"b{k}"], (n + 1,)), float_array(z[f"a{k}"], (n + 1,))) for k in range(2)
        )

    inputs = (Phi, Gam, C, D)
    return cached("free-motion-transfer-functions", _CACHE_VERSION, inputs, build, decode)


class FreeMotionPredictor:
    """Γ^p of the free-motion model, one sample at a time or over arrays, with one state.

    Γ^p is the moment at the model's ``output_position_m`` x (the base moment Γ1^p at the
    default x = 0; the same class predicts the second gauge's Γ2^p from a model at x2).
    The discrete model (first-order hold, :meth:`FreeMotionModel.discrete_state_space`) is
    used as its two transfer functions, from θu and from g cos θu to Γ^p, which share one
    denominator. A free-motion segment starts at static equilibrium on the attitude θ0 of
    its first sample (:meth:`reset`); by linearity its prediction is the static moment at
    θ0, −B(x) g cos θ0 with the model's ``gravity_arm_kg`` B(x) = ρ(L − x)²/2, plus the
    zero-state response to the deviations θu − θ0 and g cos θu − g cos θ0.

    :meth:`step` advances one sample with plain floats (a transposed direct form II whose
    state is the sum of both inputs' contributions); :meth:`predict_arrays` is its array
    twin (``scipy.signal.lfilter``) and continues from the same state.

    Parameters
    ----------
    model : FreeMotionModel
    sample_period_s : float
        T [s].
    """

    __slots__ = (
        "_arrays",
        "_basis",
        "_state_matrix",
        "a_den",
        "b_gravity",
        "b_theta",
        "gravity_arm_kg",
        "gravity_m_s2",
        "static_nm",
        "theta0_rad",
        "ug0",
        "z0",
        "z1",
        "z2",
        "z3",
    )

    def __init__(self, model: FreeMotionModel, sample_period_s: float) -> None:
        (bt, at), (bg, ag) = _cached_transfer_functions(model, sample_period_s)
        self._basis: NDArray[np.float64] | None = None
        if at.size != 5 or not np.allclose(at, ag, rtol=1e-12, atol=0.0):
            raise ModelError("free-motion transfer functions must share a 4th-order denominator")
        self.b_theta = tuple(float(v) for v in bt / at[0])
        self.b_gravity = tuple(float(v) for v in bg / at[0])
        self.a_den = tuple(float(v) for v in at / at[0])
        self.gravity_m_s2 = model.gravity_m_s2
        self.gravity_arm_kg = model.gravity_arm_kg
        # the same coefficients as arrays for lfilter, and the matrix that gives a DF2T
        # state from the last four inputs and outputs (see FreeMotionBlock.state_before)
        self._arrays = tuple(np.array(c) for c in (self.b_theta, self.b_gravity, self.a_den))
        self._state_matrix = _state_matrix(self.b_theta, self.b_gravity, self.a_den)
        self.reset(0.0)

    def reset(self, theta_u_rad: float) -> None:
        """Start a segment at static equilibrium on the attitude ``theta_u_rad``."""
        self.theta0_rad = theta_u_rad
        self.ug0 = self.gravity_m_s2 * math.cos(theta_u_rad)
        self.static_nm = -self.gravity_arm_kg * self.ug0  # −ρ g cos θ0 (L − x)² / 2
        self.z0 = self.z1 = self.z2 = self.z3 = 0.0

    def step(self, theta_u_rad: float) -> float:
        """Γ^p [N·m] for the next sample's attitude θu [rad]."""
        ut = theta_u_rad - self.theta0_rad
        ug = self.gravity_m_s2 * math.cos(theta_u_rad) - self.ug0
        t0, t1, t2, t3, t4 = self.b_theta
        g0, g1, g2, g3, g4 = self.b_gravity
        _, a1, a2, a3, a4 = self.a_den
        y = t0 * ut + g0 * ug + self.z0
        self.z0 = t1 * ut + g1 * ug - a1 * y + self.z1
        self.z1 = t2 * ut + g2 * ug - a2 * y + self.z2
        self.z2 = t3 * ut + g3 * ug - a3 * y + self.z3
        self.z3 = t4 * ut + g4 * ug - a4 * y
        return y + self.static_nm

    def segment_basis(self, n: int) -> NDArray[np.float64] | None:
        """The precomputed segment responses for offsets 0..n−1, or ``None`` past
        :data:`MAX_BASIS_SAMPLES` (see :class:`FreeMotionBlock`)."""
        if n > MAX_BASIS_SAMPLES:
            return None
        basis = self._basis
        if basis is None or basis.shape[0] < n:
            size = max(4096, 1 << (n - 1).bit_length())
            basis = self._basis = _segment_basis(self.b_theta, self.b_gravity, self.a_den, size)
        return basis

    def block(
        self, theta_u_rad: NDArray[np.float64], gamma1_nm: NDArray[np.float64] | None = None
    ) -> FreeMotionBlock:
        """The block response (:class:`FreeMotionBlock`) for the attitudes of a block."""
        return FreeMotionBlock(self, theta_u_rad, gamma1_nm)

    def predict_arrays(self, theta_u_rad: NDArray[np.float64]) -> NDArray[np.float64]:
        """Array twin of :meth:`step` over consecutive samples; the state moves to the end."""
        theta = np.asarray(theta_u_rad, dtype=float)
        if theta.size == 0:
            return theta.copy()
        ug = np.cos(theta)
        ug *= self.gravity_m_s2
        ug -= self.ug0
        zi = np.array((self.z0, self.z1, self.z2, self.z3))
        bt, bg, a = self._arrays
        from scipy.signal import lfilter  # the array twin only (start-up: module doc)

        pt, zt = lfilter(bt, a, theta - self.theta0_rad, zi=zi)
        pg, zg = lfilter(bg, a, ug, zi=np.zeros(4))
        self.z0, self.z1, self.z2, self.z3 = (float(v) for v in zt + zg)
        pt += pg
        pt += self.static_nm
        return pt


#: Longest segment offset [samples] of the precomputed segment responses; beyond it a
#: segment is predicted with the filters themselves (only lightly damped models need it).
MAX_BASIS_SAMPLES = 1 << 16


class FreeMotionBlock:
    """Γ^p of every free-motion segment of a block, from one pass of the filters over it.

    Γ^p is the moment at the position of the predictor's model (Γ1^p at the clamp).

    The filters run once over the whole block from rest: Y = H_t θu + H_g g cos θu. A
    segment that starts at sample r on the attitude θ0 with the deviation-form state z_seg
    of :class:`FreeMotionPredictor` (zero after a reset) then predicts, by linearity,

        Γ^p(r + m) = static(θ0) + Y(r + m) − θ0 S_t(m) − g cos θ0 S_g(m)
                      − ZI(m; s(r − 1) − z_seg)

    with S_t, S_g the step responses of H_t and H_g, s(r − 1) the block pass's filter state
    before r and ZI(m; s) the zero-input response of a state s (it depends on the shared
    denominator only). The step and zero-input responses are precomputed per model, so a
    segment costs one small matrix product instead of two filter runs.

    Parameters
    ----------
    predictor : FreeMotionPredictor
        The model (its coefficients; its state is the segment state at the block start).
    theta_u_rad : ndarray
        θu of the block's samples [rad].
    gamma1_nm : ndarray, optional
        The measured moment at the model's position (Γ1 at the clamp) of the block's
        samples [N·m], for :meth:`residue`.
    """

    def __init__(
        self,
        predictor: FreeMotionPredictor,
        theta_u_rad: NDArray[np.float64],
        gamma1_nm: NDArray[np.float64] | None = None,
    ) -> None:
        self.predictor = predictor
        self.theta = np.asarray(theta_u_rad, dtype=float)
        self.ug = np.cos(self.theta)
        self.ug *= predictor.gravity_m_s2
        bt, bg, a = predictor._arrays
        from scipy.signal import lfilter  # the array twin only (start-up: module doc)

        self.y = lfilter(bt, a, self.theta)
        self.y += lfilter(bg, a, self.ug)  # Y = H_t θu + H_g g cos θu
        self.gamma1_less_y = None if gamma1_nm is None else np.subtract(gamma1_nm, self.y)
        self._window = np.empty(12)  # the last four θ, g cos θ, Y before a segment

    def state_before(self, r: int) -> NDArray[np.float64]:
        """The block pass's DF2T state after sample r − 1 (zero before the block).

        z_i[n] = Σ_j (b_t,i+1+j θ[n−j] + b_g,i+1+j u[n−j] − a_i+1+j Y[n−j]), n = r − 1:
        both paths share the denominator, so their outputs enter as the sum Y.
        """
        window = self._window
        if r >= 4:
            window[0:4], window[4:8], window[8:12] = (
                self.theta[r - 4 : r],
                self.ug[r - 4 : r],
                self.y[r - 4 : r],
            )
        else:  # zeros before the block
            window.fill(0.0)
            for k, x in enumerate((self.theta, self.ug, self.y)):
                window[4 * k + 4 - r : 4 * k + 4] = x[:r]
        return self.predictor._state_matrix @ window

    def segment(self, r: int) -> tuple[int, NDArray[np.float64]]:
        """(r, coefficients) of the segment that the predictor's state describes, starting
        at block sample r: Γ^p = Y + basis @ coefficients (see :meth:`predict`)."""
        p = self.predictor
        coeffs = np.array((-p.theta0_rad, -p.ug0, p.static_nm, p.z0, p.z1, p.z2, p.z3))
        coeffs[3:] -= self.state_before(r)
        return r, coeffs

    def predict(
        self, seg: tuple[int, NDArray[np.float64]], lo: int, hi: int
    ) -> NDArray[np.float64]:
        """Γ^p [N·m] of segment ``seg`` over the block samples [lo, hi) (lo ≥ its start)."""
        r, coeffs = seg
        basis = self.predictor.segment_basis(hi - r)
        if basis is None:  # beyond the precomputed responses: run the filters
            return self._predict_by_filtering(seg, lo, hi)
        out = basis[lo - r : hi - r] @ coeffs
        out += self.y[lo:hi]
        return out

    def residue(
        self, seg: tuple[int, NDArray[np.float64]], lo: int, hi: int
    ) -> NDArray[np.float64]:
        """Γ − Γ^p [N·m] of segment ``seg`` over [lo, hi) (the block was given Γ)."""
        r, coeffs = seg
        basis = self.predictor.segment_basis(hi - r)
        measured = self.gamma1_less_y
        if measured is None:
            raise ModelError("FreeMotionBlock.residue needs the block's gamma1_nm")
        if basis is None:
            return measured[lo:hi] + self.y[lo:hi] - self.predict(seg, lo, hi)
        out = basis[lo - r : hi - r] @ coeffs
        np.subtract(measured[lo:hi], out, out=out)
        return out

    def _predict_by_filtering(
        self, seg: tuple[int, NDArray[np.float64]], lo: int, hi: int
    ) -> NDArray[np.float64]:
        r = seg[0]
        p = self.predictor
        saved = (p.z0, p.z1, p.z2, p.z3)
        out = p.predict_arrays(self.theta[r:hi])[lo - r :]
        p.z0, p.z1, p.z2, p.z3 = saved
        return out


@functools.lru_cache(maxsize=32)
def _cached_transfer_functions(model: FreeMotionModel, sample_period_s: float) -> tuple:
    return transfer_functions(model, sample_period_s)


@functools.lru_cache(maxsize=32)
def free_motion_model(cfg: SensorConfig, position_m: float = 0.0) -> FreeMotionModel:
    """:meth:`FreeMotionModel.from_config`, cached per configuration and output position
    ``position_m`` [m] (default 0, the base moment; it integrates modes)."""
    return FreeMotionModel.from_config(cfg, position_m)


@functools.lru_cache(maxsize=8)
def _segment_basis(
    b_theta: tuple[float, ...], b_gravity: tuple[float, ...], a_den: tuple[float, ...], n: int
) -> NDArray[np.float64]:
    """Columns S_t, S_g, 1, ZI(e_0..e_3) over n samples (see :class:`FreeMotionBlock`)."""
    from scipy.signal import lfilter  # the array twin only (start-up: module doc)

    out = np.empty((n, 7))
    ones = np.ones(n)
    out[:, 0] = lfilter(b_theta, a_den, ones)
    out[:, 1] = lfilter(b_gravity, a_den, ones)
    out[:, 2] = 1.0
    zeros = np.zeros(n)
    for i in range(4):
        out[:, 3 + i] = lfilter(b_theta, a_den, zeros, zi=np.eye(4)[i])[0]
    out.flags.writeable = False
    return out


def _state_matrix(
    b_theta: tuple[float, ...], b_gravity: tuple[float, ...], a_den: tuple[float, ...]
) -> NDArray[np.float64]:
    """M with the DF2T state z(n) = M @ [θ(n−3..n), u(n−3..n), Y(n−3..n)]."""
    m = np.zeros((4, 3, 4))  # state i, input θ / u / output Y, sample n−3 .. n
    for i in range(4):
        for j in range(4 - i):  # the term of sample n − j
            k = i + 1 + j
            m[i, :, 3 - j] = (b_theta[k], b_gravity[k], -a_den[k])
    return m.reshape(4, 12)


def predict_base_moment(
    model: FreeMotionModel, theta_u_rad: NDArray[np.float64], sample_period_s: float
) -> NDArray[np.float64]:
    """Γ^p [N·m] over a free-motion record that starts at rest (batch, ``lfilter``).

    Γ^p is the moment at the model's ``output_position_m`` (the base moment Γ1^p for the
    default model at the clamp). The system starts at static equilibrium for θu[0] (see
    :class:`FreeMotionPredictor`).
    """
    theta = np.asarray(theta_u_rad, dtype=float)
    predictor = FreeMotionPredictor(model, sample_period_s)
    predictor.reset(float(theta[0]))
    return predictor.predict_arrays(theta)
