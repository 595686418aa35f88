//! The terrain pass's one mesh: a quarter patch of grid vertices, its triangles, its
//! wireframe lines and its skirt.

/// Flag on a grid vertex's X: a skirt vertex, hanging below the edge vertex at the
/// grid position in the low 16 bits.
pub(super) const SKIRT_FLAG: u32 = 1 << 16;

/// The quarter-patch mesh: `(n+1)²` grid vertices, triangles split along the
/// `(x, z)–(x+1, z+1)` diagonal like the heightfield, the triangle edges as lines, and
/// the skirt: a copy of each edge vertex (flagged [`SKIRT_FLAG`]) and two triangles per
/// edge segment hanging from it, drawn for nodes that can meet T-junctions (see
/// `TerrainRenderer`'s instance build).
/// Returns (vertices, triangles, lines, skirt triangles).
pub(super) fn quarter_patch(n: u32) -> (Vec<[u32; 2]>, Vec<u32>, Vec<u32>, Vec<u32>) {
    let v = |x: u32, z: u32| z * (n + 1) + x;
    let mut verts: Vec<[u32; 2]> = (0..=n).flat_map(|z| (0..=n).map(move |x| [x, z])).collect();
    let mut tris = Vec::with_capacity(6 * (n * n) as usize);
    let mut lines = Vec::new();
    for z in 0..n {
        for x in 0..n {
            let (a, b, c, d) = (v(x, z), v(x + 1, z), v(x, z + 1), v(x + 1, z + 1));
            tris.extend_from_slice(&[a, d, b, a, c, d]);
            lines.extend_from_slice(&[a, b, a, c, a, d]);
        }
    }
    for i in 0..n {
        lines.extend_from_slice(&[v(n, i), v(n, i + 1), v(i, n), v(i + 1, n)]);
    }
    let mut skirt = Vec::with_capacity(4 * 6 * n as usize);
    let edges: [&dyn Fn(u32) -> (u32, u32); 4] =
        [&|i| (i, 0), &|i| (i, n), &|i| (0, i), &|i| (n, i)];
    for e in edges {
        let first = verts.len() as u32;
        for i in 0..=n {
            let (x, z) = e(i);
            verts.push([x | SKIRT_FLAG, z]);
        }
        for i in 0..n {
            let (a, b) = (e(i), e(i + 1));
            let (a, b) = (v(a.0, a.1), v(b.0, b.1));
            let (sa, sb) = (first + i, first + i + 1);
            skirt.extend_from_slice(&[a, b, sb, a, sb, sa]);
        }
    }
    (verts, tris, lines, skirt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quarter_patch_mesh() {
        for n in [1u32, 2, 8, 16] {
            let (v, t, l, sk) = quarter_patch(n);
            let grid = ((n + 1) * (n + 1)) as usize;
            assert_eq!(v.len(), grid + 4 * (n + 1) as usize);
            assert!(v[..grid].iter().all(|g| g[0] & SKIRT_FLAG == 0));
            assert!(v[grid..].iter().all(|g| g[0] & SKIRT_FLAG != 0));
            // Every skirt triangle joins one edge segment to its copy below.
            assert_eq!(sk.len() as u32, 4 * 6 * n);
            for tri in sk.chunks(3) {
                let below = tri.iter().filter(|&&i| i as usize >= grid).count();
                assert!(below == 1 || below == 2, "{tri:?}");
                for &i in tri {
                    let [x, z] = v[i as usize];
                    let x = x & !SKIRT_FLAG;
                    assert!(x == 0 || x == n || z == 0 || z == n, "{tri:?}");
                }
            }
            assert!(sk.iter().all(|&i| (i as usize) < v.len()));
            assert_eq!(t.len() as u32, 6 * n * n);
            // Edges: 3 per quad plus the far borders; each drawn once.
            assert_eq!(l.len() as u32, 2 * (3 * n * n + 2 * n));
            let mut edges: Vec<(u32, u32)> = l
                .chunks(2)
                .map(|e| (e[0].min(e[1]), e[0].max(e[1])))
                .collect();
            edges.sort_unstable();
            let before = edges.len();
            edges.dedup();
            assert_eq!(edges.len(), before, "n = {n}: an edge twice");
            assert!(t.iter().chain(&l).all(|&i| (i as usize) < grid));
        }
    }
}
