# A strip f32 GeoTIFF with NoData (NaN) holes, for the push-pull fill figures:
# python3 nodata_tiff.py SIZE OUT.tif (a disc of radius SIZE/8 and every 97th sample).
import struct, math, sys, array
W = H = int(sys.argv[1]); out = sys.argv[2]
# f32 heights with NaN holes: a disc of radius W/8 and every 97th sample.
rows = []
hdr = 8
ntags = 11
ifd_size = 2 + ntags*12 + 4
offs_pos = hdr + ifd_size
counts_pos = offs_pos + 4*H
scale_pos = counts_pos + 4*H
data_pos = scale_pos + 24
with open(out, 'wb') as f:
    f.write(b'II*\x00' + struct.pack('<I', hdr))
    tags = [(256,4,1,W),(257,4,1,H),(258,3,1,32),(259,3,1,1),(262,3,1,1),(273,4,H,offs_pos),
            (277,3,1,1),(278,4,1,1),(279,4,H,counts_pos),(339,3,1,3),(33550,12,3,scale_pos)]
    f.write(struct.pack('<H', ntags))
    for t,ty,n,v in tags:
        if ty == 3 and n == 1: f.write(struct.pack('<HHIHH', t, ty, n, v, 0))
        else: f.write(struct.pack('<HHII', t, ty, n, v))
    f.write(struct.pack('<I', 0))
    f.write(b''.join(struct.pack('<I', data_pos + 4*W*z) for z in range(H)))
    f.write(struct.pack('<I', 4*W) * H)
    f.write(struct.pack('<ddd', 2.0, 2.0, 0.0))
    cx = cz = W/2; r2 = (W/8)**2
    for z in range(H):
        a = array.array('f', [0.0]*W)
        for x in range(W):
            if (x-cx)**2 + (z-cz)**2 < r2 or (z*W + x) % 97 == 0:
                a[x] = float('nan')
            else:
                a[x] = 100.0*math.sin(x*0.01) + 50.0*math.cos(z*0.013)
        f.write(a.tobytes())
