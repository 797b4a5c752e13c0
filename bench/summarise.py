"""Print one line per `powderdamp bench --json` object read from files or standard input."""

import json
import sys


def objects(text: str):
    dec, i = json.JSONDecoder(), 0
    while True:
        while i < len(text) and text[i].isspace():
            i += 1
        if i >= len(text):
            return
        obj, i = dec.raw_decode(text, i)
        yield obj


text = "".join(open(f).read() for f in sys.argv[1:]) if sys.argv[1:] else sys.stdin.read()
for d in objects(text):
    runs = ", ".join(f"{u:.1f}" for u in d["us_per_step_runs"])
    split = ", ".join(f"{k} {100 * v:.0f}%" for k, v in d["split"].items())
    print(f"{d['model']:>9} {d['threads']} thr: {d['us_per_step']:7.1f} µs/step ({runs}); "
          f"{d['contacts_per_step']:.0f} contacts, {d['ns_per_contact']:.1f} ns/contact; {split}")
