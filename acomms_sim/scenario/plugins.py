"""Plug-ins: models a scenario names that live outside the package.

Lives here: the kinds of swappable model a scenario picks by name (``KINDS``), their
contracts (what a plug-in object must be), the resolution of a name to an object (a built-in,
``module:attr``, or an entry point an installed distribution registered), the listing of
``acomms-sim plugins`` and the check the loader runs on every plug-in a scenario names. Not
here: the built-in models (``acomms_sim.link``, ``acomms_sim.agent``) or their registries
(``build.py``), which this module reads.

Where a scenario names a model (``formation.strategy``, ``comms.loss.kind``,
``comms.mac.kind``, ``comms.phy.path_loss``, ``comms.phy.noise``, ``estimation.motion_model``,
``agents.behaviour`` and ``agents.list[].behaviour``), the name is, in this order:

1. a built-in name (``bernoulli``, ``tdma``, ...);
2. ``module:attr`` (``mylab.wedge:WedgeStrategy``; ``attr`` may be dotted), imported from
   ``sys.path``;
3. the name of an entry point in the kind's group (``acomms_sim.strategies``, ...), which an
   installed distribution declared (``pip install mylab-acomms`` makes ``strategy: wedge``
   work), as in ``[project.entry-points."acomms_sim.loss_models"] flaky = "mylab.loss:Flaky"``.

Importing a plug-in runs its code, so only names written in the scenario (or the entry
points an installed distribution registered, when that name is written) are ever imported;
listing the available names reads the distributions' metadata without importing anything, and
nothing read from a trace or results file is resolved here.

The contracts (checked when the scenario is loaded, so a wrong object is a located error):

- **strategy**: a callable ``f(positions, target, radius, **options) -> Assignment``, as
  :func:`acomms_sim.agent.formation.paper_score` (``options`` are ``candidates`` and
  ``spacing_weight``).
- **loss model**: a class (or factory) with a ``Params`` pydantic model, called as
  ``cls(params, rng)`` with the validated parameters (the mapping's other keys) and the
  link's own ``numpy.random.Generator``; what it returns has ``evaluate(dist_m) -> Verdict``
  (:class:`acomms_sim.link.loss.base.LossModel`). See :class:`LossModelPlugin`.
- **MAC**: a class (or factory) with a ``Params`` pydantic model, called as
  ``cls(params, context)`` (:class:`acomms_sim.scenario.build.MacContext`); what it returns has
  ``next_tx_time(node_index, now, airtime_s) -> float``
  (:class:`acomms_sim.link.mac.base.Mac`). See :class:`MacPlugin`.
- **path loss**: ``f(distance_m, frequency_khz, spreading) -> dB``, as
  :func:`acomms_sim.link.propagation.thorp.thorp_path_loss_db`.
- **noise**: ``f(frequency_khz, shipping, wind_mps) -> dB re uPa^2/Hz``, as
  :func:`acomms_sim.link.propagation.noise.wenz_noise_psd_db`.
- **motion model**: a class keeping :class:`acomms_sim.agent.estimation.base.MotionModel`
  (``Params``, ``dim_x``, ``initial``, ``predict``, ``delayed_position``), built as
  ``cls(cls.Params())`` for each observing agent's EKF bank (the scenario names it only).
- **agent** (behaviour): a subclass of :class:`acomms_sim.agent.behaviour.base.Behaviour`
  with a ``Params`` pydantic model (the behaviour mapping's other keys), built as
  ``cls(params)`` once per agent and run as that agent's process.
- **encoding** (``comms.message_encoding``): a class (or factory) called with no arguments,
  whose instances have ``encode(PositionMessage) -> bytes``, ``decode(bytes) ->
  PositionMessage`` and ``size_bytes() -> int`` (:class:`acomms_sim.link.packet.Encoding`), as
  :class:`acomms_sim.link.packet.CompactEncoding`.
- **traffic** (``comms.traffic``): ``f(period_s, phase_s, jitter_s, rng) -> iterator of
  generation times`` (non-decreasing, s; ``rng`` the node's own stream ``traffic/ID``), as
  :func:`acomms_sim.link.traffic.periodic_times`.
"""

from __future__ import annotations

import difflib
import importlib
import inspect
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from importlib import metadata
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from pydantic import BaseModel, ValidationError

from acomms_sim.scenario.schema import LOSS_KINDS, MAC_KINDS


class PluginError(ValueError):
    """A plug-in name that does not resolve, or an object that does not keep its contract."""


@runtime_checkable
class LossModelPlugin(Protocol):
    """What ``comms.loss.kind: NAME`` may name besides a built-in.

    Attributes
    ----------
    Params : type of pydantic.BaseModel
        The model's parameters: the keys of the loss mapping other than ``kind``, validated
        by this model (its errors are reported at their key path in the scenario).

    Notes
    -----
    Called once per directed link as ``plugin(params, rng)``: ``params`` a ``Params``
    instance, ``rng`` the link's own ``numpy.random.Generator`` (draw from nothing else, or a
    run is not reproducible). The object returned answers ``evaluate(dist_m)`` with a
    :class:`acomms_sim.link.loss.base.Verdict` for each reception, in transmit order.
    """

    Params: ClassVar[type[BaseModel]]

    def __call__(self, params: Any, rng: np.random.Generator) -> Any:
        ...


@runtime_checkable
class MacPlugin(Protocol):
    """What ``comms.mac.kind: NAME`` may name besides a built-in.

    Attributes
    ----------
    Params : type of pydantic.BaseModel
        The MAC's parameters: the keys of the mac mapping other than ``kind``.

    Notes
    -----
    Called once as ``plugin(params, context)`` with a
    :class:`acomms_sim.scenario.build.MacContext` (the node ids, the channel, the random
    streams, the longest airtime and the largest delay); the object returned answers
    ``next_tx_time(node_index, now, airtime_s)`` (s) as :class:`acomms_sim.link.mac.base.Mac`.
    """

    Params: ClassVar[type[BaseModel]]

    def __call__(self, params: Any, context: Any) -> Any:
        ...


def _needs_params(what: str, method: str) -> Callable[[Any], str | None]:
    def check(obj: Any) -> str | None:
        params = getattr(obj, "Params", None)
        if not callable(obj):
            return f"is not callable (expected {what})"
        if not (inspect.isclass(params) and issubclass(params, BaseModel)):
            return f"has no Params pydantic model (expected {what})"
        if inspect.isclass(obj) and not callable(getattr(obj, method, None)):
            return f"has no method {method}() (expected {what})"
        return None
    return check


def _callable(what: str) -> Callable[[Any], str | None]:
    def check(obj: Any) -> str | None:
        return None if callable(obj) else f"is not callable (expected {what})"
    return check


def _strategies() -> dict[str, Any]:
    from acomms_sim.agent.formation import STRATEGIES

    return dict(STRATEGIES)


def _losses() -> dict[str, Any]:
    from acomms_sim.scenario.build import LOSS_MODELS

    return dict(LOSS_MODELS)


def _macs() -> dict[str, Any]:
    from acomms_sim.scenario.build import MACS

    return dict(MACS)


def _path_losses() -> dict[str, Any]:
    from acomms_sim.scenario.build import PATH_LOSS

    return dict(PATH_LOSS)


def _noises() -> dict[str, Any]:
    from acomms_sim.scenario.build import NOISE

    return dict(NOISE)


def _behaviours() -> dict[str, Any]:
    from acomms_sim.scenario.build import BEHAVIOURS

    return dict(BEHAVIOURS)


def _motion_models() -> dict[str, Any]:
    from acomms_sim.scenario.build import MOTION_MODELS

    return dict(MOTION_MODELS)


def _motion_model_check(obj: Any) -> str | None:
    what = ("a class with a Params pydantic model, an integer dim_x and the methods "
            "initial, predict and delayed_position (acomms_sim.agent.estimation.base."
            "MotionModel)")
    if not inspect.isclass(obj):
        return f"is not a class (expected {what})"
    params = getattr(obj, "Params", None)
    if not (inspect.isclass(params) and issubclass(params, BaseModel)):
        return f"has no Params pydantic model (expected {what})"
    dim_x = getattr(obj, "dim_x", None)
    if not isinstance(dim_x, int) or dim_x < 3:
        return f"has no integer dim_x of at least 3 (expected {what})"
    for method in ("initial", "predict", "delayed_position"):
        if not callable(getattr(obj, method, None)):
            return f"has no method {method}() (expected {what})"
    try:
        params()
    except ValidationError:
        return ("has a Params model without defaults for every field (the scenario names a "
                "motion model only, so its defaults apply)")
    return None


def _behaviour_check(obj: Any) -> str | None:
    from acomms_sim.agent.behaviour.base import Behaviour

    what = ("a subclass of acomms_sim.agent.behaviour.base.Behaviour with a Params pydantic "
            "model")
    if not (inspect.isclass(obj) and issubclass(obj, Behaviour)):
        return f"is not a Behaviour subclass (expected {what})"
    params = getattr(obj, "Params", None)
    if not (inspect.isclass(params) and issubclass(params, BaseModel)):
        return f"has no Params pydantic model (expected {what})"
    return None


def _encodings() -> dict[str, Any]:
    from acomms_sim.scenario.build import ENCODINGS

    return dict(ENCODINGS)


def _traffics() -> dict[str, Any]:
    from acomms_sim.scenario.build import TRAFFIC

    return dict(TRAFFIC)


def _encoding_check(obj: Any) -> str | None:
    what = "a class whose instances have encode(message), decode(data) and size_bytes()"
    if not callable(obj):
        return f"is not callable (expected {what})"
    if inspect.isclass(obj):
        missing = [m for m in ("encode", "decode", "size_bytes")
                   if not callable(getattr(obj, m, None))]
        if missing:
            return f"has no method {missing[0]}() (expected {what})"
    return None


@dataclass(frozen=True)
class Kind:
    """One kind of swappable model."""

    name: str
    """As ``acomms-sim plugins`` shows it."""
    key: str
    """The scenario key that names one."""
    group: str | None
    """Its entry-point group (None: built-ins and ``module:attr`` only)."""
    builtins: Callable[[], dict[str, Any]]
    check: Callable[[Any], str | None]
    """None if an object keeps the contract, else what is wrong (after "NAME ")."""
    params: bool
    """Does a plug-in declare ``Params`` (the mapping's other keys)?"""
    names: tuple[str, ...]
    """The built-in names (known without importing the models)."""


KINDS: dict[str, Kind] = {k.name: k for k in (
    Kind("strategy", "formation.strategy", "acomms_sim.strategies", _strategies,
         _callable("f(positions, target, radius, **options) -> Assignment"), False,
         ("paper_score", "assignment")),
    Kind("loss", "comms.loss.kind", "acomms_sim.loss_models", _losses,
         _needs_params("a class with a Params pydantic model whose instances have "
                       "evaluate(dist_m)", "evaluate"), True, LOSS_KINDS),
    Kind("mac", "comms.mac.kind", "acomms_sim.macs", _macs,
         _needs_params("a class with a Params pydantic model whose instances have "
                       "next_tx_time(node_index, now, airtime_s)", "next_tx_time"), True,
         MAC_KINDS),
    Kind("path_loss", "comms.phy.path_loss", "acomms_sim.propagation", _path_losses,
         _callable("f(distance_m, frequency_khz, spreading) -> dB"), False, ("thorp",)),
    Kind("noise", "comms.phy.noise", None, _noises,
         _callable("f(frequency_khz, shipping, wind_mps) -> dB re uPa^2/Hz"), False,
         ("wenz",)),
    Kind("agent", "agents.behaviour", "acomms_sim.agents", _behaviours, _behaviour_check, True,
         ("paper",)),
    Kind("motion_model", "estimation.motion_model", "acomms_sim.motion_models", _motion_models,
         _motion_model_check, False, ("closed_loop", "constant_velocity")),
    Kind("encoding", "comms.message_encoding", "acomms_sim.encodings", _encodings,
         _encoding_check, False, ("compact", "float64")),
    Kind("traffic", "comms.traffic", "acomms_sim.traffic", _traffics,
         _callable("f(period_s, phase_s, jitter_s, rng) -> iterator of times"), False,
         ("periodic", "poisson")),
)}
"""Every kind of model a scenario can name, by the name ``acomms-sim plugins`` shows."""


@dataclass(frozen=True)
class Plugin:
    """A resolved name."""

    kind: str
    name: str
    obj: Any
    origin: str
    """``built-in``, ``module`` (a ``module:attr`` outside any distribution) or the
    distribution's name."""
    version: str | None = None
    """The distribution's version (None for built-ins and bare modules)."""
    module: str | None = None

    @property
    def builtin(self) -> bool:
        return self.origin == "built-in"


def _entry_points(group: str) -> Iterator[metadata.EntryPoint]:
    seen = set()
    for ep in metadata.entry_points(group=group):
        if ep.name not in seen:  # the first on sys.path wins, as for an import
            seen.add(ep.name)
            yield ep


def _distribution_of(module: str) -> tuple[str, str | None]:
    top = module.split(".")[0]
    names = metadata.packages_distributions().get(top) or []
    for name in names:
        try:
            return name, metadata.version(name)
        except metadata.PackageNotFoundError:  # pragma: no cover - metadata and files disagree
            continue
    return "module", None


def _import(target: str) -> Any:
    module, _, attr = target.partition(":")
    if not module or not attr:
        raise PluginError(f"{target!r} is not MODULE:ATTR (expected e.g. mylab.wedge:Wedge)")
    try:
        obj: Any = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        raise PluginError(f"cannot import {module!r} for {target!r}: {exc} (expected a module "
                          "on sys.path or in an installed distribution)") from None
    except Exception as exc:  # a plug-in's own code failing is the user's to see, located
        raise PluginError(f"importing {module!r} for {target!r} failed: "
                          f"{type(exc).__name__}: {exc}") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise PluginError(f"{module!r} has no attribute {attr!r} (for {target!r})")
        obj = getattr(obj, part)
    return obj


def resolve(kind: str, name: str) -> Plugin:
    """The object ``name`` stands for as a model of ``kind`` (a key of ``KINDS``).

    Raises
    ------
    PluginError
        The name resolves to nothing, its import fails, or the object does not keep the
        kind's contract; the message says which, without a traceback.
    """
    k = KINDS[kind]
    if name in k.names:
        return Plugin(kind, name, k.builtins()[name], "built-in")
    builtins = k.names
    if ":" in name:
        obj = _import(name)
        origin, version = _distribution_of(name.partition(":")[0])
        plugin = Plugin(kind, name, obj, origin, version, name.partition(":")[0])
    else:
        ep = next((e for e in _entry_points(k.group) if e.name == name), None) if k.group \
            else None
        if ep is None:
            choices = [*builtins, *(e.name for e in _entry_points(k.group))] if k.group \
                else list(builtins)
            close = difflib.get_close_matches(name, choices, n=1)
            raise PluginError(
                f"unknown kind {name!r}" + (f"; did you mean {close[0]!r}?" if close else "")
                + f" (expected one of: {', '.join(choices)}, or MODULE:ATTR)")
        try:
            obj = ep.load()
        except Exception as exc:
            raise PluginError(f"loading entry point {name!r} ({ep.value}) failed: "
                              f"{type(exc).__name__}: {exc}") from None
        dist = ep.dist
        plugin = Plugin(kind, name, obj, dist.name if dist else "module",
                        dist.version if dist else None, ep.value.partition(":")[0])
    problem = k.check(plugin.obj)
    if problem is not None:
        raise PluginError(f"{name!r} {problem}")
    return plugin


def available() -> dict[str, list[dict[str, str | None]]]:
    """Every name per kind and where it comes from, without importing any plug-in:
    ``{kind: [{"name", "origin", "version", "value"}, ...]}`` (``acomms-sim plugins --json``)."""
    out: dict[str, list[dict[str, str | None]]] = {}
    for k in KINDS.values():
        rows: list[dict[str, str | None]] = [
            {"name": n, "origin": "built-in", "version": None, "value": None}
            for n in k.names]
        if k.group:
            taken = {r["name"] for r in rows}
            for ep in _entry_points(k.group):
                if ep.name in taken:
                    continue  # a built-in name is never shadowed
                dist = ep.dist
                rows.append({"name": ep.name, "origin": dist.name if dist else "module",
                             "version": dist.version if dist else None, "value": ep.value})
        out[k.name] = rows
    return out


# --- the scenario's plug-ins ---------------------------------------------------------------
Loc = tuple[str | int, ...]


def named_models(s: Any) -> Iterator[tuple[str, Loc, str, dict[str, Any]]]:
    """``(kind, loc of the name, name, params)`` for every model scenario ``s`` names."""
    yield "strategy", ("formation", "strategy"), s.formation.strategy, {}
    for i, cfg in enumerate(s.comms.loss):
        yield "loss", ("comms", "loss", i, "kind"), cfg.kind, _extras(cfg)
    for j, link in enumerate(s.comms.links):
        for i, cfg in enumerate(link.loss):
            yield "loss", ("comms", "links", j, "loss", i, "kind"), cfg.kind, _extras(cfg)
    yield "mac", ("comms", "mac", "kind"), s.comms.mac.kind, _extras(s.comms.mac)
    yield "path_loss", ("comms", "phy", "path_loss"), s.comms.phy.path_loss, {}
    yield "noise", ("comms", "phy", "noise"), s.comms.phy.noise, {}
    yield "motion_model", ("estimation", "motion_model"), s.estimation.motion_model, {}
    yield ("agent", ("agents", "behaviour", "kind"), s.agents.behaviour.kind,
           _extras(s.agents.behaviour))
    for i, a in enumerate(s.agents.list or []):
        if a.behaviour is not None:
            yield ("agent", ("agents", "list", i, "behaviour", "kind"), a.behaviour.kind,
                   _extras(a.behaviour))
    yield "encoding", ("comms", "message_encoding"), s.comms.message_encoding, {}
    yield "traffic", ("comms", "traffic"), s.comms.traffic, {}


def _extras(cfg: BaseModel) -> dict[str, Any]:
    return dict(cfg.model_extra or {})


def plugin_params(kind: str, name: str, params: dict[str, Any]) -> Any:
    """A plug-in's validated ``Params`` (raises ``pydantic.ValidationError``)."""
    return resolve(kind, name).obj.Params.model_validate(params)


def check_scenario(s: Any, describe: Callable[[dict[str, Any]], str]
                   ) -> tuple[list[tuple[Loc, str, str]], list[Plugin]]:
    """Resolve every plug-in ``s`` names and validate its parameters.

    Returns the errors (``(loc, message, type)``: the loc of the name, or of a parameter
    inside the model's mapping, and pydantic's error type, ``""`` for a name that does not
    resolve; ``describe`` words a pydantic error) and the plug-ins (built-ins left out).
    """
    errors: list[tuple[Loc, str, str]] = []
    found: dict[tuple[str, str], Plugin] = {}
    for kind, loc, name, params in named_models(s):
        if name in KINDS[kind].names:
            # a built-in takes its parameters in its own schema, except those that declare
            # Params (the behaviour paper takes none: a key given to it is an error)
            builtin = KINDS[kind].builtins()[name] if params else None
            if not hasattr(builtin, "Params"):
                continue
            plugin = Plugin(kind, name, builtin, "built-in")
        else:
            try:
                plugin = resolve(kind, name)
            except PluginError as exc:
                errors.append((loc, str(exc), ""))
                continue
            found.setdefault((kind, name), plugin)
        if KINDS[kind].params:
            try:
                plugin.obj.Params.model_validate(params)
            except ValidationError as exc:
                for err in exc.errors(include_url=False):
                    at = loc[:-1] + tuple(err["loc"])
                    text = (_unknown_key(str(err["loc"][-1]), plugin.obj.Params)
                            if err["type"] == "extra_forbidden" else describe(dict(err)))
                    errors.append((at, text, err["type"]))
    return errors, list(found.values())


def _unknown_key(key: str, params: type[BaseModel]) -> str:
    choices = sorted(params.model_fields)
    close = difflib.get_close_matches(key, choices, n=1)
    return (f"unknown key {key!r}" + (f"; did you mean {close[0]!r}?" if close else "")
            + (f" (expected one of: kind, {', '.join(choices)})" if choices else
               " (expected kind only)"))


def resolved_comment(s: Any) -> str:
    """Comment lines for ``scenario.resolved.yaml``: each plug-in, its distribution and
    version (empty for a scenario of built-ins only)."""
    lines = []
    seen = set()
    for kind, loc, name, _ in named_models(s):
        if name in KINDS[kind].names:
            continue
        try:
            p = resolve(kind, name)
        except PluginError:  # pragma: no cover - the loader refused it already
            continue
        if p.builtin or (kind, name) in seen:
            continue
        seen.add((kind, name))
        where = (f"distribution {p.origin} {p.version}" if p.version is not None
                 else f"module {p.module} (no distribution)")
        lines.append(f"# plug-in {'.'.join(map(str, loc))}: {name} from {where}")
    return "".join(line + "\n" for line in lines)
