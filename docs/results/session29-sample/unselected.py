"""The mean against a draw on the validation scenes the rollout check did not use (they chose nothing).

    python docs/results/session29-sample/unselected.py    # after eval.py ... seed_range=val episodes=20 sample=false out=mode-sS
"""
import json
from pathlib import Path

from tfa_lightning.report.tables import mcnemar

HERE = Path(__file__).resolve().parent
A, B = [], []
def ep(f):
    return {(r["command"], int(r["seed"])): r for r in json.load(open(f))["protocols"]["benign"]["episodes"]}


for s in (0, 1):
    chk=ep(HERE / f"sample-s{s}/mode_rollout_epoch019.json")
    m = ep(HERE / f"mode-s{s}/results.json")
    d = ep(HERE / f"sample-s{s}/results.json")
    same=[k for k in chk if bool(chk[k]["success"])!=bool(m[k]["success"])]
    keys=sorted(set(m)&set(d)-set(chk))
    a = [bool(m[k]["success"]) for k in keys]
    b = [bool(d[k]["success"]) for k in keys]
    t = mcnemar(a, b)
    A += a
    B += b
    print(f"seed {s}: {len(keys)} scenes, mean {100*t['a_rate']:.1f}, draw {100*t['b_rate']:.1f}, {t['a_only']}/{t['b_only']}, p={t['p']:.2g}; mean on all 80: {100*sum(bool(r['success']) for r in m.values())/len(m):.1f}; check scenes differing from this rerun: {len(same)}")
t = mcnemar(A, B)
print(f"pooled: {t['pairs']} scenes, mean {100*t['a_rate']:.1f}, draw {100*t['b_rate']:.1f}, {t['a_only']}/{t['b_only']}, p={t['p']:.2g}")
