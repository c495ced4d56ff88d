//! The BVH's queries against brute force, and its node test's SIMD form against the scalar.

use super::blas::SMALL_BLAS;
use super::node::*;
use super::*;
use crate::math::Transform;
use crate::sampling::Pcg32;
use glam::Vec3A;
use obvhs::ray::Ray as BvhRay;

/// A ray from the cube [-2, 2]³ in a random direction.
fn random_ray(rng: &mut Pcg32) -> (Vec3A, Vec3A) {
    let mut v = || rng.next_f32();
    let o = Vec3A::new(v() * 4.0 - 2.0, v() * 4.0 - 2.0, v() * 4.0 - 2.0);
    let d = Vec3A::new(v() - 0.5, v() - 0.5, v() - 0.5).normalize();
    (o, d)
}

/// Prefetching (on for large BLASes only) changes no query's answer.
#[test]
fn prefetching_traversal_finds_the_same_hits() {
    let m = crate::geometry::shapes::sphere(Vec3::ZERO, 1.0, 64);
    let plain = Blas::build(&[(&m, 0)]);
    assert!(
        !plain.prefetch,
        "a small BLAS traverses without prefetching"
    );
    let fetching = Blas {
        prefetch: true,
        ..plain.clone()
    };
    let mut rng = Pcg32::new(3, 9);
    let (mut hits, mut blocked) = (0, 0);
    for _ in 0..20_000 {
        let (o, d) = random_ray(&mut rng);
        let tmax = rng.next_f32() * 3.0;
        let miss = Hit::none(f32::INFINITY);
        let (mut a, mut b) = (miss, miss);
        let found = plain.intersect(o, d, &mut a, 0);
        assert_eq!(found, fetching.intersect(o, d, &mut b, 0));
        assert_eq!(a, b);
        let occluded = plain.occluded(o, d, tmax);
        assert_eq!(occluded, fetching.occluded(o, d, tmax));
        hits += found as u32;
        blocked += occluded as u32;
    }
    assert!(
        hits > 2000 && blocked > 1000,
        "{hits} hits, {blocked} blocked"
    );
}

#[test]
fn cache_sizes_parse() {
    assert_eq!(cache_size("32768K\n"), Some(32 << 20));
    assert_eq!(cache_size("32M"), Some(32 << 20));
    assert_eq!(cache_size("512"), Some(512));
    assert_eq!(cache_size("12X"), None);
    assert_eq!(cache_size(""), None);
    assert!(prefetch_bytes() >= 1 << 20);
}

/// The SIMD node test agrees with the scalar one on random rays through a real BVH.
#[test]
fn simd_node_test_matches_scalar() {
    let m = crate::geometry::shapes::sphere(Vec3::ZERO, 1.0, 24);
    let b = Blas::build(&[(&m, 0)]);
    let mut rng = Pcg32::new(7, 7);
    let mut checked = 0;
    for _ in 0..20_000 {
        let (o, d) = random_ray(&mut rng);
        let r = BvhRay::new(o, d, 0.0, rng.next_f32() * 5.0);
        for node in b.nodes.iter() {
            let (h, near) = node_hits(node, o, r.inv_direction, r.tmax);
            let (hs, near_s) = node_hits_scalar(node, o, r.inv_direction, r.tmax);
            assert_eq!(h, hs);
            for c in 0..8 {
                if h & (1 << c) != 0 {
                    assert!((near[c] - near_s[c]).abs() <= 1e-5 * near_s[c].abs().max(1.0));
                }
            }
            checked += 1;
        }
    }
    assert!(checked > 20_000);
}

/// The walk finds what testing every triangle finds: the same closest hit (distance
/// and, but for ties, triangle) and the same occlusion answer, on a mesh deep enough
/// for several levels, through a TLAS of transformed instances as well.
#[test]
fn walk_agrees_with_brute_force() {
    let m = crate::geometry::shapes::sphere(Vec3::new(0.3, -0.2, 0.1), 1.0, 48);
    let blas = Blas::build(&[(&m, 0)]);
    assert!(blas.node_count() > 9, "{} nodes", blas.node_count());
    assert!(blas.blocks.is_empty());
    queries_agree_with_brute_force(blas, 0.0);
}

/// A BLAS small enough to be tested whole, in blocks of eight ([`super::super::tri8`]),
/// answers as the brute-force loop does: the same triangles, distances and barycentrics
/// within rounding (its test divides once, at the end).
#[test]
fn blocks_agree_with_brute_force() {
    // 56 triangles (seven blocks); a degenerate one (a point) and a duplicate, whose
    // ties the blocks must break as well as the loop does
    let mut m = crate::geometry::shapes::sphere(Vec3::new(0.3, -0.2, 0.1), 1.0, 4);
    let n = m.positions.len() as u32;
    m.positions.push(Vec3::ZERO);
    m.indices.push([n, n, n]);
    m.indices.push(m.indices[5]);
    let blas = Blas::build(&[(&m, 0)]);
    assert_eq!(blas.blocks.is_empty(), !super::super::tri8::AVAILABLE);
    assert!(
        blas.triangle_count() <= SMALL_BLAS,
        "{}",
        blas.triangle_count()
    );
    queries_agree_with_brute_force(blas, 1e-5);
}

/// Closest hits and occlusion against testing every triangle with [`intersect_tri`], on
/// `blas` and on a TLAS of two instances of it; distances and barycentrics agree to
/// within `tol` relative (0: bit for bit).
fn queries_agree_with_brute_force(blas: Blas, tol: f32) {
    let near = |a: f32, b: f32| (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0);
    let brute = |o: Vec3A, d: Vec3A, tmax: f32| {
        let mut best: Option<(f32, usize)> = None;
        for (i, tri) in blas.tris.iter().enumerate() {
            if let Some((t, _, _)) = intersect_tri(tri, o, d, best.map_or(tmax, |b| b.0)) {
                best = Some((t, i));
            }
        }
        best
    };
    let shift = Transform::translate(Vec3::new(2.5, 0.0, 0.0));
    let accel = Accel::new(
        vec![blas.clone()],
        vec![
            InstanceRecord {
                blas: 0,
                to_world: Transform::IDENTITY,
                identity: true,
            },
            InstanceRecord {
                blas: 0,
                to_world: shift,
                identity: false,
            },
        ],
    );
    let mut rng = Pcg32::new(11, 5);
    let (mut hits, mut blocked) = (0, 0);
    for _ in 0..20_000 {
        let (o, d) = random_ray(&mut rng);
        let tmax = rng.next_f32() * 4.0;
        let mut h = Hit::none(tmax);
        let found = blas.intersect(o, d, &mut h, 0);
        let want = brute(o, d, tmax);
        assert_eq!(found, want.is_some());
        if let Some((t, i)) = want {
            assert!(near(h.t, t), "{} vs {t}", h.t);
            let (_, u, v) = intersect_tri(&blas.tris[h.prim as usize], o, d, f32::INFINITY)
                .expect("the triangle hit");
            assert!(near(h.b.x, u) && near(h.b.y, v), "{} vs {u}, {v}", h.b);
            assert!(h.prim == i as u32 || blas.tris[h.prim as usize].ng != blas.tris[i].ng);
            hits += 1;
        }
        assert_eq!(blas.occluded(o, d, tmax), want.is_some());
        blocked += want.is_some() as u32;
        // the TLAS: the nearer of the two instances' answers
        let there = brute(o - Vec3A::new(2.5, 0.0, 0.0), d, tmax);
        let ray = Ray::new(o.into(), d.into(), tmax);
        let nearest = match (want, there) {
            (Some(a), Some(b)) => Some(a.0.min(b.0)),
            (a, b) => a.or(b).map(|x| x.0),
        };
        let got = accel.intersect(&ray);
        assert_eq!(got.is_some(), nearest.is_some());
        if let (Some(h), Some(t)) = (got, nearest) {
            assert!(near(h.t, t), "{} vs {t}", h.t);
        }
        assert_eq!(accel.occluded(&ray), nearest.is_some());
    }
    assert!(
        hits > 2000 && blocked > 2000,
        "{hits} hits, {blocked} blocked"
    );
}
