"""Evaluates S1 and S2 on the test split (unseen shapes, unseen environment maps) by the
protocol of docs/design.md "Metrics", and prints the tables of the model card (`models/README.md`).

    .venv-train/bin/python models/train/evaluate.py                      # PyTorch, trained weights
    .venv-train/bin/python models/train/evaluate.py --onnx models/int8w   # a quantized variant (onnxruntime)
    .venv-train/bin/python models/train/evaluate.py --size 96             # the networks run at 96² (`Resized`)

Each test object is seen from the source view θ = 0°; S1 predicts N1/N2 from its image crop and
mask; S2 predicts tN1, tN2 and the coverage at every target view −9…9° (every view the dataset
has). Everything is measured on the network's crop (the square window around the object the
networks see, `src/synth/dataset.rs`); "crop" metrics are over all its pixels, "masked" over
the true target coverage.

- Normals: mean angular error (degrees) over the mask: N1, N2 (Table 3), tN1, tN2 per angle
  (Tables 5–6), S2 fed S1's prediction vs S2 fed the true source normals (Table 4), and the
  silhouette prior (normals of the ellipsoid with the mask's second moments).
- Images, PSNR/SSIM on the tone-mapped image (sRGB OETF of the clamped value, data range 1;
  SSIM with an 11-tap Gaussian window, σ 1.5), against two ground truths:
  *two-bounce* — the rendering layer on the true target normals (what the paper's method
  models: its Table 2 setting), and *full-path* — the synthesizer's multi-bounce render (what a
  camera sees; issue "beyond two bounces"). Beside the model always: *copy* (the source view's
  object pixels — two-bounce or full-path, matching the ground truth — pasted over the exact
  target background) and *oracle* (true tN1/tN2 and coverage through the rendering layer).
- `--bounces all` (the appearance network, `nets.Appearance`, when `--app` exists): copy plus
  the network's residual, against full-path (exact copy at θ = 0°); `--appearance-only` skips
  S1 and S2 and prints only the copy / all table (per angle and per family).

    .venv-train/bin/python models/train/evaluate.py --appearance-only     # copy vs --bounces all
"""

import argparse
import json
import math
import os
import sys
from collections import defaultdict

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import data  # noqa: E402
import nets  # noqa: E402
import prior as balloon_prior  # noqa: E402
import twin  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))


def tone(x):
    x = torch.clamp(torch.nan_to_num(x, nan=0.0), 0.0, 1.0)
    return torch.where(x <= 0.0031308, 12.92 * x, 1.055 * x.clamp(min=1e-10) ** (1 / 2.4) - 0.055)


def psnr(a, b, m=None):
    d = (tone(a) - tone(b)) ** 2
    if m is None:
        mse = d.mean()
    else:
        w = m.expand_as(d)
        mse = (d * w).sum() / w.sum().clamp(min=1e-9)
    return float(-10 * torch.log10(mse.clamp(min=1e-12)))


def _gauss():
    g = torch.exp(-((torch.arange(11) - 5.0) ** 2) / (2 * 1.5**2))
    g = g / g.sum()
    return (g[:, None] * g[None, :])[None, None].repeat(3, 1, 1, 1)


GAUSS = _gauss()


def ssim(a, b, m=None):
    """Mean SSIM map (per channel, averaged) over the crop or weighted by the mask."""
    x, y = tone(a), tone(b)
    c1, c2 = 0.01**2, 0.03**2
    f = lambda t: F.conv2d(F.pad(t, (5, 5, 5, 5), mode="reflect"), GAUSS, groups=3)  # noqa: E731
    mx, my = f(x), f(y)
    sxx, syy, sxy = f(x * x) - mx * mx, f(y * y) - my * my, f(x * y) - mx * my
    s = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))
    if m is None:
        return float(s.mean())
    w = m.expand_as(s)
    return float((s * w).sum() / w.sum().clamp(min=1e-9))


def ang(pred, true, m):
    dot = (pred * true).sum(1, keepdim=True).clamp(-1, 1)
    w = m.gt(0.5).float()
    return float((torch.rad2deg(torch.acos(dot)) * w).sum() / w.sum().clamp(min=1))


def silhouette_prior(mask, ior=1.4723):
    """The normals of the ellipsoid whose outline has the mask's second moments (depth semi-axis
    the geometric mean of the other two), seen orthographically: N1 where the pixel's ray enters
    it, N2 (inward, docs/design.md "Normals") where the refracted ray leaves it; camera space (y up)."""
    m = mask[0, 0].double()
    h, w = m.shape
    jj, ii = torch.meshgrid(torch.arange(h, dtype=torch.float64), torch.arange(w, dtype=torch.float64), indexing="ij")
    tot = m.sum().clamp(min=1)
    cx, cy = (m * ii).sum() / tot, (m * jj).sum() / tot
    dx, dy = ii - cx, jj - cy
    cov = torch.tensor([[(m * dx * dx).sum(), (m * dx * dy).sum()], [(m * dx * dy).sum(), (m * dy * dy).sum()]]) / tot
    cov = cov + torch.eye(2, dtype=torch.float64) * 1e-3
    # A uniform ellipse of semi-axes a, b has covariance R diag(a², b²) R^T / 4.
    mm = torch.linalg.inv(4 * cov)
    c2 = torch.sqrt(torch.linalg.det(4 * cov))  # c² = a·b
    q = torch.zeros(3, 3, dtype=torch.float64)
    q[:2, :2] = mm
    q[2, 2] = 1 / c2
    p = torch.stack([dx, dy]).reshape(2, -1)
    r = (p * (mm @ p)).sum(0).clamp(max=0.999)
    p1 = torch.cat([p, torch.sqrt(c2 * (1 - r))[None]])  # image coords (x right, y down, z to camera)
    n1 = q @ p1
    n1 = n1 / n1.norm(dim=0, keepdim=True)
    d = torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64)[:, None]
    eta = 1.0 / ior
    cosi = n1[2:3]
    t = eta * d + (eta * cosi - torch.sqrt(1 - eta * eta * (1 - cosi * cosi))) * n1
    s = -2 * (p1 * (q @ t)).sum(0) / (t * (q @ t)).sum(0)
    n2 = -(q @ (p1 + s * t))
    n2 = n2 / n2.norm(dim=0, keepdim=True)
    flip = torch.tensor([1.0, -1.0, 1.0], dtype=torch.float64)[:, None]
    return torch.cat([n1 * flip, n2 * flip]).reshape(1, 6, h, w).float()


class ObjectScene:
    """One test object as the metrics see it: its crops [views, 10, C, C], and the rendering
    layer (`render`) and the exact background (`background`) at any orbit angle over its crop
    window, in its environment map (mip level for the crop's pixel footprint), yaw and
    exposure. `levels_cache` keeps each map's pyramid across objects."""

    def __init__(self, ds, o, levels_cache):
        self.ds = ds
        self.crops = torch.from_numpy(np.asarray(ds.crops(ds.objects.index(o)), dtype=np.float32))
        self.view = data.CropView(ds, o, levels_cache)

    def render(self, n, m, theta):
        v = self.view
        return twin.shade(n[:, 0:3], n[:, 3:6], m, v.dirs, twin.orbit_to_world(theta), v.tex, yaw_deg=v.yaw, ior=self.ds.ior, exposure=v.expo)

    def background(self, theta):
        return self.view.background(theta)[None]


def checkpoint_args(path):
    """The training arguments stored in a checkpoint (`train.py`), with its `step` and `elapsed`
    (seconds) added, or {} for a bare state_dict."""
    st = torch.load(path, map_location="cpu", weights_only=False)
    if not (isinstance(st, dict) and "model" in st):
        return {}
    return dict(st.get("args", {}), step=st.get("step"), elapsed=st.get("elapsed"))


class TorchNets:
    def __init__(self, s1_path, s2_path, texture=True, prior=False):
        self.prior = prior
        self.s1 = nets.S1(texture=texture, prior=prior).eval()
        self.s1.load_state_dict({k.removeprefix("s1."): v for k, v in nets.load_state(s1_path).items()})
        self.enc, self.dec = nets.S2Encoder().eval(), nets.S2Decoder().eval()
        st = nets.load_state(s2_path)
        self.enc.load_state_dict({k.removeprefix("enc."): v for k, v in st.items() if k.startswith("enc.")})
        self.dec.load_state_dict({k.removeprefix("dec."): v for k, v in st.items() if k.startswith("dec.")})

    def run_s1(self, img, mask):
        return self.s1(img, mask, balloon_prior.prior_batch(mask) if self.prior else None)

    def run_s2(self, n, mask, dthetas):
        skips = self.enc(n, mask)
        out = []
        for d in dthetas:
            out.append(self.dec(*skips, nets.view_code(torch.tensor([float(d)]))))
        return out


class TorchAppearance:
    def __init__(self, path, reach=0):
        self.app = nets.Appearance(reach=reach).eval()
        self.app.load_state_dict({k.removeprefix("app."): v for k, v in nets.load_state(path).items()})

    def __call__(self, copy, bg, mask, dtheta):
        return self.app(copy, bg, mask, nets.view_code(torch.tensor([float(dtheta)])))


class OrtAppearance:
    def __init__(self, path):
        import onnxruntime as ort

        o = ort.SessionOptions()
        o.intra_op_num_threads = 2
        self.sess = ort.InferenceSession(path, o)

    def __call__(self, copy, bg, mask, dtheta):
        feed = {"copy": copy.numpy(), "bg": bg.numpy(), "mask": mask.numpy(), "dtheta": np.array([float(dtheta)], dtype=np.float32)}
        return torch.from_numpy(self.sess.run(None, feed)[0])


class OrtNets:
    def __init__(self, folder):
        import onnxruntime as ort

        o = ort.SessionOptions()
        o.intra_op_num_threads = 2
        self.s1 = ort.InferenceSession(os.path.join(folder, "s1.onnx"), o)
        self.enc = ort.InferenceSession(os.path.join(folder, "s2_encoder.onnx"), o)
        self.dec = ort.InferenceSession(os.path.join(folder, "s2_decoder.onnx"), o)

    def run_s1(self, img, mask):
        return torch.from_numpy(self.s1.run(None, {"image": img.numpy(), "mask": mask.numpy()})[0])

    def run_s2(self, n, mask, dthetas):
        skips = self.enc.run(None, {"normals": n.numpy(), "mask": mask.numpy()})
        feed = {f"skip{k}": s for k, s in enumerate(skips)}
        out = []
        for d in dthetas:
            feed["dtheta"] = np.array([float(d)], dtype=np.float32)
            nn_, mm = self.dec.run(None, feed)
            out.append((torch.from_numpy(nn_), torch.from_numpy(mm)))
        return out


class Resized:
    """Runs `inner` (TorchNets or OrtNets) at `size`² instead of the crop's side (issue "Speed
    against error": the nets are fully convolutional, so the input size trades speed for error).
    The network inputs are resampled from the crop (area when shrinking, bilinear when growing;
    normals renormalised, masks kept in [0,1]) and the outputs resampled back to the crop
    (bilinear, normals renormalised), so every metric stays on the same crop-sized ground truth.
    `size` must be a multiple of 16 (four stride-2 levels)."""

    def __init__(self, inner, size, crop):
        assert size % 16 == 0, f"--size {size}: must be a multiple of 16"
        self.inner, self.size, self.crop = inner, size, crop

    @staticmethod
    def _resample(x, s, mode=None):
        mode = mode or ("area" if s < x.shape[-1] else "bilinear")
        return F.interpolate(x, size=(s, s), mode=mode, **({"align_corners": False} if mode == "bilinear" else {}))

    @staticmethod
    def _unit(n):
        return torch.cat([nets.unit(n[:, 0:3]), nets.unit(n[:, 3:6])], dim=1)

    def _in(self, x):
        return self._resample(x, self.size)

    def _out(self, x):
        return self._resample(x, self.crop, "bilinear")

    def run_s1(self, img, mask):
        n = self.inner.run_s1(self._in(img), self._in(mask).clamp(0, 1))
        return self._unit(self._out(n))

    def run_s2(self, n, mask, dthetas):
        out = self.inner.run_s2(self._unit(self._in(n)), self._in(mask).clamp(0, 1), dthetas)
        return [(self._unit(self._out(tn)), self._out(tm).clamp(0, 1)) for tn, tm in out]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.path.join(REPO, "assets", "dataset"))
    ap.add_argument("--s1", default=os.path.join(REPO, "models", "checkpoints", "s1.pt"))
    ap.add_argument("--s2", default=os.path.join(REPO, "models", "checkpoints", "s2.pt"))
    ap.add_argument("--onnx", default=None, help="evaluate these ONNX files (onnxruntime) instead of the PyTorch weights")
    ap.add_argument("--no-texture", action="store_true")
    ap.add_argument("--s1-prior", action="store_true",
                    help="S1 takes the balloon prior as input (train.py --prior); read from the checkpoint's arguments when it has them")
    ap.add_argument("--limit", type=int, default=0, help="first N test objects only (after --offset)")
    ap.add_argument("--offset", type=int, default=0, help="skip the first N test objects")
    ap.add_argument("--json", default=None, help="write every figure here")
    ap.add_argument("--s1-only", action="store_true", help="normals of S1 only (the texture ablation)")
    ap.add_argument("--no-traced", action="store_true",
                    help="skip the traced balloon N2 baseline (prior.traced_n2, the slow one; its columns then read nan)")
    ap.add_argument("--app", default=os.path.join(REPO, "models", "checkpoints", "app.pt"),
                    help="appearance network checkpoint (--bounces all); with --onnx, DIR/appearance.onnx")
    ap.add_argument("--app-reach", type=int, default=0, help="the appearance residual's reach beyond the mask, crop pixels (PyTorch only; the graph has 0)")
    ap.add_argument("--appearance-only", action="store_true", help="only copy against --bounces all (no S1, S2)")
    ap.add_argument("--size", type=int, default=nets.SIZE,
                    help="run the networks at this input size (multiple of 16); metrics stay on the crop")
    args = ap.parse_args()
    torch.set_grad_enabled(False)

    ds = data.Dataset(args.data, "test")
    ck_args = {} if args.onnx else checkpoint_args(args.s1)
    use_prior = args.s1_prior or bool(ck_args.get("prior", False))
    texture = not (args.no_texture or bool(ck_args.get("no_texture", False)))
    model = OrtNets(args.onnx) if args.onnx else TorchNets(args.s1, args.s2, texture=texture, prior=use_prior)
    app_path = os.path.join(args.onnx, "appearance.onnx") if args.onnx else args.app
    app = None
    if os.path.exists(app_path):
        app = OrtAppearance(app_path) if args.onnx else TorchAppearance(app_path, args.app_reach)
    assert app is not None or not args.appearance_only, f"--appearance-only: {app_path} does not exist"
    views = [float(v) for v in ds.views]
    src = views.index(0.0)
    c = ds.crop
    if args.size != c:
        model = Resized(model, args.size, c)
    objects = ds.objects[args.offset:]
    objects = objects[: args.limit] if args.limit else objects
    acc = defaultdict(list)  # key → list of values
    levels_cache = {}
    for oi, o in enumerate(objects):
        scene = ObjectScene(ds, o, levels_cache)
        crops, fam, render, background = scene.crops, o["family"], scene.render, scene.background

        img, n_true, m_src = crops[src, 0:3][None], crops[src, 3:9][None], crops[src, 9:10][None]
        if app is not None:
            for t, theta in enumerate(views):
                full, tm_true = crops[t, 0:3][None], crops[t, 9:10][None]
                bg = background(theta)
                copy_full = m_src * img + (1 - m_src) * bg
                im = copy_full if t == src else copy_full + app(copy_full, bg, m_src, theta - views[src])
                a = int(round(theta))
                for name, x in (("copy", copy_full), ("all", im)):
                    acc[f"app_{name}_psnr_mask_{a}"].append(psnr(x, full, tm_true))
                    acc[f"app_{name}_ssim_crop_{a}"].append(ssim(x, full))
                    if abs(a) >= 3:
                        acc[f"app_{name}_psnr_mask_{fam}"].append(acc[f"app_{name}_psnr_mask_{a}"][-1])
                        acc[f"app_{name}_ssim_crop_{fam}"].append(acc[f"app_{name}_ssim_crop_{a}"][-1])
        if args.appearance_only:
            print(f"[{oi + 1}/{len(objects)}] {o['shape']}", file=sys.stderr, flush=True)
            continue
        n_pred = model.run_s1(img, m_src)
        prior = silhouette_prior(m_src, ds.ior)
        # The balloon prior (src/layers/prior.rs, models/train/prior.py), N2 with the sign of
        # the dataset's convention (inward) and, to check that sign, the other one.
        bal = torch.from_numpy(balloon_prior.prior_n1n2(m_src[0, 0].numpy()))[None]
        bal_other = torch.cat([bal[:, 0:3], -bal[:, 3:6]], dim=1)
        # N2 by the paper's definition on the balloon: the refracted ray traced to its back.
        n2_traced = (torch.full_like(bal[0, 3:6], float("nan")) if args.no_traced
                     else torch.from_numpy(balloon_prior.traced_n2(m_src[0, 0].numpy(), ds.ior)))
        bal_traced = torch.cat([bal[:, 0:3], n2_traced[None]], dim=1)
        for key, n in (("s1", n_pred), ("prior", prior), ("balloon", bal), ("balloon_other", bal_other), ("balloon_traced", bal_traced)):
            acc[f"{key}_n1"].append(ang(n[:, 0:3], n_true[:, 0:3], m_src))
            acc[f"{key}_n2"].append(ang(n[:, 3:6], n_true[:, 3:6], m_src))
            acc[f"{key}_n1_{fam}"].append(acc[f"{key}_n1"][-1])
            acc[f"{key}_n2_{fam}"].append(acc[f"{key}_n2"][-1])
        if args.s1_only:
            print(f"[{oi + 1}/{len(objects)}] {o['shape']}: N1 {acc['s1_n1'][-1]:.2f}° N2 {acc['s1_n2'][-1]:.2f}°", file=sys.stderr, flush=True)
            continue
        src_twobounce = render(n_true, m_src, 0.0)
        dth = [v - views[src] for v in views]
        s2_pred = model.run_s2(n_pred, m_src, dth)
        s2_gt = model.run_s2(n_true, m_src, dth)
        for t, theta in enumerate(views):
            tn_true, tm_true, full = crops[t, 3:9][None], crops[t, 9:10][None], crops[t, 0:3][None]
            tn, tm = s2_pred[t]
            tn_g, _ = s2_gt[t]
            a = int(round(theta))
            acc[f"tn1_{a}"].append(ang(tn[:, 0:3], tn_true[:, 0:3], tm_true))
            acc[f"tn2_{a}"].append(ang(tn[:, 3:6], tn_true[:, 3:6], tm_true))
            acc[f"gt_tn1_{a}"].append(ang(tn_g[:, 0:3], tn_true[:, 0:3], tm_true))
            acc[f"gt_tn2_{a}"].append(ang(tn_g[:, 3:6], tn_true[:, 3:6], tm_true))
            acc[f"mask_iou_{a}"].append(float(((tm > 0.5) & (tm_true > 0.5)).sum() / ((tm > 0.5) | (tm_true > 0.5)).sum().clamp(min=1)))
            ours = render(tn, tm, theta)
            oracle = render(tn_true, tm_true, theta)
            bg = background(theta)
            copy_tb = m_src * src_twobounce + (1 - m_src) * bg
            copy_full = m_src * img + (1 - m_src) * bg
            for gt_name, gt, copy in (("tb", oracle, copy_tb), ("full", full, copy_full)):
                for name, im in (("ours", ours), ("copy", copy), ("oracle", oracle)):
                    if gt_name == "tb" and name == "oracle":
                        continue
                    acc[f"{gt_name}_{name}_psnr_mask_{a}"].append(psnr(im, gt, tm_true))
                    acc[f"{gt_name}_{name}_psnr_crop_{a}"].append(psnr(im, gt))
                    acc[f"{gt_name}_{name}_ssim_mask_{a}"].append(ssim(im, gt, tm_true))
                    acc[f"{gt_name}_{name}_ssim_crop_{a}"].append(ssim(im, gt))
                    if abs(a) >= 3:
                        acc[f"{gt_name}_{name}_psnr_mask_{fam}"].append(acc[f"{gt_name}_{name}_psnr_mask_{a}"][-1])
        print(f"[{oi + 1}/{len(objects)}] {o['shape']}: N1 {acc['s1_n1'][-1]:.2f}° N2 {acc['s1_n2'][-1]:.2f}°", file=sys.stderr, flush=True)

    mean = {k: float(np.mean(v)) for k, v in acc.items()}
    angles = sorted({int(round(v)) for v in views})
    fams = sorted({o["family"] for o in objects})
    app_table = []
    if app is not None:
        app_table.append(f"--bounces all against copy, {len(objects)} test objects, full-path ground truth "
                         f"(masked PSNR over the true target coverage, dB; SSIM over the crop):\n")
        app_table.append("| θ (°) | PSNR masked: copy | PSNR masked: --bounces all | SSIM crop: copy | SSIM crop: --bounces all |\n|---|---|---|---|---|")
        for a in angles:
            app_table.append(f"| {a} | {mean[f'app_copy_psnr_mask_{a}']:.2f} | {mean[f'app_all_psnr_mask_{a}']:.2f} "
                             f"| {mean[f'app_copy_ssim_crop_{a}']:.3f} | {mean[f'app_all_ssim_crop_{a}']:.3f} |")
        app_table.append("\nPer shape family, |θ| ≥ 3°:\n")
        app_table.append("| family | objects | PSNR masked: copy | --bounces all | SSIM crop: copy | --bounces all |\n|---|---|---|---|---|---|")
        for f in fams:
            n = sum(1 for o in objects if o["family"] == f)
            app_table.append(f"| {f} | {n} | {mean[f'app_copy_psnr_mask_{f}']:.2f} | {mean[f'app_all_psnr_mask_{f}']:.2f} "
                             f"| {mean[f'app_copy_ssim_crop_{f}']:.3f} | {mean[f'app_all_ssim_crop_{f}']:.3f} |")
        worst = min(mean[f"app_all_psnr_mask_{a}"] - mean[f"app_copy_psnr_mask_{a}"] for a in angles if abs(a) >= 3)
        worst_s = min(mean[f"app_all_ssim_crop_{a}"] - mean[f"app_copy_ssim_crop_{a}"] for a in angles if abs(a) >= 3)
        app_table.append(f"\nSmallest margin over copy at |θ| ≥ 3°: {worst:+.2f} dB masked PSNR, {worst_s:+.3f} crop SSIM.")
    if args.appearance_only:
        print("\n".join(app_table))
        if args.json:
            with open(args.json, "w") as fh_:
                json.dump({"objects": len(objects), "mean": mean}, fh_, indent=1, sort_keys=True)
        return
    if args.s1_only:
        if ck_args.get("step") is not None:
            print(f"{args.s1}: step {ck_args['step']}, {ck_args['elapsed'] / 60:.1f} min of training")
        print(f"S1 on {len(objects)} test objects: N1 {mean['s1_n1']:.2f}°, N2 {mean['s1_n2']:.2f}° (prior {mean['prior_n1']:.2f}°, {mean['prior_n2']:.2f}°)")
        print(f"\nS1 ({'with the balloon prior as input' if use_prior else 'no prior input'}) and the priors per shape family "
              f"(mean angular error, °, over the mask; balloon N2 = {balloon_prior.N2_SIGN:+.0f} × back normal, "
              f"and with the other sign; traced: the refracted ray's exit, `prior.traced_n2`):\n")
        print("| family | objects | S1 N1 | S1 N2 | ellipsoid N1 | ellipsoid N2 | balloon N1 | balloon N2 | balloon N2, other sign | balloon N2, traced |\n|---|---|---|---|---|---|---|---|---|---|")
        for f in fams + ["all"]:
            n = len(objects) if f == "all" else sum(1 for o in objects if o["family"] == f)
            sfx = "" if f == "all" else f"_{f}"
            print(f"| {f} | {n} | {mean['s1_n1' + sfx]:.2f} | {mean['s1_n2' + sfx]:.2f} | {mean['prior_n1' + sfx]:.2f} | {mean['prior_n2' + sfx]:.2f} "
                  f"| {mean['balloon_n1' + sfx]:.2f} | {mean['balloon_n2' + sfx]:.2f} | {mean['balloon_other_n2' + sfx]:.2f} | {mean['balloon_traced_n2' + sfx]:.2f} |")
        if args.json:
            with open(args.json, "w") as fh_:
                json.dump({"objects": len(objects), "mean": mean}, fh_, indent=1, sort_keys=True)
        return
    out = []
    out.append(f"Test split: {len(objects)} objects (unseen shapes and environment maps), source view 0°, crops {c}×{c}"
               + (f", networks run at {args.size}×{args.size} (resampled)" if args.size != c else "") + ".\n")
    out.append("| normals (mean angular error, °, over the mask) | N1 | N2 |\n|---|---|---|")
    out.append(f"| S1 | {mean['s1_n1']:.2f} | {mean['s1_n2']:.2f} |")
    out.append(f"| silhouette prior (fitted ellipsoid) | {mean['prior_n1']:.2f} | {mean['prior_n2']:.2f} |\n")
    avg = lambda key: float(np.mean([mean[f"{key}_{a}"] for a in angles]))  # noqa: E731
    out.append("| target normals, averaged over −9…9° | tN1 | tN2 |\n|---|---|---|")
    out.append(f"| S1 + S2 | {avg('tn1'):.2f} | {avg('tn2'):.2f} |")
    out.append(f"| true normals + S2 | {avg('gt_tn1'):.2f} | {avg('gt_tn2'):.2f} |\n")
    out.append("| θ (°) | tN1 | tN2 | tN1 (true N + S2) | tN2 (true N + S2) | mask IoU | PSNR masked vs two-bounce: ours / copy | vs full-path: ours / copy / oracle | SSIM crop vs full-path: ours / copy |")
    out.append("|---|---|---|---|---|---|---|---|---|")
    for a in angles:
        out.append(
            f"| {a} | {mean[f'tn1_{a}']:.2f} | {mean[f'tn2_{a}']:.2f} | {mean[f'gt_tn1_{a}']:.2f} | {mean[f'gt_tn2_{a}']:.2f} | {mean[f'mask_iou_{a}']:.3f} "
            f"| {mean[f'tb_ours_psnr_mask_{a}']:.2f} / {mean[f'tb_copy_psnr_mask_{a}']:.2f} "
            f"| {mean[f'full_ours_psnr_mask_{a}']:.2f} / {mean[f'full_copy_psnr_mask_{a}']:.2f} / {mean[f'full_oracle_psnr_mask_{a}']:.2f} "
            f"| {mean[f'full_ours_ssim_crop_{a}']:.3f} / {mean[f'full_copy_ssim_crop_{a}']:.3f} |"
        )
    t2 = [a for a in angles if a != 0 and abs(a) <= 3]
    avg2 = lambda key: float(np.mean([mean[f"{key}_{a}"] for a in t2]))  # noqa: E731
    out.append("\nTable 2 protocol (targets ±1°, ±2°, ±3°):\n")
    out.append("| vs | method | PSNR crop | PSNR masked | SSIM crop | SSIM masked |\n|---|---|---|---|---|---|")
    for gt_name, label in (("tb", "two-bounce"), ("full", "full-path")):
        for name in ("ours", "copy", "oracle"):
            if gt_name == "tb" and name == "oracle":
                continue
            k = f"{gt_name}_{name}"
            out.append(f"| {label} | {name} | {avg2(k + '_psnr_crop'):.2f} | {avg2(k + '_psnr_mask'):.2f} | {avg2(k + '_ssim_crop'):.3f} | {avg2(k + '_ssim_mask'):.3f} |")
    out.append("\nPer shape family (N1/N2 in °; masked PSNR at |θ| ≥ 3°, dB):\n")
    out.append("| family | objects | N1 | N2 | prior N1 | prior N2 | vs two-bounce: ours / copy | vs full-path: ours / copy / oracle |\n|---|---|---|---|---|---|---|---|")
    for f in fams:
        n = sum(1 for o in objects if o["family"] == f)
        out.append(
            f"| {f} | {n} | {mean[f's1_n1_{f}']:.2f} | {mean[f's1_n2_{f}']:.2f} | {mean[f'prior_n1_{f}']:.2f} | {mean[f'prior_n2_{f}']:.2f} "
            f"| {mean[f'tb_ours_psnr_mask_{f}']:.2f} / {mean[f'tb_copy_psnr_mask_{f}']:.2f} "
            f"| {mean[f'full_ours_psnr_mask_{f}']:.2f} / {mean[f'full_copy_psnr_mask_{f}']:.2f} / {mean[f'full_oracle_psnr_mask_{f}']:.2f} |"
        )
    text = "\n".join(out + ([""] + app_table if app_table else []))
    print(text)
    if args.json:
        with open(args.json, "w") as fh_:
            json.dump({"objects": len(objects), "mean": mean}, fh_, indent=1, sort_keys=True)


if __name__ == "__main__":
    main()
