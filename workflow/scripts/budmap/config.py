"""Load and check the workflow config, and resolve its scenes.

The JSON schema (workflow/schemas/config.schema.yaml) checks shape, types and bounds and fills
the defaults; what a schema cannot express (min above max, fractions summing to 1, the combos
file and its values, the preset name) is checked here. Every error names the key and its value,
and all of them are reported at once, before any job starts.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, Iterator

import jsonschema
import numpy as np
import pandas as pd
import yaml

from budmap.params import PHYSICAL_PARAMETERS, MembraneParams, implausible

SCHEMA_PATH = Path(__file__).resolve().parents[2] / "schemas" / "config.schema.yaml"
"""workflow/schemas/config.schema.yaml (this file is workflow/scripts/budmap/config.py)."""

SCENE_PARAMETERS = tuple(p for p in PHYSICAL_PARAMETERS if p != "c0_per_nm")
"""Parameters a scene varies or fixes; c0 is swept for every combination instead."""

_MEMBRANE_DEFAULTS = {f.name: f.default for f in fields(MembraneParams) if f.default is not MISSING}
"""Values of parameters a scene neither varies nor fixes (radius and tension have none)."""

_RANGE_TOLERANCE = 1e-9
"""Relative slack when checking combos-file values against a range (CSV round-off)."""


class ConfigError(ValueError):
    """The config is invalid; str() lists every problem, one per line, key and value first."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("invalid config:\n  " + "\n  ".join(problems))


@dataclass(frozen=True)
class Range:
    """steps evenly spaced values from min to max inclusive."""

    min: float
    max: float
    steps: int

    def grid(self) -> np.ndarray:
        return np.linspace(self.min, self.max, self.steps)

    def contains(self, values: np.ndarray) -> np.ndarray:
        slack = _RANGE_TOLERANCE * max(abs(self.min), abs(self.max), 1e-300)
        return (values >= self.min - slack) & (values <= self.max + slack)

    def as_dict(self) -> dict[str, Any]:
        return {"min": self.min, "max": self.max, "steps": self.steps}


@dataclass(frozen=True)
class Scene:
    """One parameter study, resolved: every physical parameter is either varied or fixed."""

    name: str
    description: str
    vary: dict[str, Range]
    fixed: dict[str, float]
    c0_per_nm: Range
    sampling: dict[str, Any] = field(default_factory=dict)

    @property
    def features(self) -> tuple[str, ...]:
        """Model inputs: c0 followed by the varied parameters, in config order."""
        return ("c0_per_nm", *self.vary)

    def as_dict(self) -> dict[str, Any]:
        """JSON-able form (rule params, Parquet provenance); Scene.from_dict inverts it."""
        return {
            "name": self.name,
            "description": self.description,
            "vary": {k: r.as_dict() for k, r in self.vary.items()},
            "fixed": dict(self.fixed),
            "c0_per_nm": self.c0_per_nm.as_dict(),
            "sampling": dict(self.sampling),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Scene":
        return cls(
            name=d["name"],
            description=d["description"],
            vary={k: Range(**r) for k, r in d["vary"].items()},
            fixed=dict(d["fixed"]),
            c0_per_nm=Range(**d["c0_per_nm"]),
            sampling=dict(d["sampling"]),
        )


PLANE = ("tension_pN_per_nm", "radius_nm")
"""The two parameters every scene varies and every phase map is drawn against (with c0)."""


def held_parameters(scene: Scene) -> list[str]:
    """The varied parameters besides tension and radius, in config order. The model phase maps
    and the onset map hold each at its figures.at value, the truth slice's (budmap.truth)."""
    missing = [name for name in PLANE if name not in scene.vary]
    if missing:
        raise ValueError(f"figures need scene '{scene.name}' to vary {missing}; it varies {list(scene.vary)}")
    return [name for name in scene.vary if name not in PLANE]


def load_schema() -> dict[str, Any]:
    with open(SCHEMA_PATH) as fh:
        return yaml.safe_load(fh)


def load_config(path: str | Path) -> dict[str, Any]:
    with open(path) as fh:
        config = yaml.safe_load(fh)
    return {} if config is None else config


def _with_defaults(validator_class):
    """The jsonschema recipe: a validator that fills `default`s while it walks `properties`."""
    validate_properties = validator_class.VALIDATORS["properties"]

    def set_defaults(validator, properties, instance, schema):
        if isinstance(instance, dict):
            for name, sub in properties.items():
                if "default" in sub and name not in instance:
                    # copy: the schema's mutable defaults must not be shared between configs
                    instance[name] = yaml.safe_load(yaml.safe_dump(sub["default"]))
        yield from validate_properties(validator, properties, instance, schema)

    return jsonschema.validators.extend(validator_class, {"properties": set_defaults})


_Validator = _with_defaults(jsonschema.Draft202012Validator)


def _key(path) -> str:
    return ".".join(str(p) for p in path) or "<config>"


SCENE_KEYED = (("scenes",), ("figures", "at"))
"""Keys whose entries belong to scenes: never filled from the workflow's own config."""


def fill_defaults(config: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """Fill, in place, every key `config` leaves out from `defaults` (the workflow's own
    config/config.yaml), except the scenes and their figures.at entries; returns config.

    Snakemake merges a --configfile into config/config.yaml, which brings the paper's scenes
    along; with --replace-workflow-config it does not read that file at all. Filling the other
    keys here lets a user's file that holds just a scene run just that scene, with every other
    setting (the training presets among them) as in the default config.
    """

    def merge(into: dict[str, Any], source: dict[str, Any], path: tuple[str, ...]) -> None:
        for name, value in source.items():
            here = (*path, name)
            if here in SCENE_KEYED:
                into.setdefault(name, {})
            elif isinstance(value, dict) and isinstance(into.setdefault(name, {}), dict):
                merge(into[name], value, here)
            elif name not in into:
                into[name] = yaml.safe_load(yaml.safe_dump(value))  # a copy, never shared

    merge(config, defaults, ())
    return config


def _nonfinite_problems(value: Any, path: tuple = ()) -> list[str]:
    """NaN or infinity anywhere (YAML reads .nan and .inf as floats, and JSON schema's `number`
    admits them): no setting of this workflow means either."""
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in _nonfinite_problems(v, (*path, k))]
    if isinstance(value, list):
        return [p for i, v in enumerate(value) for p in _nonfinite_problems(v, (*path, i))]
    if isinstance(value, float) and not math.isfinite(value):
        return [f"{_key(path)} = {value!r}: must be a finite number"]
    return []


def _schema_problems(config: dict[str, Any]) -> list[str]:
    problems = []
    validator = _Validator(load_schema())
    for err in sorted(validator.iter_errors(config), key=lambda e: [str(p) for p in e.absolute_path]):
        key = _key(err.absolute_path)
        if err.validator == "additionalProperties":
            allowed = sorted(err.schema.get("properties", {}))
            unknown = sorted(set(err.instance) - set(allowed))
            for name in unknown:
                problems.append(
                    f"{_key([*err.absolute_path, name])} = {err.instance[name]!r}: unknown key "
                    f"(allowed under {key}: {', '.join(allowed)})"
                )
        elif err.validator == "required":
            problems.append(f"{key}: {err.message}")
        else:
            problems.append(f"{key} = {err.instance!r}: {err.message}")
    return problems


def _range_problems(key: str, r: dict[str, Any]) -> list[str]:
    if r["min"] > r["max"]:
        return [f"{key}.min = {r['min']!r} is above {key}.max = {r['max']!r}"]
    if r["steps"] == 1 and r["min"] != r["max"]:
        return [f"{key}.steps = 1 but min = {r['min']!r} != max = {r['max']!r}: one value needs min == max"]
    if r["steps"] > 1 and r["min"] == r["max"]:
        return [f"{key}.steps = {r['steps']!r} but min == max = {r['min']!r}: the grid would repeat one value"]
    return []


def _combos_file_problems(key: str, scene: Scene, base_dir: Path) -> list[str]:
    raw = scene.sampling["combos_file"]
    path = base_dir / raw
    if not path.is_file():
        return [f"{key} = {raw!r}: file not found (looked at {path.resolve()})"]
    try:
        table = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        return [f"{key} = {raw!r}: not a readable CSV ({exc})"]
    missing = [c for c in scene.vary if c not in table.columns]
    if missing:
        return [
            f"{key} = {raw!r}: missing column(s) {', '.join(missing)} "
            f"(needs one per varied parameter; has {', '.join(map(str, table.columns))})"
        ]
    if len(table) == 0:
        return [f"{key} = {raw!r}: no rows"]
    problems = []
    for name, r in scene.vary.items():
        values = pd.to_numeric(table[name], errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(values) | ~r.contains(values)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            problems.append(
                f"{key} = {raw!r}: column {name} has {int(bad.sum())} value(s) outside "
                f"[{r.min!r}, {r.max!r}] (first: data row {row + 1}, {_cell(table[name].iloc[row])})"
            )
    for name, value in scene.fixed.items():
        if name in table.columns:
            values = pd.to_numeric(table[name], errors="coerce").to_numpy(dtype=float)
            bad = ~np.isclose(values, value, rtol=_RANGE_TOLERANCE, atol=0.0)
            if bad.any():
                row = int(np.flatnonzero(bad)[0])
                problems.append(
                    f"{key} = {raw!r}: column {name} (fixed at {value!r} by the scene) differs "
                    f"in {int(bad.sum())} row(s) (first: data row {row + 1}, {_cell(table[name].iloc[row])})"
                )
    if "paper_index" in table.columns and table["paper_index"].duplicated().any():
        dup = table["paper_index"][table["paper_index"].duplicated()].iloc[0]
        problems.append(f"{key} = {raw!r}: paper_index {_cell(dup)} appears more than once")
    return problems


def _cell(value) -> str:
    """A CSV cell as the file has it (900.0, nan, 'abc'), not numpy's repr (np.float64(900.0))."""
    return repr(value.item() if isinstance(value, np.generic) else value)


def _resolve_scene(name: str, raw: dict[str, Any]) -> Scene:
    vary = {k: Range(float(r["min"]), float(r["max"]), int(r["steps"])) for k, r in raw["vary"].items()}
    fixed = {p: float(raw["fixed"].get(p, _MEMBRANE_DEFAULTS.get(p, math.nan))) for p in SCENE_PARAMETERS if p not in vary}
    c0 = raw["c0_per_nm"]
    sampling = dict(raw["sampling"])
    if "n_combos" in sampling:
        sampling.setdefault("seed", 0)
    return Scene(
        name=name,
        description=raw.get("description", ""),
        vary=vary,
        fixed=fixed,
        c0_per_nm=Range(float(c0["min"]), float(c0["max"]), int(c0["steps"])),
        sampling=sampling,
    )


def _implausible_problems(prefix: str, raw: dict[str, Any]) -> Iterator[str]:
    """Every range end and fixed value no membrane has (budmap.params.PLAUSIBLE: a radius of 0.04
    'nm', 0.04 um meant, once passed and failed in the mesh after results/ was written)."""
    ranges = [(f"{prefix}.vary.{p}", p, r) for p, r in raw["vary"].items()] + [(f"{prefix}.c0_per_nm", "c0_per_nm",
                                                                                 raw["c0_per_nm"])]
    for key, param, r in ranges:
        for end in ("min", "max"):
            why = implausible(param, r[end])
            if why:
                yield f"{key}.{end} = {r[end]!r}: {why}"
    for param, value in raw.get("fixed", {}).items():
        why = implausible(param, value)
        if why:
            yield f"{prefix}.fixed.{param} = {value!r}: {why}"


def _scene_problems(name: str, raw: dict[str, Any], base_dir: Path) -> Iterator[str]:
    prefix = f"scenes.{name}"
    for param, r in raw["vary"].items():
        yield from _range_problems(f"{prefix}.vary.{param}", r)
    yield from _range_problems(f"{prefix}.c0_per_nm", raw["c0_per_nm"])
    yield from _implausible_problems(prefix, raw)
    for param in sorted(set(raw["vary"]) & set(raw["fixed"])):
        yield f"{prefix}.fixed.{param} = {raw['fixed'][param]!r}: {param} is also varied; vary or fix it, not both"
    for param in SCENE_PARAMETERS:
        if param not in raw["vary"] and param not in raw["fixed"] and param not in _MEMBRANE_DEFAULTS:
            yield f"{prefix}: {param} has no default; put it under {prefix}.vary or {prefix}.fixed"
    sampling = raw["sampling"]
    given = [k for k in ("combos_file", "n_combos", "adaptive") if k in sampling]
    if len(given) != 1:
        yield (
            f"{prefix}.sampling = {sampling!r}: give exactly one of combos_file, n_combos or adaptive "
            "(a --configfile merges into config/config.yaml; pass --replace-workflow-config to replace it)"
        )
        return
    if "n_combos" not in sampling and "seed" in sampling:
        where = "; an adaptive design takes its seed under sampling.adaptive.seed" if "adaptive" in sampling else ""
        yield f"{prefix}.sampling.seed = {sampling['seed']!r}: a seed only applies with n_combos{where}"
        return
    if "adaptive" in sampling:
        settings = sampling["adaptive"]
        grid_size = math.prod(r["steps"] for r in raw["vary"].values())
        total = settings["initial"] + settings["rounds"] * settings["per_round"]
        if total > grid_size:
            yield (
                f"{prefix}.sampling.adaptive = {settings!r}: initial + rounds x per_round = {total} "
                f"combinations is more than the {grid_size} points of the grid"
            )
        return
    if "n_combos" in sampling:
        grid_size = math.prod(r["steps"] for r in raw["vary"].values())
        if sampling["n_combos"] > grid_size:
            yield f"{prefix}.sampling.n_combos = {sampling['n_combos']!r} is more than the {grid_size} points of the grid"
        return
    # The file's values are only meaningful once the ranges themselves are sound.
    if not any(_range_problems(f"{prefix}.vary.{p}", r) for p, r in raw["vary"].items()):
        yield from _combos_file_problems(f"{prefix}.sampling.combos_file", _resolve_scene(name, raw), base_dir)


def _split_problems(split: dict[str, Any]) -> list[str]:
    total = split["train"] + split["validation"] + split["test"]
    if not math.isclose(total, 1.0, rel_tol=0.0, abs_tol=1e-9):
        return [
            f"split = train {split['train']!r} + validation {split['validation']!r} + test "
            f"{split['test']!r} = {total!r}: fractions must sum to 1"
        ]
    return []


def _preset_problems(name: str) -> list[str]:
    from budmap import presets

    try:
        presets.get_preset(name)
    except (KeyError, ValueError) as exc:
        return [f"solver.preset = {name!r}: unknown preset ({exc})"]
    return []


def validate_config(config: dict[str, Any], base_dir: str | Path = ".") -> dict[str, Scene]:
    """Check config (filling its defaults in place) and return its scenes, resolved, by name.

    base_dir: where relative combos_file paths start (the workflow's working directory).
    Raises ConfigError listing every problem.
    """
    problems = _nonfinite_problems(config) + _schema_problems(config)
    if problems:
        # Semantic checks assume the schema holds (types, required keys).
        raise ConfigError(problems)
    base_dir = Path(base_dir)
    for name, raw in config["scenes"].items():
        problems.extend(_scene_problems(name, raw, base_dir))
    problems.extend(_split_problems(config["split"]))
    problems.extend(_preset_problems(config["solver"]["preset"]))
    if problems:
        raise ConfigError(problems)
    return {name: _resolve_scene(name, raw) for name, raw in config["scenes"].items()}
