#!/usr/bin/env python3
"""Lists the cycles of the file-level import graph of src/ (a file imports another when it names
`crate::…` or `super::…` paths that resolve to it; test modules and comments are left out).
Run from the repository root; prints the number of cycles, then each pair on one."""
import re,os,collections
files={}
for root,_,fs in os.walk('src'):
    for f in fs:
        if f.endswith('.rs'):
            p=os.path.join(root,f); parts=p[4:-3].split('/')
            if parts[-1] in ('mod','lib','main'): parts=parts[:-1]
            files['::'.join(parts)]=p
def resolve(path):
    parts=path.split('::')
    for k in range(len(parts),0,-1):
        m='::'.join(parts[:k])
        if m in files: return m
    return None
g=collections.defaultdict(set)
for m,p in files.items():
    src=open(p).read()
    if '#[cfg(test)]' in src: src=src[:src.index('#[cfg(test)]')]
    base=m.split('::')
    # `use crate::a::b::{self, …}` and `use crate::a::b;` make `b::…` a path into crate::a::b
    aliases={}
    for mm in re.finditer(r'use crate((?:::\w+)+)(?:::\{([^}]*)\}|;)',src):
        head=mm.group(1)[2:]
        if mm.group(2) is None or 'self' in [x.strip() for x in mm.group(2).split(',')]:
            aliases[head.split('::')[-1]]=head
        if mm.group(2):
            for x in mm.group(2).split(','):
                x=x.strip()
                if x and x!='self' and resolve(head+'::'+x)==head+'::'+x:
                    aliases[x]=head+'::'+x
    for line in src.split('\n'):
        code=re.sub(r'//.*','',line.strip())
        if not code.startswith('use '):
            for mm in re.finditer(r'(?<![\w:])(\w+)((?:::\w+)+)',code):
                if mm.group(1) in aliases:
                    r=resolve(aliases[mm.group(1)]+mm.group(2))
                    if r and r!=m and not m.startswith(r+'::'): g[m].add(r)
        l=re.sub(r'//.*','',line.strip())
        # expand use crate::a::{b, c}
        for mm in re.finditer(r'crate((?:::\w+)+)(?:::\{([^}]*)\})?',l):
            head=mm.group(1)[2:]
            items=[head]
            if mm.group(2):
                items=[head+'::'+x.strip().split(' ')[0] for x in mm.group(2).split(',') if x.strip() and x.strip()!='self']+[head]
            for it in items:
                r=resolve(it)
                if r and r!=m and not m.startswith(r+'::') : g[m].add(r)
        for mm in re.finditer(r'super((?:::\w+)+)',l):
            parent=base[:-1] if m in files and not files[m].endswith('mod.rs') else base[:-1]
            r=resolve('::'.join(parent+mm.group(1)[2:].split('::')))
            if r and r!=m and not m.startswith(r+'::'): g[m].add(r)
def reach(a,b,seen):
    for n in g.get(a,()):
        if n==b: return True
        if n not in seen:
            seen.add(n)
            if reach(n,b,seen): return True
    return False
cyc=sorted({tuple(sorted((a,b))) for a in g for b in g[a] if reach(b,a,set())})
print(f"{len(cyc)} import cycles between files of src/")
for a,b in cyc:
    d='<->' if (b in g[a] and a in g[b]) else '...'
    print(a,d,b)
