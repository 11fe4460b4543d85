"""Training throughput of S1 (issue 14 item 4): steps per second of `train.py`'s S1 step under
one setting, measured on the real data stream, and how busy the machine was meanwhile.

    .venv-train/bin/python models/train/throughput.py --threads 2 --steps 300
    .venv-train/bin/python models/train/throughput.py --threads 2 --steps 300 --prior --no-texture --channels-last

Each step is what `train.py --stage s1` runs (sample a batch, forward, loss, backward, clip,
Adam), at a constant learning rate (the schedule costs nothing per step). Prints the median
step time as steps/s, the median time of the sampling part (data and, with `--prior`, the
balloon prior of each mask), and the CPU that *other* processes used over the measurement, in
cores (from /proc/stat minus this process), so a figure says whether the machine was idle.
Nothing is written unless `--json`.
"""

import argparse
import json
import os
import statistics
import sys
import time

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import data  # noqa: E402
import train  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))


def busy_seconds():
    """CPU seconds all processes have spent busy (user, nice, system, irq, softirq, steal)."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    hz = os.sysconf("SC_CLK_TCK")
    return (v[0] + v[1] + v[2] + v[5] + v[6] + v[7]) / hz


def own_seconds():
    t = os.times()
    return t.user + t.system


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=os.path.join(REPO, "assets", "dataset"))
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--warmup", type=int, default=20, help="steps run before measuring")
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--prior", action="store_true")
    ap.add_argument("--no-texture", action="store_true")
    ap.add_argument("--channels-last", action="store_true")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    ds = data.Dataset(args.data, "train")
    sampler = data.Sampler(ds, seed=args.seed * 1000)
    model = train.build("s1", not args.no_texture, args.prior)
    if args.channels_last:
        model = model.to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    model.train()
    cl = args.channels_last
    step_t, data_t = [], []
    b0 = o0 = w0 = None
    for i in range(args.warmup + args.steps):
        if i == args.warmup:
            b0, o0, w0 = busy_seconds(), own_seconds(), time.perf_counter()
        t0 = time.perf_counter()
        b = sampler.s1_batch(args.batch, prior=args.prior)
        t1 = time.perf_counter()
        img, mask, n = b[:3]
        p = train.to_memory_format(b[3], cl) if args.prior else None
        pred = model(train.to_memory_format(img, cl), train.to_memory_format(mask, cl), p)
        loss = train.normal_loss(pred[:, 0:3], n[:, 0:3], mask) + train.normal_loss(pred[:, 3:6], n[:, 3:6], mask)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
        opt.step()
        t2 = time.perf_counter()
        if i >= args.warmup:
            step_t.append(t2 - t0)
            data_t.append(t1 - t0)
    wall = time.perf_counter() - w0
    others = ((busy_seconds() - b0) - (own_seconds() - o0)) / wall
    med = statistics.median(step_t)
    res = {
        "setting": {k: v for k, v in vars(args).items() if k not in ("data", "json")},
        "torch_threads": torch.get_num_threads(),
        "steps": args.steps,
        "median_step_s": med,
        "steps_per_s": 1.0 / med,
        "mean_steps_per_s": args.steps / sum(step_t),
        "median_sampling_ms": 1000 * statistics.median(data_t),
        "other_processes_cores": others,
        "loadavg_end": open("/proc/loadavg").read().split()[:3],
    }
    print(
        f"threads {res['torch_threads']} prior {args.prior} texture {not args.no_texture} channels_last {cl}: "
        f"{res['steps_per_s']:.3f} steps/s (median of {args.steps}; mean {res['mean_steps_per_s']:.3f}), "
        f"sampling {res['median_sampling_ms']:.1f} ms/step; other processes used {others:.2f} cores meanwhile",
        flush=True,
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
