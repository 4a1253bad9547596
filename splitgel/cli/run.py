"""``splitgel run SCENE.toml [--out DIR] [--set KEY=VALUE ...] [--resume]``."""

from __future__ import annotations

from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("run", help="run one scene")
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--out", default=None, help="run directory (default: runs/<scene name>)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key by dotted path; VALUE is a TOML value")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def main(args) -> int:
    from ..run import run_scene
    from ..scene import load_scene

    scene = load_scene(args.scene, args.overrides)
    out = Path(args.out) if args.out else Path("runs") / scene["scene"]["name"]
    summary = run_scene(scene, out, resume=args.resume, quiet=args.quiet)
    print(f"{summary['status']}: {summary['message']} ({out})")
    # 130: the shell's code for a run stopped by SIGINT (it saved a checkpoint first)
    return {"ok": 0, "interrupted": 130}.get(summary["status"], 1)
