"""Reads the synthesizer's dataset (`tnvs-synth dataset`, `src/synth/dataset.rs`) for training
and evaluation: `manifest.json`, each finished object's `crops.f16` (views × 10 channels ×
C × C, channels `R G B N1.xyz N2.xyz mask`) and `done.json` (the crop window in frame pixels),
and `envs/NN.f32` (each environment map, sanitised, level 0) for the rendering loss; where the
dataset has them (`layers.json`), each object's true layers `layers.f16` (issue "Layered scene
model": every 3° view × `L.count` then `Lk.Z Lk.NX Lk.NY Lk.NZ` for k = 1…6 × C × C, the
straight-ray interfaces through the same crop window: distance from the view's eye, outward
normal in its camera space, 0 beyond the count).

Samples are drawn on the fly with the augmentations the data allows: exposure (log-uniform,
two stops either way, on top of the object's own), photo-like clipping at 1 with 8-bit
quantisation, sensor noise, and horizontal mirroring (image flipped, normals' x negated, and
for the rendering loss the orbit angle, yaw and environment map mirrored too, so the mirrored
sample is still a physically consistent scene).
"""

import json
import os

import numpy as np
import torch

CHANNELS = 10


class Dataset:
    def __init__(self, root: str, split: str):
        self.root = root
        with open(os.path.join(root, "manifest.json")) as f:
            self.manifest = json.load(f)
        m = self.manifest
        assert m["format"] == "tnvs-synth dataset 2", f"{root}/manifest.json: unknown format {m['format']!r}"
        assert m["crop"], f"{root}: made without --crop; training reads crops"
        self.crop = m["crop"]
        self.frame = tuple(m["size"])
        self.fov = m["fov_deg"]
        self.ior = m["ior"]
        self.views = np.array(m["views_deg"], dtype=np.float32)
        self.objects = []
        for o in m["objects"]:
            d = os.path.join(root, o["dir"])
            done = os.path.join(d, "done.json")
            if o["split"] != split or not os.path.exists(done):
                continue
            with open(done) as f:
                info = json.load(f)
            fam = o["shape"].split(":")[0]
            self.objects.append(dict(o, family=fam, crop_window=info["crop"], path=os.path.join(d, "crops.f16")))
        assert self.objects, f"{root}: no finished {split} objects"
        self._maps = {}
        self._env_index = None
        # The true layers, where the dataset has them (`src/synth/dataset.rs`, `layers.json`).
        self.layer_views = None
        lpath = os.path.join(root, "layers.json")
        if os.path.exists(lpath):
            with open(lpath) as f:
                li = json.load(f)
            assert li["format"] == "tnvs-synth crop layers 1", f"{lpath}: unknown format {li['format']!r}"
            self.layer_views = np.array(li["views_deg"], dtype=np.float32)
            self.max_layers = li["max_layers"]
            self.layer_channels = li["channels"]
            # Index into `views` of each layer view.
            self.layer_view_index = np.array([int(np.nonzero(np.isclose(self.views, t))[0][0]) for t in self.layer_views])

    def __len__(self):
        return len(self.objects)

    def crops(self, i: int) -> np.ndarray:
        """[views, 10, C, C] float16, memory-mapped."""
        c = self.crop
        return np.memmap(self.objects[i]["path"], dtype="<f2", mode="r", shape=(len(self.views), CHANNELS, c, c))

    def layers(self, i: int) -> np.ndarray:
        """[layer views, 1 + 4·max_layers, C, C] float16, memory-mapped: `L.count`, then each
        layer's `Z NX NY NZ`; layer view j is view `layer_view_index[j]` of `crops(i)`."""
        assert self.layer_views is not None, f"{self.root}: no layers.json (rerun the dataset command to add the layers)"
        c = self.crop
        path = os.path.join(os.path.dirname(self.objects[i]["path"]), "layers.f16")
        return np.memmap(path, dtype="<f2", mode="r", shape=(len(self.layer_views), len(self.layer_channels), c, c))

    def crop_rays(self, o: dict) -> torch.Tensor:
        """[C, C, 3] unit camera-space pixel-centre rays through object `o`'s crop window
        (`twin.camera_rays`, as `Window::ray` in Rust)."""
        import twin  # noqa: PLC0415

        win = o["crop_window"]
        return twin.camera_rays(self.frame[0], self.frame[1], self.fov, x0=win["x0"], y0=win["y0"], scale=win["side"] / self.crop, out_width=self.crop, out_height=self.crop)

    def env(self, k: int) -> torch.Tensor:
        """Environment map k, level 0, [H, W, 3] float32 (cached)."""
        if self._env_index is None:
            with open(os.path.join(self.root, "envs", "index.json")) as f:
                self._env_index = json.load(f)
        if k not in self._maps:
            e = self._env_index[k]
            a = np.fromfile(os.path.join(self.root, "envs", e["file"]), dtype="<f4").reshape(e["height"], e["width"], 3)
            self._maps[k] = torch.from_numpy(a.copy())
        return self._maps[k]


def photo_like(img: torch.Tensor, rng: np.random.Generator, with_gain: bool = False):
    """Exposure change, and sometimes what a camera does: clip at 1 and quantise to 8 bits.
    With `with_gain`, also the exposure factor drawn (for what is rendered beside the photo)."""
    gain = float(2.0 ** rng.uniform(-1.0, 1.0))
    img = img * gain
    if rng.random() < 0.4:
        img = torch.clamp(img, 0.0, 1.0)
        # Quantise in sRGB as an 8-bit file would, back to linear.
        s = torch.where(img <= 0.0031308, 12.92 * img, 1.055 * img.clamp(min=1e-8) ** (1 / 2.4) - 0.055)
        s = torch.round(s * 255.0) / 255.0
        img = torch.where(s <= 0.04045, s / 12.92, ((s + 0.055) / 1.055) ** 2.4)
    if rng.random() < 0.5:
        img = img * (1.0 + float(rng.uniform(0.0, 0.03)) * torch.randn_like(img))
    img = img.clamp(min=0.0)
    return (img, gain) if with_gain else img


def mirror_normals(n: torch.Tensor) -> torch.Tensor:
    """[..., 3·k, H, W] (k 3-vectors, x first: N1/N2, or a layered S1's prior planes) → flipped
    left–right with every x component negated."""
    n = torch.flip(n, dims=[-1]).clone()
    n[..., 0::3, :, :] *= -1
    return n


class Sampler:
    """Draws training batches from a Dataset with a seeded generator."""

    def __init__(self, ds: Dataset, seed: int, max_delta: float = 9.0):
        self.ds = ds
        self.rng = np.random.default_rng(seed)
        self.max_delta = max_delta

    def s1_batch(self, b: int, prior: bool = False):
        """Images, masks, true N1/N2; with `prior`, also the balloon prior of each (augmented)
        mask (`prior.prior_n1n2`) as a fourth tensor. The prior draws nothing from the
        generator, so the sample stream is the same either way."""
        imgs, masks, normals = [], [], []
        for _ in range(b):
            i = self.rng.integers(len(self.ds))
            v = self.rng.integers(len(self.ds.views))
            a = torch.from_numpy(np.asarray(self.ds.crops(i)[v], dtype=np.float32))
            img, n, m = photo_like(a[0:3], self.rng), a[3:9], a[9:10]
            if self.rng.random() < 0.5:
                img, m, n = torch.flip(img, dims=[-1]), torch.flip(m, dims=[-1]), mirror_normals(n)
            imgs.append(img)
            masks.append(m)
            normals.append(n)
        out = (torch.stack(imgs), torch.stack(masks), torch.stack(normals))
        if prior:
            import prior as prior_  # noqa: PLC0415 (scipy only where the prior is used)

            out = out + (prior_.prior_batch(out[1]),)
        return out

    def s2_batch(self, b: int):
        """Source normals + mask, orbit angle, target normals + mask, and what the rendering
        loss needs: target-view camera-to-world angle, yaw, environment index, crop window,
        exposure, mirrored flag."""
        out = {k: [] for k in ("src_n", "src_m", "dtheta", "tgt_n", "tgt_m", "theta_t", "yaw", "env", "window", "exposure", "mirror")}
        views = self.ds.views
        for _ in range(b):
            i = self.rng.integers(len(self.ds))
            o = self.ds.objects[i]
            s = self.rng.integers(len(views))
            ok = np.nonzero(np.abs(views - views[s]) <= self.max_delta + 1e-3)[0]
            t = ok[self.rng.integers(len(ok))]
            c = self.ds.crops(i)
            a_s = torch.from_numpy(np.asarray(c[s], dtype=np.float32))
            a_t = torch.from_numpy(np.asarray(c[t], dtype=np.float32))
            src_n, src_m, tgt_n, tgt_m = a_s[3:9], a_s[9:10], a_t[3:9], a_t[9:10]
            dtheta, theta_t, yaw = float(views[t] - views[s]), float(views[t]), float(o["yaw_deg"])
            mirror = bool(self.rng.random() < 0.5)
            if mirror:
                src_n, tgt_n = mirror_normals(src_n), mirror_normals(tgt_n)
                src_m, tgt_m = torch.flip(src_m, dims=[-1]), torch.flip(tgt_m, dims=[-1])
                dtheta, theta_t, yaw = -dtheta, -theta_t, -yaw
            out["src_n"].append(src_n)
            out["src_m"].append(src_m)
            out["tgt_n"].append(tgt_n)
            out["tgt_m"].append(tgt_m)
            out["dtheta"].append(dtheta)
            out["theta_t"].append(theta_t)
            out["yaw"].append(yaw)
            out["env"].append(o["env"])
            out["window"].append(o["crop_window"])
            out["exposure"].append(float(o["exposure"]))
            out["mirror"].append(mirror)
        for k in ("src_n", "src_m", "tgt_n", "tgt_m"):
            out[k] = torch.stack(out[k])
        out["dtheta"] = torch.tensor(out["dtheta"])
        return out


class CropView:
    """What one object's crop window sees of its environment: the camera rays through the crop
    pixels (`twin.camera_rays`), its map at the mip level of a crop pixel's footprint, yaw and
    exposure. `levels_cache` keeps each map's pyramid across objects. Shared by the metrics'
    scenes (`evaluate.ObjectScene`) and the appearance network's sampler."""

    def __init__(self, ds: Dataset, o: dict, levels_cache: dict):
        import twin

        self.twin, self.c = twin, ds.crop
        fw = ds.frame[0]
        scale = o["crop_window"]["side"] / ds.crop
        self.dirs = ds.crop_rays(o)
        if o["env"] not in levels_cache:
            levels_cache[o["env"]] = twin.env_pyramid(ds.env(o["env"]))
        levels = levels_cache[o["env"]]
        self.tex = levels[twin.level_for_footprint(levels, twin.pixel_footprint_rad(fw, ds.fov, scale))]
        self.yaw, self.expo = o["yaw_deg"], o["exposure"]

    def background(self, theta: float) -> torch.Tensor:
        """[3, C, C] linear: the environment behind every crop pixel at orbit angle `theta`."""
        d = self.dirs.reshape(-1, 3) @ self.twin.orbit_to_world(theta).T
        c = self.c
        return self.twin.env_lookup(self.tex, d, yaw_deg=self.yaw).reshape(c, c, 3).permute(2, 0, 1) * self.expo


class AppearanceSampler:
    """Batches for the appearance network (`nets.Appearance`): for a random object, source view
    s and target view t (|t − s| ≤ max_delta), the source crop and mask, the target crop (the
    full-path ground truth), and the exact target-view background behind every crop pixel (the
    object's environment map at the crop's mip level, `twin.env_lookup`), at one random exposure
    (two stops either way) for all three; half the samples mirrored left–right (Δθ negated,
    still a physically consistent scene); sensor noise on half the source crops."""

    def __init__(self, ds: Dataset, seed: int, max_delta: float = 9.0):
        self.ds = ds
        self.rng = np.random.default_rng(seed)
        self.max_delta = max_delta
        self._levels, self._views = {}, {}

    def background(self, i: int, theta: float) -> torch.Tensor:
        """[3, C, C] linear target-view background of object i (its exposure applied)."""
        if i not in self._views:
            self._views[i] = CropView(self.ds, self.ds.objects[i], self._levels)
        return self._views[i].background(theta)

    def batch(self, b: int):
        out = {k: [] for k in ("src", "src_m", "bg", "tgt", "tgt_m", "dtheta")}
        views = self.ds.views
        for _ in range(b):
            i = int(self.rng.integers(len(self.ds)))
            s = int(self.rng.integers(len(views)))
            ok = np.nonzero(np.abs(views - views[s]) <= self.max_delta + 1e-3)[0]
            t = int(ok[self.rng.integers(len(ok))])
            c = self.ds.crops(i)
            a_s = torch.from_numpy(np.asarray(c[s], dtype=np.float32))
            a_t = torch.from_numpy(np.asarray(c[t], dtype=np.float32))
            gain = float(2.0 ** self.rng.uniform(-1.0, 1.0))
            src, src_m, tgt, tgt_m = a_s[0:3] * gain, a_s[9:10], a_t[0:3] * gain, a_t[9:10]
            bg = self.background(i, float(views[t])) * gain
            if self.rng.random() < 0.5:
                src = (src * (1.0 + float(self.rng.uniform(0.0, 0.03)) * torch.randn_like(src))).clamp(min=0.0)
            dtheta = float(views[t] - views[s])
            if self.rng.random() < 0.5:
                src, src_m, bg, tgt, tgt_m = (torch.flip(x, dims=[-1]) for x in (src, src_m, bg, tgt, tgt_m))
                dtheta = -dtheta
            for k, v in (("src", src), ("src_m", src_m), ("bg", bg), ("tgt", tgt), ("tgt_m", tgt_m), ("dtheta", dtheta)):
                out[k].append(v)
        for k in ("src", "src_m", "bg", "tgt", "tgt_m"):
            out[k] = torch.stack(out[k])
        out["dtheta"] = torch.tensor(out["dtheta"])
        out["copy"] = out["src_m"] * out["src"] + (1.0 - out["src_m"]) * out["bg"]
        return out


def perturb_normals(n: torch.Tensor, m: torch.Tensor, rng: np.random.Generator) -> torch.Tensor:
    """Source normals as S1 might predict them: smooth low-frequency error plus pixel noise,
    renormalised (S2 learns to cope with S1's errors without S1 in the loop)."""
    b, _, h, w = n.shape
    amp = torch.from_numpy(rng.uniform(0.0, 0.15, size=(b, 1, 1, 1)).astype(np.float32))
    low = torch.nn.functional.interpolate(torch.randn(b, 6, 8, 8), size=(h, w), mode="bilinear", align_corners=False)
    n = n + amp * low + 0.03 * torch.randn_like(n)
    n1 = n[:, 0:3] / torch.sqrt((n[:, 0:3] ** 2).sum(1, keepdim=True) + 1e-12)
    n2 = n[:, 3:6] / torch.sqrt((n[:, 3:6] ** 2).sum(1, keepdim=True) + 1e-12)
    return torch.cat([n1, n2], 1) * m.gt(0).float()
