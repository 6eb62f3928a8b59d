"""The registry of drive effects: name -> (params class, fit function, chain position, ...).

The chain of an axis is its effects sorted by ``order``; each effect's torque is subtracted from the
running residual, so an effect sees (through ``ChainContext``) the residual and the torques of the
effects before it. Built-in order (seed 000 Figure 1, adapted):

    gravity 10, friction 20, inertia 30, ripple 40, transfer 50, standstill 90

Another room adds an effect with :func:`register_effect` (e.g. diagnosis' ``reversal_hysteresis``
at order 25); ``identify`` fits every registered effect whose ``applies(config)`` is true, unless
the caller names the effects explicitly, and ``DriveModel.from_json`` finds the params class here.
A room that registers effects names its registering module as an entry point of the group
``spindlewatch.drive_effects`` (pyproject.toml), so a model file that contains its effects loads
without the caller importing that room first (:func:`ensure_registered`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable
from importlib.metadata import entry_points
from typing import Any, NamedTuple

from spindlewatch.drive.effects.base import FitContext, Fitted, FloatArray
from spindlewatch.drive.effects.friction import FrictionParams, fit_friction
from spindlewatch.drive.effects.gravity import GravityParams, fit_gravity
from spindlewatch.drive.effects.inertia import InertiaParams, fit_inertia
from spindlewatch.drive.effects.ripple import RippleParams, fit_ripple
from spindlewatch.drive.effects.standstill import StandstillParams, fit_standstill
from spindlewatch.drive.effects.transfer import TransferParams, fit_transfer
from spindlewatch.drive.signals import AxisSignals
from spindlewatch.machine import AxisConfig

FitFn = Callable[[AxisSignals, FloatArray, FitContext], Fitted]


class EffectSpec(NamedTuple):
    """params_cls : the frozen parameter dataclass; fit : ``fit(sig, target, fctx) -> Fitted``;
    order : chain position (lower first); applies : which axes get it by default;
    default : whether ``identify`` includes it without being asked;
    post : fitted after the additive effects have converged (it reads their torques or the
    running residual: transfer, standstill) instead of inside the backfitting sweeps."""

    params_cls: type[Any]
    fit: FitFn
    order: float
    applies: Callable[[AxisConfig], bool]
    default: bool = True
    post: bool = False


def _always(c: AxisConfig) -> bool:
    return True


def _vertical(c: AxisConfig) -> bool:
    return c.vertical


REGISTRY: dict[str, EffectSpec] = {
    "gravity": EffectSpec(GravityParams, fit_gravity, 10.0, _vertical),
    "friction": EffectSpec(FrictionParams, fit_friction, 20.0, _always),
    "inertia": EffectSpec(InertiaParams, fit_inertia, 30.0, _always),
    "ripple": EffectSpec(RippleParams, fit_ripple, 40.0, _always),
    "transfer": EffectSpec(TransferParams, fit_transfer, 50.0, _always, post=True),
    "standstill": EffectSpec(StandstillParams, fit_standstill, 90.0, _always, post=True),
}


def register_effect(name: str, spec: EffectSpec, *, replace: bool = False) -> None:
    """Add an effect to the chain registry (``spec.params_cls.name`` must equal ``name``)."""
    if getattr(spec.params_cls, "name", None) != name:
        raise ValueError(f"effect {name!r}: params class {spec.params_cls.__name__} has "
                         f"name {getattr(spec.params_cls, 'name', None)!r}; they must agree")
    if name in REGISTRY and not replace:
        raise ValueError(f"effect {name!r} is already registered; pass replace=True to override")
    REGISTRY[name] = spec


ENTRY_POINT_GROUP = "spindlewatch.drive_effects"


def ensure_registered(names: Iterable[str]) -> None:
    """Import the plug-in modules of :data:`ENTRY_POINT_GROUP` when any of ``names`` is not
    registered yet (each module registers its effects on import); a broken plug-in raises."""
    if all(n in REGISTRY for n in names):
        return
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        importlib.import_module(ep.value.split(":")[0])


def chain_order(names: list[str] | tuple[str, ...]) -> list[str]:
    """``names`` sorted into chain order; unknown names raise with the known ones listed."""
    ensure_registered(names)
    unknown = [n for n in names if n not in REGISTRY]
    if unknown:
        raise KeyError(f"unknown drive effect(s) {unknown}; registered: {sorted(REGISTRY)}")
    return sorted(names, key=lambda n: (REGISTRY[n].order, n))


def default_effects(config: AxisConfig) -> list[str]:
    """The effects ``identify`` fits on an axis with this configuration, in chain order."""
    return chain_order([n for n, s in REGISTRY.items() if s.default and s.applies(config)])
