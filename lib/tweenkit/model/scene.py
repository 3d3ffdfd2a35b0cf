"""The format-neutral scene: node hierarchy, rest transforms and animations of tracks.

glTF and USD readers build a :class:`Scene`; resampling, metrics, gimbal
analysis and checks work on it alone. The reader's own document rides along
in ``Scene.document`` so the writer can put new tracks back into it and
keep everything else as it was.

Units: seconds, scene units (metres in glTF), quaternions x, y, z, w.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tweenkit.errors import UsageError
from tweenkit.model.curves import Track

#: The node properties tweenkit resamples.
NODE_PATHS = ("rotation", "translation", "scale", "weights")


@dataclass
class Node:
    """A node and its rest transform (``matrix`` is set when authored as one)."""

    index: int
    name: str
    parent: int | None = None
    children: list[int] = field(default_factory=list)
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    matrix: np.ndarray | None = None
    mesh: int | None = None
    skin: int | None = None
    morph_targets: int = 0
    #: The node this one was converted from (``tweenkit convert`` keeps them in USD customData):
    #: its glTF name ("" for an unnamed node; None when unknown) and index. Matching uses them.
    source_name: str | None = None
    source_index: int | None = None

    @property
    def match_name(self) -> str:
        """The name :mod:`tweenkit.measurement.matching` pairs by: the source's when known."""
        return self.name if self.source_name is None else self.source_name


@dataclass
class Channel:
    """One animated node property.

    ``where`` is the channel's place in the source (a JSON pointer such as
    ``/animations/0/channels/3``, or a USD attribute path); ``pointer`` is the
    KHR_animation_pointer target when the channel came through one.
    """

    node: int
    path: str
    track: Track
    where: str = ""
    pointer: str | None = None
    source: dict = field(default_factory=dict)

    def with_track(self, track: Track) -> "Channel":
        # Direct construction: dataclasses.replace re-validates every field, per channel.
        return type(self)(self.node, self.path, track, self.where, self.pointer, self.source)


@dataclass
class PassThrough:
    """A channel tweenkit does not resample; it is written back unchanged."""

    where: str
    target: str
    reason: str
    source: dict = field(default_factory=dict)


@dataclass
class Animation:
    name: str
    index: int
    channels: list[Channel] = field(default_factory=list)
    passthrough: list[PassThrough] = field(default_factory=list)
    source: dict = field(default_factory=dict)

    # The first and last key times of the tracks (Track.start / Track.end), one float() each.
    @property
    def start(self) -> float:
        return float(min([c.track.times[0] for c in self.channels])) if self.channels else 0.0

    @property
    def end(self) -> float:
        return float(max([c.track.times[-1] for c in self.channels])) if self.channels else 0.0

    @property
    def label(self) -> str:
        return self.name or f"animation_{self.index}"

    @property
    def match_name(self) -> str:
        """The name :mod:`tweenkit.measurement.matching` pairs by: the name it had before
        ``tweenkit convert`` when known (``source["source_name"]``), else its own."""
        return self.source.get("source_name") or self.name

    def with_channels(self, channels: list[Channel]) -> "Animation":
        """This animation with ``channels`` instead of its own (pass-throughs and source info
        copied one level, as every operation that rebuilds an animation keeps them)."""
        return Animation(self.name, self.index, channels, list(self.passthrough), dict(self.source))

    def selected(self, wanted) -> bool:
        """Whether ``wanted`` (names or indices; ``None``: all) picks this animation."""
        if wanted is None:
            return True
        return any(w == self.name or (str(w).isdigit() and int(w) == self.index) for w in wanted)


@dataclass
class Skin:
    """A skin: joint node indices and their inverse bind matrices ``(J, 4, 4)``."""

    index: int
    joints: list[int]
    inverse_bind: np.ndarray


@dataclass
class Scene:
    """A scene. ``document`` is the reader's own handle; it also offers geometry
    (``mesh_positions(mesh)``, ``skinned_vertices(mesh)``) for the metrics."""

    path: Path
    format: str
    nodes: list[Node]
    animations: list[Animation]
    document: Any = None
    notes: list[str] = field(default_factory=list)
    skins: list[Skin] = field(default_factory=list)

    def __repr__(self) -> str:
        # One line, like numpy's repr of a large array: the dataclass repr printed every key
        # array (megabytes, and seconds to format, for a large rig).
        channels = [c for a in self.animations for c in a.channels]
        keys = sum(len(c.track.times) for c in channels)
        duration = max((a.end - a.start for a in self.animations), default=0.0)
        return (f"<Scene {str(self.path)!r} ({self.format}): {len(self.nodes)} nodes, "
                f"{len(self.animations)} animations, {len(channels)} channels, {keys} keys, "
                f"{duration:g} s>")

    def check_animation_names(self, wanted) -> None:
        """UsageError when ``wanted`` names an animation this scene does not have."""
        if wanted is None:
            return
        names = {a.name for a in self.animations} | {str(a.index) for a in self.animations}
        missing = [w for w in wanted if str(w) not in names]
        if missing:
            have = ", ".join(f"{a.index}: {a.label!r}" for a in self.animations) or "none"
            raise UsageError(f"{self.path}: no animation named or numbered {missing[0]!r} "
                             f"({len(self.animations)} animation(s), by index: {have})")

    def node_name(self, index: int) -> str:
        if 0 <= index < len(self.nodes) and self.nodes[index].name:
            return self.nodes[index].name
        return f"node_{index}"

    def replace_animations(self, animations: list[Animation], notes: list[str] | None = None) -> "Scene":
        return replace(self, animations=animations, notes=list(self.notes) + list(notes or []))
