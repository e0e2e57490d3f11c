//! Union-find over dense indices, for shells, surface components and similar groupings.

/// Disjoint sets over `0..n` with path halving and union by size.
#[derive(Debug, Clone)]
pub struct Dsu {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl Dsu {
    /// `n` singleton sets.
    pub fn new(n: usize) -> Self {
        Dsu {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }

    /// Representative of `x`'s set.
    pub fn find(&mut self, mut x: u32) -> u32 {
        // Path halving: each visited element skips to its grandparent.
        loop {
            let p = self.parent[x as usize];
            if p == x {
                return x;
            }
            let g = self.parent[p as usize];
            if g == p {
                return p;
            }
            self.parent[x as usize] = g;
            x = g;
        }
    }

    /// Representative of `x`'s set, without shortening paths (for shared, read-only use).
    pub fn root(&self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            x = self.parent[x as usize];
        }
        x
    }

    /// Merge the sets of `a` and `b`; returns the new representative.
    pub fn union(&mut self, a: u32, b: u32) -> u32 {
        // Usually both already hang from one root (paths are halved as they are walked).
        let (pa, pb) = (self.parent[a as usize], self.parent[b as usize]);
        if pa == pb {
            return self.find(pa);
        }
        let (mut ra, mut rb) = (self.find(pa), self.find(pb));
        if ra == rb {
            return ra;
        }
        if self.size[ra as usize] < self.size[rb as usize] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb as usize] = ra;
        self.size[ra as usize] += self.size[rb as usize];
        ra
    }

    /// Dense labels `0..k` per element, numbered in order of first appearance (deterministic), and `k`.
    pub fn labels(&mut self) -> (Vec<u32>, usize) {
        let n = self.parent.len();
        let mut label_of_root = vec![u32::MAX; n];
        let mut labels = vec![0; n];
        let mut k = 0u32;
        for i in 0..n as u32 {
            let r = self.find(i) as usize;
            if label_of_root[r] == u32::MAX {
                label_of_root[r] = k;
                k += 1;
            }
            labels[i as usize] = label_of_root[r];
        }
        (labels, k as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unions_and_labels() {
        let mut d = Dsu::new(5);
        d.union(0, 3);
        d.union(4, 3);
        let (l, k) = d.labels();
        assert_eq!(k, 3);
        assert_eq!(l, vec![0, 1, 2, 0, 0]);
    }

    #[test]
    fn long_chains_and_repeated_unions_keep_one_representative() {
        let mut d = Dsu::new(1000);
        for i in (1..1000).rev() {
            d.union(i, i - 1);
            d.union(i - 1, i);
        }
        let r = d.find(999);
        assert!((0..1000).all(|i| d.root(i) == r && d.find(i) == r));
        assert_eq!(d.labels(), (vec![0; 1000], 1));
    }
}
