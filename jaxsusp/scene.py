"""A run's full description: :class:`Scene` (frozen, hashable, serialisable)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields
from typing import Literal

import numpy as np

from . import neighbours as nb
from . import sizes as _sizes
from ._validation import check_finite, check_n, check_phi
from .state import DynamicsModel, DynamicsParams, check_engine
from .model import ForceModel, ForceParams, check_params

__all__ = ["Scene", "SIGMA0_FACTOR", "KN_PER_SIGMA_MIN"]

SIGMA0_FACTOR = 6.0 * math.pi
# Softest contacts accepted under stress control: k_n >= 5 σ (both in the Scene's units). The stability grid
# (docs/stability.md) measures the largest overlap ≈ 0.8 σ/k_n of the smaller radius wherever the shear stress
# drives the contacts (0.41 at k_n/σ = 2 for φ = 0.40 at σ = 1 and at σ = 1000): below the bound overlaps exceed
# ~16 % of a radius and the rigid-particle model stops being meaningful.
KN_PER_SIGMA_MIN = 5.0
_OMIT_IF_DEFAULT = {"solver": "sequential", "preconditioner": "block_jacobi", "engine": "jax", "allow_soft_contacts": False,
                    "contacts": True, "step_rule": "bounded"}  # paper σ (units of σ₀ = F₀/(6πa²)) = 6π × internal stress (F₀/a²)


_REAL_FIELDS = ("phi", "radius_scale", "sigma", "shear_rate", "mu", "kn", "kt_ratio", "delta", "debye_length", "h_cut",
                "tau_n", "disp_max", "skin", "cg_rtol")
_OPTIONAL_FIELDS = ("sigma", "shear_rate")
_BOOL_FIELDS = ("einstein", "allow_soft_contacts", "contacts")


def _check_types(scene) -> None:
    """Refuse values of the wrong kind by field name (before any range check reads them as numbers)."""
    for name in _REAL_FIELDS:
        v = getattr(scene, name)
        if v is None and name in _OPTIONAL_FIELDS:
            continue
        if isinstance(v, (str, bytes, bool, np.bool_)) or not hasattr(v, "__float__") or np.ndim(v) != 0:
            raise ValueError(f"{name} must be a real number, got {v!r} ({type(v).__name__})")
    v = scene.seed
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < 0:
        raise ValueError(f"seed must be an integer >= 0, got {v!r}")
    for name in _BOOL_FIELDS:
        v = getattr(scene, name)
        if not isinstance(v, (bool, np.bool_)):
            raise ValueError(f"{name} must be True or False, got {v!r} ({type(v).__name__})")


@dataclass(frozen=True)
class Scene:
    """Everything that defines a run. Defaults are the paper's (Section II, Table I).

    Units: radii and lengths in a; σ in σ₀ = F₀/(6πa²) (paper Table I), so
    ``sigma=100`` is the paper's σ = 100; ``shear_rate`` in γ̇₀ = F₀/(6πη₀a²);
    ``kn`` in F₀/a (LF-DEM's input unit: the paper's (σ, k_n) pairs (25, 500),
    (25, 2000), (100, 2000) are used as given); ``debye_length`` λ in a.

    ``radius_scale`` multiplies preset radii (ambiguity A5): 1.0 takes Table II's values as radii in
    units of a; 1/1.29 reads them in ℓ_c with a = 1.29 ℓ_c.

    Under stress control ``kn`` must be at least :data:`KN_PER_SIGMA_MIN` × ``sigma`` (softer contacts
    overlap by more than ~16 % of a radius: docs/stability.md); ``allow_soft_contacts=True`` lifts the check.

    ``step_rule``: "bounded" (default) takes dt = disp_max over the largest velocity (sliding and affine
    included), capped at ``DynamicsParams.dt_max`` (1e-2) and at the softest contact's overdamped relaxation
    time (stable forward Euler for the springs); "lfdem" is LF-DEM's rule, the displacement bound alone (no
    cap: in a jammed, nearly static state the step grows as the velocities vanish, so the run keeps advancing
    in strain; docs/conventions.md, "Shear jamming").

    ``contacts=False`` switches contact forces (springs, friction) off: lubrication and repulsion only
    (``kn`` and ``mu`` are then unused). With contacts on, ``kn`` must be > 0.

    Numbers must be numbers: a string such as ``phi="0.78"`` is refused naming the field, so is a
    bool where a number is expected (TOML values too). ``n`` and ``seed`` are integers.

    Give exactly one of ``sigma`` (stress control, the paper's mode) and
    ``shear_rate`` (rate control), and one of ``sizes`` (a preset name
    of :data:`jaxsusp.sizes.PRESETS`, or target moments as ``"normal-m1.5-sd0.35"``:
    :data:`jaxsusp.sizes.MOMENT_NAME_FORMS`) and ``radii`` (explicit radii, any array-like: stored as a
    tuple; when given they win and ``sizes`` becomes None).
    """

    n: int = 200
    phi: float = 0.76
    sizes: str | None = "bidisperse-normal-0.2"
    radii: tuple[float, ...] | None = None
    radius_scale: float = 1.0
    sigma: float | None = 100.0
    shear_rate: float | None = None
    mu: float = 0.5
    kn: float = 2000.0
    kt_ratio: float = 0.9
    delta: float = 1e-3
    debye_length: float = 0.05
    h_cut: float = 0.5
    tau_n: float = 1e-3
    seed: int = 0
    lubrication: Literal["tangential", "normal", "none"] = "tangential"
    einstein: bool = False
    spring_scaling: Literal["lfdem", "paper"] = "lfdem"
    repulsion_convention: Literal["lfdem", "paper"] = "lfdem"
    contact_damping: Literal["relaxation", "lubrication"] = "relaxation"
    disp_max: float = 1e-3
    skin: float = 0.3
    cg_rtol: float = 1e-8
    precision: Literal["float64", "float32"] = "float64"
    solver: Literal["sequential", "fused", "numba"] = "sequential"
    preconditioner: Literal["block_jacobi", "pairs", "clusters"] = "block_jacobi"
    engine: Literal["jax", "host"] = "jax"
    allow_soft_contacts: bool = False
    contacts: bool = True
    step_rule: Literal["bounded", "lfdem"] = "bounded"

    def __post_init__(self):
        _check_types(self)
        check_n(self.n)
        check_phi(self.phi)
        if (self.sigma is None) == (self.shear_rate is None):
            raise ValueError("give exactly one of sigma (stress control) and shear_rate (rate control)")
        if self.sigma is not None:
            v = check_finite("sigma", self.sigma)
            if v <= 0:
                raise ValueError(f"sigma must be > 0 (units of sigma_0), got {v}")
        if self.shear_rate is not None:
            v = check_finite("shear_rate", self.shear_rate)
            if v <= 0:
                raise ValueError(f"shear_rate must be > 0, got {v}")
        if self.radii is not None:
            # explicit radii win over the (defaulted) preset; any array-like is normalised to a tuple of floats
            try:
                r = np.asarray(self.radii, dtype=float).ravel()
            except (TypeError, ValueError):
                raise ValueError("radii must be an array-like of numbers") from None
            object.__setattr__(self, "radii", tuple(float(x) for x in r))
            object.__setattr__(self, "sizes", None)
        if self.sizes is None and self.radii is None:
            raise ValueError("give one of sizes (a preset name) and radii (explicit radii)")
        if self.sizes is not None and self.sizes not in _sizes.PRESETS:
            _sizes.check_sizes(self.sizes)  # a name by moments, its moments reachable; else the error says why
        if self.radii is not None:
            r = np.asarray(self.radii, dtype=float)
            if r.shape != (self.n,):
                raise ValueError(f"radii must have n = {self.n} entries, got {r.shape}")
            if not np.all(np.isfinite(r)) or np.any(r <= 0):
                raise ValueError("radii must be finite and > 0")
        for name, lo, hi in (("radius_scale", 0.0, 100.0), ("disp_max", 0.0, 0.1), ("skin", 0.0, 5.0), ("cg_rtol", 0.0, 1e-2)):
            v = check_finite(name, getattr(self, name))
            if not lo < v <= hi:
                raise ValueError(f"{name} must be in ({lo}, {hi}], got {v}")
        if self.preconditioner not in ("block_jacobi", "pairs", "clusters"):
            raise ValueError(f"preconditioner must be 'block_jacobi', 'pairs' or 'clusters', got {self.preconditioner!r}")
        if self.solver == "numba":
            from .host_solver import available

            if not available():
                raise ValueError("solver='numba' needs the optional numba package: pip install 'jaxsusp[fast-cpu]'")
        if self.precision not in ("float64", "float32"):
            raise ValueError(f"precision must be 'float64' or 'float32', got {self.precision!r}")
        if self.step_rule not in ("bounded", "lfdem"):
            raise ValueError(f"step_rule must be 'bounded' (dt capped by dt_max and the contact relaxation time) "
                             f"or 'lfdem' (the displacement bound alone), got {self.step_rule!r}")
        check_engine(self.engine, self.solver, self.precision)
        if self.contacts and self.kn <= 0:
            raise ValueError(f"kn must be > 0 (contact stiffness, units F0/a), got {self.kn:g}; for a run without "
                             f"contact forces (lubrication and repulsion only) give contacts=False")
        check_params(self.force_params())
        self.force_model()  # validates the literals
        if self.sigma is not None and self.contacts and self.kn < KN_PER_SIGMA_MIN * self.sigma \
                and not self.allow_soft_contacts:
            raise ValueError(
                f"kn = {self.kn:g} is below {KN_PER_SIGMA_MIN:g} x sigma = {KN_PER_SIGMA_MIN * self.sigma:g} "
                f"(kn / sigma = {self.kn / self.sigma:.3g}): the largest overlaps would reach about "
                f"{0.8 * self.sigma / self.kn:.0%} of the smaller radius (docs/stability.md); allowed: "
                f"kn >= {KN_PER_SIGMA_MIN:g} * sigma, or allow_soft_contacts=True to run it anyway")

    def __repr__(self) -> str:
        parts = []
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "radii" and v is not None:
                a = np.asarray(v)
                v = f"<{a.size} radii: mean {a.mean():.4g}, sd {a.std():.4g}, min {a.min():.4g}, max {a.max():.4g}>"
                parts.append(f"radii={v}")
                continue
            if f.name in _OMIT_IF_DEFAULT and v == _OMIT_IF_DEFAULT[f.name]:
                continue
            parts.append(f"{f.name}={v!r}")
        return f"Scene({', '.join(parts)})"

    # -- derived objects -------------------------------------------------
    def particle_radii(self) -> np.ndarray:
        if self.radii is not None:
            return np.asarray(self.radii, dtype=np.float64)
        return self.radius_scale * _sizes.preset(self.sizes, self.n, seed=self.seed)

    def force_params(self) -> ForceParams:
        return ForceParams(
            delta=self.delta, h_cut=self.h_cut, kn=self.kn, kt_ratio=self.kt_ratio, mu=self.mu,
            tau_n=self.tau_n, F0=1.0, lam=self.debye_length, a_ref=1.0,
        )  # fmt: skip

    def force_model(self) -> ForceModel:
        contacts = self.contacts
        return ForceModel(
            lubrication=self.lubrication,
            contacts=contacts,
            friction=contacts and self.mu > 0 and self.kt_ratio > 0,
            repulsion=True,
            contact_damping=self.contact_damping,
            spring_scaling=self.spring_scaling,
            repulsion_convention=self.repulsion_convention,
        )

    def dynamics(self, spec: nb.NeighbourSpec) -> tuple[DynamicsModel, DynamicsParams]:
        model = DynamicsModel(
            force=self.force_model(),
            spec=spec,
            control="stress" if self.sigma is not None else "rate",
            einstein=self.einstein,
            solver=self.solver,
            preconditioner=self.preconditioner,
            engine=self.engine,
        )
        params = DynamicsParams(
            force=self.force_params(),
            sigma=(self.sigma or 0.0) / SIGMA0_FACTOR,
            shear_rate=self.shear_rate or 0.0,
            disp_max=self.disp_max,
            **({"spring_dt": 0.0, "dt_max": float("inf")} if self.step_rule == "lfdem" else {}),
            # float32 CG cannot reach float64 tolerances (jaxsusp.linalg): floor at 2e-6
            cg_rtol=self.cg_rtol if self.precision == "float64" else max(self.cg_rtol, 2e-6),
        )
        return model, params

    # -- serialisation ---------------------------------------------------
    def to_json(self) -> str:
        d = asdict(self)
        for name, default in _OMIT_IF_DEFAULT.items():  # fields added later: old files and hashes stay valid
            if d.get(name) == default:
                d.pop(name)
        return json.dumps(d, sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict) -> "Scene":
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"unknown scene keys: {sorted(unknown)}; allowed: {sorted(known)}")
        d = dict(d)
        if "contacts" not in d and d.get("kn") == 0:  # files written before the field: kn = 0 meant no contacts
            d["contacts"] = False
        if d.get("radii") is not None:
            d["radii"] = tuple(float(x) for x in d["radii"])
        return cls(**d)

    @classmethod
    def from_json(cls, text: str) -> "Scene":
        return cls.from_dict(json.loads(text))
