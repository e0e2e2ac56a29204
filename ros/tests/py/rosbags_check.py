"""Checks coop-ros's encoding against rosbags, an independent ROS 2 serializer.

Reads JSON cases from stdin: [{"type": "pkg/msg/T", "hash": "RIHS01_…", "cdr": hex,
"values": {…}}]. For each: rosbags decodes coop's bytes, the values must equal the
case's, rosbags encodes them again and the bytes must equal coop's, and rosbags's
REP-2016 hash of the type must equal coop's. Prints one line per case; exits 1 on
the first difference.
"""
import json
import sys

import numpy as np
from rosbags.typesys import Stores, get_typestore


def plain(v, store):
    """A decoded rosbags message as JSON-like values (its fields, not its constants)."""
    if isinstance(v, np.ndarray):
        return [plain(x, store) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [plain(x, store) for x in v]
    if hasattr(v, "__msgtype__"):
        fields = store.fielddefs[v.__msgtype__][1]
        return {name: plain(getattr(v, name), store) for name, _ in fields}
    if isinstance(v, np.generic):
        return v.item()
    return v


def main():
    store = get_typestore(Stores.ROS2_JAZZY)
    cases = json.load(sys.stdin)
    for c in cases:
        ty, ours = c["type"], bytes.fromhex(c["cdr"])
        msg = store.deserialize_cdr(ours, ty)
        got = plain(msg, store)
        if got != c["values"]:
            print(f"{ty}: rosbags decoded {got}, coop encoded {c['values']}")
            sys.exit(1)
        theirs = bytes(store.serialize_cdr(msg, ty))
        if theirs != ours:
            print(f"{ty}: rosbags encodes {theirs.hex()}, coop {ours.hex()}")
            sys.exit(1)
        if store.hash_rihs01(ty) != c["hash"]:
            print(f"{ty}: rosbags hashes {store.hash_rihs01(ty)}, coop {c['hash']}")
            sys.exit(1)
        print(f"{ty}: {len(ours)} bytes and {c['hash'][:15]}… equal")


main()
