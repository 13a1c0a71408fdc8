"""Where failed test episodes fail, split by whether the hand reached the named object.

    python docs/results/session26-dart/failure_breakdown.py docs/results/session25-demos/{seed0,seed1,e120-seed0,e120-seed1}/eval_policy

reads each folder's ``results.json`` (benign protocol) and counts its failed episodes by (reached the target?,
failure).
"""

import json
import sys
from collections import Counter
from pathlib import Path

counts: Counter = Counter()
for folder in sys.argv[1:]:
    episodes = json.loads((Path(folder) / "results.json").read_text())["protocols"]["benign"]["episodes"]
    counts.update((e["reached"], e["failure"]) for e in episodes if not e["success"])
print(f"{sum(counts.values())} failed episodes in {len(sys.argv) - 1} runs")
for (reached, failure), n in counts.most_common():
    print(f"  {'reached' if reached else 'did not reach'} the target, {failure}: {n}")
