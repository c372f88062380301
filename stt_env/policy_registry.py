"""The policy registry: names -> factories, and :func:`resolve_policy` for any policy spec.

Policies register through the entry point group ``stt_env.policies`` (name -> a class or a
zero-argument factory), the way stt_env registers its own in ``pyproject.toml``::

    [project.entry-points."stt_env.policies"]
    my_policy = "my_package.module:MyPolicy"

after which ``evaluate("my_policy", ...)`` and ``stt-env compare --policies my_policy`` find it.
Combinators named ``"<prefix>:<policy>"`` (``"shield:go_to_goal"``) register in the group
``stt_env.policy_wrappers``: prefix -> ``factory(spec: str) -> (() -> Policy)``.

:data:`BUILTIN` and :data:`BUILTIN_WRAPPERS` repeat stt_env's own declarations (a test keeps
them equal to pyproject.toml), so a source checkout without installed metadata has them too.
Entries are loaded (imported) on first use; :func:`register_policy` adds one at run time.
"""

from __future__ import annotations

import copy
import importlib
import importlib.util
import inspect
import warnings
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Iterator, MutableMapping

from .policy import as_policy

__all__ = [
    "POLICIES",
    "WRAPPERS",
    "BUILTIN",
    "BUILTIN_WRAPPERS",
    "ENTRY_POINT_GROUP",
    "WRAPPER_GROUP",
    "register_policy",
    "make_policy",
    "resolve_policy",
    "policy_label",
    "import_object",
]

#: The entry point group of policies (name -> class or zero-argument factory).
ENTRY_POINT_GROUP = "stt_env.policies"
#: The entry point group of policy combinators (prefix -> factory of factories).
WRAPPER_GROUP = "stt_env.policy_wrappers"

#: stt_env's own policies, as declared under ``stt_env.policies`` in pyproject.toml.
BUILTIN = {
    "stt": "stt_env.controller:STTController",
    "go_to_goal": "stt_env.baselines.go_to_goal:GoToGoal",
    "potential_field": "stt_env.baselines.potential_field:PotentialField",
    "cbf": "stt_env.baselines.cbf_filter:CBFSafetyFilter",
    "random": "stt_env.baselines.random_policy:seeded_random",
    "ppo": "stt_env.baselines.learned:LearnedPolicy",
    "ppo_shield_trained": "stt_env.baselines.learned:ppo_shield_trained",
}
#: stt_env's own combinators, as declared under ``stt_env.policy_wrappers``.
BUILTIN_WRAPPERS = {"shield": "stt_env.shielding:ShieldedFactory"}


def import_object(path: str) -> Any:
    """``"pkg.module:Name"`` or ``"file.py:Name"`` -> the object; ``ValueError`` saying why not."""
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise ValueError(f"policy import path must look like 'package.module:Name', got {path!r}")
    if module_name.endswith(".py"):
        file = Path(module_name)
        if not file.is_file():
            raise ValueError(f"policy file {module_name!r} does not exist")
        spec = importlib.util.spec_from_file_location(f"_stt_policy_{file.stem}", file)
        module = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(module)
        except Exception as exc:  # noqa: BLE001 - user code may raise anything at import
            raise ValueError(
                f"cannot load policy file {module_name!r}: {type(exc).__name__}: {exc}"
            ) from exc
    else:
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            raise ValueError(
                f"cannot import module {module_name!r} for policy {path!r}: {exc}"
            ) from exc
        except Exception as exc:  # noqa: BLE001
            raise ValueError(
                f"importing module {module_name!r} failed: {type(exc).__name__}: {exc}"
            ) from exc
    obj = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ValueError(
                f"module {module_name!r} has no attribute {attr!r} (policy {path!r})"
            ) from None
    return obj


class Registry(MutableMapping):
    """A name -> object mapping filled lazily from an entry point group and built-in paths.

    Values are loaded on first access; assigning or deleting a name changes only this
    process's registry (e.g. ``monkeypatch.setitem`` in a test).
    """

    def __init__(self, group: str, builtin: dict[str, str]) -> None:
        self.group = group
        self._builtin = dict(builtin)
        self._pending: dict[str, Callable[[], Any]] | None = None
        self._loaded: dict[str, Any] = {}

    def _table(self) -> dict[str, Callable[[], Any]]:
        """Name -> loader of every entry not yet loaded (read once from the metadata)."""
        if self._pending is None:
            pending: dict[str, Callable[[], Any]] = {
                name: (lambda p=path: import_object(p)) for name, path in self._builtin.items()
            }
            for ep in metadata.entry_points(group=self.group):
                if ep.name in self._builtin:
                    if ep.value.replace(" ", "") != self._builtin[ep.name]:
                        warnings.warn(
                            f"entry point {ep.name!r} = {ep.value!r} of group {self.group!r} "
                            f"clashes with stt_env's own {self._builtin[ep.name]!r}; ignored",
                            stacklevel=3,
                        )
                    continue
                pending.setdefault(ep.name, ep.load)
            for name in self._loaded:
                pending.pop(name, None)
            self._pending = pending
        return self._pending

    def __getitem__(self, name: str) -> Any:
        if name in self._loaded:
            return self._loaded[name]
        table = self._table()
        if name not in table:
            raise KeyError(name)
        try:
            obj = table[name]()
        except Exception as exc:  # noqa: BLE001 - a plug-in may fail in any way at import
            raise ValueError(
                f"cannot load {self.group} entry {name!r}: {type(exc).__name__}: {exc}"
            ) from exc
        self._loaded[name] = obj
        del table[name]
        return obj

    def __setitem__(self, name: str, obj: Any) -> None:
        if not isinstance(name, str) or not name or ":" in name:
            raise ValueError(f"a registry name is a non-empty string without ':', got {name!r}")
        self._table().pop(name, None)
        self._loaded[name] = obj

    def __delitem__(self, name: str) -> None:
        if name in self._loaded:
            del self._loaded[name]
        else:
            del self._table()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(sorted({*self._loaded, *self._table()}))

    def __len__(self) -> int:
        return len({*self._loaded, *self._table()})

    def __contains__(self, name: object) -> bool:
        return name in self._loaded or name in self._table()


#: Policy name -> class or factory (keyword arguments go to the constructor).
POLICIES = Registry(ENTRY_POINT_GROUP, BUILTIN)
#: Combinator prefix -> ``factory(spec) -> (() -> Policy)`` for ``"<prefix>:<policy>"`` specs.
WRAPPERS = Registry(WRAPPER_GROUP, BUILTIN_WRAPPERS)


def register_policy(name: str, factory: Callable[..., Any], replace: bool = False) -> None:
    """Add ``factory`` (a class or a zero-argument factory) as policy ``name`` in this process."""
    if not callable(factory):
        raise TypeError(f"policy {name!r}: factory must be callable, got {type(factory).__name__}")
    if name in POLICIES and not replace:
        raise ValueError(f"policy {name!r} is already registered; pass replace=True to override it")
    POLICIES[name] = factory


def make_policy(name: str, **kwargs: Any) -> Any:
    """A new policy from :data:`POLICIES`; ``KeyError`` listing the names otherwise."""
    if name not in POLICIES:
        raise KeyError(f"unknown policy {name!r}; known policies: {sorted(POLICIES)}")
    return POLICIES[name](**kwargs)


def resolve_policy(spec: Any) -> Callable[[], Any]:
    """A zero-argument factory that returns a fresh policy for ``spec``.

    ``spec`` is a name in :data:`POLICIES` (``"stt"``, ``"go_to_goal"``, ...), a combinator
    ``"<prefix>:<policy>"`` of :data:`WRAPPERS` (``"shield:cbf"``), an import path
    ``"pkg.module:Name"`` / ``"path/to/file.py:Name"`` naming a class, a factory or a policy
    instance, or a policy object / plain callable (copied with ``copy.deepcopy`` for every
    episode).
    """
    if isinstance(spec, str):
        prefix, colon, _ = spec.partition(":")
        if colon and prefix in WRAPPERS:
            return WRAPPERS[prefix](spec)
        if colon:
            obj = import_object(spec)
            if isinstance(obj, type) or (
                not hasattr(obj, "act") and callable(obj) and _is_factory(obj)
            ):
                return lambda: as_policy(obj())
            if isinstance(obj, str) or not (
                callable(obj) or (hasattr(obj, "act") and hasattr(obj, "reset"))
            ):
                raise ValueError(
                    f"policy import path {spec!r} names a {type(obj).__name__}, "
                    "not a policy class, "
                    "factory or instance"
                )
            return resolve_policy(obj)
        if spec not in POLICIES:
            raise KeyError(
                f"unknown policy {spec!r}; known policies: {sorted(POLICIES)} "
                "or 'package.module:Name'"
            )
        return lambda: as_policy(POLICIES[spec]())
    if isinstance(spec, type):
        return lambda: as_policy(spec())
    if not (callable(spec) or (hasattr(spec, "act") and hasattr(spec, "reset"))):
        raise TypeError(
            "policy must be a name, an import path, a Policy (reset/act) or a callable, "
            f"got {type(spec).__name__}"
        )
    as_policy(spec)
    return _Copier(spec)


def _is_factory(fn: Callable) -> bool:
    """Whether a plain callable takes no required arguments (a factory, not obs -> actions)."""
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return False
    return all(
        p.default is not p.empty or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
        for p in sig.parameters.values()
    )


class _Copier:
    """Picklable factory returning a deep copy of a template policy (the template if uncopyable)."""

    def __init__(self, template: Any) -> None:
        self.template = template

    def __call__(self) -> Any:
        try:
            return as_policy(copy.deepcopy(self.template))
        except (TypeError, copy.Error):
            return as_policy(self.template)


def policy_label(spec: Any) -> str:
    """A short display name for ``spec``."""
    if isinstance(spec, str):
        return spec
    if isinstance(spec, type):
        return spec.__name__
    if callable(spec) and not hasattr(spec, "act") and hasattr(spec, "__name__"):
        return spec.__name__
    return getattr(spec, "name", None) or type(spec).__name__
