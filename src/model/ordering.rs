//! DOF ordering for a narrow band.
//!
//! The structure is a graph: rotor nodes (4 DOF) and pedestals (3 DOF) are
//! vertices; shaft elements and bearings are edges. Sorting nodes along Z
//! interleaves the shafts, which leaves a half-bandwidth of 15 DOF for the
//! reference rig; Cuthill-McKee orderings started from every vertex (keeping
//! the best) bring it to 11, which cuts the work of every Newmark step.

/// Half-bandwidth in DOFs of the vertex order `order`.
pub fn bandwidth(order: &[usize], sizes: &[usize], adjacency: &[Vec<usize>]) -> usize {
    let mut start = vec![0usize; sizes.len()];
    let mut next = 0;
    for &v in order {
        start[v] = next;
        next += sizes[v];
    }
    let mut b = 0;
    for (u, nbrs) in adjacency.iter().enumerate() {
        b = b.max(sizes[u].saturating_sub(1));
        for &v in nbrs {
            let hi = (start[v] + sizes[v]).max(start[u] + sizes[u]) - 1;
            let lo = start[u].min(start[v]);
            b = b.max(hi - lo);
        }
    }
    b
}

/// Cuthill-McKee order from `root`, neighbours by increasing degree, then by
/// `rank`; disconnected parts follow in rank order.
fn cuthill_mckee(root: usize, adjacency: &[Vec<usize>], rank: &[usize]) -> Vec<usize> {
    let n = adjacency.len();
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut by_rank: Vec<usize> = (0..n).collect();
    by_rank.sort_by_key(|&v| rank[v]);
    let mut roots = std::iter::once(root).chain(by_rank);
    while order.len() < n {
        let Some(r) = roots.find(|&v| !seen[v]) else {
            break;
        };
        seen[r] = true;
        let mut head = order.len();
        order.push(r);
        while head < order.len() {
            let u = order[head];
            head += 1;
            let mut nbrs: Vec<usize> = adjacency[u].iter().copied().filter(|&v| !seen[v]).collect();
            nbrs.sort_by_key(|&v| (adjacency[v].len(), rank[v]));
            nbrs.dedup();
            for v in nbrs {
                if !seen[v] {
                    seen[v] = true;
                    order.push(v);
                }
            }
        }
    }
    order
}

/// The vertex order with the smallest half-bandwidth among the `rank` order
/// itself and Cuthill-McKee orders from every vertex (ties keep the earlier
/// candidate, so the result is deterministic).
pub fn narrow_band_order(sizes: &[usize], adjacency: &[Vec<usize>], rank: &[usize]) -> Vec<usize> {
    let n = sizes.len();
    let mut best: Vec<usize> = (0..n).collect();
    best.sort_by_key(|&v| rank[v]);
    let mut best_b = bandwidth(&best, sizes, adjacency);
    let mut roots: Vec<usize> = (0..n).collect();
    roots.sort_by_key(|&v| rank[v]);
    for r in roots {
        let cand = cuthill_mckee(r, adjacency, rank);
        let b = bandwidth(&cand, sizes, adjacency);
        if b < best_b {
            best_b = b;
            best = cand;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn star_of_three_chains_gets_narrow_band() {
        // chains 0-1-2-3 (hub 3), 3-4-5-6 and 3-7-8-9, all 4-DOF vertices
        let edges = [
            (0, 1),
            (1, 2),
            (2, 3),
            (3, 4),
            (4, 5),
            (5, 6),
            (3, 7),
            (7, 8),
            (8, 9),
        ];
        let mut adj = vec![Vec::new(); 10];
        for (a, b) in edges {
            adj[a].push(b);
            adj[b].push(a);
        }
        let sizes = vec![4; 10];
        let rank: Vec<usize> = (0..10).collect();
        let plain = bandwidth(&(0..10).collect::<Vec<_>>(), &sizes, &adj);
        let order = narrow_band_order(&sizes, &adj, &rank);
        let b = bandwidth(&order, &sizes, &adj);
        assert_eq!(plain, 4 * 4 + 3);
        assert_eq!(b, 2 * 4 + 3);
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(sorted, (0..10).collect::<Vec<_>>());
    }
}
