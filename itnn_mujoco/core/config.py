"""The controller's settings: everything the paper leaves open (ALGORITHM.md §7).

One frozen, validated :class:`ControllerConfig` holds γ, c, T, η, μ', ε, K,
Λ, the basis, the initial weights of unreached instants, the data window and
the segmented-training regions. :meth:`ControllerConfig.paper` is the paper's
plain scheme, every departure off; the defaults are the tuned scheme used by
the shipped tasks, and each departure is a named field:

=====================  =========  ==========  =================================
setting                paper      tuned       departure
=====================  =========  ==========  =================================
``init``               ``zero``   neighbour   an instant never trained, and
                                              every instant past a segment
                                              when training extends, starts
                                              from the last trained
                                              instant's Ŵ and F
``window``             ``0``      ``2``       instant k also learns from the
                                              samples k−w … k+w of a trial
``position_learning``  ``0``      ``0.5``     after each full trial within
                                              Ω_D the output target grows by
                                              β C_pos (x_d − x): removes the
                                              position error that tracking
                                              z = q̇ + Λq at the samples
                                              leaves (the integrator's)
``position_leakage``   ``0``      ``0.1``     that correction decays by
                                              (1 − ℓ) per trial (robust ILC)
``forgetting``         ``1``      ``1``       ρ < 1: exponentially weighted
                                              least squares, F ≤ F(k, 0)
``prior_scale``        ``1``      ``100``     κ: F(k, 0) = κγ I, the floor
                                              keeps cγ (the prior's two roles
                                              apart: a trial's update fits
                                              its own sample)
``error_weighting``    off        on          samples weighted by
                                              1/max(e, Ω_D)² (weighted least
                                              squares: a sample far from x_d
                                              carries a larger modelling error;
                                              F ≤ F(k, 0) per direction)
``floor``              ``0``      ``1``       Ḡ = symmetric part of Ĝ with its
                                              eigenvalues lifted to ≥ ϑcγ‖φ‖
                                              (replaces the threshold rule:
                                              SPD, continuous, no SVD choice)
``probe``              ``0``      ``0.2``     a > 0: the floor's metric measured:
                                              the first visits of each instant
                                              add a random ±a ū torque and G is
                                              measured with it (Ḡ ≥ ϑ P(k),
                                              P ≈ G; no γ, c in the floor);
                                              off: see docs/algorithm.md §9;
                                              ``probe_axis`` time or iteration
                                              (``probe_clamp``: how P is kept
                                              SPD, off-by-default option, §9)
``probe_run_floor``    ``0``      ``1``       each window's P(k) ⪰ c P̄ (the
                                              run-wide estimate): no window reads
                                              a direction's coupling below c ×
                                              the run's
``one_off_ratio``      ``0``      ``0``       with the probe, a sample whose
                                              residual against P(k) is > c × its
                                              neighbours' median and did not
                                              occur in the previous
                                              trial (a one-off contact) enters
                                              no update (c = 6: see §9, off by
                                              default)
``probe_scale``        off        off         with the probe, each joint's dither
                                              a ū shrunk by g₀P₀ᵢᵢ / Ḡᵢᵢ(k) where
                                              the run's coupling exceeds the
                                              prior's (light wrists: §9)
``retraction``         ``0``      ``6``       with the probe, an instant whose
                                              probed visit had an event (c × the
                                              local median residual) near it
                                              drops its probed samples at its
                                              first unprobed visit (§9)
``settle``             ``0``      ``10``      once M trials within Ω_D lower
                                              the error by < 10 %, the
                                              networks stop updating; a
                                              trial that leaves Ω_D or
                                              triples the error reopens them
``segments.``          off        on          Ω_D judged with the initial
``reset_allowance``                           error's decay e^{−λt} allowed for
=====================  =========  ==========  =================================

docs/algorithm.md §9 gives the reasoning and the measurements.

Size: about 620 lines: one validated config, as the project keeps it; every field
carries its documentation, and the scheme rule (paper, tuned, with_scheme) and the
checks between settings sit beside the fields they read.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np

from itnn_mujoco.errors import ConfigError
from itnn_mujoco.schema import check, check_finite, doc, from_mapping, to_mapping

__all__ = ["BasisConfig", "ControllerConfig", "SegmentConfig", "without_removed"]

BasisKind = Literal["constant", "taylor", "rbf", "high_order", "fuzzy"]


@dataclasses.dataclass(frozen=True)
class BasisConfig:
    """Basis functions φ(k, x) of every local network.

    Each basis reads the scaled deviation from the desired state,
    ξ = (x − x_d(k)) / scale, so the networks are local to the trajectory.
    """

    kind: BasisKind = doc("constant", "constant [1], taylor [1, ξ], rbf, high_order or fuzzy")
    scale: tuple[float, ...] = doc(
        (1.0,),
        "deviation scale: one value for all states, two values (positions, "
        "velocities) for a robot state (q, q̇), or one per state component",
    )
    width: float = doc(1.0, "rbf/fuzzy: Gaussian width σ, in units of ξ")
    offset: float = doc(1.0, "rbf/fuzzy: centres at 0 and ±offset along each axis of ξ")
    degree: int = doc(2, "high_order: all monomials of ξ of total degree ≤ degree")

    def __post_init__(self) -> None:
        check_finite(self)
        check(
            len(self.scale) >= 1 and all(s > 0 for s in self.scale),
            "scale",
            self.scale,
            "a list of positive numbers",
        )
        check(self.width > 0, "width", self.width, "a positive number")
        check(self.offset > 0, "offset", self.offset, "a positive number")
        check(1 <= self.degree <= 4, "degree", self.degree, "an integer in 1..4")

    def scale_vector(self, m: int) -> np.ndarray:
        """The scale for a state of dimension ``m``, shape (m,)."""
        s = self.scale
        if len(s) == 1:
            return np.full(m, s[0])
        if len(s) == 2 and m % 2 == 0:
            return np.repeat(np.asarray(s, float), m // 2)
        check(len(s) == m, "scale", s, f"1, 2 or {m} values for a state of dimension {m}")
        return np.asarray(s, float)


@dataclasses.dataclass(frozen=True)
class SegmentConfig:
    """Segmented training (paper Section IV, end).

    The error measure is the maximum absolute joint error max_j |q_d − q|
    (rad) on a robot, max |x_d − x| on a generic plant.
    """

    enabled: bool = doc(True, "split the trajectory where the error leaves Ω")
    omega: float = doc(0.2, "Ω: region bound on the error (rad); a trial stops when it leaves Ω")
    omega_d: float = doc(0.005, "Ω_D: precision that lets training extend past a split (rad)")
    extend: Literal["end", "next"] = doc(
        "end", "after Ω_D is met: extend to the end (paper) or only to the next split point"
    )
    reset_allowance: bool = doc(
        True,
        "judge Ω_D with the initial error's decay allowed for: joint j's error at time t "
        "counts as |e_j(t)| − |e_j(0)| e^{−λ_j t} (robot outputs z = q̇ + Λq; false: the paper, "
        "and what the paper scheme uses)",
    )

    def __post_init__(self) -> None:
        check_finite(self)
        check(self.omega > 0, "omega", self.omega, "a positive number")
        check(
            0 < self.omega_d < self.omega,
            "omega_d",
            self.omega_d,
            f"a number in (0, omega = {self.omega})",
        )


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """Settings of the iterative-training NN controller (paper eqs. (6)–(25)).

    The defaults are the tuned scheme; :meth:`paper` is the plain scheme.
    """

    gamma: float = doc(
        0.6,
        "γ: initial covariance F(k, 0) = γ I (tuned: κγ I; with the probe γ is only that "
        "prior, without it also the floor's scale cγ, which needs γ sized to the arm)",
    )
    c: float = doc(0.5, "c in (0, 1): intensity of the SVD modification (17)")
    threshold: float = doc(0.15, "T > 0: singular-value threshold of the modification")
    eta: float = doc(0.0, "η ≥ 0: bound of the modelling error ε₁ (dead zone)")
    mu: float = doc(0.01, "μ' ≥ 0: normalised bound of the modelling error ε₂ u (dead zone)")
    epsilon: float = doc(1e-3, "ε > 0 of the dead-zone width δ̄² = α(δ² + εδ)")
    gain: tuple[float, ...] = doc((0.0,), "K: one value or one per output; |τK| < 1")
    Lambda: tuple[float, ...] = doc(
        (10.0,), "Λ (1/s): robot output z = q̇ + Λ q; one value or one per joint"
    )
    modification: bool = doc(True, "law (25) with the SVD modification; false: law (11)")
    init: Literal["zero", "neighbour"] = doc(
        "neighbour",
        "weights of instants not yet trained within Ω: zero (paper) or copied from the last "
        "trained neighbour (also past a segment when training extends)",
    )
    window: int = doc(2, "w ≥ 0: instant k also learns from samples k−w … k+w of a trial")
    forgetting: float = doc(
        1.0,
        "ρ in (0, 1]: exponential forgetting of old trials (1: the paper's least squares); "
        "every eigenvalue of F is then kept ≤ the prior's (F ≤ F(k, 0) per direction)",
    )
    prior_scale: float = doc(
        100.0,
        "κ ≥ 1: the weights' prior covariance is F(k, 0) = κγ I while the trial-0 coupling "
        "(the floor g₀ = ϑcγ‖φ‖) keeps γ (1: the paper, where one γ is both); κγ‖Ȳ‖² ≫ 1 "
        "makes a trial's update reproduce its own sample",
    )
    error_weighting: bool = doc(
        True,
        "samples weighted by 1/max(e, Ω_D)², e the trial's error at the sample (weighted "
        "least squares: the local networks model f near x_d, so a sample taken farther "
        "away carries a larger modelling error); applied as a per-instant forgetting "
        "ρ = min(1, (max(e_i, Ω_D)/max(e_{i−1}, Ω_D))²) of the earlier trials, every eigenvalue "
        "of F kept ≤ κγ (F ≤ F(k, 0))",
    )
    position_learning: float = doc(
        0.5,
        "β in [0, 1]: after each trial the output target z_d(k) grows by β Λ (q_d − q)(k) "
        "(an integral correction along iterations; 0: the paper's fixed target)",
    )
    position_leakage: float = doc(
        0.1, "ℓ in [0, 1): the target correction decays by (1 − ℓ) per trial (robustness)"
    )
    svd_alignment: bool = doc(
        False,
        "tie-break the SVD of Ĝ where it is not unique (zero singular values): "
        "left null vectors aligned with the right ones (false: as LAPACK returns them)",
    )
    floor: float = doc(
        1.0,
        "ϑ ≥ 0: instead of the threshold rule, Ḡ's singular values are lifted to at least "
        "g₀ = ϑ c γ ‖φ‖ (ϑ = 1: the trial-0 coupling; for an SPD G, e.g. a torque-driven "
        "arm); 0: the paper's threshold rule with T",
    )
    probe: float = doc(
        0.2,
        "a in [0, 0.5]: with the floor, the first `probe_trials` visits of each instant (and "
        "further ones until its window is measured, at most 3 × `probe_trials`) add "
        "a random ±a × torque limit to each joint's torque, and the floor's metric becomes "
        "the coupling P(k) ≈ G measured with it (Ḡ ≥ ϑ‖φ‖P; before any measurement P₀: an "
        "output error of Ω commands the torque limit); 0: Ḡ ≥ ϑcγ‖φ‖ I. Needs the plant's "
        "declared input limits",
    )
    probe_trials: int = doc(
        1,
        "trials that probe each instant (its first visits; more while its window is not "
        "measured, at most 3 × probe_trials)",
    )
    probe_run_floor: float = doc(
        1.0,
        "c ≥ 0: each window's measured P(k) is lifted to ≥ c P̄ in every direction (Loewner "
        "order), P̄ the probe's estimate over the whole run: a window never counts the arm "
        "as less mobile than c times its run-wide coupling (under-estimating G makes the "
        "feedback unstable, over-estimating it only softer); 0: the window alone",
    )
    probe_scale: bool = doc(
        False,
        "with the probe: each joint's dither ±a ū_i is multiplied by min(1, g₀P₀,ii / "
        "Ḡ_ii(k)), Ḡ(k) the controller's coupling at x_d(k): its one-step effect on the "
        "output stays what the prior intends (a fraction a of Ω) on arms whose motors "
        "out-accelerate the prior (core/probe_scale.py); false: ±a ū_i",
    )
    probe_clamp: Literal["relative", "confidence", "resolved"] = doc(
        "relative",
        "how the probe's measured P keeps positive definite: 'relative' each eigenvalue "
        "≥ 0.05 × the largest (in the prior's metric); 'confidence' each ≥ 2 standard "
        "errors of its own measurement (the window's residual and excitation); 'resolved' "
        "each ≥ the lower of the two (the relative clamp only where the data do not resolve "
        "the eigenvalue); both time axis only (docs/algorithm.md §9)",
    )
    one_off_ratio: float = doc(
        0.0,
        "c ≥ 0: with the probe, a sample whose residual against the probe's coupling P(k) "
        "is more than c times the median of its neighbours' (an event: a contact, an "
        "impact) and that the previous trial did not have near the same instant (a "
        "one-off) enters no update; what repeats is learned from its second occurrence "
        "(core/one_off.py); 0: every sample",
    )
    retraction: float = doc(
        6.0,
        "c ≥ 0: with the probe, an instant whose probed visit has an event (a residual "
        "against the probe's P(k) above c times its neighbours' median: a contact, an "
        "impact) within the learning window + 1 samples keeps a second estimate without "
        "its probed samples, and takes it at its first unprobed visit (core/retraction.py); "
        "0: the probed samples stay",
    )
    settle: int = doc(
        10,
        "M ≥ 0 trials: once every trial of the last 2M is full and within Ω_D and the "
        "lowest trial error of the last M is not below settle_gain × the lowest of the M "
        "before, the networks stop updating (the learning no longer lowers the error; "
        "core/settle.py); they update again after a trial that stops early, leaves Ω_D or "
        "whose error is 3× the settled one; 0: always update (the paper)",
    )
    settle_gain: float = doc(
        0.9,
        "in (0, 1): with settle = M, learning has settled when M trials improve the lowest "
        "error by less than the factor (1 − settle_gain)",
    )
    probe_axis: Literal["time", "iteration"] = doc(
        "time",
        "what the probe differences to cancel the drift f: 'time' Δa(k) = a(k) − a(k−1) "
        "within a trial; 'iteration' a_i(k) − a_{i−1}(k) between two probed trials at the "
        "same instant (also cancels what repeats at that instant: contacts, friction); "
        "'iteration' needs probe_trials ≥ 2",
    )
    basis: BasisConfig = doc(default_factory=BasisConfig, text="basis functions")
    segments: SegmentConfig = doc(default_factory=SegmentConfig, text="segmented training")

    def __post_init__(self) -> None:
        check_finite(self)
        check(self.gamma > 0, "gamma", self.gamma, "a positive number")
        check(0 < self.c < 1, "c", self.c, "a number in (0, 1)")
        check(self.threshold > 0, "threshold", self.threshold, "a positive number (T > 0)")
        check(self.eta >= 0, "eta", self.eta, "a number ≥ 0")
        check(self.mu >= 0, "mu", self.mu, "a number ≥ 0")
        check(self.epsilon > 0, "epsilon", self.epsilon, "a positive number")
        check(len(self.gain) >= 1, "gain", self.gain, "one value or one per output")
        check(
            len(self.Lambda) >= 1 and all(v > 0 for v in self.Lambda),
            "Lambda",
            self.Lambda,
            "positive numbers",
        )
        check(self.floor >= 0, "floor", self.floor, "a number ≥ 0")
        check(0 <= self.probe <= 0.5, "probe", self.probe, "a number in [0, 0.5]")
        check(
            0 <= self.probe_run_floor <= 1,
            "probe_run_floor",
            self.probe_run_floor,
            "a number in [0, 1]",
        )
        check(self.settle >= 0, "settle", self.settle, "an integer ≥ 0 (trials; 0: off)")
        check(0 < self.settle_gain < 1, "settle_gain", self.settle_gain, "a number in (0, 1)")
        check(
            self.retraction == 0 or self.retraction >= 2,
            "retraction",
            self.retraction,
            "0 (off) or a number ≥ 2 (times the local median residual)",
        )
        check(
            self.one_off_ratio == 0 or self.one_off_ratio >= 2,
            "one_off_ratio",
            self.one_off_ratio,
            "0 (off) or a number ≥ 2 (times the local median residual)",
        )
        check(
            self.probe == 0 or self.floor > 0,
            "probe",
            self.probe,
            f"0 while floor = {self.floor} (the probe measures the floor's metric)",
        )
        check(
            1 <= self.probe_trials <= 100, "probe_trials", self.probe_trials, "an integer in 1..100"
        )
        check(
            self.probe_clamp in ("relative", "confidence", "resolved"),
            "probe_clamp",
            self.probe_clamp,
            "'relative', 'confidence' or 'resolved'",
        )
        check(
            self.probe_clamp == "relative" or self.probe_axis == "time",
            "probe_clamp",
            self.probe_clamp,
            "'relative' with probe_axis 'iteration' (the other clamps need the time axis)",
        )
        check(
            self.probe_axis in ("time", "iteration"),
            "probe_axis",
            self.probe_axis,
            "'time' or 'iteration'",
        )
        check(
            self.probe == 0 or self.probe_axis == "time" or self.probe_trials >= 2,
            "probe_trials",
            self.probe_trials,
            "≥ 2 with probe_axis = 'iteration' (one difference needs two probed trials)",
        )
        check(0 <= self.window <= 50, "window", self.window, "an integer in 0..50")
        check(0 < self.forgetting <= 1, "forgetting", self.forgetting, "a number in (0, 1]")
        check(self.prior_scale >= 1, "prior_scale", self.prior_scale, "a number ≥ 1")
        check(
            0 <= self.position_learning <= 1,
            "position_learning",
            self.position_learning,
            "a number in [0, 1]",
        )
        check(
            0 <= self.position_leakage < 1,
            "position_leakage",
            self.position_leakage,
            "a number in [0, 1)",
        )

    # -- construction -----------------------------------------------------
    @classmethod
    def paper(cls, **overrides: Any) -> ControllerConfig:
        """The paper's plain scheme: every departure off."""
        return cls(**{**_paper_base(), **overrides})

    @classmethod
    def from_mapping(
        cls,
        data: Mapping[str, Any],
        *,
        source: str | Path | None = None,
        prefix: str = "controller",
    ) -> ControllerConfig:
        """Validated construction from a TOML table (see :func:`settings.from_mapping`).

        The key ``scheme = "paper"`` starts from :meth:`paper` instead of the
        tuned defaults; other keys override it.
        """
        data = dict(data)
        for name, why in _REMOVED.items():  # a removed setting: refused, not ignored
            value = data.pop(name, 0)  # its off value 0 (older run folders) is what runs
            if isinstance(value, bool) or value != 0:
                raise ConfigError(f"{prefix}.{name}", value, why, source)
        scheme = data.pop("scheme", "tuned")
        check(scheme in ("tuned", "paper"), f"{prefix}.scheme", scheme, "'tuned' or 'paper'")
        # validated against the scheme's own base: a paper table is checked as the paper
        # scheme (probe off), not as the tuned defaults with its keys on top
        base = _paper_base() if scheme == "paper" else None
        cfg = from_mapping(cls, data, source=source, prefix=prefix, base=base)
        seg = data.get("segments")
        if scheme == "paper" and isinstance(seg, Mapping) and "reset_allowance" not in seg:
            # the paper's judgement unless the table asks for the allowance
            cfg = dataclasses.replace(
                cfg, segments=dataclasses.replace(cfg.segments, reset_allowance=False)
            )
        return cfg

    def refuse_inert_probe_settings(
        self, given: Mapping[str, Any], *, key: str = "controller.{}", source: Any = None
    ) -> None:
        """Refuse a probe setting that would be silently ignored.

        ``given`` holds the settings a file or the command line named explicitly
        (field name → the value as given). While the probe is off (probe = 0) its own
        settings do nothing; one of them given with a value other than its off one
        (probe_trials 1, probe_axis 'time', probe_run_floor 0, probe_scale false, probe_clamp
        'relative', one_off_ratio 0,
        retraction 0) is an
        error naming it
        (``key`` formats its name, e.g. ``"--set controller.{}"``).

        Raises:
            ConfigError: such a setting.
        """
        if self.probe > 0:
            return
        off = ControllerConfig.paper()  # the probe's settings as the plain scheme has them
        for name, value in given.items():
            if name in _PROBE_SETTINGS and getattr(self, name) != getattr(off, name):
                raise ConfigError(
                    key.format(name),
                    value,
                    "no probe setting while the probe is off (controller.probe = 0, as "
                    "the paper scheme has it): set controller.probe in (0, 0.5] too, or "
                    "leave this key out",
                    source,
                )

    def for_scheme(self, scheme: str) -> ControllerConfig:
        """This configuration (``"tuned"``) or its plain-paper counterpart (``"paper"``).

        The paper counterpart keeps every value the paper leaves open (γ, c, T,
        η, μ', ε, K, Λ, basis, segmentation, law) and turns every departure off.
        """
        check(scheme in ("tuned", "paper"), "scheme", scheme, "'tuned' or 'paper'")
        if scheme == "tuned":
            return self
        kept = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.name not in _DEPARTURES
        }
        kept["segments"] = dataclasses.replace(self.segments, reset_allowance=False)
        return ControllerConfig.paper(**kept)

    def with_scheme(self, scheme: str) -> ControllerConfig:
        """This configuration with every departure set to ``scheme``'s value.

        The scheme rule of a command line's ``--scheme``: the values the paper
        leaves open (γ, c, T, …, the basis, the segments' Ω and Ω_D) are kept;
        every departure, ``segments.reset_allowance`` included, becomes the tuned
        default (``"tuned"``: :class:`ControllerConfig`'s defaults) or the paper's
        (``"paper"``: :meth:`paper`, the same as :meth:`for_scheme`). So
        ``ControllerConfig().with_scheme("tuned") == ControllerConfig()`` and
        ``ControllerConfig(window=5).with_scheme("paper") == ControllerConfig.paper()``.

        Raises:
            ConfigError: ``scheme`` is neither ``"tuned"`` nor ``"paper"``.
        """
        check(scheme in ("tuned", "paper"), "scheme", scheme, "'tuned' or 'paper'")
        base = ControllerConfig() if scheme == "tuned" else ControllerConfig.paper()
        kept = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.name not in _DEPARTURES
        }
        kept["segments"] = dataclasses.replace(
            self.segments, reset_allowance=base.segments.reset_allowance
        )
        return dataclasses.replace(base, **kept)

    def to_mapping(self, *, minimal: bool = False) -> dict[str, Any]:
        """All settings as a plain dict (``minimal``: only those off their defaults)."""
        return to_mapping(self, minimal=minimal)

    def replace(self, **changes: Any) -> ControllerConfig:
        return dataclasses.replace(self, **changes)

    # -- derived quantities ------------------------------------------------
    def gain_vector(self, n: int) -> np.ndarray:
        """K as a vector of n diagonal entries."""
        return _broadcast(self.gain, n, "gain")

    def lambda_vector(self, n: int) -> np.ndarray:
        """Λ as a vector of n diagonal entries (1/s)."""
        return _broadcast(self.Lambda, n, "Lambda")

    @property
    def departures(self) -> tuple[str, ...]:
        """Names of the settings in which this configuration departs from the paper
        (``segments.reset_allowance`` for the sub-table's departure)."""
        plain = ControllerConfig.paper()
        names = tuple(k for k in _DEPARTURES if getattr(self, k) != getattr(plain, k))
        if self.segments.reset_allowance != plain.segments.reset_allowance:
            names += ("segments.reset_allowance",)
        return names


_DEPARTURES = (
    "init",
    "window",
    "forgetting",
    "prior_scale",
    "error_weighting",
    "position_learning",
    "position_leakage",
    "svd_alignment",
    "floor",
    "probe",
    "probe_run_floor",
    "probe_scale",
    "one_off_ratio",
    "retraction",
    "settle",
)


def _paper_base() -> dict[str, Any]:
    """The values of every departure in the paper's plain scheme (all off)."""
    return dict(
        init="zero",
        window=0,
        forgetting=1.0,
        prior_scale=1.0,
        error_weighting=False,
        position_learning=0.0,
        position_leakage=0.0,
        svd_alignment=False,
        floor=0.0,
        probe=0.0,
        probe_run_floor=0.0,
        probe_scale=False,
        probe_clamp="relative",
        one_off_ratio=0.0,
        retraction=0.0,
        settle=0,
        segments=SegmentConfig(reset_allowance=False),
    )


# settings removed (a key with its off value 0, as older run folders store it, loads)
_REMOVED = {
    "blend": (
        "no blend key (removed in issue 31: off in both schemes, it fixed no case of "
        "the suite; docs/algorithm.md §9, 'Off in both schemes')"
    ),
}


def without_removed(mapping: Mapping[str, Any]) -> dict[str, Any]:
    """A stored config mapping (a checkpoint's, a run folder's) as it reads today: the
    removed settings at their off value dropped, and a departure added since (absent
    from it) at its off value, which is what the code that wrote it did. So it equals
    :meth:`ControllerConfig.to_mapping` of the configuration it ran with."""
    out = {
        k: v
        for k, v in mapping.items()
        if not (k in _REMOVED and not isinstance(v, bool) and v == 0)
    }
    for key, off in _paper_base().items():
        if key not in out and not isinstance(off, SegmentConfig):
            out[key] = off
    return out


# the probe's own settings (inert while probe = 0; their off values are paper()'s)
_PROBE_SETTINGS = (
    "probe_trials",
    "probe_axis",
    "probe_run_floor",
    "probe_scale",
    "probe_clamp",
    "one_off_ratio",
    "retraction",
)


def _broadcast(values: tuple[float, ...], n: int, key: str) -> np.ndarray:
    if len(values) == 1:
        return np.full(n, float(values[0]))
    check(len(values) == n, key, values, f"1 or {n} values")
    return np.asarray(values, float)
