"""``splitgel run [SCENE.toml] [--out DIR] [--set KEY=VALUE ...] [--resume | --overwrite]``.

With ``--resume`` the run stored in ``DIR/checkpoint`` continues: SCENE and the
``--set`` flags may be left out (they are taken from the checkpoint); whatever is
given must resolve to the stored scene, else exit 2 naming the keys that differ.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError


def add_parser(sub):
    p = sub.add_parser("run", help="run one scene")
    p.add_argument("scene", nargs="?", default=None,
                   help="scene file (TOML); with --resume it may be left out (taken from the checkpoint)")
    p.add_argument("--out", default=None, help="run directory (default: runs/<scene name>)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key by dotted path; VALUE is a TOML value")
    p.add_argument("--resume", action="store_true",
                   help="continue the run checkpointed in --out (SCENE and --set must agree with it)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an earlier splitgel run in --out (clears the folder first)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def _read_text(path: Path) -> str:
    try:
        return path.read_text()
    except FileNotFoundError:
        raise InputError(f"scene file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read scene file {path}: {exc.__class__.__name__}") from None


def _resume_scene(args, out: Path):
    """The stored resolved scene, after checking that SCENE and --set given agree with it."""
    from ..run.checkpoint import extended_end, read_manifest, scene_differences
    from ..scene.loader import resolve_text

    manifest = read_manifest(out / "checkpoint")
    if manifest is None:
        raise InputError(f"--resume: no checkpoint in {out / 'checkpoint'}")
    stored = manifest["scene"]
    if args.scene is not None or args.overrides:
        # what is given, with the stored overrides under the given ones, must resolve to the stored scene
        if args.scene is not None:
            path, text = Path(args.scene), _read_text(Path(args.scene))
        elif stored.get("text") is not None:
            path, text = Path(stored.get("path") or "scene.toml"), stored["text"]
        else:
            path, text = None, None
        if text is None:
            from ..scene.loader import resolve

            given = resolve(stored["resolved"], args.overrides)
        else:
            given = resolve_text(text, path, [*stored.get("overrides", []), *args.overrides])
        diffs = scene_differences(stored["resolved"], given, extend=True)
        if diffs:
            raise InputError(f"--resume: the scene given differs from the one checkpointed in {out}: "
                             f"would change {'; '.join(diffs)}. Leave out SCENE and --set (but a later "
                             "time.end) to continue the stored run, or use --overwrite to start afresh")
        if extended_end(stored["resolved"], given) is not None:
            # continued past its end: the run folder records the new end (RunDirectory)
            return given, stored
    return stored["resolved"], stored


def main(args) -> int:
    # the command line is a thin layer over the Python API (splitgel.api): the same run either way
    from ..api import Scene, load_scene, run
    from ..run.folder import safe_name

    if args.resume and args.overwrite:
        raise InputError("--resume and --overwrite contradict each other: give one")
    if args.resume and args.out is None and args.scene is None:
        raise InputError("--resume needs --out DIR (or SCENE, for the default runs/<scene name>)")
    if args.resume and args.out is not None:
        out = Path(args.out)
        scene = Scene(*_resume_scene(args, out))
    else:
        if args.scene is None:
            raise InputError("a scene file is needed (it may be left out only with --out DIR --resume)")
        scene = load_scene(Path(args.scene), args.overrides)
        # scene.name comes from a file: one harmless path component under runs/, never a path
        out = Path(args.out) if args.out else Path("runs") / safe_name(scene.name)
        if args.resume:
            scene = Scene(*_resume_scene(args, out))
    summary = run(scene, out, resume=args.resume, quiet=args.quiet, overwrite=args.overwrite).summary
    line = f"{summary['status']}: {summary['message']} ({out})"
    print(line, flush=True)
    if summary["status"] not in ("ok", "interrupted"):
        import sys

        # a failure is news for stderr too (stdout may be a file or a pipe nobody reads)
        sys.stderr.write(f"splitgel: numerical failure: {summary['message']} ({out})\n")
    # 130: the shell's code for a run stopped by SIGINT (it saved a checkpoint first)
    return {"ok": 0, "interrupted": 130}.get(summary["status"], 1)
