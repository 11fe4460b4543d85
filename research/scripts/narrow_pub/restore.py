"""Reads cargo's JSON messages; makes `pub` again each definition a privacy error points at."""
import json,sys,re,collections
root=sys.argv[1]; fixes=collections.defaultdict(set); codes=collections.Counter(); other=[]
def spans(m,top=True):
    for s in m.get('spans',[]): yield dict(s,is_primary=s.get('is_primary') and top), m.get('message','')
    for c in m.get('children',[]):
        yield from spans(c,False)
for line in open(sys.argv[2]):
    try: j=json.loads(line)
    except: continue
    if j.get('reason')!='compiler-message': continue
    m=j['message']; code=(m.get('code') or {}).get('code')
    lint=code in ('private_interfaces','private_bounds')
    if m['level']!='error' and not lint: continue
    if code in ('E0603','E0624','E0364','E0365','E0616','E0451') or lint:
        codes[code]+=1
        for s,msg in spans(m):
            fn=s['file_name']
            if fn.startswith('src/') or fn.startswith(root+'/src/'):
                if s.get('is_primary') and code in ('E0603','E0624','E0616','E0451'): continue
                fixes[fn.replace(root+'/','')].add(s['line_start'])
    else:
        other.append(m.get('rendered','')[:300])
print(dict(codes)); n=0
for f,lines in fixes.items():
    L=open(f'{root}/{f}').read().split('\n')
    for ln in lines:
        # the definition's line or, for a span on an attribute/doc, the next lines
        for k in range(ln-1,min(ln+15,len(L))):
            if re.match(r'\s*pub\(crate\) ',L[k]):
                L[k]=L[k].replace('pub(crate) ','pub ',1); n+=1; break
            if re.match(r'\s*pub ',L[k]): break
    open(f'{root}/{f}','w').write('\n'.join(L))
print('restored',n,'other errors',len(other))
for o in other[:8]: print(o)
# "type `tnvs::a::b::Name` is private" (no code): the type named in a public signature
import glob,os
names=set()
for line in open(sys.argv[2]):
    try: j=json.loads(line)
    except: continue
    if j.get('reason')!='compiler-message': continue
    mm=re.match(r"type `tnvs::([\w:]+)::(\w+)(?:<.*)?` is private",j['message']['message'])
    if mm: names.add((mm.group(1),mm.group(2)))
k=0
for mod,name in names:
    d=f"{root}/src/"+mod.replace('::','/')
    files=glob.glob(d+'.rs')+glob.glob(d+'/**/*.rs',recursive=True)
    pat=re.compile(r'^(\s*)pub\(crate\) ((?:struct|enum|type|trait) '+name+r'\b)',re.M)
    hit=0
    for g in files:
        t=open(g).read(); t2,c=pat.subn(r'\1pub \2',t)
        if c: open(g,'w').write(t2); hit+=c
    if not hit:
        for g in glob.glob(f"{root}/src/**/*.rs",recursive=True):
            t=open(g).read(); t2,c=pat.subn(r'\1pub \2',t)
            if c: open(g,'w').write(t2); hit+=c
    k+=hit
print('types restored',k,'of',len(names))
