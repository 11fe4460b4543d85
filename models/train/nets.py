"""The networks S1 and S2 (paper §3.1–3.3), sized for two CPU cores and for tract's fast paths.

Every graph is a plain encoder–decoder with skips built only from ops tract runs well in f32:
3×3 `Conv` (stride 1 or 2), `Relu`, `ConvTranspose` 2×2/2 for upsampling (no bilinear
`Resize`), `Concat`, and a few elementwise ops. BatchNorm folds into the convolutions at export.

- **S1** (`S1`): linear image crop + mask → `N1`, `N2` (unit, camera space of the source view).
  The image is normalised *inside the graph* by the mean brightness of the crop's background
  (pixels off the mask), then tone-mapped `y = x / (x + 1)`, so a photo at any exposure and the
  HDR training data look alike, and Rust needs no preprocessing of its own. The texture branch
  (docs/design.md "Networks: the I/O contract": no ImageNet VGG here) is a fixed bank of oriented band-pass filters on the
  luminance (`TextureBank`), its rectified responses fed to the encoder beside the image;
  `S1(texture=False)` is the ablation without it.
- **S2**, split so the per-angle work is only what depends on the view (docs/design.md "Pipeline"):
  `S2Encoder` (source `N1`, `N2`, mask → skip features, once per input) and `S2Decoder`
  (features + view code → target `tN1`, `tN2`, coverage; once per angle). The view enters the
  decoder at every scale as a per-channel scale and shift (FiLM) computed from
  `view_code(Δθ)`, the orbit angle from source to target.

The I/O contract (names, shapes, ranges) is written in `models/README.md` and checked by
`tests/models.rs`.
"""

import math

import torch
import torch.nn as nn
import torch.nn.functional as F

SIZE = 128  # network input: a square crop around the mask, resized to SIZE×SIZE
WIDTHS = (16, 32, 64, 96, 128)  # channels at 128, 64, 32, 16, 8 pixels ("full")
# The designs: channel widths per level (finest first) and whether the finest level is a
# space-to-depth stem at S/2 (then the levels are at S/2 … S/32). "full" is S1's and S2's
# design (full-resolution 16-channel layers); "s2d" replaces those by the stem (measured for
# issue "Speed against error": 0.6× the time in tract, but tract/onnxruntime stays at 1.9–2.3×:
# benches/README.md); "app" is the appearance network's (`Appearance`).
ARCHS = {
    "full": {"widths": WIDTHS, "stem": False},
    "s2d": {"widths": (32, 64, 96, 128, 128), "stem": True},
    "app": {"widths": (24, 32, 48, 64), "stem": True},
    # The layered S1 grown where it is cheap (issue 14: it underfits): the two coarsest levels
    # widened, 2× the parameters for 1.16× the multiply-adds (`layers.migrate` grows "full"
    # into it, computing what the narrow network did).
    "wide": {"widths": (16, 32, 64, 128, 256), "stem": False},
}
DEFAULT_ARCH = "full"


def skip_shapes(arch: str = DEFAULT_ARCH, s: int = SIZE):
    """[(channels, side)] of S2's five skip tensors, finest first."""
    a = ARCHS[arch]
    first = s // 2 if a["stem"] else s
    return [(w, first >> k) for k, w in enumerate(a["widths"])]
VIEW_DIMS = 4
MAX_ANGLE_DEG = 9.0


def view_code(dtheta_deg: torch.Tensor) -> torch.Tensor:
    """[B] orbit angles (degrees, target − source) → [B, VIEW_DIMS] decoder input."""
    a = dtheta_deg / MAX_ANGLE_DEG
    r = dtheta_deg * (math.pi / 180.0)
    return torch.stack([a, a * a, torch.sin(r) * 6.0, (1.0 - torch.cos(r)) * 40.0], dim=1)


def conv_block(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


def stem_block(cin: int, cout: int) -> nn.Sequential:
    """Space-to-depth stem: a 2×2 stride-2 convolution (each 2×2 block of pixels, all channels,
    to `cout` features at half resolution; no padding), then one 3×3 convolution there."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, 2, stride=2, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
        conv_block(cout, cout),
    )


class Encoder(nn.Module):
    """VGG-style: two 3×3 convolutions per scale, stride-2 convolution between scales. With
    `stem=True` the full-resolution level is a space-to-depth stem instead (`stem_block`) and
    `widths` start at S/2."""

    def __init__(self, cin: int, widths=WIDTHS, stem: bool = False):
        super().__init__()
        self.levels = nn.ModuleList()
        prev = cin
        for k, w in enumerate(widths):
            if k == 0 and stem:
                self.levels.append(stem_block(prev, w))
            else:
                self.levels.append(nn.Sequential(conv_block(prev, w, stride=1 if k == 0 else 2), conv_block(w, w)))
            prev = w

    def forward(self, x):
        skips = []
        for level in self.levels:
            x = level(x)
            skips.append(x)
        return skips  # finest first


class Decoder(nn.Module):
    """Transposed-convolution upsampling, concatenated skips; optional FiLM by a view code."""

    def __init__(self, cout: int, widths=WIDTHS, film: bool = False, stem: bool = False):
        super().__init__()
        self.film = film
        rev = list(reversed(widths))  # coarsest first
        self.ups = nn.ModuleList()
        self.blocks = nn.ModuleList()
        for k in range(1, len(rev)):
            self.ups.append(nn.ConvTranspose2d(rev[k - 1], rev[k], 2, stride=2))
            self.blocks.append(nn.Sequential(conv_block(2 * rev[k], rev[k]), conv_block(rev[k], rev[k])))
        # With a space-to-depth stem the last level is at S/2: a 2×2 stride-2 transposed
        # convolution (depth-to-space) gives the full-resolution output.
        self.head = nn.ConvTranspose2d(rev[-1], cout, 2, stride=2) if stem else nn.Conv2d(rev[-1], cout, 3, padding=1)
        if film:
            # One (scale, shift) pair per channel at the bottleneck and after each up block.
            self.films = nn.ModuleList([nn.Linear(VIEW_DIMS, 2 * c) for c in rev])
            for f in self.films:
                nn.init.zeros_(f.weight)
                nn.init.zeros_(f.bias)

    def modulate(self, k, x, view):
        if not self.film:
            return x
        gb = self.films[k](view)
        g, b = gb.chunk(2, dim=1)
        return x * (1.0 + g[:, :, None, None]) + b[:, :, None, None]

    def forward(self, skips, view=None):
        x = self.modulate(0, skips[-1], view)
        for k, (up, block) in enumerate(zip(self.ups, self.blocks)):
            x = up(x)
            x = block(torch.cat([x, skips[-2 - k]], dim=1))
            x = self.modulate(k + 1, x, view)
        return self.head(x)


def unit(v: torch.Tensor) -> torch.Tensor:
    """Normalise 3-vectors along dim 1; a zero vector stays finite."""
    return v / torch.sqrt((v * v).sum(dim=1, keepdim=True) + 1e-12)


class TextureBank(nn.Module):
    """Fixed (untrained) oriented band-pass filters on the luminance: 4 orientations × 2
    frequencies of odd and even Gabor-like 7×7 kernels, rectified. The paper's texture
    features come from an ImageNet VGG19; this is what can be had without one."""

    CHANNELS = 16

    def __init__(self):
        super().__init__()
        k = 7
        ys, xs = torch.meshgrid(torch.arange(k) - k // 2, torch.arange(k) - k // 2, indexing="ij")
        ys, xs = ys.float(), xs.float()
        filters = []
        for freq, sigma in ((0.25, 1.2), (0.125, 2.2)):
            for o in range(4):
                t = o * math.pi / 4
                u = xs * math.cos(t) + ys * math.sin(t)
                env = torch.exp(-(xs * xs + ys * ys) / (2 * sigma * sigma))
                for phase in (torch.cos, torch.sin):
                    f = env * phase(2 * math.pi * freq * u)
                    f = f - f.mean()
                    filters.append(f / f.abs().sum())
        self.register_buffer("weight", torch.stack(filters)[:, None])

    def forward(self, lum):
        return torch.abs(F.conv2d(lum, self.weight, padding=3)) * 4.0


def image_scale(image: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """[B,1,1,1]: the mean background luminance of the crop (pixels off the mask; the whole
    crop if it has too little background), what `normalise_image` divides by."""
    lum = 0.2126 * image[:, 0:1] + 0.7152 * image[:, 1:2] + 0.0722 * image[:, 2:3]
    bg = 1.0 - mask
    mean_bg = (lum * bg).sum(dim=(2, 3), keepdim=True) / (bg.sum(dim=(2, 3), keepdim=True) + 1e-3)
    mean_all = lum.mean(dim=(2, 3), keepdim=True)
    # Mostly-object crops have too little background to measure: fall back to the whole crop.
    return torch.where(bg.mean(dim=(2, 3), keepdim=True) > 0.05, mean_bg, mean_all) + 1e-4


def tone(image: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """Linear RGB divided by `scale` ([`image_scale`]), then x/(x+1)."""
    x = torch.clamp(image, min=0.0) / scale
    return x / (x + 1.0)


def normalise_image(image: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Linear RGB → exposure-free tone-mapped input: divided by the mean background luminance
    of the crop (pixels off the mask; the whole crop if it has none), then x/(x+1)."""
    return tone(image, image_scale(image, mask))


class S1(nn.Module):
    """image [B,3,S,S] linear RGB, mask [B,1,S,S] in [0,1] → normals [B,6,S,S] (N1 then N2, unit).

    `prior=True` (issue 14 item 2): a third input, prior [B,6,S,S] — the balloon prior's N1/N2
    of the mask (`prior.prior_n1n2`, mirroring `src/layers/prior.rs`; zero off the silhouette) —
    is fed to the encoder beside the image and mask, and the network predicts a correction of
    it: output = normalise(prior + decoder output). The decoder's last convolution starts at
    zero, so an untrained network outputs the prior exactly. `S1()` (no prior) is the graph of
    `models/checkpoints/s1.pt` and `s1.onnx`, unchanged."""

    PRIOR_CHANNELS = 6

    def __init__(self, texture: bool = True, arch: str = DEFAULT_ARCH, prior: bool = False):
        super().__init__()
        self.texture = TextureBank() if texture else None
        self.prior = prior
        cin = 3 + 1 + (TextureBank.CHANNELS if texture else 0) + (self.PRIOR_CHANNELS if prior else 0)
        self.encoder = Encoder(cin, **ARCHS[arch])
        self.decoder = Decoder(6, **ARCHS[arch])
        if prior:
            nn.init.zeros_(self.decoder.head.weight)
            nn.init.zeros_(self.decoder.head.bias)

    def forward(self, image, mask, prior=None):
        y = normalise_image(image, mask)
        parts = [y * 2.0 - 1.0, mask * 2.0 - 1.0]
        if self.texture is not None:
            lum = 0.2126 * y[:, 0:1] + 0.7152 * y[:, 1:2] + 0.0722 * y[:, 2:3]
            parts.append(self.texture(lum))
        if self.prior:
            assert prior is not None, "S1(prior=True) needs the prior's normals"
            parts.append(prior)
        out = self.decoder(self.encoder(torch.cat(parts, dim=1)))
        if self.prior:
            out = out + prior
        return torch.cat([unit(out[:, 0:3]), unit(out[:, 3:6])], dim=1)


class S2Encoder(nn.Module):
    """normals [B,6,S,S] (source N1, N2), mask [B,1,S,S] → five skip tensors (finest first)."""

    def __init__(self, arch: str = DEFAULT_ARCH):
        super().__init__()
        self.encoder = Encoder(7, **ARCHS[arch])

    def forward(self, normals, mask):
        return tuple(self.encoder(torch.cat([normals * mask, mask * 2.0 - 1.0], dim=1)))


class S2Decoder(nn.Module):
    """five skips + view [B,VIEW_DIMS] → normals [B,6,S,S] (tN1, tN2 unit), mask [B,1,S,S] in [0,1]."""

    def __init__(self, arch: str = DEFAULT_ARCH):
        super().__init__()
        self.decoder = Decoder(7, film=True, **ARCHS[arch])

    def logits(self, skips, view):
        out = self.decoder(list(skips), view)
        return torch.cat([unit(out[:, 0:3]), unit(out[:, 3:6])], dim=1), out[:, 6:7]

    def forward(self, s0, s1, s2, s3, s4, view):
        normals, logit = self.logits((s0, s1, s2, s3, s4), view)
        return normals, torch.sigmoid(logit)


def luminance(x: torch.Tensor) -> torch.Tensor:
    return 0.2126 * x[:, 0:1] + 0.7152 * x[:, 1:2] + 0.0722 * x[:, 2:3]


class Appearance(nn.Module):
    """The learned residual over *copy* (issue "beyond two bounces"): what a camera sees at the
    target view, as a correction of the source photo's object pixels pasted over the target
    view's background.

    copy [B,3,S,S] linear (source pixels where the source mask is, target background
    elsewhere), bg [B,3,S,S] linear target-view background (the environment behind every crop
    pixel), mask [B,1,S,S] source coverage, view [B,VIEW_DIMS] (`view_code(Δθ)`) →
    residual [B,3,S,S] linear: target ≈ copy + residual.

    Inside, both images are divided by the background's mean luminance and tone-mapped
    x/(x+1) (exposure-free, as S1's input); the network adds its output to the tone-mapped
    copy, and the residual is the difference of the two back in linear units. Its last layer
    starts at zero, so training starts from copy exactly. The residual is kept only within
    `reach` crop pixels of the source mask (a max-pool of the mask; 0: on the mask itself):
    elsewhere copy's background is already exact. Training used `reach` = 5 (a silhouette
    moves less than that over ±9°); the exported graph uses 0, which measured better on crop
    SSIM for the same masked PSNR (`docs/experiments/2026-12-networks.md`, "Beyond two bounces"). The head's 2×2
    transposed convolution can leave a pattern of period two pixels (seen as stripes once the
    crop is resized to the frame), so the residual goes through a fixed 3×3 tent filter
    ([1, 2, 1]/4 each way), which is zero at that frequency."""

    T_MAX = 0.995  # tone-mapped ceiling (199 × the background's mean luminance)

    def __init__(self, arch: str = "app", reach: int = 0):
        super().__init__()
        self.reach = reach
        self.encoder = Encoder(7, **ARCHS[arch])
        self.decoder = Decoder(3, film=True, **ARCHS[arch])
        nn.init.zeros_(self.decoder.head.weight)
        nn.init.zeros_(self.decoder.head.bias)
        t = torch.tensor([1.0, 2.0, 1.0]) / 4.0
        self.register_buffer("tent", (t[:, None] * t[None, :]).expand(3, 1, 3, 3).contiguous(), persistent=False)

    def forward(self, copy, bg, mask, view):
        scale = luminance(bg).mean(dim=(2, 3), keepdim=True) + 1e-4
        xc = torch.clamp(copy, min=0.0) / scale
        tc = xc / (xc + 1.0)
        xb = torch.clamp(bg, min=0.0) / scale
        tb = xb / (xb + 1.0)
        r = self.decoder(self.encoder(torch.cat([tc * 2.0 - 1.0, tb * 2.0 - 1.0, mask * 2.0 - 1.0], dim=1)), view)
        r = F.conv2d(F.pad(r, (1, 1, 1, 1), mode="replicate"), self.tent, groups=3)
        near = F.max_pool2d(mask, 2 * self.reach + 1, stride=1, padding=self.reach) if self.reach else mask
        t1 = torch.clamp(tc + r * near, 0.0, self.T_MAX)
        t0 = torch.clamp(tc, 0.0, self.T_MAX)
        return (t1 / (1.0 - t1) - t0 / (1.0 - t0)) * scale


def flops(model: nn.Module, *inputs) -> int:
    """Multiply–adds ×2 of the model's convolutions on these inputs (the dominant cost)."""
    total = 0

    def hook(m, inp, out):
        nonlocal total
        if isinstance(m, nn.Conv2d):
            total += 2 * out.numel() * m.in_channels // m.groups * m.kernel_size[0] * m.kernel_size[1]
        elif isinstance(m, nn.ConvTranspose2d):
            total += 2 * inp[0].numel() * m.out_channels * m.kernel_size[0] * m.kernel_size[1]

    hs = [m.register_forward_hook(hook) for m in model.modules() if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d))]
    with torch.no_grad():
        model(*inputs)
    for h in hs:
        h.remove()
    return total


def load_state(path: str) -> dict:
    """Model weights from a training checkpoint (`models/checkpoints/NAME.pt`, which also holds
    the optimiser's state) or from a bare `state_dict` file (`models/weights/NAME.pt`)."""
    st = torch.load(path, map_location="cpu", weights_only=False)
    return st["model"] if isinstance(st, dict) and "model" in st else st
