"""Plain-YAML training configs, checked against a schema (key, expected type/range on error)."""

from __future__ import annotations

import pathlib
from typing import Any, Mapping

from anymal_prior_sim.params import Spec, read_yaml_mapping, validate

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[1] / "configs"


def load(path: str | pathlib.Path, schema: Mapping[str, Spec], overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    values = read_yaml_mapping(path)
    values.update(overrides or {})
    return validate(values, schema, where=str(path))


def set_override(raw: dict, item: str, sections: tuple[str, ...] = ("env", "ppo"), rewards: str | None = None) -> None:
    """Apply one ``--set SECTION.KEY=VALUE`` (a section of ``sections``) to a raw config, the value
    read as YAML. With ``rewards`` (the name of the raw config's reward table in use)
    ``rewards.TERM.PARAM=VALUE`` sets a parameter or the weight of a term that table already has: a
    new term is a change to the file, not to one run. Anything else is refused, naming what is taken."""
    import yaml

    from anymal_prior_sim.params import ConfigError

    key, sep, value = item.partition("=")
    section, _, name = key.partition(".")
    if rewards is not None and section == "rewards" and sep:
        term, _, param = name.partition(".")
        if term not in raw[rewards] or not param:
            raise ConfigError(f"--set {item!r}: expected rewards.TERM.PARAM=VALUE with TERM one of "
                              f"{sorted(raw[rewards])}")
        raw[rewards][term][param] = yaml.safe_load(value)
        return
    if not sep or section not in sections or not name:
        forms = [f"{s}.KEY=VALUE" for s in sections] + (["rewards.TERM.PARAM=VALUE"] if rewards is not None else [])
        expected = forms[0] if len(forms) == 1 else f"{', '.join(forms[:-1])} or {forms[-1]}"
        raise ConfigError(f"--set {item!r}: expected {expected}")
    raw[section][name] = yaml.safe_load(value)
