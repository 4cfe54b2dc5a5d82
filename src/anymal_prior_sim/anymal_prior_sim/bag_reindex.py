"""Make a crashed recording readable again: the `ros2 bag reindex` we can run here.

    reindex_bag BAG_DIR [--force]

Rebuilds the storage file's index (the mcap summary) and ``metadata.yaml`` from every complete
record the file holds, keeps the crashed file as ``<file>.crashed``, and prints how many messages
each topic got back and what was dropped (the record or chunk the crash cut). Exit 0 when the bag
is readable afterwards, 1 when there was nothing to recover, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

from .bag_repair import BagRepairError, reindex


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bag", type=pathlib.Path, help="the bag directory (what record_bag was given)")
    ap.add_argument("--force", action="store_true", help="rebuild even a bag that has a metadata.yaml")
    args = ap.parse_args(argv)
    try:
        found = reindex(args.bag, force=args.force)
    except BagRepairError as e:
        print(f"reindex_bag: {e}", file=sys.stderr)
        return 1
    for name, n in sorted(found.counts().items()):
        print(f"  {name}: {n} messages")
    print(f"recovered {len(found.messages)} messages on {len(found.topics)} topics from {args.bag} "
          f"({found.storage}); dropped {found.dropped_bytes} bytes of an incomplete tail"
          + (f" and {found.dropped_chunks} corrupt chunk(s)" if found.dropped_chunks else ""))
    for p in found.problems:
        print(f"  note: {p}")
    return 0 if found.messages else 1


if __name__ == "__main__":
    sys.exit(main())
