"""S1 predicting the layers (issue 14 item 1): from the photo crop and mask (and, with
`prior=True`, the balloon prior of the mask), every interface the straight camera ray crosses —
for k = 1…K: whether it exists, its distance from the eye along the pixel-centre ray (world
units; the object inside the unit sphere at distance 3) and its outward unit normal in the
camera space of docs/design.md "Normals" — the layer file's convention (`src/layers/mod.rs`), trained on the
dataset's true layers (`layers.f16`, `data.Dataset.layers`).

Construction, not only losses, keeps the output a valid layer stack: depths increase along the
ray by construction (the first in [2, 4], each next one a positive step further), normals are
unit, and the count is the number of leading layers whose existence probability is over ½ (a
layer after a missing one does not count). With the prior, layer k's normal is a residual over
the balloon's front normal (odd k, entering) or back normal (even k, leaving), with the head
initialised to zero, so the untrained network outputs the balloon.

`thin_gate=True` (with the prior; `train.py --thin-gate`): a leaving layer's base is a gated
mix of minus the normal of the entering layer just before it (a thin wall: a hollow object's
ray leaves the front wall a wall's thickness behind where it entered, the two faces nearly
parallel) and the balloon's back normal (a solid: it leaves through the back), the gate one
more head channel per leaving layer. The second interface is where the plain residual fails
most (`evaluate_layers.py`'s by-layer table: 15° on bottles against 8° for the first, 28° on
vases), and its target flips the balloon back normal's tilt for a hollow object: a large
residual near the silhouette, which the gate turns into one choice. The gates start at
sigmoid(GATE_BIAS) (mostly the balloon), so a network migrated from one without gates
(`train.py --init-from`) starts close to where it was.

`physics=True` (with the prior; `train.py --physics`, issue 14 item 3): channels that carry the
physics where the photo's environment is known (`--env` is the photo's own). The input
`physics` [B, PHYSICS_INPUTS, S, S] holds the balloon prior rendered in that environment by the
rendering layer (`twin.shade` on the prior's N1/N2, linear RGB at the photo's exposure), the
layer's TIR mask of that render, and a flag plane (1 where the render is given, 0 where not);
the network sees the render tone-mapped by the *photo's* scale (`nets.image_scale`), the error
map photo − render in that tone (Li et al. 2020's), the TIR mask and the flag, all zero where
the flag is 0. Training drops them at random (`PHYSICS_DROP`) so one network works with and
without the photo's environment. Grown from a network without them (`migrate`: a grown input's
new weights are zero), it starts as that network.

`prior_mix=True` (with `revolution`; `train.py --prior-mix`): each layer's base normal is a
predicted mix of the two priors — (1 − g)·balloon + g·revolution, front normals for entering
layers, back normals for leaving ones — g the sigmoid of one more head channel per layer,
started at sigmoid(MIX_BIAS) (mostly the balloon). Fed to the encoder as channels, the
revolution prior was learned only part of the way in 9 000 steps (`experiments/compare_priors.py`: the
per-pixel best of prior and network is 2.5° on bottles where the network reached 6.2°); the
choice between the two priors is a product of a decision (is this a solid of revolution?) and
a vector (their difference), which a convolution head computes badly from ReLU features and
a gate computes exactly.

The normal loss (`loss(normal_loss=…)`): "l2", the squared difference of unit vectors as the
paper's S1 (≈ θ², so it fits the mean of what the photo leaves open), or "angle", the angle
itself (atan2 of |n × t| and n · t: finite gradient at 0 and 180°), which is what the bars
measure (mean angular error) and fits the median instead.

    .venv-train/bin/python models/train/train.py --stage s1l --name s1l --prior --channels-last ...
"""

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

import nets

K = 6  # layers predicted: what the dataset keeps (`src/synth/dataset.rs` CROP_LAYERS)
FIRST_DEPTH, FIRST_RANGE, STEP_SCALE = 3.0, 1.0, 0.25
GATE_BIAS = -2.0  # thin_gate: the gates' initial logit (sigmoid ≈ 0.12)
MIX_BIAS = -3.0  # prior_mix: the mix gates' initial logit (sigmoid ≈ 0.047, mostly the balloon)
PHYSICS_INPUTS = 5  # physics: render RGB (linear), TIR mask, flag
PHYSICS_CHANNELS = 8  # what the network sees of them: render (toned), error, TIR, flag
PRIOR_CHANNELS = 6  # the balloon's N1 and N2 (`prior.prior_n1n2`)
REVOLUTION_CHANNELS = 6  # the surface of revolution's N1 and N2 (`prior.revolution_n1n2`)
PHYSICS_DROP = 0.3  # training: the share of samples without them


class S1Layers(nn.Module):
    """image [B,3,S,S], mask [B,1,S,S] (, prior [B,6,S,S] N1/N2 of the balloon, or [B,12,S,S]
    the balloon's then the surface of revolution's with `revolution`) →
    (exist logits [B,K,S,S], depth [B,K,S,S], normals [B,K,3,S,S])."""

    def __init__(self, prior: bool = False, arch: str = nets.DEFAULT_ARCH, k: int = K, thin_gate: bool = False, physics: bool = False,
                 revolution: bool = False, prior_mix: bool = False):
        super().__init__()
        assert revolution or not prior_mix, "prior_mix mixes the balloon and the revolution prior: it needs revolution=True"
        assert not (prior_mix and thin_gate), "prior_mix and thin_gate together: not built"
        assert prior or not thin_gate, "thin_gate mixes the prior's back normal: it needs prior=True"
        assert prior or not physics, "physics renders the prior: it needs prior=True"
        assert prior or not revolution, "revolution is a second prior beside the balloon: it needs prior=True"
        assert not (physics and revolution), "physics and revolution together: not built"
        self.k, self.prior, self.thin_gate, self.physics, self.revolution = k, prior, thin_gate, physics, revolution
        self.prior_mix = prior_mix
        # With `revolution` the prior tensor is 12 channels: the balloon's N1/N2, then the
        # surface-of-revolution prior's (`prior.revolution_n1n2`), appended after the balloon's
        # so that `migrate` grows a plain network into this one with zero weights on them.
        cin = 4 + (PRIOR_CHANNELS if prior else 0) + (REVOLUTION_CHANNELS if revolution else 0) + (PHYSICS_CHANNELS if physics else 0)
        self.encoder = nets.Encoder(cin, **nets.ARCHS[arch])
        # Head channels: per layer existence, depth, normal (5k), then the thin gates (k/2),
        # then the mix gates (k): appended in this order so `migrate` grows one into the next.
        self.mix_at = 5 * k + (k // 2 if thin_gate else 0)
        self.decoder = nets.Decoder(self.mix_at + (k if prior_mix else 0), **nets.ARCHS[arch])
        if prior:
            nn.init.zeros_(self.decoder.head.weight)
            nn.init.zeros_(self.decoder.head.bias)
        with torch.no_grad():
            if thin_gate:
                self.decoder.head.bias[5 * k:self.mix_at] = GATE_BIAS
            if prior_mix:
                self.decoder.head.bias[self.mix_at:] = MIX_BIAS

    def forward(self, image, mask, prior=None, physics=None):
        scale = nets.image_scale(image, mask)
        y = nets.tone(image, scale)
        parts = [y * 2.0 - 1.0, mask * 2.0 - 1.0]
        if self.prior:
            assert prior is not None, "S1Layers(prior=True) needs the prior's normals"
            parts.append(prior)
        if self.physics:
            if physics is None:  # no environment known: the flag is 0, so is everything else
                physics = torch.zeros(image.shape[0], PHYSICS_INPUTS, *image.shape[2:], dtype=image.dtype, device=image.device)
            flag = physics[:, 4:5]
            r = nets.tone(physics[:, 0:3], scale)
            parts += [(r * 2.0 - 1.0) * flag, (y - r) * 2.0 * flag, physics[:, 3:4] * flag, flag]
        out = self.decoder(self.encoder(torch.cat(parts, dim=1)))
        k = self.k
        exist = out[:, 0:k]
        first = FIRST_DEPTH + FIRST_RANGE * torch.tanh(out[:, k:k + 1])
        steps = STEP_SCALE * F.softplus(out[:, k + 1:2 * k])
        depth = torch.cumsum(torch.cat([first, steps], dim=1), dim=1)
        raw = out[:, 2 * k:5 * k].reshape(out.shape[0], k, 3, *out.shape[2:])
        if self.prior:
            # Entering layers start at the balloon's front normal, leaving ones at its back
            # normal (outward: minus the prior's inward N2).
            front, back = prior[:, 0:3], -prior[:, 3:6]
            if self.prior_mix:
                # Per layer: (1 − g)·balloon + g·revolution, [B,K,3,H,W].
                g = torch.sigmoid(out[:, self.mix_at:self.mix_at + k]).unsqueeze(2)
                rfront, rback = prior[:, 6:9], -prior[:, 9:12]
                ball = torch.stack([front if j % 2 == 0 else back for j in range(k)], dim=1)
                rev = torch.stack([rfront if j % 2 == 0 else rback for j in range(k)], dim=1)
                mixed = ball + g * (rev - ball)
                return exist, depth, unit3(raw + mixed)
            if self.thin_gate:
                return exist, depth, self.gated_normals(raw, front, back, torch.sigmoid(out[:, 5 * k:self.mix_at]))
            base = torch.stack([front if j % 2 == 0 else back for j in range(k)], dim=1)
            raw = raw + base
        return exist, depth, unit3(raw)

    def gated_normals(self, raw, front, back, gates):
        """raw [B,K,3,H,W] residuals, front/back [B,3,H,W], gates [B,K/2,H,W] → unit normals:
        entering layers over `front`, leaving layer j over gate·(−normal of layer j−1) +
        (1 − gate)·`back`."""
        normals = []
        for j in range(self.k):
            if j % 2 == 0:
                base = front
            else:
                g = gates[:, j // 2:j // 2 + 1]
                base = g * -normals[j - 1] + (1.0 - g) * back
            v = raw[:, j] + base
            normals.append(v / v.norm(dim=1, keepdim=True).clamp(min=1e-6))
        return torch.stack(normals, dim=1)


def head_extra(state: dict, k: int = K) -> int:
    """How many head channels a `S1Layers` state dict has beyond the 5·K plain ones: K/2 thin
    gates, K mix gates (the two are not built together)."""
    return state["decoder.head.bias"].shape[0] - 5 * k


def has_thin_gate(state: dict, k: int = K) -> bool:
    """Whether a `S1Layers` state dict has the thin-wall gates."""
    return head_extra(state, k) == k // 2


def has_prior_mix(state: dict, k: int = K) -> bool:
    """Whether a `S1Layers` state dict has the prior mix gates (`prior_mix`)."""
    return head_extra(state, k) == k


def first_conv(state: dict) -> str:
    """The name of a `S1Layers` state dict's first convolution weight (the one that reads the
    input channels)."""
    return next(k for k, v in state.items() if k.startswith("encoder.") and v.dim() == 4)


def has_revolution(state: dict) -> bool:
    """Whether a `S1Layers` state dict was made with `revolution` (its first convolution reads
    the 4 + 6 + 6 inputs)."""
    return state[first_conv(state)].shape[1] == 4 + PRIOR_CHANNELS + REVOLUTION_CHANNELS


def from_checkpoint(path: str):
    """The `S1Layers` of a `train.py --stage s1l` checkpoint, in eval mode, made with the
    options its weights show (prior from the stored arguments; the design, thin gates, physics
    channels, the revolution prior and the prior mix from the shapes), and the checkpoint itself."""
    ck = torch.load(path, map_location="cpu", weights_only=False)
    state = ck["model"]
    net = S1Layers(prior=bool(ck.get("args", {}).get("prior", False)), arch=arch_of(state), thin_gate=has_thin_gate(state),
                   physics=has_physics(state), revolution=has_revolution(state), prior_mix=has_prior_mix(state))
    net.load_state_dict(state)
    net.eval()
    return net, ck


def prior_input(mask: torch.Tensor, rays: torch.Tensor, revolution: bool) -> torch.Tensor:
    """The prior channels `S1Layers` takes for coverage `mask` [B,1,S,S] seen along camera-space
    `rays` [B,S,S,3]: the balloon's N1/N2 (`prior.prior_batch`), with `revolution` followed by
    the surface of revolution's (`prior.revolution_n1n2`)."""
    import prior as prior_  # noqa: PLC0415

    p = prior_.prior_batch(mask)
    if not revolution:
        return p
    m, d = mask.detach().cpu().numpy(), rays.detach().cpu().numpy()
    r = np.stack([prior_.revolution_n1n2(m[k, 0], d[k]) for k in range(m.shape[0])])
    return torch.cat([p, torch.from_numpy(r).to(p.device)], dim=1)


def has_physics(state: dict) -> bool:
    """Whether a `S1Layers` state dict was made with `physics` (its first convolution reads
    the 4 + 6 + PHYSICS_CHANNELS inputs)."""
    return state[first_conv(state)].shape[1] == 4 + PRIOR_CHANNELS + PHYSICS_CHANNELS


def migrate(model: nn.Module, state: dict) -> list:
    """Loads `state` into `model` where the shapes agree; a tensor of `model` larger than its
    `state` counterpart (a head given more output channels, a first convolution given more
    input channels, a level widened: `nets.ARCHS["wide"]`) gets the old values in its leading
    part and keeps its own initial values in the rest — except a convolution's weights on
    grown *inputs* (dimension 1 of a `Conv2d`, 0 of a `ConvTranspose2d`), which are zero, so
    the grown network computes what the old one did (new channels see the old ones through
    their own random weights, and nothing sees them until training gives them weight). A
    decoder block's first convolution reads the concatenation [upsampled, skip]: its old
    input halves go to the two new halves. Returns the names migrated so."""
    own = model.state_dict()
    grown = []
    with torch.no_grad():
        for name, old in state.items():
            new = own[name]
            if new.shape == old.shape:
                new.copy_(old)
                continue
            diff = [d for d in range(new.dim()) if new.shape[d] != old.shape[d]]
            assert new.dim() == old.dim() and all(new.shape[d] > old.shape[d] for d in diff), f"{name}: {tuple(old.shape)} cannot grow into {tuple(new.shape)}"
            module = model.get_submodule(name.rsplit(".", 1)[0])
            inputs = 1 if isinstance(module, nn.Conv2d) else 0 if isinstance(module, nn.ConvTranspose2d) else None
            grown_inputs = inputs is not None and new.dim() == 4 and inputs in diff
            if grown_inputs and inputs == 1 and ".blocks." in name and name.endswith(".0.0.weight"):
                # [upsampled, skip]: each old half to its own place, both halves' new inputs zero.
                h_old, h_new = old.shape[1] // 2, new.shape[1] // 2
                new[:, h_old:h_new] = 0.0
                new[:, h_new + h_old:] = 0.0
                new[:old.shape[0], :h_old] = old[:, :h_old]
                new[:old.shape[0], h_new:h_new + h_old] = old[:, h_old:]
            else:
                if grown_inputs:
                    new.narrow(inputs, old.shape[inputs], new.shape[inputs] - old.shape[inputs]).zero_()
                new[tuple(slice(0, n) for n in old.shape)] = old
            grown.append(name)
    model.load_state_dict(own)
    return grown


def arch_of(state: dict) -> str:
    """The `nets.ARCHS` design of a `S1Layers` state dict, by its encoder's level widths."""
    widths = tuple(int(state[f"encoder.levels.{k}.1.0.weight"].shape[0]) for k in range(5))
    found = [a for a, spec in nets.ARCHS.items() if not spec["stem"] and tuple(spec["widths"]) == widths]
    assert found, f"encoder widths {widths}: no design in nets.ARCHS has them"
    return found[0]


def unit3(v: torch.Tensor) -> torch.Tensor:
    """[B,K,3,H,W] → unit along dim 2 (zero stays zero)."""
    return v / v.norm(dim=2, keepdim=True).clamp(min=1e-6)


def count(exist_logits: torch.Tensor) -> torch.Tensor:
    """[B,K,H,W] logits → [B,H,W] leading layers with probability over ½."""
    present = (exist_logits > 0).float()
    return torch.cumprod(present, dim=1).sum(dim=1)


def targets(layers: torch.Tensor, k: int = K):
    """The dataset's layer channels [B, 1+4·Kd, H, W] → (count [B,H,W], depth [B,k,H,W],
    normals [B,k,3,H,W], valid [B,k,H,W]) for the first k layers."""
    n = layers[:, 0]
    kd = (layers.shape[1] - 1) // 4
    assert kd >= k, f"the dataset keeps {kd} layers, the network predicts {k}"
    per = layers[:, 1:1 + 4 * k].reshape(layers.shape[0], k, 4, *layers.shape[2:])
    valid = (torch.arange(k, device=layers.device).view(1, k, 1, 1) < n.unsqueeze(1)).float()
    return n, per[:, :, 0], per[:, :, 1:4], valid


def depth_normals(depth, dirs):
    """The normals of the surfaces the depths describe: depth [B,K,H,W] along the unit
    camera-space pixel-centre rays dirs [B,H,W,3] → [B,K,3,H,W] by central differences (zero on
    the crop's border), oriented as the layers' outward normals are: odd layers (entering)
    towards the eye, even ones (leaving) away from it."""
    p = depth.unsqueeze(-1) * dirs.unsqueeze(1)  # [B,K,H,W,3]
    dx = F.pad((p[:, :, 1:-1, 2:] - p[:, :, 1:-1, :-2]).permute(0, 1, 4, 2, 3), (1, 1, 1, 1))
    dy = F.pad((p[:, :, :-2, 1:-1] - p[:, :, 2:, 1:-1]).permute(0, 1, 4, 2, 3), (1, 1, 1, 1))  # rows go down, y up
    g = torch.cross(dx, dy, dim=2)
    g = g / g.norm(dim=2, keepdim=True).clamp(min=1e-12)
    towards = (g * dirs.permute(0, 3, 1, 2).unsqueeze(1)).sum(dim=2, keepdim=True) < 0
    entering = (torch.arange(depth.shape[1], device=depth.device) % 2 == 0).view(1, -1, 1, 1, 1)
    return torch.where(towards == entering, g, -g)


def interior(valid):
    """[B,K,H,W] → where the layer exists at the pixel and its four neighbours."""
    v = F.pad(valid, (1, 1, 1, 1))
    return valid * v[..., 2:, 1:-1] * v[..., :-2, 1:-1] * v[..., 1:-1, 2:] * v[..., 1:-1, :-2]


def consistency(pred, valid, dirs):
    """Depth–normal agreement: 1 − cos between each layer's predicted normal and the normal
    of the surface its predicted depths describe ([`depth_normals`]), over interior pixels of
    the true layers. Computed on the crop's inner pixels with the vector components as
    separate [B,K,H−2,W−2] planes: the same value as through `depth_normals` (which pads the
    border, where no pixel is interior), without its strided 3-vector operations, which
    made this term cost more than the rest of the step (`throughput.py … layers,cons`)."""
    _, depth, normals = pred
    inner = interior(valid)[..., 1:-1, 1:-1]
    d = [dirs[..., c].unsqueeze(1) for c in range(3)]  # [B,1,H,W] each
    p = [depth * dc for dc in d]
    dx = [pc[..., 1:-1, 2:] - pc[..., 1:-1, :-2] for pc in p]
    dy = [pc[..., :-2, 1:-1] - pc[..., 2:, 1:-1] for pc in p]  # rows go down, y up
    g = [dx[1] * dy[2] - dx[2] * dy[1], dx[2] * dy[0] - dx[0] * dy[2], dx[0] * dy[1] - dx[1] * dy[0]]
    norm = torch.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).clamp(min=1e-12)
    towards = (g[0] * d[0][..., 1:-1, 1:-1] + g[1] * d[1][..., 1:-1, 1:-1] + g[2] * d[2][..., 1:-1, 1:-1]) < 0
    entering = (torch.arange(depth.shape[1], device=depth.device) % 2 == 0).view(1, -1, 1, 1)
    sign = torch.where(towards == entering, 1.0, -1.0)
    n = normals[..., 1:-1, 1:-1]
    cos = sign * (n[:, :, 0] * g[0] + n[:, :, 1] * g[1] + n[:, :, 2] * g[2]) / norm
    return ((1.0 - cos) * inner).sum() / inner.sum().clamp(min=1.0)


def consistency_reference(pred, valid, dirs):
    """[`consistency`] the direct way, through [`depth_normals`] (for tests)."""
    _, depth, normals = pred
    inner = interior(valid)
    cos = (normals * depth_normals(depth, dirs)).sum(dim=2)
    return ((1.0 - cos) * inner).sum() / inner.sum().clamp(min=1.0)


NORMAL_LOSSES = ("l2", "angle")


def normal_error(normals, target, valid, kind: str = "l2"):
    """Per-pixel normal loss [B,K,H,W] of unit `normals` against `target` (both [B,K,3,H,W]),
    meaningful where `valid`: "l2" the squared difference, "angle" the angle in radians.
    For "angle" the target is replaced by the (detached) prediction where it is not valid, so
    that the zero targets there give a zero angle and no 0/0 in atan2's gradient."""
    if kind == "l2":
        return ((normals - target) ** 2).sum(dim=2)
    assert kind == "angle", f"normal loss {kind!r}: expected one of {NORMAL_LOSSES}"
    t = torch.where(valid.unsqueeze(2) > 0, target, normals.detach())
    # Component planes, not torch.cross on the length-3 dimension: strided 3-vector ops cost
    # more than the rest of the step (see `consistency`).
    n0, n1, n2 = normals[:, :, 0], normals[:, :, 1], normals[:, :, 2]
    t0, t1, t2 = t[:, :, 0], t[:, :, 1], t[:, :, 2]
    c0, c1, c2 = n1 * t2 - n2 * t1, n2 * t0 - n0 * t2, n0 * t1 - n1 * t0
    sin = torch.sqrt(c0 * c0 + c1 * c1 + c2 * c2 + 1e-12)
    return torch.atan2(sin, n0 * t0 + n1 * t1 + n2 * t2)


def loss(pred, layers, depth_weight: float = 5.0, dirs=None, consistency_weight: float = 0.0, normal_loss: str = "l2"):
    """Existence (BCE over every pixel), normals ([`normal_error`]: "l2" the squared difference
    as the paper's S1 loss, "angle" the angle) and depths (L1) over the layers that exist, and
    with `consistency_weight` > 0 the depth–normal agreement ([`consistency`], needs the rays
    `dirs`); returns (total, parts)."""
    exist, depth, normals = pred
    n, z, nrm, valid = targets(layers, exist.shape[1])
    le = F.binary_cross_entropy_with_logits(exist, valid)
    w = valid.sum().clamp(min=1.0)
    ln = (normal_error(normals, nrm, valid, normal_loss) * valid).sum() / w
    lz = ((depth - z).abs() * valid).sum() / w
    total = le + ln + depth_weight * lz
    parts = {"l_exist": float(le), "l_normal": float(ln), "l_depth": float(lz)}
    if consistency_weight > 0:
        lc = consistency(pred, valid, dirs)
        total = total + consistency_weight * lc
        parts["l_consistency"] = float(lc)
    return total, parts


@torch.no_grad()
def metrics(pred, layers, mask):
    """The issue's figures on a batch: first-layer normal error (°, over covered pixels with a
    layer), mean depth error over the layers that exist (scene units), share of covered pixels
    whose layer count is right (%)."""
    exist, depth, normals = pred
    n, z, nrm, valid = targets(layers, exist.shape[1])
    cover = (mask[:, 0] > 0.5).float()
    first = cover * (n > 0).float()
    dot = (normals[:, 0] * nrm[:, 0]).sum(dim=1).clamp(-1.0, 1.0)
    e1 = float((torch.rad2deg(torch.acos(dot)) * first).sum() / first.sum().clamp(min=1.0))
    ez = float(((depth - z).abs() * valid).sum() / valid.sum().clamp(min=1.0))
    right = ((count(exist) == n.clamp(max=exist.shape[1])).float() * cover).sum() / cover.sum().clamp(min=1.0)
    return e1, ez, 100.0 * float(right)


def crop_rays(ds, i: int) -> torch.Tensor:
    """[C,C,3] unit camera-space pixel-centre rays of object i's crop window."""
    return ds.crop_rays(ds.objects[i])


def layer_views(ds, i: int):
    """Object i's layer views as the evaluation scripts score them: its true layers
    ([V,K,…], `data.Dataset.layers`), the crops of those views ([V,C,S,S]) and their image and
    mask planes ([V,3,S,S], [V,1,S,S]), float32 tensors."""
    lay = torch.from_numpy(np.asarray(ds.layers(i), dtype=np.float32))
    crops = torch.from_numpy(np.asarray(ds.crops(i)[ds.layer_view_index], dtype=np.float32))
    return lay, crops, crops[:, 0:3], crops[:, 9:10]


def angle_deg(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Per pixel, the angle in degrees between two unit normal fields [B,3,H,W] → [B,H,W]."""
    return torch.rad2deg(torch.acos((a * b).sum(dim=1).clamp(-1.0, 1.0)))


def physics_inputs(ds, i: int, view: int, mask: torch.Tensor, exposure: float, levels_cache: dict) -> torch.Tensor:
    """[PHYSICS_INPUTS, C, C] for object i's crop at dataset view `view` (unmirrored) and
    coverage `mask` [1, C, C]: the balloon prior of `mask` rendered by the rendering layer in
    the object's own environment (its yaw, the view's orbit angle, the dataset's IoR) at
    `exposure` × the object's exposure, the render's TIR mask, and the flag plane 1."""
    import data  # noqa: PLC0415
    import prior as prior_  # noqa: PLC0415
    import twin  # noqa: PLC0415

    o = ds.objects[i]
    cv = data.CropView(ds, o, levels_cache)
    p = torch.from_numpy(prior_.prior_n1n2(mask[0].numpy()))
    out = twin.shade(p[None, 0:3], p[None, 3:6], mask[None], cv.dirs, twin.orbit_to_world(float(ds.views[view])), cv.tex,
                     yaw_deg=cv.yaw, ior=ds.ior, exposure=cv.expo * exposure, return_m_err=True)
    return torch.cat([out.rgb[0], out.m_err[0].float(), torch.ones_like(mask)])


def cached_physics(sampler, i: int, view: int, mask: torch.Tensor, gain: float) -> torch.Tensor:
    """`physics_inputs` of object i at `view` and exposure `gain`, from the sampler's cache of
    each (object, view)'s render at exposure 1 (the render is linear in the exposure and the
    TIR mask does not depend on it; float32, as a sun's radiance overflows float16; 2.5 GB
    if every pair of the training split is drawn): the rendering layer was half a step's
    sampling."""
    if not hasattr(sampler, "physics_cache"):
        sampler.physics_cache, sampler.levels_cache = {}, {}
    key = (int(i), int(view))
    if key not in sampler.physics_cache:
        sampler.physics_cache[key] = physics_inputs(sampler.ds, i, view, mask, 1.0, sampler.levels_cache)
    ph = sampler.physics_cache[key].clone()
    ph[0:3] *= gain
    return ph


def batch(sampler, b: int, prior: bool = False, physics: bool = False, drop: float = PHYSICS_DROP, revolution: bool = False,
          objects=None):
    """Images, masks, true layer channels, the prior (None without `prior`), the crops'
    camera rays [B,C,C,3] and the physics inputs (None without `physics`; `physics_inputs`,
    all zero for a share `drop` of the samples) of `b` random (object, layer view) pairs, with
    the S1 augmentations (photo-like exposure, clipping, noise — the render at the same
    exposure; mirroring with every layer's x and the rays' x negated, the render mirrored with
    the photo, the prior taken from the sampler's cache, `cached_prior`, and mirrored). Without
    `physics` the generator's stream is what it always was. `objects` (indices into the
    dataset) draws from those objects only (`train.py --half-res-family`); None: every one."""
    import data  # noqa: PLC0415

    ds, rng = sampler.ds, sampler.rng
    imgs, masks, lays, rays, phys, priors = [], [], [], [], [], []
    for _ in range(b):
        i = rng.integers(len(ds)) if objects is None else objects[rng.integers(len(objects))]
        j = rng.integers(len(ds.layer_views))
        view = ds.layer_view_index[j]
        a = torch.from_numpy(np.asarray(ds.crops(i)[view], dtype=np.float32))
        lay = torch.from_numpy(np.asarray(ds.layers(i)[j], dtype=np.float32))
        (img, gain), m, d = data.photo_like(a[0:3], rng, with_gain=True), a[9:10], crop_rays(ds, i)
        ph = None
        if physics:
            keep = rng.random() >= drop
            ph = cached_physics(sampler, i, view, m, gain) if keep else torch.zeros(PHYSICS_INPUTS, *m.shape[1:])
        pr = cached_prior(sampler, i, j, m, d, revolution) if prior else None
        if rng.random() < 0.5:
            img, m, lay = torch.flip(img, dims=[-1]), torch.flip(m, dims=[-1]), torch.flip(lay, dims=[-1]).clone()
            lay[2::4] *= -1  # every layer's NX (channels 2, 6, 10, …)
            d = torch.flip(d, dims=[1]).clone()
            d[..., 0] *= -1
            ph = torch.flip(ph, dims=[-1]) if ph is not None else None
            pr = data.mirror_normals(pr) if pr is not None else None
        imgs.append(img)
        masks.append(m)
        lays.append(lay)
        rays.append(d)
        phys.append(ph)
        priors.append(pr)
    img, mask = torch.stack(imgs), torch.stack(masks)
    rays = torch.stack(rays)
    p = torch.stack(priors) if prior else None
    return img, mask, torch.stack(lays), p, rays, torch.stack(phys) if physics else None


def even_pixels(t):
    """A plane tensor [..., H, W] at its even pixels (half the size each way); None stays None.
    What `halve` and `evaluate_layers.py --half-res` take of every plane (rays, [..., H, W, 3],
    are taken by their own two axes)."""
    return None if t is None else t[..., ::2, ::2].contiguous()


def halve(b):
    """A [`batch`] at half the crop's resolution each way (`train.py --half-res`: progressive
    resizing, a quarter of the convolutions' work per sample): every plane — image, mask, layers,
    prior, rays, physics inputs — taken at the even pixels, so they stay one another's (the
    rays still the pixels' own, the prior the mask's, the depths along those rays; the
    depth–normal term works in 3-D points, so pixel size does not enter it). The network is
    fully convolutional and is evaluated at the full size."""
    img, mask, lay, prior, rays, phys = b
    sub = even_pixels
    return sub(img), sub(mask), sub(lay), sub(prior), rays[:, ::2, ::2].contiguous(), sub(phys)


def cached_prior(sampler, i: int, j: int, mask: torch.Tensor, rays: torch.Tensor, revolution: bool) -> torch.Tensor:
    """[`prior_input`]'s channels [6 or 12, C, C] for object i's layer view j (unmirrored
    coverage `mask` [1, C, C] and rays [C, C, 3]), from the sampler's cache: the prior depends
    on nothing else, and in numpy it was half a step's sampling (the revolution prior 5 ms a
    crop). float32, 0.79 MB a view with the revolution prior (5.9 GB if every view of the
    training split is drawn). A mirrored sample takes it mirrored (`data.mirror_normals`: the
    priors are mirror-equivariant to 1e-6, `test_layers.py check_prior_cache`)."""
    if getattr(sampler, "no_prior_cache", False):  # `throughput.py … nocache`: as before the cache
        return prior_input(mask[None], rays[None], revolution)[0]
    if not hasattr(sampler, "prior_cache"):
        sampler.prior_cache = {}
    key = (int(i), int(j), bool(revolution))
    if key not in sampler.prior_cache:
        sampler.prior_cache[key] = prior_input(mask[None], rays[None], revolution)[0]
    return sampler.prior_cache[key]
