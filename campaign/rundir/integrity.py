"""Integrity of finished runs: digests recorded when a run is done, verified by whoever reads.

A done run's status.json carries ``digests``: {file: {"sha256", "size"}} of its inputs
(params.json, effective.json, the rendered decks), its raw output (what LIGGGHTS wrote, and its
screen output, which the checks read) and its derived files.  Readers verify what they read:

* ``quick`` (status): every recorded file exists with its recorded size (a stat each);
* ``full`` (results, re-derivation, ``campaign run``): the SHA-256 of the files read.

A damaged run is named with the file and the reason and never aborts a reader: ``status`` shows it,
``results`` leaves it out and counts it, ``campaign run`` heals it (``runner.heal``): re-derives it
when its raw output is intact, redoes it when not.  A done status that records no digests is damage
too: nothing on disk is taken on trust.
"""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass
from pathlib import Path

SCREEN = "stdout.txt"
SCREEN_PART = "stdout.part{}.txt"  # the screen of an attempt a checkpointed run went on from (1, 2, ...)
CPU_LINE = "CAMPAIGN cpu {:.3f} s"  # a screen's last line, written by the runner once the run has ended: the CPU
CPU_RE = re.compile(r"^CAMPAIGN cpu ([\d.]+) s$", re.MULTILINE)  # seconds its processes were given (logstats)


def screen_lines(screen: str) -> list[str]:
    """A screen's lines as LIGGGHTS wrote them (without the runner's ``CPU_LINE``)."""
    return [ln for ln in screen.strip().splitlines() if not CPU_RE.match(ln)]
INPUTS = ("params.json", "effective.json")


@dataclass(frozen=True)
class Damage:
    file: str
    reason: str

    def __str__(self) -> str:
        return f"{self.file}: {self.reason}"


def sha256_of(path: Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while True:
            block = fh.read(chunk)
            if not block:
                break
            h.update(block)
    return h.hexdigest()


def screen_parts(run_dir: Path) -> list[Path]:
    """The screens of the attempts a run went on from, in order (``SCREEN_PART``)."""
    head, tail = SCREEN_PART.split("{}")
    numbered = [(p.name[len(head):-len(tail)], p) for p in Path(run_dir).glob(SCREEN_PART.format("*"))]
    return [p for n, p in sorted((int(n), p) for n, p in numbered if n.isdigit())]


def names_to_record(kind, rendered: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    """The files a done run of ``kind`` records, by role: inputs, raw, derived."""
    return {"inputs": INPUTS + tuple(rendered), "raw": tuple(kind.outputs) + (SCREEN,), "derived": tuple(kind.derived)}


def record(run_dir: Path, roles: dict[str, tuple[str, ...]]) -> dict:
    """{"roles": {...}, "files": {name: {"sha256", "size"}}} of the files that exist now."""
    run_dir = Path(run_dir)
    files = {}
    for names in roles.values():
        for name in names:
            p = run_dir / name
            if p.is_file():
                files[name] = {"sha256": sha256_of(p), "size": p.stat().st_size}
    return {"roles": {k: [n for n in v if n in files] for k, v in roles.items()}, "files": files}


def check(run_dir: Path, digests: dict | None, names=None, full: bool = True) -> list[Damage]:
    """What is wrong with the recorded files (``names``: only these; ``full``: hash them, else sizes only).
    No digests at all is damage too: a done status that records none cannot be verified, so it is not trusted."""
    if not isinstance(digests, dict) or not isinstance(digests.get("files"), dict) or not digests["files"]:
        return [Damage("status.json", "done, but records no digests of its files (not written by a finished run)")]
    base = str(run_dir)
    out = []
    for name, want in digests.get("files", {}).items():
        if names is not None and name not in names:
            continue
        p = os.path.join(base, name)
        try:
            size = os.stat(p).st_size
        except FileNotFoundError:
            out.append(Damage(name, "missing"))
            continue
        except OSError as exc:
            out.append(Damage(name, f"unreadable: {exc.strerror or exc}"))
            continue
        if size != want["size"]:
            out.append(Damage(name, f"size {size} bytes, {want['size']} recorded"))
        elif full:
            try:
                if sha256_of(p) != want["sha256"]:
                    out.append(Damage(name, "content differs from its recorded digest"))
            except OSError as exc:
                out.append(Damage(name, f"unreadable: {exc.strerror or exc}"))
    return out


def role_of(digests: dict, role: str) -> tuple[str, ...]:
    return tuple((digests or {}).get("roles", {}).get(role, ()))
