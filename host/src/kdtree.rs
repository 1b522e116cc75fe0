//! A static k-d tree for exact k-nearest-neighbour queries in a few dimensions (`f32`).
//!
//! Built once (median splits on the dimension of widest spread, buckets of [`LEAF`] points),
//! queried many times. A subtree is searched only if it can hold a point as near as the
//! current `k`-th: the query's squared distance to the subtree's bounding box (stored per
//! node), and before that to its cell, from the offsets to the splitting planes on the way down
//! (Arya & Mount 1993), not only to the last plane. Both bounds are sums of per-dimension
//! squares that are each at most the point's own, added in the same order, so in floating
//! point too they never exceed a point's computed distance: the pruning is exact.
//!
//! Exact: the result is the `k` points of smallest squared Euclidean distance, ties broken by
//! the smaller point index, so queries are deterministic and agree with a brute-force scan
//! (tested in `host/tests/learned.rs`).

/// Largest bucket scanned linearly.
pub const LEAF: usize = 12;

/// A k-d tree over `n` points of dimension `dim`.
#[derive(Clone, Debug)]
pub struct KdTree {
    dim: usize,
    /// Points in tree order, `dim` values each.
    coords: Vec<f32>,
    /// Original index of each point in tree order.
    ids: Vec<u32>,
    /// Split dimension of the node whose median sits at this tree position.
    split: Vec<u8>,
    /// Index of the node whose median sits at this tree position into `boxes` (`u32::MAX`
    /// for points in leaves).
    node: Vec<u32>,
    /// Bounding box of each node's subtree: `dim` lower then `dim` upper corners.
    boxes: Vec<f32>,
}

/// `Σ (p_d − q_d)²` over `N` dimensions, summed in order (as the general loop does).
#[inline(always)]
fn dist2_n<const N: usize>(p: &[f32], q: &[f32]) -> f32 {
    match (<&[f32; N]>::try_from(p), <&[f32; N]>::try_from(q)) {
        (Ok(p), Ok(q)) => {
            let mut acc = 0f32;
            for d in 0..N {
                acc += (p[d] - q[d]) * (p[d] - q[d]);
            }
            acc
        }
        _ => p.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum(),
    }
}

/// One neighbour: squared distance and the point's original index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// Squared Euclidean distance to the query.
    pub dist2: f32,
    /// Index of the point in the input order.
    pub index: u32,
}

/// Why a tree cannot be built.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum KdTreeError {
    /// The values do not form points of the dimension (which must be in `1..=255`).
    #[error("k-d tree: {values} values are not points of dimension {dim}")]
    Shape {
        /// Values given.
        values: usize,
        /// The dimension asked for.
        dim: usize,
    },
    /// More points than a `u32` index holds.
    #[error("k-d tree: {points} points are too many")]
    TooMany {
        /// Points given.
        points: usize,
    },
}

impl KdTree {
    /// Builds the tree over `points` (row-major, `dim` values per point). `dim` must be in
    /// `1..=255` and divide `points.len()`; the point count must fit in `u32`.
    pub fn build(points: &[f32], dim: usize) -> Result<Self, KdTreeError> {
        if dim == 0 || dim > 255 || !points.len().is_multiple_of(dim) {
            return Err(KdTreeError::Shape {
                values: points.len(),
                dim,
            });
        }
        let n = points.len() / dim;
        if n > u32::MAX as usize {
            return Err(KdTreeError::TooMany { points: n });
        }
        let mut ids: Vec<u32> = (0..n as u32).collect();
        let mut split = vec![0u8; n];
        let mut node = vec![u32::MAX; n];
        let mut boxes = Vec::new();
        Self::build_range(points, dim, &mut ids, &mut split, &mut node, &mut boxes, 0);
        let mut coords = Vec::with_capacity(points.len());
        for &i in &ids {
            let i = i as usize;
            coords.extend_from_slice(&points[i * dim..(i + 1) * dim]);
        }
        Ok(Self {
            dim,
            coords,
            ids,
            split,
            node,
            boxes,
        })
    }

    /// Builds the subtree of `ids` (tree positions `off..off + ids.len()`).
    fn build_range(
        points: &[f32],
        dim: usize,
        ids: &mut [u32],
        split: &mut [u8],
        node: &mut [u32],
        boxes: &mut Vec<f32>,
        off: usize,
    ) {
        let n = ids.len();
        if n <= LEAF {
            return;
        }
        // Dimension of widest spread, and the bounding box.
        let mut best = (0usize, -1.0f32);
        let at = boxes.len();
        boxes.resize(at + 2 * dim, 0.0);
        for d in 0..dim {
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for &i in ids.iter() {
                let v = points[i as usize * dim + d];
                lo = lo.min(v);
                hi = hi.max(v);
            }
            boxes[at + d] = lo;
            boxes[at + dim + d] = hi;
            if hi - lo > best.1 {
                best = (d, hi - lo);
            }
        }
        let d = best.0;
        let m = n / 2;
        ids.select_nth_unstable_by(m, |&a, &b| {
            points[a as usize * dim + d]
                .total_cmp(&points[b as usize * dim + d])
                .then(a.cmp(&b))
        });
        split[off + m] = d as u8;
        node[off + m] = (at / (2 * dim)) as u32;
        let (left, right) = ids.split_at_mut(m);
        Self::build_range(points, dim, left, split, node, boxes, off);
        Self::build_range(
            points,
            dim,
            &mut right[1..],
            split,
            node,
            boxes,
            off + m + 1,
        );
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Whether the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Dimension of the points.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The `k` nearest points to `query` (length [`Self::dim`]), nearest first, written into
    /// `out` (cleared first). Fewer than `k` only when the tree holds fewer points.
    pub fn nearest(&self, query: &[f32], k: usize, out: &mut Vec<Neighbour>) {
        out.clear();
        if k == 0 || query.len() != self.dim {
            return;
        }
        let mut off = vec![0f32; self.dim];
        self.search(query, k, 0, self.ids.len(), out, &mut off, 0.0);
    }

    /// `Σ_d max(lo_d − q_d, 0, q_d − hi_d)²` for node `b`'s box, summed in dimension order.
    fn box_dist2(&self, b: usize, q: &[f32]) -> f32 {
        let lo = &self.boxes[2 * self.dim * b..][..self.dim];
        let hi = &self.boxes[2 * self.dim * b + self.dim..][..self.dim];
        let mut acc = 0f32;
        for ((&l, &h), &x) in lo.iter().zip(hi).zip(q) {
            let e = if x < l {
                l - x
            } else if x > h {
                x - h
            } else {
                0.0
            };
            acc += e * e;
        }
        acc
    }

    fn dist2(&self, pos: usize, q: &[f32]) -> f32 {
        let p = &self.coords[pos * self.dim..(pos + 1) * self.dim];
        // The learned forecaster's dimensions, unrolled (the same sum, in the same order).
        match self.dim {
            3 => dist2_n::<3>(p, q),
            5 => dist2_n::<5>(p, q),
            7 => dist2_n::<7>(p, q),
            9 => dist2_n::<9>(p, q),
            11 => dist2_n::<11>(p, q),
            13 => dist2_n::<13>(p, q),
            _ => p.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum(),
        }
    }

    fn offer(&self, pos: usize, q: &[f32], k: usize, out: &mut Vec<Neighbour>) {
        let dist2 = self.dist2(pos, q);
        let cand = Neighbour {
            dist2,
            index: self.ids[pos],
        };
        let worse = |a: &Neighbour, b: &Neighbour| {
            a.dist2
                .total_cmp(&b.dist2)
                .then(a.index.cmp(&b.index))
                .is_gt()
        };
        if out.len() == k {
            match out.last() {
                Some(last) if worse(&cand, last) => return,
                _ => {}
            }
            out.pop();
        }
        let at = out.partition_point(|o| !worse(o, &cand));
        out.insert(at, cand);
    }

    /// Searches tree positions `lo..hi`, whose cell lies `|off[d]|` from the query along each
    /// dimension `d` (0 inside), about `rd = Σ off[d]²` in all (kept incrementally).
    #[allow(clippy::too_many_arguments)]
    fn search(
        &self,
        q: &[f32],
        k: usize,
        lo: usize,
        hi: usize,
        out: &mut Vec<Neighbour>,
        off: &mut [f32],
        rd: f32,
    ) {
        let n = hi - lo;
        if n <= LEAF {
            for pos in lo..hi {
                self.offer(pos, q, k, out);
            }
            return;
        }
        let m = lo + n / 2;
        let d = usize::from(self.split[m]);
        let diff = q[d] - self.coords[m * self.dim + d];
        self.offer(m, q, k, out);
        let (near, far) = if diff < 0.0 {
            ((lo, m), (m + 1, hi))
        } else {
            ((m + 1, hi), (lo, m))
        };
        self.search(q, k, near.0, near.1, out, off, rd);
        let bound = out.last().map_or(f32::INFINITY, |w| w.dist2);
        // The far cell is `|diff|` away along `d`, instead of `off[d]` (`|diff| ≥ |off[d]|`,
        // so the sum only grows on the way down and its rounding error stays below 1e-5 of
        // it). Within that margin of the bound, the sum is taken afresh in dimension order,
        // which never exceeds a point's computed distance.
        let old = off[d];
        off[d] = diff;
        let far_rd = rd - old * old + diff * diff;
        let cell_ok = far_rd <= bound
            || (far_rd <= bound + 1e-5 * far_rd && off.iter().map(|o| o * o).sum::<f32>() <= bound);
        // `<=` keeps equal-distance points on the far side reachable for the index tie-break;
        // a far subtree that passes the plane test is tried against its bounding box too.
        let far_n = far.1 - far.0;
        if out.len() < k
            || (cell_ok
                && (far_n <= LEAF
                    || self.box_dist2(self.node[far.0 + far_n / 2] as usize, q) <= bound))
        {
            self.search(q, k, far.0, far.1, out, off, far_rd);
        }
        off[d] = old;
    }
}
