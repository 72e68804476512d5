#!/usr/bin/env python3
"""Print the markdown results table of docs/evaluation.md from a `dfn eval` eval.json."""
import json
import sys

d = json.load(open(sys.argv[1]))
print("| start | NaN | frozen (data mix) | explosions (ticks of 120k) | APD 1/4/10 s (data) | norm. FD (data mix / first 10 s) | skating gen/data (m/s) | speed / accel gen (data) | transitions/min |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for s in d["starts"]:
    st = s["stability"]["total"]
    dv = s["diversity"]
    fs = s["foot_skating"]
    tr = s["transitions"]
    dc = d["data"]["classes"][s["data_class"]]
    speed = st["speed_sum"] / max(1, st["speed_ticks"])
    accel = st["accel_sum"] / max(1, st["accel_ticks"])
    sr = s["stability"]
    frozen_mix = f" ({100 * sr['data_mixture_frozen_fraction']:.1f} %)" if "data_mixture_frozen_fraction" in sr else ""
    re = s["realism"]
    fd_ref = (
        f" ({re['data_mixture_normalised']:.3f} / {re['early_normalised']:.3f})"
        if "early_normalised" in re
        else ""
    )
    print(
        f"| {s['name']} | {st['nan_ticks']} | {st['frozen_windows']} / {st['windows']}{frozen_mix} | "
        f"{st['explosion_ticks']} (height {st['height_explosions']}, speed {st['speed_explosions']}) | "
        f"{dv['apd_1s']:.3f} / {dv['apd_4s']:.3f} / {dv['apd_10s']:.3f} ({dv['data_apd']:.3f}) | "
        f"{s['realism']['normalised']:.3f}{fd_ref} | {fs['generated']['mean_contact_speed']:.3f} / "
        f"{fs['data']['mean_contact_speed']:.3f} | {speed:.2f} / {accel:.1f} "
        f"({dc['mean_pose_speed']:.2f} / {dc['mean_pose_accel']:.1f}) | {tr['per_minute']:.1f} |"
    )
passed = sum(1 for t in d["targets"] if t["pass"])
print(f"\nTargets passed: {passed} / {len(d['targets'])}.")
