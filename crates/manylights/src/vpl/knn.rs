//! k-nearest-neighbour distances of points (a kd-tree, O(n log n) to build, O(log n + k) per
//! query): VSL radii from the local density of virtual lights.

use super::{VirtualLights, VlKind};
use glam::Vec3;

/// Turns surface lights into VSLs: radius = `scale` × distance to the `k`-th nearest
/// surface light.
pub fn make_vsls(vls: &mut VirtualLights, k: usize, scale: f32) {
    let idx: Vec<usize> = (0..vls.len())
        .filter(|&i| vls.lights[i].kind == VlKind::Surface)
        .collect();
    let pts: Vec<Vec3> = idx.iter().map(|&i| vls.lights[i].position()).collect();
    let r = radii(&pts, k, scale);
    for (&i, r) in idx.iter().zip(r) {
        vls.lights[i].set_vsl_radius(r);
    }
}

/// Static kd-tree over points (indices reordered in place, median split on the widest axis).
pub struct KdTree {
    pts: Vec<Vec3>,
    /// Tree order: node i's point is pts[idx[i]]; children of the range [lo, hi) split at mid.
    idx: Vec<u32>,
    axes: Vec<u8>,
}

impl KdTree {
    pub fn new(pts: Vec<Vec3>) -> KdTree {
        let n = pts.len();
        let mut idx: Vec<u32> = (0..n as u32).collect();
        let mut axes = vec![0u8; n];
        build(&pts, &mut idx, &mut axes, 0, n);
        KdTree { pts, idx, axes }
    }

    /// Distance from `q` to its k-th nearest point (excluding points at distance 0 when
    /// `skip_self`), or the largest distance found when there are fewer.
    pub fn kth_distance(&self, q: Vec3, k: usize, skip_self: bool) -> f32 {
        let mut best: Vec<f32> = Vec::with_capacity(k + 1); // sorted squared distances
        self.search(q, k, skip_self, 0, self.idx.len(), &mut best);
        best.last().map_or(0.0, |d| d.sqrt())
    }

    fn search(
        &self,
        q: Vec3,
        k: usize,
        skip_self: bool,
        lo: usize,
        hi: usize,
        best: &mut Vec<f32>,
    ) {
        if lo >= hi {
            return;
        }
        let mid = (lo + hi) / 2;
        let p = self.pts[self.idx[mid] as usize];
        let d2 = (p - q).length_squared();
        if !(skip_self && d2 == 0.0) && (best.len() < k || d2 < *best.last().unwrap()) {
            let pos = best.partition_point(|&x| x < d2);
            best.insert(pos, d2);
            if best.len() > k {
                best.pop();
            }
        }
        let a = self.axes[mid] as usize;
        let diff = q[a] - p[a];
        let (near, far) = if diff < 0.0 {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.search(q, k, skip_self, near.0, near.1, best);
        if best.len() < k || diff * diff < *best.last().unwrap() {
            self.search(q, k, skip_self, far.0, far.1, best);
        }
    }
}

fn build(pts: &[Vec3], idx: &mut [u32], axes: &mut [u8], lo: usize, hi: usize) {
    if hi - lo <= 1 {
        return;
    }
    let mut mn = Vec3::splat(f32::INFINITY);
    let mut mx = Vec3::splat(f32::NEG_INFINITY);
    for &i in &idx[lo..hi] {
        mn = mn.min(pts[i as usize]);
        mx = mx.max(pts[i as usize]);
    }
    let ext = mx - mn;
    let a = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = (lo + hi) / 2;
    idx[lo..hi].select_nth_unstable_by(mid - lo, |&p, &q| {
        pts[p as usize][a].total_cmp(&pts[q as usize][a])
    });
    axes[mid] = a as u8;
    build(pts, idx, axes, lo, mid);
    build(pts, idx, axes, mid + 1, hi);
}

/// Radius of each point's VSL: `scale` × the distance to its k-th nearest neighbour.
pub fn radii(points: &[Vec3], k: usize, scale: f32) -> Vec<f32> {
    use rayon::prelude::*;
    let tree = KdTree::new(points.to_vec());
    points
        .par_iter()
        .map(|&p| tree.kth_distance(p, k, true) * scale)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Pcg32;

    #[test]
    fn matches_brute_force() {
        let mut rng = Pcg32::new(2, 2);
        let pts: Vec<Vec3> = (0..2000)
            .map(|_| Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32() * 0.1))
            .collect();
        let tree = KdTree::new(pts.clone());
        for q in pts.iter().take(200) {
            let mut d: Vec<f32> = pts
                .iter()
                .map(|p| (*p - *q).length())
                .filter(|&x| x > 0.0)
                .collect();
            d.sort_by(|a, b| a.total_cmp(b));
            let got = tree.kth_distance(*q, 10, true);
            assert!((got - d[9]).abs() < 1e-6, "{got} vs {}", d[9]);
        }
    }
}
