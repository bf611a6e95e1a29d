"""Configuration of the mock PR2: config/mock_pr2.yaml, a profile, overrides.

File layout (see config/mock_pr2.yaml)::

    profile: paper            # profile applied on top of the sections below
    physics: {...}            # PhysicsParams fields
    node: {...}               # the node's fields (scripts/mock_pr2_node.py)
    profiles:
      paper: {}               # the defaults as written
      hard: {physics: {...}, node: {...}}

Overrides are ``key=value`` strings; ``key`` is ``section.field``, or a bare
field name when only one section has it; ``value`` is parsed as YAML
(``0.1``, ``[1, 2, 3]``, ``null``, ``positive``).
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path
from typing import Any, Dict, Iterable, Optional, Sequence

from .params import PhysicsParams

SECTIONS = ("physics", "node")
DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "config" / "mock_pr2.yaml"


class ConfigError(ValueError):
    """A bad configuration file, profile or override (message names the key)."""


def _yaml():
    try:
        import yaml
    except ImportError as e:  # pragma: no cover - PyYAML is in requirements-ros.txt
        raise ConfigError("PyYAML is needed to read the config (pip install pyyaml)") from e
    return yaml


def parse_value(text: str) -> Any:
    try:
        return _yaml().safe_load(text)
    except Exception as e:
        raise ConfigError(f"cannot parse value {text!r}: {e}") from e


def _merge(base: Dict[str, Any], over: Dict[str, Any], where: str) -> None:
    for sec, vals in over.items():
        if sec not in SECTIONS:
            raise ConfigError(f"{where}: unknown section {sec!r} (expected one of {', '.join(SECTIONS)})")
        if vals is None:
            continue
        if not isinstance(vals, dict):
            raise ConfigError(f"{where}.{sec}: must be a mapping")
        base.setdefault(sec, {}).update(copy.deepcopy(vals))


def load_config(path: Optional[Path | str] = None, profile: Optional[str] = None,
                overrides: Iterable[str] = (), node_fields: Sequence[str] = ()) -> Dict[str, Dict[str, Any]]:
    """Return ``{"physics": {...}, "node": {...}, "profile": name}``.

    ``path=None`` reads the repository's config/mock_pr2.yaml when it exists
    (else starts from the dataclass defaults).  ``node_fields`` lets bare
    override keys resolve to the node section.
    """
    cfg: Dict[str, Any] = {"physics": {}, "node": {}}
    data: Dict[str, Any] = {}
    if path is None and DEFAULT_CONFIG.exists():
        path = DEFAULT_CONFIG
    if path is not None:
        path = Path(path)
        try:
            data = _yaml().safe_load(path.read_text()) or {}
        except OSError as e:
            raise ConfigError(f"cannot read {path}: {e}") from e
        except Exception as e:
            raise ConfigError(f"{path}: not valid YAML: {e}") from e
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: top level must be a mapping")
        unknown = set(data) - set(SECTIONS) - {"profile", "profiles"}
        if unknown:
            raise ConfigError(f"{path}: unknown top-level key(s): {', '.join(sorted(unknown))}")
        _merge(cfg, {s: data.get(s) for s in SECTIONS if s in data}, str(path))
    profiles = data.get("profiles") or {}
    if not isinstance(profiles, dict):
        raise ConfigError("profiles: must be a mapping of name -> {physics, node}")
    name = profile if profile is not None else (data.get("profile") or "paper")
    if name != "paper" and name not in profiles:
        raise ConfigError(f"profile {name!r} not found (have: {', '.join(sorted(set(profiles) | {'paper'}))})")
    if name in profiles and profiles[name]:
        if not isinstance(profiles[name], dict):
            raise ConfigError(f"profiles.{name}: must be a mapping")
        _merge(cfg, profiles[name], f"profiles.{name}")
    cfg["profile"] = name

    phys_fields = {f.name for f in dataclasses.fields(PhysicsParams)}
    node_fields = set(node_fields)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r}: expected key=value")
        key, text = item.split("=", 1)
        key = key.strip()
        if "." in key:
            sec, fld = key.split(".", 1)
            if sec not in SECTIONS:
                raise ConfigError(f"override {key!r}: unknown section {sec!r}")
        else:
            fld = key
            hits = [s for s, names in (("physics", phys_fields), ("node", node_fields)) if fld in names]
            if len(hits) != 1:
                raise ConfigError(f"override {key!r}: " + ("unknown key" if not hits else
                                  "ambiguous, write physics.{0} or node.{0}".format(fld)))
            sec = hits[0]
        known = phys_fields if sec == "physics" else node_fields
        if known and fld not in known:
            raise ConfigError(f"override {key!r}: unknown {sec} parameter {fld!r}")
        cfg[sec][fld] = parse_value(text)
    return cfg


def physics_params(cfg: Dict[str, Dict[str, Any]]) -> PhysicsParams:
    try:
        return PhysicsParams.from_dict(cfg.get("physics") or {})
    except (TypeError, ValueError) as e:
        raise ConfigError(str(e)) from e
