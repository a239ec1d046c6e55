"""Every controller by name: what ``itnn train --controller`` and ``itnn compare`` build.

===================  ===================================  ==========  =====================
name                 law                                  learns      knows of the model
===================  ===================================  ==========  =====================
``nn``               law (25), the paper's NN controller  iterations  nothing of f, G
``law11``            law (11), no SVD modification        iterations  nothing of f, G
``pd_gravity``       PD + exact gravity                   no          g(q), diag M(q_d(0))
``computed_torque``  inverse dynamics of the exact model  no          exact model
``arimoto_ilc``      PD feedback + PD-type ILC            iterations  diag M(q_d(0))
``adaptive_rbf``     Slotine–Li adaptive RBF network      time        diag M(q_d(0))
===================  ===================================  ==========  =====================

``ilc`` is another name for ``arimoto_ilc``. Gains of the baselines are
scaled per joint by m_j = diag M(q_d(0)) (armature included; the Jaco's
≈ 4.3 / 2.0 kg·m²), so one bandwidth ω (rad/s) means the same closed loop on
every joint and task. The defaults came from a sweep on both shipped tasks
(see ``docs/compare``).

A controller from outside the package is named the same way everywhere
(``itnn train --controller``, ``itnn compare --controllers``, a sweep spec's
``controllers``): by an import path ``mypkg.module:factory`` (or
``path/to/file.py:factory``), or by the name an installed package gives it in
the entry-point group ``itnn_mujoco.controllers``. The factory's signature and
the protocol it must return are on ``docs/controllers.md``; :func:`resolve`
turns a name into its :class:`ControllerKind`.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import importlib.util
import inspect
import re
import sys
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

from itnn_mujoco.controllers.adaptive_rbf import AdaptiveRBF
from itnn_mujoco.controllers.base import Controller, LearningBaseline
from itnn_mujoco.controllers.computed_torque import ComputedTorque
from itnn_mujoco.controllers.ilc import ArimotoILC
from itnn_mujoco.controllers.law11 import law11_controller
from itnn_mujoco.controllers.nn import KNOWS as NN_KNOWS
from itnn_mujoco.controllers.nn import make_controller
from itnn_mujoco.controllers.pd_gravity import PDGravity
from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.errors import ConfigError

__all__ = [
    "ALIASES",
    "BASELINES",
    "CONTROLLERS",
    "ENTRY_POINT_GROUP",
    "ControllerKind",
    "build",
    "canonical",
    "installed",
    "resolve",
]

ENTRY_POINT_GROUP = "itnn_mujoco.controllers"
"""The entry-point group an installed package adds named controllers to."""


@dataclasses.dataclass(frozen=True)
class ControllerKind:
    """A controller by name: the package's own, an entry point's or an import path's.

    Attributes:
        name: the name that finds it again (registry key, entry-point name or
            ``module:factory``): what a run folder, a table row and a cell record.
        label: its name in tables.
        knows: what of the plant's model it is given.
        learns: it changes from trial to trial (a checkpoint saves its state;
            ``itnn compare`` runs a controller that does not learn for two
            trials only and repeats the last).
        build: ``(env, config, **gains) → controller``.
        takes_config: it is built from a :class:`ControllerConfig` (the task's
            ``[controller]`` table, ``--scheme``, ``--set controller.*``); a
            baseline or plugin has its own gains instead, and only the config's Ω_D
            (``segments.omega_d``, the precision of ``converged_iteration``)
            applies to it.
        takes_state: ``build`` takes ``state=`` (a ``state_dict()`` to start from).
        evaluable: ``itnn eval RUN`` can rebuild it from its run folder (the
            checkpoint of one that learns, the recorded gains of one that does not).
        source: where it comes from: ``itnn_mujoco``, ``entry point NAME = VALUE``
            (with its distribution) or ``import path``.
        origin: the file of a plugin's factory (None for the package's own).
        factory: what ``build`` calls with the gains (a baseline's class, a
            plugin's factory; None for the NN's).
    """

    name: str
    label: str
    knows: str
    learns: bool
    build: Callable[..., Controller]
    takes_config: bool = False
    takes_state: bool = False
    evaluable: bool = True
    source: str = "itnn_mujoco"
    origin: str | None = None
    factory: Any = dataclasses.field(default=None, compare=False, repr=False)

    def rebuild_gains(self, recorded: dict[str, Any]) -> dict[str, Any]:
        """The gains of a run's ``summary.json`` ``config`` that ``build`` takes back
        (``gains()`` may report derived figures too, e.g. the RBF network's centre count)."""
        if self.takes_config or self.factory is None:
            return {}
        try:
            params = inspect.signature(self.factory).parameters.values()
        except (TypeError, ValueError):
            return dict(recorded)
        if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
            return dict(recorded)
        names = {p.name for p in params if p.kind is not inspect.Parameter.POSITIONAL_ONLY}
        return {k: v for k, v in recorded.items() if k in names}

    @property
    def slug(self) -> str:
        """A folder-name form of :attr:`name` (a sweep's cell ids, a run's default name)."""
        if self.source == "itnn_mujoco" or _SLUG.fullmatch(self.name):
            return self.name
        return _slug(self.name)


_SLUG = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+=-]*")


def _slug(name: str) -> str:
    """``pkg.mod:factory`` → ``factory``; ``dir/file.py:make`` → ``file.make``."""
    where, _, attr = name.rpartition(":")
    stem = Path(where).stem if where.endswith(".py") else ""
    text = f"{stem}.{attr}" if stem else attr
    return re.sub(r"[^A-Za-z0-9_.+=-]", "_", text).strip("_.") or "plugin"


def _baseline(cls: type) -> Callable[..., Controller]:
    def build(env: Any, config: ControllerConfig, **gains: Any) -> Controller:
        del config  # the NN's settings: a baseline has its own gains
        try:
            return cls(env, **gains)
        except TypeError as exc:
            raise ConfigError(f"baseline {cls.name}", gains, f"gains it takes ({exc})") from None

    return build


def _nn(env: Any, config: ControllerConfig, **gains: Any) -> Controller:
    if gains:
        raise ConfigError("controller nn", gains, "no gains (set controller.* in the task)")
    return make_controller(env, config)


def _law11(env: Any, config: ControllerConfig, state: Any = None, **gains: Any) -> Controller:
    if gains:
        raise ConfigError("controller law11", gains, "no gains (set controller.* in the task)")
    return law11_controller(env, config, state)


BASELINES: dict[str, type] = {
    cls.name: cls for cls in (PDGravity, ComputedTorque, ArimotoILC, AdaptiveRBF)
}
"""The baselines' classes by name."""

CONTROLLERS: dict[str, ControllerKind] = {
    k.name: k
    for k in (
        ControllerKind("nn", "NN, law (25)", NN_KNOWS, True, _nn, takes_config=True),
        ControllerKind(
            "law11", "NN, law (11)", NN_KNOWS, True, _law11, takes_config=True, takes_state=True
        ),
        *(
            ControllerKind(
                cls.name,
                label,
                cls.knows,
                issubclass(cls, LearningBaseline),
                _baseline(cls),
                factory=cls,
            )
            for cls, label in (
                (PDGravity, "PD + gravity"),
                (ComputedTorque, "computed torque (exact model)"),
                (ArimotoILC, "Arimoto PD-type ILC"),
                (AdaptiveRBF, "adaptive RBF (Slotine–Li)"),
            )
        ),
    )
}
"""Every controller the package ships, by name."""

ALIASES = {"ilc": "arimoto_ilc"}


# ------------------------------------------------------------------ plugins
def installed() -> dict[str, metadata.EntryPoint]:
    """The controllers installed packages add (entry-point group ``itnn_mujoco.controllers``)."""
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _valid_names() -> str:
    names = [*CONTROLLERS, *ALIASES, *installed()]
    return "one of " + ", ".join(names) + ", or an import path module:factory"


def _load_file(path: Path, value: str) -> Any:
    """The module of a ``file.py`` (one module per file and content, in sys.modules)."""
    digest = hashlib.sha256(str(path).encode()).hexdigest()[:12]
    modname = f"itnn_plugin_{re.sub(r'[^A-Za-z0-9_]', '_', path.stem)}_{digest}"
    if modname in sys.modules:
        return sys.modules[modname]
    spec = importlib.util.spec_from_file_location(modname, path)
    if spec is None or spec.loader is None:
        raise ConfigError("controller", value, "an importable Python file before ':'")
    module = importlib.util.module_from_spec(spec)
    sys.modules[modname] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[modname]
        raise
    return module


def _import(value: str) -> Any:
    """The object ``module:attr`` (or ``file.py:attr``) names; ConfigError naming ``value``."""
    where, _, attr = value.rpartition(":")
    if not where or not attr:
        raise ConfigError("controller", value, "an import path module:factory")
    try:
        if where.endswith(".py"):
            path = Path(where).expanduser().resolve()
            if not path.is_file():
                raise ConfigError("controller", value, f"an existing Python file ({path} is none)")
            obj = _load_file(path, value)
        else:
            obj = importlib.import_module(where)
    except ConfigError:
        raise
    except ImportError as exc:
        raise ConfigError("controller", value, f"an importable module {where!r} ({exc})") from None
    except Exception as exc:
        raise ConfigError(
            "controller", value, f"a module that imports ({type(exc).__name__}: {exc})"
        ) from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ConfigError(
                "controller", value, f"a factory {attr!r} in {where} (it has none)"
            ) from None
    return obj


def _plugin_kind(name: str, factory: Any, source: str) -> ControllerKind:
    """The kind of a user's factory (see docs/controllers.md)."""
    if not callable(factory):
        raise ConfigError(
            "controller", name, f"a callable factory (it names a {type(factory).__name__})"
        )
    takes_config = bool(getattr(factory, "takes_config", False))

    def build(env: Any, config: ControllerConfig, **gains: Any) -> Controller:
        args = (env, config) if takes_config else (env,)
        try:
            inspect.signature(factory).bind(*args, **gains)
        except TypeError as exc:
            raise ConfigError(
                f"controller {name}", gains, f"gains its factory takes ({exc})"
            ) from None
        except ValueError:  # no signature to check (a builtin): let the call tell
            pass
        ctrl = factory(*args, **gains)
        if not isinstance(ctrl, Controller):
            raise ConfigError(
                "controller",
                name,
                "a factory returning a Controller (iteration, start_trial, act, observe, "
                f"end_trial); it returned {type(ctrl).__name__}",
            )
        return ctrl

    try:
        origin = inspect.getsourcefile(inspect.unwrap(factory))
    except TypeError:
        origin = None
    return ControllerKind(
        name=name,
        label=str(getattr(factory, "label", name)),
        knows=str(getattr(factory, "knows", "(not declared)")),
        learns=bool(getattr(factory, "learns", True)),
        build=build,
        takes_config=takes_config,
        source=source,
        origin=origin,
        factory=factory,
    )


@functools.lru_cache(maxsize=64)
def _resolve_plugin(name: str) -> ControllerKind:
    if ":" in name:
        return _plugin_kind(name, _import(name), "import path")
    eps = installed()
    if name not in eps:
        raise ConfigError("controller", name, _valid_names())
    ep = eps[name]
    try:
        factory = ep.load()
    except Exception as exc:
        raise ConfigError(
            "controller",
            name,
            f"an entry point that loads ({ep.group}: {ep.name} = {ep.value}: "
            f"{type(exc).__name__}: {exc})",
        ) from None
    dist = getattr(ep, "dist", None)
    where = f" of {dist.name}" if dist is not None else ""
    return _plugin_kind(name, factory, f"entry point {ep.name} = {ep.value}{where}")


def resolve(name: str) -> ControllerKind:
    """The controller ``name``: a key of :data:`CONTROLLERS` (or an alias), an
    installed entry point's name, or an import path ``module:factory``.

    Raises:
        ConfigError: nothing by that name (the message lists the valid ones), an
            import path that does not import, or names no callable.
    """
    if not isinstance(name, str) or not name:
        raise ConfigError("controller", name, _valid_names())
    name = ALIASES.get(name, name)
    if name in CONTROLLERS:
        return CONTROLLERS[name]
    return _resolve_plugin(name)


def canonical(name: str) -> str:
    """The name of ``name``'s controller (an alias resolved); ConfigError listing the valid ones."""
    return resolve(name).name


def build(name: str, env: Any, config: ControllerConfig, **gains: Any) -> Controller:
    """The controller ``name`` on ``env`` (``config``: the NN's settings; ``gains``: a baseline's).

    Raises:
        ConfigError: unknown name (the message lists the valid ones) or a bad gain.
    """
    return resolve(name).build(env, config, **gains)
