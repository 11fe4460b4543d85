"""Turns every `pub` item (fn, struct, enum, trait, type, const, static) under REPO/src into
`pub(crate)`: python3 privatise.py REPO. Step 1 of run.sh."""
import re,os,sys
root=sys.argv[1]
pat=re.compile(r'^(\s*)pub (fn|struct|enum|trait|type|const|static|unsafe fn)\b',re.M)
n=0
for dp,dn,fn in os.walk(os.path.join(root,'src')):
    for f in fn:
        if not f.endswith('.rs'): continue
        p=os.path.join(dp,f); s=open(p).read()
        t,k=pat.subn(r'\1pub(crate) \2',s); n+=k
        if k: open(p,'w').write(t)
print('privatised',n)
