"""Makes `pub` again the items that `pub use` lines re-export, found by name below the
re-exporting module, from the E0364/E0365 errors in cargo's JSON messages:
python3 reexport.py REPO MESSAGES.json. A re-export through a `crate::` path is not found and
is named with `?` (put back by hand)."""
import json,re,os,sys,glob
root=sys.argv[1]; n=0; seen=set()
for l in open(sys.argv[2]):
    try: j=json.loads(l)
    except: continue
    if j.get('reason')!='compiler-message': continue
    m=j['message']; code=(m.get('code') or {}).get('code')
    if code not in ('E0364','E0365'): continue
    name=re.search(r'`(\w+)`',m['message']).group(1)
    s=[s for s in m['spans'] if s['is_primary']][0]; f=s['file_name']
    if (f,name) in seen: continue
    seen.add((f,name))
    d=os.path.dirname(f) if f.endswith('mod.rs') or f.endswith('lib.rs') else f[:-3]
    files=sorted(glob.glob(f'{root}/{d}/**/*.rs',recursive=True))
    pat=re.compile(r'^pub\(crate\) ((?:const |unsafe )?(?:fn|struct|enum|trait|type|const|static|mod) '+name+r'\b)',re.M)
    hit=0
    for g in files:
        t=open(g).read(); t2,k=pat.subn(r'pub \1',t)
        if k: open(g,'w').write(t2); hit+=k
    n+=hit
    if hit!=1: print('?',f,name,hit)
print('restored',n)
