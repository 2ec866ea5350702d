"""Fuzz worker: reads pickled cases from stdin (8-byte length prefix), runs each with
:func:`check.run_case`, writes back a pickled ``(outcome, detail)``. A crash or hang of
this process is what the parent (``run_fuzz.py``, the property tests) detects."""

from __future__ import annotations

import os
import pickle
import struct
import sys
import traceback
import warnings

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from fuzz.check import Invalid, run_case


def main() -> None:
    import partdiff as pdf

    warnings.simplefilter("error")  # a NumPy cast warning is a find too
    # ... but not partdiff's documented warning for particles closer than a small
    # fraction of h: the call goes on, and its result is checked like any other
    warnings.filterwarnings("ignore", category=pdf.NearDuplicateWarning)
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    while True:
        head = inp.read(8)
        if len(head) < 8:
            return
        (size,) = struct.unpack("<Q", head)
        case = pickle.loads(inp.read(size))
        try:
            res = (run_case(case), "")
        except Invalid as e:
            res = ("invalid", str(e))
        except Exception:  # noqa: BLE001 - a bug of the checker or an unexpected failure
            res = ("internal", traceback.format_exc(limit=6))
        blob = pickle.dumps(res)
        out.write(struct.pack("<Q", len(blob)) + blob)
        out.flush()


if __name__ == "__main__":
    main()
