#!/usr/bin/env python3
"""Tried for issue "Glassware exactly" (2026-12-25) and not kept: the fit's frames warped by the
flow between the fit and the photo at the source view. Each glass pixel's integer displacement
(within +-R px, a (2P+1)^2 patch, a penalty LAM per squared pixel) that best matches the fit's
source view to the photo is applied to every frame, in the photo's map and relit. Printed, per
family at |theta| >= 3 deg (masked PSNR, tone-mapped): the fit's frame and warped, relit and
warped, the corrected clip, and the fit's source view against the photo, warped or not. The
warp fits the photo's own map (the raw frame 19.57 to 20.82 dB, the mean of every family) and
does not carry to another map (relit 19.00 to 18.35 dB; 19.02 at best with a penalty): what
it matches is colour, not geometry.

    REV_DUMP_RAW=1 cargo run --release -p tnvs-research --example revolution_report -- \
        --envs assets/envmaps --per-family 3 --dump /tmp/revR
    python3 research/scripts/revolution/flow_warp.py [R P LAM]    # 2 2 0; 1 3 0.5; 2 4 0.5; 1 2 2
"""
import numpy as np, glob, sys, re
from PIL import Image
D=sys.argv[4] if len(sys.argv)>4 else '/tmp/revR'
R=int(sys.argv[1]) if len(sys.argv)>1 else 2
P=int(sys.argv[2]) if len(sys.argv)>2 else 2
lam=float(sys.argv[3]) if len(sys.argv)>3 else 0.0
def im(p): return np.asarray(Image.open(p)).astype(np.float64)[...,:3]/255.0
def mk(p): 
    a=np.asarray(Image.open(p)).astype(np.float64)/255.0
    return a if a.ndim==2 else a[...,0]
def psnr(a,b,w):
    se=((a-b)**2).mean(-1); return -10*np.log10(max((se*w).sum()/w.sum(),1e-12))
def boxsum(x,r):
    # sum over (2r+1)^2 window, x HxW
    c=np.cumsum(np.cumsum(np.pad(x,((r+1,r),(r+1,r))),0),1)
    return c[2*r+1:,2*r+1:]-c[:-2*r-1,2*r+1:]-c[2*r+1:,:-2*r-1]+c[:-2*r-1,:-2*r-1]
def shift(x,dy,dx):
    return np.roll(np.roll(x,-dy,0),-dx,1)
def flow(src,fit,m):
    H,W=m.shape
    best=np.full((H,W),np.inf); fy=np.zeros((H,W),int); fx=np.zeros((H,W),int)
    costs={}
    for dy in range(-R,R+1):
        for dx in range(-R,R+1):
            f=shift(fit,dy,dx); mm=shift(m,dy,dx)
            e=((src-f)**2).sum(-1)*np.minimum(m,mm) + (1-np.minimum(m,mm))*1.0
            c=boxsum(e,P)+lam*(dy*dy+dx*dx)
            costs[(dy,dx)]=c
            b=c<best; best[b]=c[b]; fy[b]=dy; fx[b]=dx
    return fy,fx,costs[(0,0)],best
def warp(x,fy,fx):
    H,W=fy.shape; jj,ii=np.mgrid[0:H,0:W]
    return x[np.clip(jj+fy,0,H-1),np.clip(ii+fx,0,W-1)]
objs=sorted(set(re.match(r'(\d+_[a-z]+)_',f.split('/')[-1]).group(1) for f in glob.glob(D+'/*_src.png')))
res={}
for o in objs:
    fam=o.split('_')[1]
    for th in ['+3','+6','+9','-3','-6','-9']:
        s=f'{D}/{o}_{th}_'
        try: src=im(s+'src.png')
        except FileNotFoundError: continue
        fit0=im(s+'fit0.png'); raw=im(s+'raw.png'); relit=im(s+'relit.png'); rt=im(s+'retruth.png'); tr=im(s+'truth.png'); rev=im(s+'rev.png')
        m=mk(s+'mask.png'); rm=mk(s+'remask.png')
        g=(m>0.99).astype(float)
        fy,fx,c0,cb=flow(src,fit0,g)
        keep=(g>0)
        fy=fy*keep; fx=fx*keep
        r=res.setdefault(fam,[])
        r.append([psnr(raw,tr,m),psnr(warp(raw,fy,fx),tr,m),psnr(relit,rt,rm),psnr(warp(relit,fy,fx),rt,rm),psnr(rev,tr,m),psnr(fit0,src,m),psnr(warp(fit0,fy,fx),src,m)])
print('family raw rawwarp relit relitwarp rev fit0 fit0warp')
allr=[]
for f,v in res.items():
    v=np.array(v); allr.append(v.mean(0)); print(f, ' '.join(f'{x:.2f}' for x in v.mean(0)))
print('mean', ' '.join(f'{x:.2f}' for x in np.mean(allr,0)))
