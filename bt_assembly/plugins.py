"""Finding, loading and checking plugins; the registry of everything they provide.

Plugins come from the ``bt_assembly.plugins`` entry-point group (the built-ins in ``plugins/``
included, so the path users take is the path tested every day). Each is registered with a
:class:`pluggy.PluginManager` against :mod:`bt_assembly.hookspecs`, then each of its hooks is
called with a checking ``register`` callback. A plugin that fails to import, has a malformed hook,
raises, or registers something invalid is recorded as *broken* with the reason; whatever it had
registered is withdrawn and the other plugins are unaffected.

The environment variable ``BT_ASSEMBLY_PLUGINS`` (or the CLI's ``--plugins``) restricts which
plugins load: a comma-separated list of plugin names, where ``builtin`` stands for all of
bt-assembly's own. Unset, every installed plugin loads.
"""

from __future__ import annotations

import importlib.metadata
import inspect
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import pluggy

from . import hookspecs
from .behaviour import Behaviour
from .errors import UsageError, available, did_you_mean, print_traceback
from .protocols import OPTIONAL_METHODS, REQUIRED_METHODS
from .vocabulary.catalogue import Catalogue, NodeKind, NodeType, leaf_type
from .vocabulary.params import Key, Param
from .world_contract import WORLD_METHODS

ENTRY_POINT_GROUP = "bt_assembly.plugins"
ENV_VAR = "BT_ASSEMBLY_PLUGINS"
DISTRIBUTION = "bt-assembly"

#: Plugin kinds and the hook that registers each.
KINDS: dict[str, str] = {
    "nodes": "bt_assembly_register_nodes",
    "slip_detectors": "bt_assembly_register_slip_detectors",
    "slip_aggregators": "bt_assembly_register_slip_aggregators",
    "block_detectors": "bt_assembly_register_block_detectors",
    "scenes": "bt_assembly_register_scenes",
    "observers": "bt_assembly_register_observers",
    "faults": "bt_assembly_register_faults",
}

#: Roles a tree file's ``plugins:`` section may fill: role -> (kind, whether it takes a list).
ROLES: dict[str, tuple[str, bool]] = {
    "slip_detector": ("slip_detectors", False),
    "slip_aggregator": ("slip_aggregators", False),
    "vision": ("block_detectors", False),
    "observers": ("observers", True),
}

#: The plugin a role gets when the tree file chooses none (roles without one stay empty): the
#: paper's 7-of-10 vote decides on the slip detector's flags.
ROLE_DEFAULTS: dict[str, str] = {"slip_aggregator": "vote"}

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


def nested_params(factory: Any) -> tuple[str, ...]:
    """The parameters of a composite plugin (an ensemble) that hold nested plugin choices of
    its own kind: its ``MEMBERS`` attribute, a name or a tuple of names (none for a plain
    plugin). The loader validates each entry there as a choice, the runner passes built
    instances, and ``validate`` runs each member's own check."""
    names = getattr(factory, "MEMBERS", None)
    if names is None:
        return ()
    return (names,) if isinstance(names, str) else tuple(names)


@dataclass(frozen=True)
class Registration:
    """One thing a plugin registered.

    Attributes:
        kind: one of :data:`KINDS`.
        name: the name tree files use.
        factory: the registered class or callable (a :class:`NodeType` for nodes).
        plugin: the registering plugin's name.
    """

    kind: str
    name: str
    factory: Any
    plugin: str

    @property
    def params(self) -> tuple[Param, ...] | None:
        """Declared parameters of the factory, or None when it declares none."""
        declared = getattr(self.factory, "PARAMS", None)
        return tuple(declared) if declared is not None else None

    @property
    def summary(self) -> str:
        doc = (getattr(self.factory, "description", None) or self.factory.__doc__ or "").strip()
        return doc.splitlines()[0] if doc else ""


@dataclass
class PluginInfo:
    """What is known about one plugin.

    Attributes:
        name: the entry-point (or registration) name.
        distribution: the installed distribution that provides it.
        version: that distribution's version.
        module: the entry point's target.
        status: ``ok``, ``broken`` or ``disabled`` (excluded by ``BT_ASSEMBLY_PLUGINS``).
        error: why it is broken.
        provides: kind -> names registered.
    """

    name: str
    distribution: str = ""
    version: str = ""
    module: str = ""
    status: str = "ok"
    error: str = ""
    provides: dict[str, list[str]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "distribution": self.distribution,
            "version": self.version,
            "module": self.module,
            "status": self.status,
            "error": self.error,
            "provides": self.provides,
        }


class RegistrationError(Exception):
    """Raised by the ``register`` callback for an invalid registration."""


class Registry:
    """Every plugin and everything they registered.

    Build it with :func:`load_registry`. Lookups by kind and name raise
    :class:`~bt_assembly.errors.UsageError` with the available names and a suggestion.
    """

    def __init__(self) -> None:
        self.plugins: dict[str, PluginInfo] = {}
        self.entries: dict[str, dict[str, Registration]] = {kind: {} for kind in KINDS}
        self.catalogue = Catalogue()
        self.manager = pluggy.PluginManager(hookspecs.PROJECT)
        self.manager.add_hookspecs(hookspecs)

    def names(self, kind: str) -> list[str]:
        """Names registered for ``kind``, sorted."""
        return sorted(self.entries[kind])

    def get(self, kind: str, name: str) -> Registration:
        """The registration of ``name`` for ``kind``.

        Raises:
            UsageError: unknown name, with the available names.
        """
        try:
            return self.entries[kind][name]
        except KeyError:
            names = self.entries[kind]
            label = kind.rstrip("s").replace("_", " ")
            raise UsageError(
                f"unknown {label} '{name}'{did_you_mean(name, names)}; {available(names)}"
                f"{self.broken_note()}"
            ) from None

    def broken_note(self) -> str:
        """``"; broken plugins that may provide it: NAME (REASON), ..."`` for the installed
        plugins that failed to load (empty when none did): a name they would have registered
        is unknown because of them, which the message about it should say."""
        broken = [(name, info.error) for name, info in sorted(self.plugins.items())
                  if info.status == "broken"]
        if not broken:
            return ""
        shown = ", ".join(f"'{name}' ({error[:120]})" for name, error in broken[:3])
        more = f" and {len(broken) - 3} more" if len(broken) > 3 else ""
        return f"; broken plugin{'s' if len(broken) > 1 else ''} that may provide it: " \
               f"{shown}{more} (bt-assembly plugins)"

    def default_instance(self, role: str) -> Any:
        """A new instance, with default parameters, of the plugin that ``role`` gets when the
        tree file chooses none (:data:`ROLE_DEFAULTS`).

        Raises:
            LookupError: ``role`` has no default.
            UsageError: the default plugin is not registered.
        """
        if role not in ROLE_DEFAULTS:
            raise LookupError(f"the tree file chooses no plugin for role '{role}'")
        return self.get(ROLES[role][0], ROLE_DEFAULTS[role]).factory()

    # -- loading ---------------------------------------------------------------------------

    def add_plugin(self, name: str, plugin: object, info: PluginInfo) -> None:
        """Register ``plugin`` (a module or object with hook implementations) under ``name``."""
        if name in self.plugins:
            info.status = "broken"
            info.error = f"plugin name '{name}' is already used by another plugin"
            self.plugins[f"{name} ({info.module})"] = info
            return
        self.plugins[name] = info
        try:
            self.manager.register(plugin, name=name)
        except (pluggy.PluginValidationError, ValueError) as error:
            self._mark_broken(info, f"invalid hook implementation: {error}")
            return
        unknown = [caller.name for caller in self.manager.get_hookcallers(plugin) or []
                   if not caller.has_spec()]
        if unknown:
            hooks = list(KINDS.values())
            self._mark_broken(info, "; ".join(
                f"unknown hook '{hook}'{did_you_mean(hook, hooks)}" for hook in unknown))
            return
        staged: list[Registration] = []
        hook_name = "its hooks"
        try:
            for kind, hook_name in KINDS.items():
                hook = getattr(self.manager.hook, hook_name)
                for impl in hook.get_hookimpls():
                    if impl.plugin_name != name:
                        continue
                    register = self._register_callback(kind, name, staged)
                    arguments = {"register": register}
                    impl.function(*[arguments[a] for a in impl.argnames])
        except RegistrationError as error:
            self._mark_broken(info, str(error))
            return
        except Exception as error:  # a plugin's bug must never take the host down
            print_traceback(error, f"plugin '{name}': {hook_name}")
            self._mark_broken(info, f"{type(error).__name__} in {hook_name} while "
                              f"registering: {error}")
            return
        for registration in staged:
            self.entries[registration.kind][registration.name] = registration
            info.provides.setdefault(registration.kind, []).append(registration.name)
            if registration.kind == "nodes":
                self.catalogue.types[registration.name] = registration.factory

    def _mark_broken(self, info: PluginInfo, reason: str) -> None:
        info.status = "broken"
        info.error = " ".join(line.strip() for line in reason.splitlines() if line.strip())
        info.error = info.error or "unknown error"
        if self.manager.has_plugin(info.name):
            self.manager.unregister(name=info.name)

    def _register_callback(self, kind: str, plugin: str, staged: list[Registration]):
        def register(name: str, factory: Any) -> None:
            if not isinstance(name, str) or not _NAME.match(name):
                raise RegistrationError(
                    f"invalid {kind} name {name!r}: use lower_case letters, digits and '_'"
                )
            taken = self.entries[kind].get(name) or next(
                (r for r in staged if r.kind == kind and r.name == name), None
            )
            if taken is not None:
                raise RegistrationError(
                    f"{kind} name '{name}' is already registered by plugin '{taken.plugin}'"
                )
            staged.append(Registration(kind, name, _checked_factory(kind, name, factory, plugin),
                                       plugin))

        return register


def _checked_factory(kind: str, name: str, factory: Any, plugin: str) -> Any:
    """Validate a factory for ``kind``; nodes are normalised to :class:`NodeType`."""
    if kind == "nodes":
        if isinstance(factory, NodeType):
            node_type = NodeType(**{**factory.__dict__, "name": name, "plugin": plugin})
        elif isinstance(factory, type) and issubclass(factory, Behaviour):
            node_type = leaf_type(name, factory, plugin=plugin)
        else:
            node_type = None
        if node_type is not None:
            _check_declarations(node_type)
            return node_type
        raise RegistrationError(
            f"node '{name}': expected a bt_assembly.Behaviour subclass or a NodeType, "
            f"got {factory!r}"
        )
    if not callable(factory):
        raise RegistrationError(f"{kind} '{name}': factory {factory!r} is not callable")
    required = WORLD_METHODS if kind == "scenes" else REQUIRED_METHODS.get(kind, ())
    missing = [m for m in required if not callable(getattr(factory, m, None))]
    started, needed = OPTIONAL_METHODS.get(kind, ((), ()))
    if any(callable(getattr(factory, m, None)) for m in started):
        missing += [m for m in needed if not callable(getattr(factory, m, None))]
    if missing:
        raise RegistrationError(
            f"{kind} '{name}': {getattr(factory, '__name__', factory)!r} lacks "
            f"{', '.join(missing)} required by the protocol"
        )
    declared = getattr(factory, "PARAMS", None)
    if declared is not None and not all(isinstance(p, Param) for p in declared):
        raise RegistrationError(f"{kind} '{name}': PARAMS must be a tuple of bt_assembly.Param")
    untaken = _untaken(factory, [p.name for p in declared or ()])
    if untaken:
        raise RegistrationError(
            f"{kind} '{name}': PARAMS declares {', '.join(untaken)}, which "
            f"{getattr(factory, '__name__', factory)!r} does not take as keyword arguments")
    return factory


def _untaken(factory: Any, names: list[str]) -> list[str]:
    """The declared parameter ``names`` that ``factory`` cannot be called with: the tree's
    parameters are the factory's keyword arguments, so a declaration without its argument
    would fail only when a tree first uses it (none for a factory taking ``**kwargs``, or one
    whose signature Python cannot read)."""
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):
        return []
    parameters = signature.parameters.values()
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters):
        return []
    taken = {p.name for p in parameters
             if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)}
    return [n for n in names if n not in taken]


def _check_declarations(node_type: NodeType) -> None:
    """Reject a node type whose declarations would break the catalogue or the loader later."""
    label = f"node '{node_type.name}'"
    if not all(isinstance(p, Param) for p in node_type.params):
        raise RegistrationError(f"{label}: PARAMS must be a tuple of bt_assembly.Param")
    names = [p.name for p in node_type.params]
    duplicated = sorted({n for n in names if names.count(n) > 1} | ({"name"} & set(names)))
    if duplicated:
        raise RegistrationError(f"{label}: parameter(s) {', '.join(duplicated)} declared twice "
                                "('name' is implicit)")
    for attribute, keys in (("READS", node_type.reads), ("WRITES", node_type.writes)):
        if not all(isinstance(k, Key) for k in keys):
            raise RegistrationError(f"{label}: {attribute} must be a tuple of bt_assembly.Key")
        for key in keys:
            if key.from_param is not None and key.from_param not in names:
                raise RegistrationError(f"{label}: {attribute} names parameter "
                                        f"'{key.from_param}', which is not declared")
    if node_type.kind != NodeKind.LEAF and not any(p.is_child for p in node_type.params):
        raise RegistrationError(f"{label}: a {node_type.kind.value} needs a 'node' or 'nodes' "
                                "parameter for its children")


def _allowed_names(spec: str | None, entry_points: Iterable[importlib.metadata.EntryPoint],
                   source: str = ENV_VAR):
    if spec is None or spec.strip() in ("", "all"):
        return None
    eps = list(entry_points)
    known = {ep.name for ep in eps}
    allowed: set[str] = set()
    for token in (t.strip() for t in spec.split(",")):
        if not token:
            continue
        if token == "builtin":
            allowed |= {ep.name for ep in eps if _distribution(ep)[0] == DISTRIBUTION}
        elif token in known:
            allowed.add(token)
        else:
            raise UsageError(
                f"{source} names unknown plugin '{token}'"
                f"{did_you_mean(token, known | {'builtin'})}; "
                f"{available(known | {'builtin'})}"
            )
    return allowed


def _distribution(ep: importlib.metadata.EntryPoint) -> tuple[str, str]:
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "", ""
    return dist.metadata["Name"] or "", dist.version or ""


def load_registry(
    plugins: str | None = None,
    *,
    extra: Iterable[tuple[str, object]] = (),
    source: str = "the plugin selection",
) -> Registry:
    """Load the installed plugins and return the :class:`Registry`.

    Args:
        plugins: which plugins to load (see the module docstring); defaults to the
            ``BT_ASSEMBLY_PLUGINS`` environment variable, and to all when that is unset.
        extra: ``(name, plugin)`` pairs registered in addition, in process (tests, notebooks).
        source: what ``plugins`` came from, for the message naming an unknown plugin (the
            command line's ``--plugins``; ``BT_ASSEMBLY_PLUGINS`` when it is read).

    Raises:
        UsageError: when ``plugins`` names a plugin that is not installed.
    """
    if plugins is None:
        plugins, source = os.environ.get(ENV_VAR), ENV_VAR
    entry_points = list(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP))
    allowed = _allowed_names(plugins, entry_points, source)
    registry = Registry()
    seen: dict[str, str] = {}
    # built-ins first so that their names win a clash with a third party's
    entry_points.sort(key=lambda ep: (_distribution(ep)[0] != DISTRIBUTION, ep.name))
    for ep in entry_points:
        dist_name, version = _distribution(ep)
        info = PluginInfo(name=ep.name, distribution=dist_name, version=version, module=ep.value)
        if ep.name in seen:
            if seen[ep.name] != dist_name:
                info.status = "broken"
                info.error = f"plugin name '{ep.name}' is already used by '{seen[ep.name]}'"
                registry.plugins[f"{ep.name} ({dist_name})"] = info
            continue
        seen[ep.name] = dist_name
        if allowed is not None and ep.name not in allowed:
            info.status = "disabled"
            registry.plugins[ep.name] = info
            continue
        try:
            module = ep.load()
        except Exception as error:  # an import failure must never take the host down
            info.status = "broken"
            info.error = f"import failed: {type(error).__name__}: {error}".splitlines()[0]
            registry.plugins[ep.name] = info
            continue
        registry.add_plugin(ep.name, module, info)
    for name, plugin in extra:
        registry.add_plugin(name, plugin, PluginInfo(name=name, module=repr(plugin)))
    return registry
