"""``splitgel scenes list`` and ``splitgel scenes copy NAME DIR``: the shipped scenes.

The scenes are the files of ``studies/`` (:mod:`splitgel.shipped`); ``copy`` puts one,
with the mesh file it reads, where a pip user can edit and run it.
"""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("scenes", help="list the shipped scenes, or copy one to a folder")
    actions = p.add_subparsers(dest="action", parser_class=type(p), required=True)
    actions.add_parser("list", help="name and one line of each shipped scene")
    c = actions.add_parser("copy", help="copy a shipped scene (and the mesh it reads) into DIR")
    c.add_argument("name", help="scene name, as 'splitgel scenes list' prints it")
    c.add_argument("dir", help="target folder (created if missing)")
    c.add_argument("--overwrite", action="store_true", help="replace files of the same name in DIR")
    return p


def main(args) -> int:
    from .. import shipped

    if args.action == "list":
        names = shipped.scene_names()
        width = max(map(len, names), default=0)
        for name in names:
            print(f"{name:{width}s}  {shipped.scene_summary(name)}")
        return 0
    for path in shipped.copy_scene(args.name, args.dir, overwrite=args.overwrite):
        print(path)
    return 0
