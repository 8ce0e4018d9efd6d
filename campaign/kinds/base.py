"""What a run kind is: its parameters, its deck, how it is rendered, reduced and named."""

from __future__ import annotations

import typing
from dataclasses import dataclass, field

from ..rundir import identity


@dataclass(frozen=True)
class BulkTest:
    """What calibration reads of a bulk kind: how to build a test of a material and what it measures."""

    build: typing.Callable  # (material, seed, pressure, **options) -> the kind's parameters
    result_file: str  # the file its reduction writes
    fields: tuple[str, ...]  # the numbers in it a target may name
    options: dict = field(default_factory=dict)  # keyword of ``build`` -> (low, high) a calibration spec may set
    seeded: bool = True  # False: one bead, no sample for a seed to vary
    pressured: bool = False  # True: the test takes a normal stress (a target's ``pressure``)


@dataclass(frozen=True)
class RunKind:
    name: str
    params_cls: type  # its frozen parameter dataclass
    deck: str  # the file LIGGGHTS runs (-in)
    outputs: tuple[str, ...]  # raw outputs LIGGGHTS must leave behind
    derived: tuple[str, ...]  # files its reduction writes from them
    render: typing.Callable  # params -> {file name: text}
    reduce: typing.Callable  # (run_dir, params) -> summary dict for status.json
    before_run: typing.Callable | None = None  # (run_dir, params): inputs measured on other runs (a disk's start)
    label: typing.Callable = lambda p: f"{p.kind} {getattr(p, 'material', '')}".strip()  # params -> readable case name
    checked: bool = False  # its reduction records checks and the post-processor's version in status.json
    bulk: BulkTest | None = None  # a bulk test a material can be calibrated on
    deck_variables: typing.Callable | None = None  # (params, ranks) -> {LIGGGHTS -var: value}: how ranks cut the box
    # a kind whose deck leaves checkpoints (a bed while it settles): (run_dir, params) -> the verified checkpoint an
    # attempt goes on from, or None; (params, ranks, machine, checkpoint) -> its deck's -var values; its files
    resume: typing.Callable | None = None
    checkpoint_variables: typing.Callable | None = None
    checkpoints: tuple[str, ...] = ()

    @property
    def templates(self) -> tuple[str, ...]:
        """Entry templates of its decks (declared by its parameter class, which identity reads)."""
        return tuple(self.params_cls.templates)

    def template_digest(self) -> str:
        return identity.template_digest(self.templates, tuple(getattr(self.params_cls, "identity_extra", ())))
