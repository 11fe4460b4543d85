"""Training throughput of S1 (issue 14 item 4): steps per second of `train.py`'s S1 step under
several settings, measured *interleaved* in one process so that every setting sees the same
machine (a shared machine's load changes by the minute: measured one after the other, the same
setting gave 0.9 and 4.0 steps/s ten minutes apart here).

    .venv-train/bin/python models/train/throughput.py --rounds 10 --block 20 t1 t2 t2,cl t2,prior t2,prior,cl

A setting is a comma-separated list: `tN` (torch threads), `cl` (channels-last model and
inputs), `prior` (S1 with the balloon prior as input, `train.py --prior`; implies no texture
branch, as the s1p run), `notex` (no texture branch), `layers` (the layered S1 of
`train.py --stage s1l`, `layers.py`: its batch, network and loss), `cons` (with `layers`: the
depth–normal agreement term at weight 1, `train.py --consistency 1`), `gate` (with `layers`
and `prior`: the thin-wall gates, `train.py --thin-gate`), `phys` (with `layers` and `prior`: the
physics channels, `train.py --physics`), `rev` (with `layers` and `prior`: the
surface-of-revolution prior beside the balloon, `train.py --revolution`), `mix` (with `rev`: the
prior mix, `train.py --prior-mix`), `angle` (with `layers`: the angular normal loss,
`train.py --normal-loss angle`), `wide` (with `layers`: the widened design, `train.py --arch
wide`), `half` (with `layers`: the batch at half the crop's size, `train.py --half-res`),
`nocache` (with `layers` and `prior`: the prior computed for
every sample, as before `layers.cached_prior`), `warm` (with `layers` and `prior`: the
sampler's prior cache filled for every view of the split before the rounds, as a run finds it
after its first passes; a minute and 0.8 MB a view). Each setting has its
own model, Adam and
sampler (same seeds); each round runs a block of `--block` steps of every setting, the order
rotated every round. A step is what `train.py --stage s1` runs (sample a batch, forward, loss,
backward, clip, Adam) at a constant learning rate (the schedule costs one scalar per step).

Printed per setting: the median step time as steps/s over all measured steps, and over the
*idle* blocks only (blocks during which other processes used < `--idle` cores, from /proc/stat
minus this process), with their count, and the median sampling time (data and, with `prior`,
the balloon prior of each mask). The first block of every setting is warm-up, not measured.
"""

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import data  # noqa: E402
import layers as layers_  # noqa: E402
import train  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))


def busy_seconds():
    """CPU seconds all processes have spent busy (user, nice, system, irq, softirq, steal)."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return (v[0] + v[1] + v[2] + v[5] + v[6] + v[7]) / os.sysconf("SC_CLK_TCK")


def own_seconds():
    t = os.times()
    return t.user + t.system


class Setting:
    def __init__(self, spec, ds, batch, seed):
        self.spec = spec
        parts = spec.split(",")
        self.threads = next((int(p[1:]) for p in parts if p.startswith("t")), 0)
        self.cl = "cl" in parts
        self.prior = "prior" in parts
        self.layers = "layers" in parts
        self.consistency = 1.0 if "cons" in parts else 0.0
        self.physics = "phys" in parts
        self.revolution = "rev" in parts
        self.normal_loss = "angle" if "angle" in parts else "l2"
        self.half = "half" in parts
        texture = not (self.prior or "notex" in parts)
        torch.manual_seed(seed)
        self.model = train.build("s1l" if self.layers else "s1", texture, self.prior, "gate" in parts, self.physics, self.revolution,
                                 "mix" in parts, "wide" if "wide" in parts else "full")
        if self.cl:
            self.model = self.model.to(memory_format=torch.channels_last)
        self.model.train()
        self.opt = torch.optim.Adam(self.model.parameters(), lr=1e-3)
        self.sampler = data.Sampler(ds, seed=seed * 1000)
        self.sampler.no_prior_cache = "nocache" in parts
        if "warm" in parts:
            for i in range(len(ds)):
                d = layers_.crop_rays(ds, i)
                for j, view in enumerate(ds.layer_view_index):
                    m = torch.from_numpy(np.asarray(ds.crops(i)[view][9:10], dtype=np.float32))
                    layers_.cached_prior(self.sampler, i, j, m, d, self.revolution)
        self.batch = batch
        self.steps, self.sampling, self.idle_steps = [], [], []

    def step(self):
        t0 = time.perf_counter()
        b = layers_.batch(self.sampler, self.batch, prior=self.prior, physics=self.physics, revolution=self.revolution) if self.layers else self.sampler.s1_batch(self.batch, prior=self.prior)
        if self.half:
            b = layers_.halve(b)
        t1 = time.perf_counter()
        img, mask, n = b[:3]
        cl = self.cl
        p = train.to_memory_format(b[3], cl) if self.prior else None  # layers.batch: None without prior
        with train.bn_stats_frozen(self.model, self.half):  # as train.s1l_step's half-size steps
            if self.physics:
                pred = self.model(train.to_memory_format(img, cl), train.to_memory_format(mask, cl), p, train.to_memory_format(b[5], cl))
            else:
                pred = self.model(train.to_memory_format(img, cl), train.to_memory_format(mask, cl), p)
        if self.layers:
            loss = layers_.loss(pred, n, dirs=b[4], consistency_weight=self.consistency, normal_loss=self.normal_loss)[0]
        else:
            loss = train.normal_loss(pred[:, 0:3], n[:, 0:3], mask) + train.normal_loss(pred[:, 3:6], n[:, 3:6], mask)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.model.parameters(), 5.0)
        self.opt.step()
        return time.perf_counter() - t0, t1 - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("settings", nargs="+")
    ap.add_argument("--data", default=os.path.join(REPO, "assets", "dataset"))
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--block", type=int, default=20, help="steps per setting per round")
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--idle", type=float, default=0.2, help="a block is idle if other processes used fewer cores than this")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    default_threads = torch.get_num_threads()
    ds = data.Dataset(args.data, "train")
    settings = [Setting(s, ds, args.batch, args.seed) for s in args.settings]
    blocks = []
    for r in range(args.rounds + 1):
        k = r % len(settings)
        for s in settings[k:] + settings[:k]:
            torch.set_num_threads(s.threads or default_threads)
            b0, o0, w0 = busy_seconds(), own_seconds(), time.perf_counter()
            times = [s.step() for _ in range(args.block)]
            wall = time.perf_counter() - w0
            others = ((busy_seconds() - b0) - (own_seconds() - o0)) / wall
            if r == 0:
                continue  # warm-up
            st = [t for t, _ in times]
            s.steps += st
            s.sampling += [d for _, d in times]
            if others < args.idle:
                s.idle_steps += st
            blocks.append({"round": r, "setting": s.spec, "others_cores": others, "median_step_s": statistics.median(st)})
            print(f"round {r} {s.spec}: {1 / statistics.median(st):.3f} steps/s, others {others:.2f} cores", file=sys.stderr, flush=True)
    res = []
    print(f"| setting | steps/s, all {args.rounds * args.block} steps (median) | steps/s, idle blocks only (median) | idle steps | sampling ms/step |")
    print("|---|---|---|---|---|")
    for s in settings:
        idle = f"{1 / statistics.median(s.idle_steps):.3f}" if s.idle_steps else "—"
        row = {"setting": s.spec, "steps_per_s": 1 / statistics.median(s.steps), "idle_steps_per_s": 1 / statistics.median(s.idle_steps) if s.idle_steps else None,
               "idle_steps": len(s.idle_steps), "sampling_ms": 1000 * statistics.median(s.sampling)}
        res.append(row)
        print(f"| {s.spec} | {row['steps_per_s']:.3f} | {idle} | {len(s.idle_steps)} | {row['sampling_ms']:.1f} |")
    oth = [b["others_cores"] for b in blocks]
    print(f"\nOther processes over the measurement: median {statistics.median(oth):.2f} cores, max {max(oth):.2f}; "
          f"{sum(o < args.idle for o in oth)} of {len(oth)} blocks idle (< {args.idle} cores).")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"args": vars(args), "settings": res, "blocks": blocks}, f, indent=1)


if __name__ == "__main__":
    main()
