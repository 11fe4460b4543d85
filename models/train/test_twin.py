"""Checks the PyTorch twin of the rendering layer (`models/train/twin.py`) against Rust.

Every case of `tests/golden/cases.json` (the golden frames `tests/render.rs` renders with the
Rust renderer in `MathMode::Exact`) is rendered by the twin and must match to 1e-4 absolute
in linear radiance over all pixels, with the same `M_err` mask; a case rendered with a
slightly wrong IoR must *not* match (the comparison can fail); and `shade` must give finite
gradients with respect to both normal maps on the golden inputs (total internal reflection and
broken-normal pixels included) and at the singular points of the mapping (poles, grazing
incidence, the critical angle).

Run from the repository root: `.venv-train/bin/python models/train/test_twin.py` (exits non-zero
on failure); pytest collects the same `test_*` functions. `TWIN_DEVICE=cuda` renders the golden
cases on a GPU instead of the CPU (same tolerance).
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import OpenEXR
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import twin  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "tests" / "golden"
TOL_ABS = 1e-4
DEVICE = torch.device(os.environ.get("TWIN_DEVICE", "cpu"))


def read_exr(path: Path) -> dict[str, np.ndarray]:
    """Every channel of an EXR as an [H, W] float32 plane, by full name (`N1.X`, `R`, …)."""
    with OpenEXR.File(str(path), separate_channels=True) as f:
        return {k: np.asarray(v.pixels, dtype=np.float32) for k, v in f.channels().items()}


def load_cases() -> list[dict]:
    return json.loads((GOLDEN / "cases.json").read_text())["cases"]


def case_inputs(case: dict) -> dict:
    """The twin's inputs for a golden case, as `tests/render.rs::golden_set_reproduces` builds
    the Rust ones."""
    nm = read_exr(GOLDEN / case["normals"])
    n1 = torch.from_numpy(np.stack([nm["N1.X"], nm["N1.Y"], nm["N1.Z"]]))[None]
    n2 = torch.from_numpy(np.stack([nm["N2.X"], nm["N2.Y"], nm["N2.Z"]]))[None]
    mask = torch.from_numpy(nm["mask.Y"])[None, None]
    env = read_exr(GOLDEN / case["env"])
    tex = torch.from_numpy(np.stack([env["R"], env["G"], env["B"]], axis=-1)).to(DEVICE)
    # The golden map is the procedural sky: finite, non-negative and without pure-blue sun
    # texels, so Rust's sanitising (`EnvMap::build`) leaves it as it is.
    assert torch.isfinite(tex).all() and (tex >= 0).all()
    blue = tex[..., 2]
    assert not ((blue > 16 * blue.mean()) & (blue > 1) & (tex[..., :2].amax(-1) < 0.05 * blue)).any()
    h, w = mask.shape[-2:]
    levels = twin.env_pyramid(tex)
    level = twin.level_for_footprint(levels, twin.pixel_footprint_rad(w, case["fov_deg"]))
    assert level == case["level"], f"{case['name']}: level {level}, the case says {case['level']}"
    assert level == twin.level_for_footprint(tex.shape[1], twin.pixel_footprint_rad(w, case["fov_deg"]))
    return dict(
        n1=n1.to(DEVICE),
        n2=n2.to(DEVICE),
        mask=mask.to(DEVICE),
        dirs_cam=twin.camera_rays(w, h, case["fov_deg"], device=DEVICE),
        to_world=twin.orbit_to_world(case["angle_deg"], device=DEVICE),
        level_tex=levels[level],
        yaw_deg=case["yaw_deg"],
        ior=case["ior"],
        exposure=case["exposure"],
        tir=case["tir"],
    )


def expected_frame(case: dict) -> tuple[torch.Tensor, torch.Tensor]:
    """The golden frame: [1, 3, H, W] linear RGB and [1, 1, H, W] bool `M_err` (`err.Y`)."""
    f = read_exr(GOLDEN / case["expected"])
    rgb = torch.from_numpy(np.stack([f["R"], f["G"], f["B"]]))[None]
    return rgb, torch.from_numpy(f["err.Y"] != 0)[None, None]


def max_abs_error(case: dict, **override) -> tuple[float, bool, int]:
    """(max |twin − golden| over all pixels and channels, M_err equal, M_err pixel count)."""
    inp = {**case_inputs(case), **override}
    with torch.no_grad():
        out = twin.shade(**inp, return_m_err=True)
    want_rgb, want_err = expected_frame(case)
    assert out.rgb.shape == want_rgb.shape and out.rgb.dtype == torch.float32
    err = (out.rgb.cpu() - want_rgb).abs().max().item()
    return err, bool(torch.equal(out.m_err.cpu(), want_err)), int(want_err.sum())


# ---------------------------------------------------------------- golden frames


def test_golden_cases_match_rust():
    cases = load_cases()
    assert len(cases) >= 5
    worst = []
    for case in cases:
        err, err_ok, n_tir = max_abs_error(case)
        print(f"  {case['name']:40s} max abs error {err:.3e}   M_err equal: {err_ok} ({n_tir} TIR pixels)")
        worst.append((case["name"], err, err_ok))
    bad = [(n, e, ok) for n, e, ok in worst if not (e <= TOL_ABS and ok)]
    assert not bad, f"cases over {TOL_ABS:g} or with a different M_err: {bad}"


def test_a_wrong_ior_fails_the_comparison():
    # The negative control: the comparison is sensitive enough to see a 0.1 % IoR change.
    for case in load_cases():
        err, _, _ = max_abs_error(case, ior=case["ior"] * 1.001)
        assert err > TOL_ABS, f"{case['name']}: IoR ×1.001 still within {TOL_ABS:g} ({err:.3e})"


def test_batched_inputs_give_the_per_case_frames():
    # One batch of all bumpy cases, each with its own yaw, IoR, exposure, camera and map
    # (the map stacked per sample) — the form the training loop uses. The TIR mode is one per
    # call, so the batch is split by mode.
    cases = [c for c in load_cases() if c["normals"] == "bumpy_normals.exr"]
    for mode in {c["tir"] for c in cases}:
        group = [c for c in cases if c["tir"] == mode]
        inps = [case_inputs(c) for c in group]
        cat = lambda k: torch.cat([i[k] for i in inps])  # noqa: E731
        per = lambda k: torch.tensor([i[k] for i in inps], dtype=torch.float32, device=DEVICE)  # noqa: E731
        out = twin.shade(
            cat("n1"),
            cat("n2"),
            cat("mask"),
            torch.stack([i["dirs_cam"] for i in inps]),
            torch.stack([i["to_world"] for i in inps]),
            torch.stack([i["level_tex"] for i in inps]),
            yaw_deg=per("yaw_deg"),
            ior=per("ior"),
            exposure=per("exposure"),
            tir=mode,
            return_m_err=True,
        )
        for b, c in enumerate(group):
            want_rgb, want_err = expected_frame(c)
            e = (out.rgb[b : b + 1].cpu() - want_rgb).abs().max().item()
            assert e <= TOL_ABS and torch.equal(out.m_err[b : b + 1].cpu(), want_err), f"{c['name']} in a batch: {e:.3e}"


def test_a_crop_window_renders_the_same_pixels_as_the_full_frame():
    # A dataset crop at one window pixel per frame pixel (x0, y0 whole numbers, scale 1) sees
    # exactly the frame's rays, so it renders exactly the frame's pixels.
    case = next(c for c in load_cases() if c["normals"] == "bumpy_normals.exr")
    inp = case_inputs(case)
    full = twin.shade(**inp)
    assert isinstance(full, torch.Tensor) and full.shape == inp["n1"].shape
    h, w = inp["mask"].shape[-2:]
    x0, y0, cw, ch = 10, 5, 20, 30
    crop = {k: inp[k][..., y0 : y0 + ch, x0 : x0 + cw] for k in ("n1", "n2", "mask")}
    rays = twin.camera_rays(w, h, case["fov_deg"], x0=x0, y0=y0, scale=1.0, out_width=cw, out_height=ch, device=DEVICE)
    assert torch.equal(rays, inp["dirs_cam"][y0 : y0 + ch, x0 : x0 + cw])
    part = twin.shade(**{**inp, **crop, "dirs_cam": rays})
    assert torch.equal(part, full[..., y0 : y0 + ch, x0 : x0 + cw])
    # Frame-sized rays for crop-sized normals are refused with what to pass.
    try:
        twin.shade(**{**inp, **crop})
    except ValueError as e:
        assert "out_width" in str(e)
    else:
        raise AssertionError("mismatched rays and normal maps were accepted")


# ---------------------------------------------------------------- gradients


def test_gradients_are_finite_on_the_golden_inputs():
    for case in load_cases():
        inp = case_inputs(case)
        n1 = inp.pop("n1").clone().requires_grad_(True)
        n2 = inp.pop("n2").clone().requires_grad_(True)
        out = twin.shade(n1, n2, **inp, return_m_err=True)
        # A weighted sum, so every pixel and channel sends a different gradient back.
        w = torch.linspace(0.5, 1.5, out.rgb.numel(), device=out.rgb.device).reshape(out.rgb.shape)
        (out.rgb * w).sum().backward()
        for name, g in (("n1", n1.grad), ("n2", n2.grad)):
            assert g is not None and torch.isfinite(g).all(), f"{case['name']}: non-finite d/d{name}"
        on = (inp["mask"] > 0) & torch.isfinite(inp["mask"])
        assert (n1.grad.abs().sum(1, keepdim=True) > 0)[on].float().mean() > 0.9, f"{case['name']}: N1 gets no gradient"
        tir = out.m_err
        if tir.any():
            # TIR pixels still learn: through F1 and the reflection at N1, and in
            # reflect-inside mode through the internally reflected exit ray at N2 as well.
            assert (n1.grad.abs().sum(1, keepdim=True) > 0)[tir].any(), f"{case['name']}: no gradient at TIR pixels"
            if case["tir"] == "reflect_inside":
                assert (n2.grad.abs().sum(1, keepdim=True) > 0)[tir].any(), f"{case['name']}: no N2 gradient at TIR pixels"
    assert any(max_abs_error(c)[2] > 0 for c in load_cases()), "the golden set has TIR pixels to check"


def test_gradients_are_finite_at_singular_points():
    # Normals built to hit the guards exactly: grazing N1 (cos θ1 = 0), N2 at the critical
    # angle (cos²θt = 0) and beyond it, a reflected ray straight up (acos at the pole,
    # atan2 at the origin), and zero and NaN normals with full coverage.
    h, w = 1, 8
    d = torch.zeros(h, w, 3)
    d[..., 2] = -1.0  # every ray straight ahead, world = camera (θ = 0)
    ior = 1.5
    n1 = torch.zeros(1, 3, h, w)
    n2 = torch.zeros(1, 3, h, w)
    n1[0, :, 0, :] = torch.tensor([0.0, 0.0, 1.0])[:, None]
    n2[0, :, 0, :] = torch.tensor([0.0, 0.0, -1.0])[:, None]
    n1[0, :, 0, 0] = torch.tensor([1.0, 0.0, 0.0])  # grazing
    # Critical angle at N2: t1 = −Z inside, N2 tilted so cos θ2 = √(1 − 1/ior²).
    sc = 1.0 / ior
    n2[0, :, 0, 1] = torch.tensor([sc, 0.0, math.sqrt(1.0 - sc * sc)])
    n2[0, :, 0, 2] = torch.tensor([0.9, 0.0, 0.2])  # beyond: TIR
    # N1 halfway between −d and +Y: the reflection is +Y, a pole of the map.
    n1[0, :, 0, 3] = torch.tensor([0.0, 1.0, 1.0]) / math.sqrt(2.0)
    n1[0, :, 0, 4] = torch.tensor([0.0, -1.0, 1.0]) / math.sqrt(2.0)
    n1[0, :, 0, 5] = 0.0  # zero normal
    n2[0, :, 0, 6] = float("nan")  # NaN normal
    n1.requires_grad_(True)
    n2.requires_grad_(True)
    mask = torch.ones(1, 1, h, w)
    tex = torch.rand(32, 64, 3, generator=torch.Generator().manual_seed(0))
    for mode in ("drop", "reflect-inside"):
        n1.grad = n2.grad = None
        out = twin.shade(n1, n2, mask, d, torch.eye(3), tex, ior=ior, tir=mode, return_m_err=True)
        assert torch.isfinite(out.rgb).all()
        out.rgb.sum().backward()
        assert torch.isfinite(n1.grad).all() and torch.isfinite(n2.grad).all(), mode
        assert out.m_err[0, 0, 0, 2], "the tilted N2 totally reflects"
    # Lookups exactly at the poles and on the seam.
    dirs = torch.tensor([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1e-30, 1.0, 0.0]], requires_grad=True)
    s = twin.env_lookup(tex, dirs, yaw_deg=30.0)
    s.sum().backward()
    assert torch.isfinite(s).all() and torch.isfinite(dirs.grad).all()


def test_guards_give_finite_gradients_at_the_domain_edges():
    # Exactly where the plain functions' derivatives are infinite or 0/0: √0 with a gradient
    # flowing in (the critical angle, not TIR), acos(±1), atan2(0, ±0).
    k = torch.tensor([0.0, -1.0, 1e-30, 1e-12, 0.25], requires_grad=True)
    s = twin._sqrt0(k)
    s.sum().backward()
    assert torch.equal(s.detach(), torch.tensor([0.0, 0.0, 1e-15, 1e-6, 0.5]))
    assert torch.isfinite(k.grad).all() and k.grad[-1] == 1.0
    x = torch.tensor([-1.0, 1.0, 0.5, 1.0 - 2.0**-24], requires_grad=True)
    a = twin._acos(x)
    a.sum().backward()
    assert torch.isfinite(x.grad).all() and x.grad[2] < 0 and x.grad[3] < 0
    assert torch.equal(a.detach(), torch.acos(x.detach().double()).float())
    y = torch.tensor([0.0, 0.0, -0.0, 1.0], requires_grad=True)
    xx = torch.tensor([0.0, -0.0, -0.0, 1.0], requires_grad=True)
    t = twin._atan2(y, xx)
    t.sum().backward()
    assert torch.isfinite(y.grad).all() and torch.isfinite(xx.grad).all()
    # Signed zeros follow libm: atan2(+0, −0) = π, atan2(−0, −0) = −π.
    assert t[0] == 0.0 and abs(t[1] - math.pi) < 1e-6 and abs(t[2] + math.pi) < 1e-6


# ---------------------------------------------------------------- small closed forms


def test_mapping_and_pyramid_follow_the_design():
    # +Z is the middle column, +X at u = 0.25 (docs/design.md "Environment maps"): a map whose texel (x, y) holds
    # (x, y, 1) reads back continuous coordinates, like envmap's `axes_land_where_the_design_says`.
    wt, ht = 64, 32
    ys, xs = torch.meshgrid(torch.arange(ht, dtype=torch.float32), torch.arange(wt, dtype=torch.float32), indexing="ij")
    tex = torch.stack([xs, ys, torch.ones_like(xs)], -1)
    s = twin.env_lookup(tex, torch.tensor([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]))
    assert torch.allclose(s[0, :2], torch.tensor([31.5, 15.5]), atol=1e-3)
    assert abs(s[1, 0].item() - 15.5) < 1e-3
    widths = [l.shape[1] for l in twin.env_pyramid(tex)]
    assert widths == [64, 32, 16, 8], widths
    assert twin.level_for_footprint(64, 0.0026) == 0
    assert twin.level_for_footprint(64, 2 * math.pi / 16) == 2
    assert twin.level_for_footprint(64, 10.0) == 3
    # Odd sizes round up and repeat the edge texel: a 5×3 ramp → 3×2, last column its own.
    ramp = torch.arange(5, dtype=torch.float32).repeat(3, 1)[..., None].expand(3, 5, 3)
    lv = twin.env_pyramid(ramp)
    assert len(lv) == 1, "a map no wider than 8 has no coarser level"
    lv1 = twin._downsample(ramp)
    assert lv1.shape == (2, 3, 3) and torch.equal(lv1[0, :, 0], torch.tensor([0.5, 2.5, 4.0]))
    # Crop windows: x0 = y0 = 0, scale = 1 is the full frame.
    assert torch.equal(twin.camera_rays(96, 72, 50.0), twin.camera_rays(96, 72, 50.0, 0.0, 0.0, 1.0, 96, 72))
    m = twin.orbit_to_world(90.0)
    assert torch.allclose(m @ torch.tensor([0.0, 0.0, -1.0]), torch.tensor([-1.0, 0.0, 0.0]), atol=1e-6)


def main() -> int:
    tests = [(k, v) for k, v in globals().items() if k.startswith("test_") and callable(v)]
    failed = 0
    for name, fn in tests:
        print(name)
        try:
            fn()
        except AssertionError as e:
            failed += 1
            print(f"FAIL {name}: {e}")
        else:
            print(f"ok   {name}")
    print(f"{len(tests) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
