"""A recipe's command line: one form for every mistake, a ``--help`` from the schema, a notice on every stop.

:func:`run_command` runs a ``@hydra.main`` function. A mistake on the command line, Hydra's own
included (an unknown group option, a value of the wrong type, an unknown key, an override it cannot
parse), ends with one line naming the setting and the fix, and exit status 2, as a
:class:`~torchrl_esr.errors.ConfigError` raised by the recipe does (``HYDRA_FULL_ERROR=1`` gives
Hydra's full output instead). Ctrl-C before the run has begun ends it with one line (status 130).
``--help`` prints :func:`recipe_help`: the choices of each config group and the settings a user
changes, each with its value under the given overrides and its description from the schema
(:func:`~torchrl_esr.config.docs.field_docs`); ``--cfg job`` prints the whole config, as in Hydra.

:class:`StopNotice` tells the user, on every stop of a run that has begun (Ctrl-C, SIGTERM, a
crash), its folder and the command that resumes it.
"""

from __future__ import annotations

import dataclasses
import difflib
import os
import re
import sys
import textwrap
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from torchrl_esr.errors import ConfigError

if TYPE_CHECKING:
    from torchrl_esr.config.schema import RunConfig
    from torchrl_esr.runs.run_dir import RunDirectory
    from torchrl_esr.train.run import PackedRuns

__all__ = ["StopNotice", "check_group_choices", "hydra_error_message", "recipe_help", "run_command", "typed_settings"]

USER_ERROR_STATUS = 2
INTERRUPTED_STATUS = 130  # 128 + SIGINT, as a shell reports a process ended by Ctrl-C
_HELP_FLAGS = ("--help", "-h")
# Sections of ``--help``, in order: (title, config key, the fields shown; None: all but dicts)
_HELP_SECTIONS = (
    ("run", "", ("seed", "run_dir", "resume", "pretrained", "pretrained_normalization", "shared_pretraining",
                 "device", "threads", "progress", "compile")),
    ("dataset (the offline data of M_i)", "dataset", None),
    ("pretrain (offline phase on M_i)", "pretrain", None),
    ("finetune (online phase on M_j)", "finetune", None),
    ("eval", "eval", None),
    ("network (sizes)", "network", None),
    ("algo (every method's; the method's own: algo=<name> --cfg job --package algo)", "algo", ("lr", "tau", "gamma")),
    ("logger", "logger", ("extra", "project", "group")),
)  # fmt: skip
_GROUPS = ("env", "algo", "dataset", "scale", "experiment")


def run_command(
    main: Callable[[], object],
    *,
    script: str,
    help: Callable[[list[str]], str] | None = None,
    argv: Sequence[str] | None = None,
) -> None:
    """Run ``main`` (a ``@hydra.main`` function) with the command line's mistakes in one line, exit status 2.

    ``script`` is the recipe as the user types it (``recipes/esr_o2o.py``); ``help``, if given,
    answers ``--help`` from the other arguments (the overrides), in place of Hydra's.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    full_error = os.environ.get("HYDRA_FULL_ERROR") == "1"  # the user asks for Hydra's own output
    try:
        if help is not None and any(flag in argv for flag in _HELP_FLAGS):
            print(help([a for a in argv if a not in _HELP_FLAGS]))
            return
        if full_error:
            main()
            return
        os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra raises its errors instead of printing them: one line below
        try:
            main()
        finally:
            del os.environ["HYDRA_FULL_ERROR"]
    except KeyboardInterrupt:
        print(f"interrupted: {script} stopped (Ctrl-C)", file=sys.stderr)
        sys.exit(INTERRUPTED_STATUS)
    except Exception as error:
        message = None if full_error else hydra_error_message(error, script=script)
        if message is None:
            raise
        print(f"ConfigError: {message}", file=sys.stderr)
        sys.exit(USER_ERROR_STATUS)


def hydra_error_message(error: BaseException, *, script: str = "recipes/esr_o2o.py") -> str | None:
    """The one-line message, with the fix, of a Hydra or OmegaConf error the command line caused;
    ``None`` where ``error`` is neither."""
    from hydra.errors import HydraException, MissingConfigException, OverrideParseException
    from omegaconf.errors import ConfigKeyError, MissingMandatoryValue, OmegaConfBaseException

    listing = f"`python {script} --help` lists the settings"
    if isinstance(error, MissingConfigException):
        group, _, option = (error.missing_cfg_file or "").rpartition("/")
        if group and error.options:
            choices = ", ".join(sorted(error.options))
            return f"{group}={option} is not an option of {group}. Fix: choose one of {choices}."
        return f"{_first_line(error)} Fix: check the config name."
    if isinstance(error, OverrideParseException):
        return (
            f"cannot read the override {error.override!r} ({_first_line(error.message)}). Fix: write key=value, "
            "quoting a list or a value with spaces, brackets or '=' (a grid's folder name): 'key=[1,2]', "
            "\"run_dir='runs/pack/seed=0'\"."
        )
    if not isinstance(error, HydraException | OmegaConfBaseException):
        return None
    text, cause = str(error), error.__cause__
    unknown = re.match(r"Could not (?:override|append to config)\. .*?'([^']+)'|Could not override '([^']+)'", text)
    if isinstance(error, ConfigKeyError) or (unknown and "already at" not in text):
        key = (unknown and (unknown.group(2) or unknown.group(1))) or _full_key(error)
        return f"{key} is not a setting{_did_you_mean(key) or ' of this recipe'}. Fix: drop it; {listing}."
    appended = re.match(r"Could not append to config\. An item is already at '([^']+)'", text)
    if appended:
        return f"{appended.group(1)} is a setting already. Fix: set it without the +: {appended.group(1)}=<value>."
    merging = re.match(r"Error merging override (.+)", text)
    if merging and isinstance(cause, OmegaConfBaseException):
        override, key = merging.group(1), cause.full_key or _full_key(cause)
        if isinstance(cause, ConfigKeyError):
            return f"{key} is not a setting{_did_you_mean(key) or ' of this recipe'}. Fix: drop {override}; {listing}."
        return f"{override}: {_first_line(cause.msg or cause)} Fix: give {key} a value of its type; {listing}."
    if isinstance(error, MissingMandatoryValue) and error.full_key:
        key = error.full_key
        return f"{key} has no value. Fix: set {key}=<value> (~{key} removes it); {listing}."
    if isinstance(error, OmegaConfBaseException) and error.full_key:
        return f"{error.full_key}: {_first_line(error.msg or error)} Fix: {listing}."
    return f"{_first_line(error)} Fix: {listing}."


def _first_line(error: object) -> str:
    line = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
    return line if line.endswith(".") else line + "."


def _full_key(error: BaseException) -> str:
    key = getattr(error, "full_key", None) or getattr(error, "key", None)
    if key:
        return str(key)
    quoted = re.search(r"'([^']+)'", str(error))
    return quoted.group(1) if quoted else "?"


def _setting_names() -> list[str]:
    """Every dotted setting of the schema (``algo.*`` of every method's schema)."""
    from torchrl_esr.config.schema import ALGO_SCHEMAS, RunConfig

    names = []

    def walk(schema: type, prefix: str) -> None:
        for field in dataclasses.fields(schema):
            if prefix == "" and field.name == "algo":
                for algo in ALGO_SCHEMAS.values():
                    names.extend(f"algo.{f.name}" for f in dataclasses.fields(algo))
            elif dataclasses.is_dataclass(field.default_factory if callable(field.default_factory) else None):
                walk(field.default_factory, f"{prefix}{field.name}.")
            else:
                names.append(prefix + field.name)

    walk(RunConfig, "")
    return sorted(set(names))


def _did_you_mean(key: str) -> str:
    names = _setting_names()
    if key in names:  # another method's setting
        return (
            " of the method chosen (another method has it: algo=<name> --cfg job --package algo shows a method's own)"
        )
    close = difflib.get_close_matches(key, names, n=3, cutoff=0.7)
    return f" of this recipe (did you mean {' or '.join(close)}?)" if close else ""


def check_group_choices(groups: Sequence[str] = _GROUPS) -> None:
    """Refuse a group option that does not exist where Hydra composes without it (an ``optional`` default:
    ``experiment=nope``), naming the options; called in the task, where Hydra's choices are known."""
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return
    loader = GlobalHydra.instance().config_loader()
    for group, choice in HydraConfig.get().runtime.choices.items():
        if group in groups and choice is not None:
            options = loader.get_group_options(group)
            if choice not in options:
                raise ConfigError(
                    f"{group}={choice} is not an option of {group}. Fix: choose one of {', '.join(options)}."
                )


def typed_settings(config: Mapping) -> RunConfig:
    """:func:`~torchrl_esr.config.schema.run_settings` of ``config``, a key or value the schema refuses
    (``+optim=adam``) raised as a :class:`ConfigError` naming it."""
    from omegaconf.errors import OmegaConfBaseException

    from torchrl_esr.config.schema import run_settings

    try:
        return run_settings(config)
    except OmegaConfBaseException as error:
        raise ConfigError(hydra_error_message(error)) from error
    except ValueError as error:  # no algo schema holds all of algo's keys
        extra = _extra_algo_keys(config.get("algo", {}))
        if not extra:
            raise
        raise ConfigError(
            f"{', '.join(extra)} is not a setting of algo={config['algo'].get('name')}. Fix: drop it; "
            "`python recipes/esr_o2o.py --help` lists the settings."
        ) from error


def _extra_algo_keys(algo: Mapping) -> list[str]:
    from torchrl_esr.config.schema import ALGO_SCHEMAS

    known = {f.name for schema in ALGO_SCHEMAS.values() for f in dataclasses.fields(schema)}
    return [f"algo.{key}" for key in algo if key not in known]


# ---------------------------------------------------------------------------------------------- --help
def recipe_help(config_dir: str | Path, config_name: str, *, script: str) -> Callable[[list[str]], str]:
    """The ``--help`` of a recipe whose config is ``config_dir/config_name.yaml`` on the schema's ``RunConfig``."""

    def render(overrides: list[str]) -> str:
        from hydra import compose, initialize_config_dir
        from omegaconf import OmegaConf

        from torchrl_esr.config.docs import field_docs
        from torchrl_esr.config.schema import RunConfig, algo_schema

        with initialize_config_dir(config_dir=str(Path(config_dir).absolute()), version_base="1.3"):
            cfg = compose(config_name=config_name, overrides=overrides, return_hydra_config=True)
        chosen = dict(cfg.hydra.runtime.choices)
        choices = {group: sorted(p.stem for p in (Path(config_dir) / group).glob("*.yaml")) for group in _GROUPS}
        lines = [
            f"python {script} [group=option ...] [key=value ...]   (a grid: -m; Hydra's own flags: --hydra-help)",
            _first_doc(RunConfig),
            "",
            "Config groups (group=option; * marks the one in use):",
        ]
        for group in _GROUPS:
            names = [f"{name}*" if name == chosen.get(group) else name for name in choices[group]]
            lines += textwrap.wrap(" ".join(names), 100, initial_indent=f"  {group:<11}", subsequent_indent=" " * 13)
        section_schema = {
            f.name: f.default_factory for f in dataclasses.fields(RunConfig) if callable(f.default_factory)
        }
        section_schema["algo"] = algo_schema(OmegaConf.to_container(cfg.algo))
        section_schema[""] = RunConfig
        for title, key, shown in _HELP_SECTIONS:
            schema = section_schema[key]
            docs = field_docs(schema)
            node = cfg if key == "" else cfg[key]
            names = shown or [f.name for f in dataclasses.fields(schema) if not isinstance(node.get(f.name), Mapping)]
            rows = [(f"{key}.{name}" if key else name) + f"={_value(node, name)}" for name in names]
            width = min(max(map(len, rows)), 40)
            lines += ["", f"{title}:"]
            lines += [f"  {row:<{width}}  {docs.get(name, '')}".rstrip() for row, name in zip(rows, names)]
        lines += ["", f"The whole config: python {script} [overrides] --cfg job. Values and sources: docs/settings.md."]
        return "\n".join(lines)

    return render


def _first_doc(schema: type) -> str:
    return " ".join((schema.__doc__ or "").split("\n\n")[0].replace("``", "").split())


def _value(node, name: str) -> str:
    from omegaconf import OmegaConf

    try:
        value = OmegaConf.to_container(node, resolve=True, enum_to_str=True)[name]
    except Exception:  # an interpolation only Hydra's run resolves (a timestamp): shown as written
        value = OmegaConf.to_container(node, resolve=False, enum_to_str=True)[name]
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list):
        return "[" + ",".join(map(str, value)) + "]"
    return str(value)


# ---------------------------------------------------------------------------------------------- stops
class StopNotice:
    """Prints, once, where a stopped run is and the exact command that resumes it.

    Call it with what stopped the run (:class:`~torchrl_esr.train.stop.GracefulStop` does, before
    it passes a signal on); as a context manager it does so for whatever else ends the run after
    :meth:`~torchrl_esr.runs.run_dir.RunDirectory.begin` (a crash, a second Ctrl-C), the setting,
    dataset and damaged-checkpoint errors excepted (their message names their own fix). A Ctrl-C it
    has told of leaves as ``SystemExit(130)``, so :func:`run_command` adds no line of its own; one
    before the run began (nothing to resume) goes on as ``KeyboardInterrupt``.
    """

    def __init__(self, run: RunDirectory | PackedRuns, *, script: str | None = None):
        self.run, self.given = run, False
        self.script = script or sys.argv[0]  # the recipe as the user typed it: the command works where they are

    @property
    def resume_command(self) -> str:
        seeds = getattr(self.run, "seeds", None)  # a pack (PackedRuns): its folder and its seeds
        packed = f" seeds=[{','.join(map(str, seeds))}]" if seeds else ""
        return f"python {self.script} run_dir={Path(self.run.path).absolute()}{packed} resume=true"

    def __call__(self, why: str) -> None:
        if self.given or not self.run.begun:
            return
        self.given = True
        print(
            f"stopped ({why}): the run folder is {Path(self.run.path).absolute()}\n"
            f"resume it with: {self.resume_command}",
            file=sys.stderr,
            flush=True,
        )

    def __enter__(self) -> StopNotice:
        return self

    def __exit__(self, exc_type, error, tb) -> None:
        if error is None or isinstance(error, ConfigError) or (isinstance(error, SystemExit) and not error.code):
            return
        from torchrl_esr.errors import DatasetError
        from torchrl_esr.train.run import _checkpoint_error

        interrupted = isinstance(error, KeyboardInterrupt)
        if not isinstance(error, (DatasetError, *_checkpoint_error())):  # those say their own fix
            self("Ctrl-C, not checkpointed" if interrupted else f"{type(error).__name__}: {error}")
        if interrupted and self.given:
            raise SystemExit(INTERRUPTED_STATUS) from None  # told where the run is and how to resume: no more lines
