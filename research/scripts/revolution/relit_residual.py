#!/usr/bin/env python3
"""Tried for issue "Glassware exactly" (2026-12-25) and not kept: relit frames corrected by the
photo's residual at the source view (photo - fit, tone-mapped), on the silhouette's 2 px band
or everywhere, added at a share, or as a ratio. The residual belongs to the photo's map: every
variant scores the relit views lower or the same (20.59 dB glassware and tori before; 20.59
at best).

    REV_DUMP_RAW=1 cargo run --release -p tnvs-research --example revolution_report -- \
        --envs assets/envmaps --per-family 3 --dump /tmp/revR
    python3 research/scripts/revolution/relit_residual.py      # pip install numpy pillow scipy
"""
import numpy as np, glob, re, sys
from PIL import Image
from scipy.ndimage import binary_erosion
D=sys.argv[1] if len(sys.argv)>1 else '/tmp/revR'
def im(p): return np.asarray(Image.open(p)).astype(np.float64)[...,:3]/255.0
def mk(p):
    a=np.asarray(Image.open(p)).astype(np.float64)/255.0
    return a if a.ndim==2 else a[...,0]
def psnr(a,b,w):
    se=((a-b)**2).mean(-1); return -10*np.log10(max((se*w).sum()/w.sum(),1e-12))
objs=sorted(set(re.match(r'(\d+_[a-z]+)_',f.split('/')[-1]).group(1) for f in glob.glob(D+'/*_src.png')))
res={}
for o in objs:
    fam=o.split('_')[1]
    if fam in ('li','box'): continue
    for th in ['+3','+6','+9','-3','-6','-9']:
        s=f'{D}/{o}_{th}_'
        src=im(s+'src.png'); fit0=im(s+'fit0.png'); relit=im(s+'relit.png'); rt=im(s+'retruth.png')
        m=mk(s+'mask.png'); rm=mk(s+'remask.png')
        inner=binary_erosion(m>0.5,iterations=2)
        band=((m>0.002)&~inner).astype(float)[...,None]
        resid=src-fit0
        row=[psnr(relit,rt,rm)]
        for g in [0.25,0.5,1.0]:
            row.append(psnr(np.clip(relit+g*resid*band,0,1),rt,rm))
        for g in [0.25,0.5]:
            row.append(psnr(np.clip(relit+g*resid,0,1),rt,rm))
        # multiplicative in display domain
        ratio=np.clip((src+0.02)/(fit0+0.02),0.5,2)
        row.append(psnr(np.clip(relit*ratio,0,1),rt,rm))
        res.setdefault(fam,[]).append(row)
print('family relit band.25 band.5 band1 all.25 all.5 ratio')
allr=[]
for f,v in res.items():
    v=np.array(v); allr.append(v.mean(0)); print(f,' '.join(f'{x:.2f}' for x in v.mean(0)))
print('mean',' '.join(f'{x:.2f}' for x in np.mean(allr,0)))
