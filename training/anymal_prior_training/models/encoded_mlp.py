"""The high-level teacher's actor and critic with small MLP encoders on named slices of its input.

The paper encodes the terrain and privileged inputs with small MLPs before the actor and critic
("Task Training" and its framework figure; it gives no sizes). ``EncodedMLPModel`` is rsl-rl's
``MLPModel`` with that front: the whole observation is normalised as in ``MLPModel`` (one
``EmpiricalNormalization`` over all of it), then each encoded slice goes through its own MLP
(every layer Linear + the activation, the last one included), and the MLP head (``hidden_dims``,
the paper's (512, 256, 128)) sees the inputs no encoder takes, in their layout order, followed by
the encoders' outputs, in layout order of their first input. Its state dict is ``MLPModel``'s
(``obs_normalizer.*``, ``mlp.*``, ``distribution.*``) plus ``encoders.<name>.net.*``.

An encoder with ``parts`` K > 1 splits its slice into K equal consecutive pieces and runs the one
MLP (shared weights) on each, its output the K outputs concatenated: ``foot_scan`` is four feet of
``RingPattern().points_per_foot`` points each, foot by foot (``HighLevelEnv.exteroception``), so
``parts: 4`` is a per-foot encoder.

The config key is the high-level's ``ppo.encoders`` (``ENCODERS_SPEC``): ``{}`` is the plain MLP
(``lowlevel.runner_config`` then builds rsl-rl's ``MLPModel``, as before), otherwise a mapping of
slice name -> hidden sizes (``[128, 64]``) or ``{hidden_dims: [...], parts: K}``. The names are the
teacher layout's (``observations.teacher_policy``) term names and the groups of ``groups()``. The
actor and the critic get the same encoders, each its own weights; the distillation's teacher is
built with them too (``distillation.EncodedTeacherInStudentUnits``).
"""

from __future__ import annotations

import copy
from typing import Any, List, Tuple

import torch
from rsl_rl.models import MLPModel
from rsl_rl.utils import resolve_nn_activation
from tensordict import TensorDict
from torch import nn

from anymal_prior_policy.foot_scan import RingPattern
from anymal_prior_policy.observations import HIGHLEVEL_ACTION, PROPRIO, Layout, student_policy, teacher_policy
from anymal_prior_policy.sparse_lidar import SparseCone
from anymal_prior_sim.params import ConfigError, Spec

MODEL_CLASS = f"{__name__}:EncodedMLPModel"


def teacher_layout() -> Layout:
    """The teacher's observation as the environment builds it (``HighLevelEnv.layout``): its
    scan and cone sizes are the perception defaults', its latent channels the action's (16 / 4,
    which the environment checks against the prior's)."""
    channels = dict(HIGHLEVEL_ACTION)["latent_command"] // 4
    return teacher_policy(4 * RingPattern().points_per_foot, SparseCone().size, channels)


def groups(layout: Layout | None = None) -> dict[str, tuple[str, ...]]:
    """Slice name -> the layout terms it covers: every term by its own name, and the groups
    ``proprioception`` (the low-level's proprioception: base velocities, gravity, joints, last
    action) and ``privileged`` (the teacher's terms the student lacks: foot forces, leg contacts,
    friction, payload, push)."""
    layout = layout or teacher_layout()
    names = [t.name for t in layout.terms]
    student = {t.name for t in student_policy().terms}
    return {**{n: (n,) for n in names},
            "proprioception": tuple(t.name for t in PROPRIO) + ("last_action",),
            "privileged": tuple(n for n in names if n not in student)}


FORM = ("{} (the plain MLP) or a mapping of slice name -> hidden sizes ([128, 64]) or "
        "{hidden_dims: [128, 64], parts: K} (one shared MLP on each of K equal pieces, e.g. 4 feet)")


def _parse(key: str, value: Any, layout: Layout) -> dict[str, dict]:
    """The checked ``ppo.encoders``: name -> {"hidden_dims": [...], "parts": K}."""
    if not isinstance(value, dict):
        raise ConfigError(f"parameter '{key}': expected {FORM}, got {value!r} ({type(value).__name__})")
    known, sizes = groups(layout), {t.name: t.size for t in layout.terms}
    out, taken = {}, {}
    for name, v in value.items():
        if name not in known:
            raise ConfigError(f"parameter '{key}': unknown slice {name!r}; expected one of {sorted(known)} ({FORM})")
        if isinstance(v, dict):
            if set(v) - {"hidden_dims", "parts"} or "hidden_dims" not in v:
                raise ConfigError(f"parameter '{key}.{name}': expected {{hidden_dims: [...], parts: K}} or a list of "
                                  f"hidden sizes, got {v!r}")
            dims, parts = v["hidden_dims"], v.get("parts", 1)
        else:
            dims, parts = v, 1
        where = f"{key}.{name}" + (".hidden_dims" if isinstance(v, dict) else "")
        dims = Spec(list, 1, 4096, item=int, min_len=1).check(where, dims)
        parts = Spec(int, 1, 4096).check(f"{key}.{name}.parts", parts)
        size = sum(sizes[t] for t in known[name])
        if size % parts:
            raise ConfigError(f"parameter '{key}.{name}.parts': {parts} does not divide the slice's {size} inputs")
        for t in known[name]:
            if t in taken:
                raise ConfigError(f"parameter '{key}': {name!r} and {taken[t]!r} both take the term {t!r}; "
                                  f"each input goes to one encoder at most")
            taken[t] = name
        out[name] = {"hidden_dims": dims, "parts": parts}
    return out


class EncodersSpec(Spec):
    """``ppo.encoders`` in a schema: checked against the teacher's layout, returned as written."""

    def __init__(self) -> None:
        super().__init__(dict)

    def describe(self) -> str:
        return FORM

    def check(self, key: str, value: Any) -> Any:
        _parse(key, value, teacher_layout())
        return copy.deepcopy(value)


ENCODERS_SPEC = EncodersSpec()


def _ranges(layout: Layout, terms: tuple[str, ...] | list[str]) -> list[list[int]]:
    """[start, stop) ranges of ``terms`` in ``layout``, adjacent ones merged, in layout order."""
    sl, out = layout.slices(), []
    for t in sorted(terms, key=lambda n: sl[n].start):
        if out and out[-1][1] == sl[t].start:
            out[-1][1] = sl[t].stop
        else:
            out.append([sl[t].start, sl[t].stop])
    return out


def resolve(encoders: dict, layout: Layout | None = None) -> dict:
    """``ppo.encoders`` -> the model's ``encoders`` argument (plain lists and ints): per name its
    input ranges in ``layout`` (the teacher's by default), hidden sizes and parts, and the input
    size the ranges were laid out for (``EncodedMLPModel`` checks it against its observation)."""
    layout = layout or teacher_layout()
    parsed, known = _parse("ppo.encoders", encoders, layout), groups(layout)
    return {"input_size": layout.size,
            "slices": {n: {"ranges": _ranges(layout, known[n]), **p} for n, p in parsed.items()}}


def model_config(base: dict, encoders: dict, layout: Layout | None = None) -> dict:
    """rsl-rl's model config ``base`` (an ``MLPModel``'s) with the encoders of ``ppo.encoders``."""
    return {**base, "class_name": MODEL_CLASS, "encoders": resolve(encoders, layout)}


class Slices(nn.Module):
    """The inputs at ``ranges`` ([start, stop) pairs) of x [..., D], concatenated."""

    def __init__(self, ranges: list) -> None:
        super().__init__()
        self.ranges: List[Tuple[int, int]] = [(int(a), int(b)) for a, b in ranges]
        self.size = sum(b - a for a, b in self.ranges)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if len(self.ranges) == 1:
            return x[..., self.ranges[0][0]:self.ranges[0][1]]
        return torch.cat([x[..., r[0]:r[1]] for r in self.ranges], -1)


class SliceEncoder(nn.Module):
    """An MLP (every layer Linear + ``activation``) on the inputs at ``ranges``, or with ``parts``
    K the same MLP on each of K equal consecutive pieces of them, outputs concatenated."""

    def __init__(self, ranges: list, hidden_dims: list, parts: int = 1, activation: str = "elu") -> None:
        super().__init__()
        self.select = Slices(ranges)  # no parameters: the state dict holds net.* only
        if self.select.size % parts:
            raise ValueError(f"{parts} parts do not divide a slice of {self.select.size} inputs")
        self.parts, self.piece = int(parts), self.select.size // parts
        layers, width = [], self.piece
        for h in hidden_dims:
            layers += [nn.Linear(width, int(h)), resolve_nn_activation(activation)]
            width = int(h)
        self.net = nn.Sequential(*layers)
        self.output_dim = self.parts * width

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = self.select(x)
        if self.parts == 1:
            return self.net(z)
        lead = list(z.shape[:-1])
        y = self.net(z.reshape(lead + [self.parts, self.piece]))
        return y.reshape(lead + [self.output_dim])


class EncodedMLPModel(MLPModel):
    """rsl-rl's ``MLPModel`` whose head sees the unencoded inputs and the encoders' outputs
    (module docstring). ``encoders``: ``resolve``'s output, ``{"input_size": D, "slices": {name:
    {"ranges": [[a, b], ...], "hidden_dims": [...], "parts": K}}}``, ranges in the concatenated
    observation of ``obs_set``; an empty ``slices`` is ``MLPModel`` itself."""

    def __init__(self, obs: TensorDict, obs_groups: dict[str, list[str]], obs_set: str, output_dim: int,
                 hidden_dims: tuple[int, ...] | list[int] = (256, 256, 256), activation: str = "elu",
                 obs_normalization: bool = False, distribution_cfg: dict | None = None,
                 encoders: dict | None = None) -> None:
        encoders = encoders or {"slices": {}}
        _, obs_dim = self._get_obs_dim(obs, obs_groups, obs_set)
        size = encoders.get("input_size", obs_dim)
        if size != obs_dim:
            raise ValueError(f"the encoders were laid out for a {size}-input observation; the '{obs_set}' observation "
                             f"has {obs_dim} (ppo.encoders applies to the teacher's layout)")
        # by the first input each takes: the head's input order does not hang on the config's key order
        order = sorted(encoders["slices"], key=lambda n: encoders["slices"][n]["ranges"][0][0])
        built, covered = [], [False] * obs_dim
        for name in order:
            s = encoders["slices"][name]
            for a, b in s["ranges"]:
                if not 0 <= a < b <= obs_dim or any(covered[a:b]):
                    raise ValueError(f"encoder {name!r}: range [{a}, {b}) is outside the {obs_dim} inputs or "
                                     f"overlaps another encoder's")
                covered[a:b] = [True] * (b - a)
            built.append((name, SliceEncoder(s["ranges"], s["hidden_dims"], s.get("parts", 1), activation)))
        free = [i for i, c in enumerate(covered) if not c]
        rest = []
        for i in free:
            if rest and rest[-1][1] == i:
                rest[-1][1] = i + 1
            else:
                rest.append([i, i + 1])
        # plain attributes before nn.Module's init: MLPModel's init reads the head's input size
        self.encoder_names = [name for name, _ in built]
        self.head_input_dim = len(free) + sum(enc.output_dim for _, enc in built)
        super().__init__(obs, obs_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization,
                         distribution_cfg)
        self.encoders = nn.ModuleDict(dict(built))
        self.rest = Slices(rest)

    def _get_latent_dim(self) -> int:
        return self.head_input_dim

    def get_latent(self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state=None) -> torch.Tensor:
        x = super().get_latent(obs, masks, hidden_state)  # concatenated and normalised, as MLPModel's
        parts = [self.rest(x)] if self.rest.size > 0 else []
        return torch.cat(parts + [enc(x) for enc in self.encoders.values()], -1)  # built in layout order

    def load_state_dict(self, state_dict, strict: bool = True, assign: bool = False):
        """As ``nn.Module``'s, but a checkpoint with other encoders (none: a plain-MLP one) is
        refused naming both sets, not by a list of missing and unexpected keys."""
        theirs = sorted({k.split(".")[1] for k in state_dict if k.startswith("encoders.")})
        if strict and theirs != sorted(self.encoder_names):
            raise RuntimeError(f"the checkpoint's model has encoders {theirs or 'none (a plain MLP)'}, this one "
                               f"{sorted(self.encoder_names) or 'none'} (ppo.encoders): a checkpoint loads only into "
                               f"the architecture it was trained with")
        return super().load_state_dict(state_dict, strict=strict, assign=assign)

    def as_jit(self) -> nn.Module:
        return _ExportEncodedMLP(self)

    def as_onnx(self, verbose: bool = False) -> nn.Module:
        return _ExportEncodedMLP(self, verbose)


class _ExportEncodedMLP(nn.Module):
    """The deterministic actor on the concatenated observation [B, D] -> [B, A], for ONNX (input
    ``obs``, output ``actions``, as rsl-rl's MLP export) and TorchScript."""

    is_recurrent: bool = False

    def __init__(self, model: EncodedMLPModel, verbose: bool = False) -> None:
        super().__init__()
        self.verbose = verbose
        self.input_size = model.obs_dim
        self.obs_normalizer = copy.deepcopy(model.obs_normalizer)
        self.rest = copy.deepcopy(model.rest)
        self.encoders = nn.ModuleList([copy.deepcopy(model.encoders[n]) for n in model.encoder_names])
        self.mlp = copy.deepcopy(model.mlp)
        self.deterministic_output = (model.distribution.as_deterministic_output_module()
                                     if model.distribution is not None else nn.Identity())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.obs_normalizer(x)
        parts: List[torch.Tensor] = [self.rest(x)] if self.rest.size > 0 else []
        for enc in self.encoders:
            parts.append(enc(x))
        return self.deterministic_output(self.mlp(torch.cat(parts, -1)))

    @torch.jit.export
    def reset(self) -> None:
        pass

    def get_dummy_inputs(self) -> tuple[torch.Tensor]:
        return (torch.zeros(1, self.input_size),)

    @property
    def input_names(self) -> list[str]:
        return ["obs"]

    @property
    def output_names(self) -> list[str]:
        return ["actions"]
