"""Long fuzz of the public geometry and operator API.

Every case (``cases.random_case(seed)``) runs in a worker process with a time limit;
the outcome is ``ok``, an allowed error (``error:ValueError`` ...), or a *find*:
``invalid`` (a wrong result or a badly formed error, see ``check.py``), ``internal``
(an unexpected exception), ``crash`` (the process died: a Rust abort or panic that
escaped) or ``hang`` (no answer in time). Finds are written one JSON object per line
(seed + description + detail); ``cases.random_case(seed)`` reproduces each.

    taskset -c 1 python tests/fuzz/run_fuzz.py --cases 100000 --out fuzz-finds.jsonl

prints the counts by outcome (and by kind of call) at the end and every 2000 cases.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from fuzz.cases import describe, random_case
from fuzz.pool import Worker

FINDS = ("invalid", "internal", "crash", "hang")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--start", type=int, default=0, help="first seed")
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds per case")
    ap.add_argument("--max-n", type=int, default=200, help="largest point count")
    ap.add_argument("--cpu", type=int, default=None, help="pin the worker to this core")
    ap.add_argument("--out", default="fuzz-finds.jsonl")
    args = ap.parse_args(argv)
    worker = Worker(threads=1, cpu=args.cpu)
    counts: collections.Counter = collections.Counter()
    by_kind: collections.Counter = collections.Counter()
    slowest = (0.0, None)
    t0 = time.time()
    with open(args.out, "w") as finds:
        for i, seed in enumerate(range(args.start, args.start + args.cases)):
            case = random_case(seed, args.max_n)
            outcome, detail, secs = worker.run(case, args.timeout)
            counts[outcome] += 1
            by_kind[(case["kind"], outcome.split(":")[0])] += 1
            if secs > slowest[0]:
                slowest = (secs, seed)
            if outcome in FINDS:
                finds.write(
                    json.dumps(
                        {"seed": seed, "outcome": outcome, "case": describe(case), "detail": detail}
                    )
                    + "\n"
                )
                finds.flush()
            if (i + 1) % 2000 == 0:
                rate = (i + 1) / (time.time() - t0)
                print(f"{i + 1} cases, {rate:.1f}/s: {dict(counts)}", flush=True)
    worker.close()
    print(
        f"\n{args.cases} cases (seeds {args.start}..{args.start + args.cases - 1}) "
        f"in {time.time() - t0:.0f} s; slowest {slowest[0]:.2f} s (seed {slowest[1]})"
    )
    for k, v in sorted(counts.items()):
        print(f"  {k:24s} {v}")
    print("by kind:")
    for (kind, o), v in sorted(by_kind.items()):
        print(f"  {kind:18s} {o:8s} {v}")
    return 1 if any(counts[f] for f in FINDS) else 0


if __name__ == "__main__":
    sys.exit(main())
