"""Rendering decks and scripts: the Jinja environment and the tested number filters.

Each kind renders its decks with ``render_template`` as a pure function of its frozen parameters,
returning {filename: text}; batch scripts use the same environment.

Jinja runs with StrictUndefined and no autoescape; every number goes through a
tested filter (``num``, ``int``) that refuses NaN, infinities and non-numbers, so
no text from a spec can reach a deck except as a validated number.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, is_dataclass
from pathlib import Path

import jinja2

from ..errors import SetupError
from ..model.seeds import template_seeds
from ..rundir.identity import PACKAGE_TEMPLATES, template_search_path

REPO_ROOT = PACKAGE_TEMPLATES.parent
TEMPLATE_DIR = PACKAGE_TEMPLATES


def fmt_num(value, digits: int = 10) -> str:
    """A float as LIGGGHTS reads it: shortest form up to ``digits`` significant digits."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"num filter: not a number: {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"num filter: not finite: {value!r}")
    text = format(float(value), f".{digits}g")
    if text == "-0":
        text = "0"
    return text


def fmt_int(value) -> str:
    if isinstance(value, bool):
        raise TypeError(f"int filter: not an integer: {value!r}")
    if isinstance(value, float):
        if not value.is_integer():
            raise ValueError(f"int filter: not an integer: {value!r}")
        value = int(value)
    if not isinstance(value, int):
        raise TypeError(f"int filter: not an integer: {value!r}")
    return str(value)


def fmt_nums(values, digits: int = 10) -> str:
    return " ".join(fmt_num(v, digits) for v in values)


def make_env(user_dir: Path | None = None) -> jinja2.Environment:
    """The Jinja environment over ``identity.template_search_path`` (the user's folder, then
    $CAMPAIGN_TEMPLATES, then the package's); one per search path, so templates compile once
    (Jinja recompiles a template whose file changed)."""
    return _env(tuple(str(p) for p in template_search_path(user_dir)))


@functools.lru_cache(maxsize=16)
def _env(paths: tuple[str, ...]) -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(list(paths)),
        undefined=jinja2.StrictUndefined,
        autoescape=False,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["num"] = _strict(fmt_num)
    env.filters["int"] = _strict(fmt_int)
    env.filters["nums"] = _strict(fmt_nums)
    env.filters["template_seeds"] = _strict(template_seeds)
    return env


def _strict(fn):
    """A filter that lets StrictUndefined raise instead of formatting an Undefined."""

    def wrapped(value, *args):
        if isinstance(value, jinja2.Undefined):
            value._fail_with_undefined_error()
        return fn(value, *args)

    wrapped.__name__ = fn.__name__
    return wrapped


def render_template(name: str, context: dict, env: jinja2.Environment | None = None) -> str:
    env = env or make_env()
    try:
        return env.get_template(name).render(**context)
    except jinja2.TemplateNotFound:
        raise SetupError(f"template {name} not found in {TEMPLATE_DIR}") from None
    except jinja2.UndefinedError as exc:
        raise SetupError(f"template {name}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise SetupError(f"template {name}: {exc}") from None


def context(params) -> dict:
    return asdict(params) if is_dataclass(params) else dict(params)
