"""Trains S1, S2 or the appearance network on the synthesizer's train split, for a wall-clock
budget, resumably.

    .venv-train/bin/python models/train/train.py --stage s1 --name s1 --minutes 45
    .venv-train/bin/python models/train/train.py --stage s2 --name s2 --minutes 50
    .venv-train/bin/python models/train/train.py --stage app --name app --minutes 85 --threads 2

State lives in `models/train/runs/NAME/` (git-ignored): `ckpt.pt` (weights, optimiser, step,
elapsed seconds, generator states; written atomically every few minutes and at the end) and
`log.csv` (loss per step, validation angular errors on held-out test-split samples). Rerunning
the same command resumes from `ckpt.pt`; a finished run exits at once. The final checkpoint is
also copied to `models/checkpoints/NAME.pt` (committed), which a fresh clone resumes from
(give a larger `--minutes` to train on). The weights of the
finished run are written to `models/weights/NAME.pt` (small, committed), and `--snapshot-step K`
also saves the weights as they were after K steps (`NAME@K.pt`: the texture ablation compares
runs of equal length, `--max-steps K`, on the same learning-rate schedule).

The learning rate follows a cosine over the *time* budget (`--schedule linear`: straight to
zero over it instead), so a run stopped and resumed ends the same way.

Issue 14 levers: `--prior` (S1 with the balloon prior's N1/N2 as input channels and a
residual head over it, `nets.S1(prior=True)`, `prior.py`), `--channels-last`, `--threads 2`
with `--threads-auto` (one thread while other processes hold a core), and `--publish-minutes M` (the checkpoint and log also copied to `models/checkpoints/NAME.pt`
and `NAME.log.csv` every M minutes, so a run left in the background can be committed as it
goes). The balloon-prior S1:

    OMP_NUM_THREADS=2 nice -n 19 .venv-train/bin/python models/train/train.py --stage s1 --name s1p --prior --no-texture \
        --channels-last --schedule linear --minutes 240 --threads 2 --threads-auto --publish-minutes 10

S1 predicting the layers (issue 14 item 1, `--stage s1l`, `layers.py`: existence, depth and
normal of six layers per pixel, trained on the dataset's `layers.f16`; the log's l_nn / l_mask /
l_r columns hold its normal / existence / depth losses, and the validation columns the first
layer's normal error in degrees and the mean depth error × 100):

    OMP_NUM_THREADS=2 nice -n 19 .venv-train/bin/python models/train/train.py --stage s1l --name s1l --prior \
        --channels-last --schedule linear --minutes 110 --threads 2 --threads-auto --publish-minutes 10

`--recipe-of CKPT` trains the recipe a checkpoint stores (`RECIPE`: network, loss, schedule,
learning rate), so `gpu_run.sh` continues a run without repeating its flags.

Seeds are fixed; on a CUDA machine the same script runs there unchanged, and
under `torchrun` it trains with DistributedDataParallel (each rank its own sample stream).

Losses (paper §3.5): S1 — L2 between predicted and true unit normals over the mask, for N1 and
N2 (L_in). S2 — the same for tN1/tN2 over the target mask (L_nn), binary cross-entropy on the
target coverage, and the rendering loss L_r: the twin of the rendering layer
(`models/train/twin.py`) renders the target view from the predicted and from the true target
normals in the object's own environment, and L_r is the mean absolute difference of the two
tone-mapped images over the target mask. Appearance (`--stage app`, `nets.Appearance`,
issue "beyond two bounces") — from copy (the source crop's object pixels over the exact
target-view background, `data.AppearanceSampler`), its residual is trained so that copy +
residual matches the *full-path* target crop: squared error of the tone-mapped images over the
true target coverage + ¼ of it over the crop + 0.05 × (1 − crop SSIM); its validation columns
hold the held-out masked PSNR (dB) of copy + residual and of copy alone, where S1 and S2 log
N1/N2 degrees.
"""

import argparse
import contextlib
import csv
import math
import os
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import data  # noqa: E402
import layers as layers_  # noqa: E402
import nets  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))


def angular_error_deg(pred: torch.Tensor, true: torch.Tensor, mask: torch.Tensor) -> float:
    """docs/design.md "Metrics": mean over the mask of acos(clamp(n̂·n, −1, 1)), degrees. pred/true [B,3,H,W]."""
    dot = (pred * true).sum(1, keepdim=True).clamp(-1.0, 1.0)
    m = mask.gt(0.5).float()
    return float((torch.rad2deg(torch.acos(dot)) * m).sum() / m.sum().clamp(min=1.0))


def normal_loss(pred, true, mask):
    m = mask.gt(0.5).float()
    return ((pred - true) ** 2).sum(1, keepdim=True).mul(m).sum() / m.sum().clamp(min=1.0)


class RenderLoss:
    """L_r through the twin of the rendering layer, on crops."""

    def __init__(self, ds: data.Dataset):
        import twin

        self.twin = twin
        self.ds = ds
        self.levels = {}
        w, h = ds.frame
        self.frame_w, self.frame_h = w, h

    def env_level(self, k: int, mirror: bool, footprint: float):
        key = (k, mirror)
        if key not in self.levels:
            tex = self.ds.env(k)
            if mirror:
                # u → −u: texel i ↔ W−1−i (x → −x in the world).
                tex = torch.flip(tex, dims=[1])
            self.levels[key] = self.twin.env_pyramid(tex)
        levels = self.levels[key]
        return levels[self.twin.level_for_footprint(levels, footprint)]

    def setup(self, batch, k):
        """Camera rays [C·C, 3], camera-to-world, map level and yaw of sample k."""
        c = self.ds.crop
        win = batch["window"][k]
        scale = win["side"] / c
        # A mirrored sample sees the mirrored window of the frame.
        x0 = self.frame_w - (win["x0"] + win["side"]) if batch["mirror"][k] else win["x0"]
        d = self.twin.camera_rays(self.frame_w, self.frame_h, self.ds.fov, x0=x0, y0=win["y0"], scale=scale, out_width=c, out_height=c)
        footprint = self.twin.pixel_footprint_rad(self.frame_w, self.ds.fov, scale)
        tex = self.env_level(batch["env"][k], batch["mirror"][k], footprint)
        return d.reshape(-1, 3), self.twin.orbit_to_world(batch["theta_t"][k]), tex, batch["yaw"][k]

    def __call__(self, pred_n, true_n, mask, batch, pixels=1024):
        """Mean absolute difference of tone-mapped renders over `pixels` random object pixels
        per sample (the layer is per-pixel, so a subset is an unbiased estimate of the
        masked mean at a fraction of the cost)."""
        total, count = 0.0, 0
        tm = lambda x: x / (1.0 + x)  # noqa: E731
        for k in range(pred_n.shape[0]):
            on = torch.nonzero(mask[k, 0].reshape(-1) > 0.5).squeeze(1)
            if on.numel() == 0:
                continue
            idx = on[torch.randint(on.numel(), (min(pixels, on.numel()),))]
            dirs, to_world, tex, yaw = self.setup(batch, k)
            d = dirs[idx][None]  # [1, N, 3]: one row of N pixels
            ones = torch.ones(1, 1, 1, idx.numel())

            def pick(n):
                return n[k].reshape(6, -1)[:, idx].reshape(1, 6, 1, -1)

            def shade(n):
                return self.twin.shade(n[:, 0:3], n[:, 3:6], ones, d, to_world, tex, yaw_deg=yaw, ior=self.ds.ior, exposure=batch["exposure"][k])

            with torch.no_grad():
                target = shade(pick(true_n))
            out = shade(pick(pred_n))
            total = total + (tm(out) - tm(target)).abs().sum() / 3.0
            count += idx.numel()
        return total / max(count, 1)


class S1Stage(torch.nn.Module):
    """What one S1 training step runs (one module, so DistributedDataParallel can wrap it).
    `prior`: the balloon prior as input channels and a residual head over it (issue 14)."""

    def __init__(self, texture: bool, prior: bool = False):
        super().__init__()
        self.s1 = nets.S1(texture=texture, prior=prior)

    def forward(self, img, mask, prior=None):
        return self.s1(img, mask, prior)


class S2Stage(torch.nn.Module):
    """Encoder then decoder: normals and coverage logit at the target view."""

    def __init__(self):
        super().__init__()
        self.enc = nets.S2Encoder()
        self.dec = nets.S2Decoder()

    def forward(self, src_n, src_m, view):
        return self.dec.logits(self.enc(src_n, src_m), view)


class AppStage(torch.nn.Module):
    """The appearance network (`nets.Appearance`): residual over copy at the target view."""

    def __init__(self):
        super().__init__()
        # The runs behind models/checkpoints/app*.pt trained the residual within 5 pixels of
        # the mask; the exported graph keeps it on the mask (nets.Appearance).
        self.app = nets.Appearance(reach=5)

    def forward(self, copy, bg, src_m, view):
        return self.app(copy, bg, src_m, view)


def build(stage: str, texture: bool, prior: bool = False, thin_gate: bool = False, physics: bool = False, revolution: bool = False,
          prior_mix: bool = False, arch: str = nets.DEFAULT_ARCH):
    return {"s1": lambda: S1Stage(texture, prior),
            "s1l": lambda: layers_.S1Layers(prior, arch=arch, thin_gate=thin_gate, physics=physics, revolution=revolution, prior_mix=prior_mix),
            "s2": S2Stage,
            "app": AppStage}[stage]()


def to_memory_format(x, channels_last: bool):
    """4-D tensors to channels-last when asked (the `--channels-last` lever); others as they are."""
    return x.contiguous(memory_format=torch.channels_last) if channels_last and x.dim() == 4 else x


def learning_rate(schedule: str, base: float, frac: float, step: int, warmup: int = 100) -> float:
    """The learning rate at fraction `frac` of the time budget: `cosine` (half a cosine to zero,
    the recipe of models/checkpoints/s1.pt, s2.pt, app.pt) or `linear` (straight to zero at the
    end of the budget, "Budgeted Training", Li, Yumer, Ramanan, ICLR 2020); both after a linear
    warm-up over the first `warmup` steps."""
    frac = min(max(frac, 0.0), 1.0)
    shape = 0.5 * (1.0 + math.cos(math.pi * frac)) if schedule == "cosine" else 1.0 - frac
    return base * shape * min(1.0, (step + 1) / warmup)


def tone(x):
    """The metrics' tone map (`evaluate.tone`): clamp to [0, 1], sRGB OETF."""
    x = torch.clamp(x, 0.0, 1.0)
    return torch.where(x <= 0.0031308, 12.92 * x, 1.055 * x.clamp(min=1e-6) ** (1 / 2.4) - 0.055)


_GAUSS = None


def ssim_map(x, y):
    """SSIM map of two tone-mapped images, `evaluate.ssim`'s (11-tap Gaussian, σ 1.5)."""
    global _GAUSS
    if _GAUSS is None:
        g = torch.exp(-((torch.arange(11) - 5.0) ** 2) / (2 * 1.5**2))
        g = g / g.sum()
        _GAUSS = (g[:, None] * g[None, :]).expand(3, 1, 11, 11).contiguous()
    f = lambda t: F.conv2d(F.pad(t, (5, 5, 5, 5), mode="reflect"), _GAUSS, groups=3)  # noqa: E731
    mx, my = f(x), f(y)
    sxx, syy, sxy = f(x * x) - mx * mx, f(y * y) - my * my, f(x * y) - mx * my
    c1, c2 = 0.01**2, 0.03**2
    return ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))


def app_loss(pred, tgt, tgt_m, ssim_weight):
    """Squared error of the tone-mapped images (what PSNR measures) over the true target
    coverage, plus a quarter of it over the whole crop, plus `ssim_weight` × (1 − crop SSIM):
    the two figures the issue's bars are on (squared error alone pulls the residual towards a
    blur that loses SSIM)."""
    a, b = tone(pred), tone(tgt)
    d = (a - b) ** 2
    w = tgt_m.expand_as(d)
    return (d * w).sum() / w.sum().clamp(min=1.0) + 0.25 * d.mean() + ssim_weight * (1.0 - ssim_map(a, b).mean())


def app_step(model, sampler, batch_size, device, ssim_weight):
    b = sampler.batch(batch_size)
    copy = b["copy"].to(device)
    r = model(copy, b["bg"].to(device), b["src_m"].to(device), nets.view_code(b["dtheta"]).to(device))
    loss = app_loss(copy + r, b["tgt"].to(device), b["tgt_m"].to(device), ssim_weight)
    return loss, {}


def masked_psnr(a, b, m):
    d = ((tone(a) - tone(b)) ** 2 * m).sum(dim=(1, 2, 3)) / (3 * m.sum(dim=(1, 2, 3))).clamp(min=1e-9)
    return -10.0 * torch.log10(d.clamp(min=1e-12))


def s1_step(model, sampler, batch_size, device, prior=False, channels_last=False):
    b = sampler.s1_batch(batch_size, prior=prior)
    img, mask, n = (t.to(device) for t in b[:3])
    p = to_memory_format(b[3].to(device), channels_last) if prior else None
    pred = model(to_memory_format(img, channels_last), to_memory_format(mask, channels_last), p)
    loss = normal_loss(pred[:, 0:3], n[:, 0:3], mask) + normal_loss(pred[:, 3:6], n[:, 3:6], mask)
    return loss, {}


def s1l_step(model, sampler, batch_size, device, prior=False, channels_last=False, consistency=0.0, physics=False, revolution=False,
             normal_loss="l2", half_res=False, half_objects=None):
    """S1 predicting the layers (`layers.py`): existence, depth and normal of every layer, and
    with `consistency` > 0 the depth–normal agreement term; with `physics`, the prior's render
    in the photo's environment as input (dropped at random, `layers.PHYSICS_DROP`); with
    `revolution`, the surface-of-revolution prior beside the balloon (`layers.prior_input`);
    `normal_loss` as `layers.loss`'s; with `half_res` the batch at half the crop's size
    (`layers.halve`), drawn from the objects `half_objects` only where given (`--half-res-family`)."""
    b = layers_.batch(sampler, batch_size, prior=prior, physics=physics, revolution=revolution,
                      objects=half_objects if half_res else None)
    if half_res:
        b = layers_.halve(b)
    img, mask, lay, dirs = (t.to(device) for t in (b[0], b[1], b[2], b[4]))
    p = to_memory_format(b[3].to(device), channels_last) if prior else None
    ph = to_memory_format(b[5].to(device), channels_last) if physics else None
    with bn_stats_frozen(model, half_res):
        pred = model(to_memory_format(img, channels_last), to_memory_format(mask, channels_last), p, ph)
    loss, parts = layers_.loss(pred, lay, dirs=dirs, consistency_weight=consistency, normal_loss=normal_loss)
    # The log's l_nn / l_mask / l_r columns hold normals / existence / depth for this stage.
    return loss, {"l_nn": parts["l_normal"], "l_mask": parts["l_exist"], "l_r": parts["l_depth"]}


@contextlib.contextmanager
def bn_stats_frozen(model, frozen: bool):
    """With `frozen`, the forwards inside leave BatchNorm's running statistics alone (momentum 0,
    restored after): a half-size step's (`--half-res`), since those statistics are what the
    network is evaluated with, at full size, where the features' statistics are not the
    half-size ones. The batch's own statistics still normalise it."""
    bns = [m for m in model.modules() if isinstance(m, torch.nn.BatchNorm2d)] if frozen else []
    kept = [m.momentum for m in bns]
    for m in bns:
        m.momentum = 0.0
    try:
        yield
    finally:
        for m, k in zip(bns, kept):
            m.momentum = k


def half_step(step: int, share: float) -> bool:
    """Whether step `step` runs at half size under `--half-res share`: the steps where
    ⌊(step + 1)·share⌋ moves, so the share is spread evenly (0.5: every other step) and a
    resumed run keeps the pattern."""
    return int((step + 1) * share) > int(step * share)


def s2_step(model, sampler, batch_size, device, render_loss, render_weight):
    b = sampler.s2_batch(batch_size)
    src_m, tgt_m, tgt_n = b["src_m"].to(device), b["tgt_m"].to(device), b["tgt_n"].to(device)
    src_n = data.perturb_normals(b["src_n"], b["src_m"], sampler.rng).to(device)
    pred, logit = model(src_n, src_m, nets.view_code(b["dtheta"]).to(device))
    ln = normal_loss(pred[:, 0:3], tgt_n[:, 0:3], tgt_m) + normal_loss(pred[:, 3:6], tgt_n[:, 3:6], tgt_m)
    lm = F.binary_cross_entropy_with_logits(logit, tgt_m)
    loss = ln + 0.5 * lm
    parts = {"l_nn": float(ln), "l_mask": float(lm)}
    if render_loss is not None and render_weight > 0:
        lr_ = render_loss(pred.cpu(), tgt_n.cpu(), tgt_m.cpu(), b)
        loss = loss + render_weight * lr_.to(device)
        parts["l_r"] = float(lr_)
    return loss, parts


@torch.no_grad()
def validate(model, stage, val, device):
    model.eval()
    errs = []
    if stage == "s1":
        img, mask, n = val[:3]
        p = val[3].to(device) if len(val) > 3 else None
        pred = model(img.to(device), mask.to(device), p).cpu()
        errs = [angular_error_deg(pred[:, 0:3], n[:, 0:3], mask), angular_error_deg(pred[:, 3:6], n[:, 3:6], mask)]
    elif stage == "s1l":
        # First-layer normal error (°) and mean depth error ×100 (scene units / 100), in the
        # log's two validation columns; the layer count's accuracy is printed.
        img, mask, lay, p = val[:4]
        p = p.to(device) if p is not None else None
        ph = val[5].to(device) if len(val) > 5 and val[5] is not None else None
        pred = tuple(t.cpu() for t in model(img.to(device), mask.to(device), p, ph))
        e1, ez, right = layers_.metrics(pred, lay, mask)
        errs = [e1, 100.0 * ez, right]
    elif stage == "app":
        # Mean masked PSNR (dB) of ours and of copy on the held-out samples (the two columns
        # that hold N1/N2 degrees for s1 and s2).
        b = val
        r = model(b["copy"].to(device), b["bg"].to(device), b["src_m"].to(device), nets.view_code(b["dtheta"]).to(device)).cpu()
        errs = [float(masked_psnr(b["copy"] + r, b["tgt"], b["tgt_m"]).mean()), float(masked_psnr(b["copy"], b["tgt"], b["tgt_m"]).mean())]
    else:
        b, src_n = val
        pred, _ = model(src_n.to(device), b["src_m"].to(device), nets.view_code(b["dtheta"]).to(device))
        pred = pred.cpu()
        errs = [angular_error_deg(pred[:, 0:3], b["tgt_n"][:, 0:3], b["tgt_m"]), angular_error_deg(pred[:, 3:6], b["tgt_n"][:, 3:6], b["tgt_m"])]
    model.train()
    return errs


class ThreadGovernor:
    """`--threads-auto`: `most` torch threads while the rest of the machine is idle, one while
    other processes use at least half a core (from /proc/stat minus this process, over the
    interval since the last call)."""

    def __init__(self, most: int):
        self.most = most
        self.last = self._sample()

    @staticmethod
    def _sample():
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
        t = os.times()
        return (v[0] + v[1] + v[2] + v[5] + v[6] + v[7]) / os.sysconf("SC_CLK_TCK"), t.user + t.system, time.perf_counter()

    def update(self):
        now = self._sample()
        busy, own, wall = (a - b for a, b in zip(now, self.last))
        self.last = now
        if wall > 0:
            others = (busy - own) / wall
            torch.set_num_threads(1 if others >= 0.5 else self.most)


# What a run *is* (network, loss, schedule, data it draws): `--recipe-of` takes these from a
# checkpoint's stored args. The rest (where the data lives, how long, batch, threads, name,
# publishing) belongs to the machine that runs it and stays the command line's.
RECIPE = ("stage", "prior", "revolution", "prior_mix", "arch", "consistency", "normal_loss", "thin_gate", "physics",
          "no_texture", "channels_last", "schedule", "lr", "seed", "half_res", "half_res_family", "render_weight",
          "ssim_weight", "init_from")


def recipe_of(args: argparse.Namespace, stored: dict, defaults: dict) -> argparse.Namespace:
    """`args` with every RECIPE value taken from a checkpoint's stored args (`stored`), so a
    run continued elsewhere (`gpu_run.sh`) trains exactly the recipe it was started with. A
    recipe flag also given on the command line (not at its default, `defaults`) must agree:
    two recipes for one run are refused, naming the flag."""
    out = argparse.Namespace(**vars(args))
    for k in RECIPE:
        if k not in stored:
            continue  # a checkpoint older than the flag: the parser's default is what it ran with
        given = getattr(args, k)
        flag = "--" + k.replace("_", "-")
        if given != defaults[k] and given != stored[k]:
            raise SystemExit(f"{flag} {given!r}: --recipe-of's checkpoint was trained with {stored[k]!r}")
        setattr(out, k, stored[k])
    return out


def save_atomic(obj, path):
    tmp = path + ".tmp"
    torch.save(obj, tmp)
    os.replace(tmp, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=os.path.join(REPO, "assets", "dataset"))
    ap.add_argument("--stage", choices=["s1", "s1l", "s2", "app"], default=None, help="required unless --recipe-of gives it")
    ap.add_argument("--recipe-of", default=None, metavar="CKPT",
                    help="train the recipe this checkpoint was trained with (its stored args: train.RECIPE); the "
                         "command line gives only --name, --minutes, --data, --batch, threads and publishing")
    ap.add_argument("--half-res", type=float, default=0.0, metavar="SHARE",
                    help="--stage s1l: this share of the steps (0 to 1, evenly spread) on crops at half the size each way "
                         "(layers.halve; validation stays full size)")
    ap.add_argument("--half-res-family", default=None, metavar="FAMILY",
                    help="with --half-res: the half-size steps draw objects of this family only (the full-size steps every "
                         "family); the unions gained from half-size steps where the thin walls lost (docs/experiments/2026-12-layered-s1.md)")
    ap.add_argument("--name", required=True)
    ap.add_argument("--minutes", type=float, required=True)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-texture", action="store_true", help="S1 without the texture branch (ablation)")
    ap.add_argument("--render-weight", type=float, default=1.0, help="weight of L_r (S2)")
    ap.add_argument("--ssim-weight", type=float, default=0.05, help="weight of 1 − crop SSIM in the appearance loss")
    ap.add_argument("--snapshot-step", type=int, default=None, help="also keep the weights after this many steps (NAME@STEP.pt)")
    ap.add_argument("--max-steps", type=int, default=None, help="stop after this many steps (the learning rate still follows --minutes)")
    ap.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: torch's default)")
    ap.add_argument("--threads-auto", action="store_true",
                    help="on a shared machine: every 20 steps, use --threads threads while other processes use under "
                         "half a core, one thread otherwise (two starved threads are slower than one: docs/experiments/2026-12-layered-s1.md)")
    ap.add_argument("--prior", action="store_true",
                    help="S1 with the balloon prior's N1/N2 as input channels and a residual head over it (issue 14)")
    ap.add_argument("--channels-last", action="store_true", help="model and inputs in channels-last memory format")
    ap.add_argument("--consistency", type=float, default=0.0,
                    help="--stage s1l: weight of the depth–normal agreement term (layers.consistency); 0 = off")
    ap.add_argument("--thin-gate", action="store_true",
                    help="--stage s1l with --prior: leaving layers' normals over a gated mix of the thin wall's and the "
                         "balloon's back normal (layers.S1Layers thin_gate)")
    ap.add_argument("--revolution", action="store_true",
                    help="the surface-of-revolution prior of the mask as input channels beside the balloon's (--stage s1l --prior; prior.revolution)")
    ap.add_argument("--prior-mix", action="store_true",
                    help="each layer's base normal a predicted mix of the balloon and the revolution prior (--revolution; "
                         "layers.S1Layers prior_mix)")
    ap.add_argument("--arch", choices=list(nets.ARCHS), default=nets.DEFAULT_ARCH,
                    help="s1l: the encoder-decoder's design (nets.ARCHS; --init-from a narrower one widens it, layers.migrate)")
    ap.add_argument("--normal-loss", choices=list(layers_.NORMAL_LOSSES), default="l2",
                    help="s1l: the layers' normal loss, squared difference (l2) or angle (layers.normal_error)")
    ap.add_argument("--physics", action="store_true",
                    help="--stage s1l with --prior: the prior rendered in the photo's environment, its error map and TIR "
                         "mask as input channels, dropped at random (issue 14 item 3; layers.S1Layers physics)")
    ap.add_argument("--init-from", default=None,
                    help="a run with no checkpoint yet starts from these weights (layers.migrate: a head with more "
                         "channels keeps the old ones), with a fresh optimiser, step 0")
    ap.add_argument("--schedule", choices=["cosine", "linear"], default="cosine",
                    help="learning rate over the --minutes budget: cosine (the old recipe) or linear to zero")
    ap.add_argument("--publish-minutes", type=float, default=0.0,
                    help="also copy the checkpoint and log to models/checkpoints/NAME.pt, NAME.log.csv this often "
                         "(0: the checkpoint only at the end)")
    args = ap.parse_args()
    if args.recipe_of:
        stored = torch.load(args.recipe_of, map_location="cpu", weights_only=False).get("args")
        assert stored, f"--recipe-of {args.recipe_of}: the checkpoint stores no args (written before train.py kept them)"
        args = recipe_of(args, stored, {k: ap.get_default(k) for k in RECIPE})
    assert args.stage, "--stage is required (or --recipe-of CKPT)"
    assert not args.prior or args.stage in ("s1", "s1l"), "--prior is for --stage s1 and s1l"
    assert not args.half_res or args.stage == "s1l", "--half-res is for --stage s1l"
    assert 0.0 <= args.half_res <= 1.0, f"--half-res {args.half_res}: a share of the steps, 0 to 1"
    assert args.half_res_family is None or args.half_res > 0, "--half-res-family goes with --half-res SHARE"
    assert not args.thin_gate or (args.stage == "s1l" and args.prior), "--thin-gate is for --stage s1l --prior"
    assert not args.physics or (args.stage == "s1l" and args.prior), "--physics is for --stage s1l --prior"
    assert not args.revolution or (args.stage == "s1l" and args.prior), "--revolution is for --stage s1l --prior"
    assert not args.prior_mix or args.revolution, "--prior-mix mixes the balloon and the revolution prior: it needs --revolution"

    distributed = int(os.environ.get("WORLD_SIZE", "1")) > 1
    rank = 0
    if distributed:
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        torch.distributed.init_process_group(backend)
        rank = torch.distributed.get_rank()
    device = torch.device(f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}" if torch.cuda.is_available() else "cpu")
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed + rank)

    run = os.path.join(HERE, "runs", args.name)
    os.makedirs(run, exist_ok=True)
    weights_dir = os.path.join(REPO, "models", "weights")
    os.makedirs(weights_dir, exist_ok=True)
    final = os.path.join(weights_dir, f"{args.name}.pt")
    committed = os.path.join(REPO, "models", "checkpoints", f"{args.name}.pt")
    committed_log = os.path.join(REPO, "models", "checkpoints", f"{args.name}.log.csv")

    train = data.Dataset(args.data, "train")
    test = data.Dataset(args.data, "test")
    make_sampler = data.AppearanceSampler if args.stage == "app" else data.Sampler
    sampler = make_sampler(train, seed=args.seed * 1000 + rank)
    half_objects = None
    if args.half_res_family is not None:
        half_objects = np.array([i for i, o in enumerate(train.objects) if o["family"] == args.half_res_family])
        families = sorted({o["family"] for o in train.objects})
        assert len(half_objects), f"--half-res-family {args.half_res_family}: no such family in the training split ({', '.join(families)})"
    # Validation: fixed held-out samples (test shapes, test maps), the same every time.
    vs = make_sampler(test, seed=12345)
    if args.stage == "s1":
        val = vs.s1_batch(32, prior=args.prior)
    elif args.stage == "s1l":
        # With --physics the held-out samples all carry the render (drop 0): the figure is the
        # network's with the photo's environment known (`evaluate_layers.py` gives both).
        val = layers_.batch(vs, 32, prior=args.prior, physics=args.physics, drop=0.0, revolution=args.revolution)
    elif args.stage == "app":
        val = vs.batch(48)
    else:
        vb = vs.s2_batch(32)
        val = (vb, data.perturb_normals(vb["src_n"], vb["src_m"], vs.rng))

    assert args.arch == nets.DEFAULT_ARCH or args.stage == "s1l", "--arch is for --stage s1l"
    model = build(args.stage, not args.no_texture, args.prior, args.thin_gate, args.physics, args.revolution, args.prior_mix, args.arch).to(device)
    if args.channels_last:
        model = model.to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    step, elapsed, snap_done = 0, 0.0, False
    ckpt_path = os.path.join(run, "ckpt.pt")
    # A fresh clone has no run folder: resume from the committed checkpoint of this run.
    start_from = ckpt_path if os.path.exists(ckpt_path) else committed if os.path.exists(committed) else None
    if start_from:
        ck = torch.load(start_from, map_location=device, weights_only=False)
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        step, elapsed, snap_done = ck["step"], ck["elapsed"], ck.get("snap_done", False)
        sampler.rng.bit_generator.state = ck["rng"]
        torch.set_rng_state(ck["torch_rng"])
        print(f"resumed {args.name} at step {step}, {elapsed / 60:.1f} min", flush=True)
    elif args.init_from:
        grown = layers_.migrate(model, nets.load_state(args.init_from))
        print(f"{args.name}: starting from the weights of {args.init_from} (grown: {', '.join(grown) or 'none'})", flush=True)
    if (elapsed >= args.minutes * 60 or (args.max_steps is not None and step >= args.max_steps)) and os.path.exists(final):
        print(f"{args.name}: already finished ({elapsed / 60:.1f} min)")
        return
    net = model
    if distributed:
        net = torch.nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)
    render_loss = RenderLoss(train) if args.stage == "s2" and args.render_weight > 0 else None

    log_path = os.path.join(run, "log.csv")
    if start_from == committed and not os.path.exists(log_path) and os.path.exists(committed_log):
        # Resuming a fresh clone from the committed checkpoint: the log goes on from the
        # committed one (rows up to the checkpoint's step), so publishing never shortens it.
        with open(committed_log, newline="") as f:
            rows = [r for r in csv.reader(f)]
        with open(log_path, "w", newline="") as f:
            csv.writer(f).writerows(rows[:1] + [r for r in rows[1:] if r and int(r[0]) <= step])
    new_log = not os.path.exists(log_path)
    log = open(log_path, "a", newline="")
    writer = csv.writer(log)
    if new_log:
        writer.writerow(["step", "minutes", "lr", "loss", "l_nn", "l_mask", "l_r", "val_n1_deg", "val_n2_deg"])
    budget = args.minutes * 60
    t_start = time.time() - elapsed
    last_ckpt = last_val = last_pub = time.time()
    warmup = 100

    def checkpoint():
        if rank != 0:
            return
        save_atomic(
            {"model": model.state_dict(), "opt": opt.state_dict(), "step": step, "elapsed": time.time() - t_start,
             "snap_done": snap_done, "rng": sampler.rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
             "args": vars(args)},
            ckpt_path,
        )

    def publish():
        """The current checkpoint and log where they are committed (one file each, replaced)."""
        if rank != 0:
            return
        os.makedirs(os.path.dirname(committed), exist_ok=True)
        log.flush()
        save_atomic(torch.load(ckpt_path, weights_only=False), committed)
        tmp = committed_log + ".tmp"
        with open(log_path, "rb") as src_, open(tmp, "wb") as dst_:
            dst_.write(src_.read())
        os.replace(tmp, committed_log)

    model.train()
    auto = ThreadGovernor(args.threads or torch.get_num_threads()) if args.threads_auto else None
    while time.time() - t_start < budget:
        if auto is not None and step % 20 == 0:
            auto.update()
        frac = (time.time() - t_start) / budget
        lr = learning_rate(args.schedule, args.lr, frac, step, warmup)
        for g in opt.param_groups:
            g["lr"] = lr
        if args.stage == "s1":
            loss, parts = s1_step(net, sampler, args.batch, device, args.prior, args.channels_last)
        elif args.stage == "s1l":
            loss, parts = s1l_step(net, sampler, args.batch, device, args.prior, args.channels_last, args.consistency, args.physics, args.revolution,
                                   args.normal_loss, half_step(step, args.half_res), half_objects)
        elif args.stage == "app":
            loss, parts = app_step(net, sampler, args.batch, device, args.ssim_weight)
        else:
            loss, parts = s2_step(net, sampler, args.batch, device, render_loss, args.render_weight)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
        opt.step()
        step += 1
        row = [step, f"{(time.time() - t_start) / 60:.3f}", f"{lr:.2e}", f"{float(loss):.5f}",
               parts.get("l_nn", ""), parts.get("l_mask", ""), parts.get("l_r", ""), "", ""]
        if time.time() - last_val > 180 or step == 1:
            errs = validate(model, args.stage, val, device)
            e1, e2 = errs[:2]
            row[-2:] = [f"{e1:.3f}", f"{e2:.3f}"]
            last_val = time.time()
            if rank == 0:
                unit = " dB" if args.stage == "app" else "°"
                shown = f"L1 normal {e1:.2f}° depth {e2 / 100:.4f} count right {errs[2]:.1f} %" if args.stage == "s1l" else f"{e1:.2f}{unit} {e2:.2f}{unit}"
                print(f"{args.name} step {step} {(time.time() - t_start) / 60:.1f} min loss {float(loss):.4f} val {shown}", flush=True)
        if rank == 0:
            writer.writerow(row)
        if args.snapshot_step is not None and not snap_done and step >= args.snapshot_step:
            snap_done = True
            if rank == 0:
                save_atomic(model.state_dict(), os.path.join(weights_dir, f"{args.name}@{args.snapshot_step}.pt"))
        if args.max_steps is not None and step >= args.max_steps:
            break
        if time.time() - last_ckpt > 120:
            checkpoint()
            log.flush()
            last_ckpt = time.time()
            if args.publish_minutes > 0 and time.time() - last_pub > args.publish_minutes * 60:
                publish()
                last_pub = time.time()
    e1, e2 = validate(model, args.stage, val, device)[:2]
    if rank == 0:
        writer.writerow([step, f"{(time.time() - t_start) / 60:.3f}", "", "", "", "", "", f"{e1:.3f}", f"{e2:.3f}"])
        log.close()
        checkpoint()
        save_atomic(model.state_dict(), final)
        os.makedirs(os.path.dirname(committed), exist_ok=True)
        save_atomic(torch.load(ckpt_path, weights_only=False), committed)
        if args.publish_minutes > 0:
            tmp = committed_log + ".tmp"
            with open(log_path, "rb") as src_, open(tmp, "wb") as dst_:
                dst_.write(src_.read())
            os.replace(tmp, committed_log)
        unit = " dB" if args.stage == "app" else "°"
        shown = f"L1 normal {e1:.2f}° depth {e2 / 100:.4f}" if args.stage == "s1l" else f"{e1:.2f}{unit} {e2:.2f}{unit}"
        print(f"{args.name}: finished at step {step}; validation {shown}; weights in models/weights/{args.name}.pt", flush=True)


if __name__ == "__main__":
    main()
