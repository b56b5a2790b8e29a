"""Where spacers lift a mat: the top surface over the spacers (the columns above each sphere's disc) against
elsewhere, and how deep the spacers sit (centre height over the local top), from result files.

    python tools/spacer_props.py RESULT.h5 [...]      # one JSON line per file (heights in µm)

docs/filtration.md, "The spacer sign": away from the spacers a 7 + 1 g/m² medium is a 7 g/m² fibre mat.
"""
import h5py, numpy as np, json, sys
out=[]
for path in sys.argv[1:]:
    h=h5py.File(path,'r')
    L=h['domain/size_m'][()]; H=h['surface/height_m'][()]; n=H.shape[0]; cell=L[0]/n
    kind=h['bodies/kind'][()].astype(str); body=h['beads/body'][()]; pos=h['beads/position_m'][()]; rad=h['beads/radius_m'][()]
    sp=np.where(kind!='fiber')[0]
    ix=np.arange(n)*cell+cell/2
    X,Y=np.meshgrid(ix,ix,indexing='ij')
    near=np.zeros_like(H,bool)
    zs=[]; tops=[]
    for b in sp:
        i=np.where(body==b)[0][0]; c=pos[i]; r=rad[i]
        dx=(X-c[0]+L[0]/2)%L[0]-L[0]/2; dy=(Y-c[1]+L[1]/2)%L[1]-L[1]/2
        m=dx**2+dy**2<=(r)**2
        near|=m
        zs.append(c[2]); tops.append(H[m].mean())
    zs=np.array(zs); tops=np.array(tops)
    r={"file":path,"n_spacers":len(sp),"spacer_diameter_um":2e6*rad[np.where(body==sp[0])[0][0]],
       "mean_height_um":1e6*H.mean(),"over_spacers_um":1e6*H[near].mean(),"elsewhere_um":1e6*H[~near].mean(),
       "area_over_spacers":float(near.mean()),"max_height_um":1e6*H.max(),
       "spacer_centre_over_local_top":float(np.mean(zs/tops)), "spacer_centre_um_mean":1e6*zs.mean(),
       "highest_column_over_spacer": bool(np.unravel_index(np.argmax(H),H.shape) in set(zip(*np.where(near))))}
    out.append(r); print(json.dumps({k:(round(v,3) if isinstance(v,float) else v) for k,v in r.items()}))
