"""The inputs of the pipelines: command-line inputs expanded (files, folders, glob patterns),
and each file read as every command reads it (:func:`load_checked`).

:func:`load_checked` reads the input, then runs the document rules
(:mod:`tweenkit.rules`) on a glTF input. A file the reader refuses (non-increasing
times, count mismatches, unresolved references, NaN, …) is refused with the
reader's own one-line message, the codes of its spec errors added. Otherwise every
finding at error severity must be of a kind in
:data:`tweenkit.operations.repair.REPAIRABLE`, which have one meaning, or the file is
refused with an :class:`~tweenkit.errors.InputError` naming the file, the JSON
pointer and the code; the rest is repaired
(:func:`tweenkit.operations.repair.repair_scene`, which says how). USD inputs have
no document rules: they are never refused here. ``check`` reads files its own way
and reports all of these as findings.
"""
from __future__ import annotations

import glob
from pathlib import Path

from tweenkit.errors import InputError, LimitError
from tweenkit.formats import GLTF_SUFFIXES, USD_SUFFIXES
from tweenkit.io import is_gltf, load
from tweenkit.io.files.atomic import note_read
from tweenkit.io.gltf.document import load_document
from tweenkit.operations.repair import FORCE_REPAIRABLE, REPAIRABLE, repair_scene
from tweenkit.rules import ALL_RULES, Finding, RuleConfig, check_document

#: File types tweenkit reads, by extension.
SUFFIXES = GLTF_SUFFIXES + USD_SUFFIXES


def expand(inputs) -> tuple[list[Path], list[InputError]]:
    """Files named by ``inputs`` (sorted by path, no duplicates) and the inputs that named none.

    A folder contributes every readable file below it (recursively); a pattern
    with ``*``, ``?`` or ``[`` is expanded as a recursive glob. A named file
    is taken whatever its extension (reading it will say if it is unknown), and
    as itself even when its name holds ``*``, ``?`` or ``[`` (a file name is data).
    A path that does not exist, or a folder or pattern that matches nothing,
    comes back as an :class:`InputError`, so a batch can report it and go on.
    """
    found: dict[str, Path] = {}
    errors: list[InputError] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            hits = [f for f in p.rglob("*") if f.is_file() and f.suffix.lower() in SUFFIXES]
            if not hits:
                errors.append(InputError(p, "", "folder holds no .gltf, .glb or .usd* files"))
        elif p.exists():
            hits = [p]
        elif any(c in str(item) for c in "*?["):
            hits = [Path(f) for f in glob.glob(str(item), recursive=True) if Path(f).is_file()]
            if not hits:
                errors.append(InputError(item, "", "pattern matches no file"))
        else:
            hits = []
            errors.append(InputError(p, "", "no such file"))
        for f in hits:
            found.setdefault(str(f), f)
    for f in found.values():
        note_read(f)   # read here or by a batch worker: no output of this command may replace it
    return [found[k] for k in sorted(found)], errors


def _detail(f: Finding, file: str) -> str:
    """A finding's message without its ``file: pointer:`` prefix."""
    for prefix in (f"{file}: {f.pointer}: ", f"{file}: "):
        if f.message.startswith(prefix):
            return f.message[len(prefix):]
    return f.message


def _refusal(path, errors: list[Finding], tail: str) -> InputError:
    first = errors[0]
    codes = sorted({e.code for e in errors})
    more = f" ({len(errors)} spec errors in all: {', '.join(codes)})" if len(errors) > 1 else ""
    return InputError(path, first.pointer, f"{first.code}: {_detail(first, str(path))}{more}; {tail}")


def load_checked(path, *, force: bool = False, config: RuleConfig = ALL_RULES, uri_root=None):
    """``(scene, repairs)``: ``path`` read as every command reads it, repaired where a spec
    error has one repair (and with ``force``, hemisphere flips too).

    Raises :class:`~tweenkit.errors.InputError` for an unreadable file and for spec
    errors that have no single right repair. ``repairs`` is a list of
    :class:`~tweenkit.operations.repair.Repair`.
    """

    path = Path(path)
    try:
        scene = load(path, uri_root=uri_root)
    except LimitError:
        raise   # too much work, not a spec error: no rule explains it
    except InputError as exc:
        # Nothing that stops the reader is repairable. The reader's message points at the
        # exact field; the codes check gives the same file follow it.
        errors = _document_errors(path, config, uri_root) if is_gltf(path) else []
        if not errors:
            raise
        codes = ", ".join(dict.fromkeys(e.code for e in errors))
        raise InputError(exc.file, exc.where, f"{exc.message} ({codes})") from None
    findings: list[Finding] = []
    if scene.format == "gltf":
        findings, unreadable = check_document(scene.document, config)
        if unreadable is not None:
            raise unreadable
    errors = [f for f in findings if f.severity == "error" and f.code not in REPAIRABLE]
    stuck = [f for f in errors if f.code not in FORCE_REPAIRABLE]
    if stuck:
        raise _refusal(path, stuck, "it has no single right repair; `tweenkit check` lists the findings")
    if errors and not force:
        raise _refusal(path, errors, "--force repairs it as players read it "
                                     f"({'; '.join(FORCE_REPAIRABLE[c] for c in dict.fromkeys(e.code for e in errors))})")
    return repair_scene(scene, findings, flips=force)


def _document_errors(path: Path, config: RuleConfig, uri_root) -> list[Finding]:
    """The error findings of the document rules on a glTF the reader refused; empty when
    even its JSON cannot be read."""

    try:
        doc = load_document(path, uri_root=uri_root)
    except InputError:
        return []
    return [f for f in check_document(doc, config)[0] if f.severity == "error"]
