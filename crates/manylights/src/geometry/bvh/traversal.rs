//! The front-to-back walk of a CWBVH, shared by closest-hit and any-hit queries.

use super::node::{node_hits, prefetch_children, TriRecord};
use glam::Vec3A;
use obvhs::cwbvh::node::CwBvhNode;

/// Entries of the traversal stack. Each keeps its node's entry distance in the high half
/// (distances are ≥ 0, so their bits order as integers) above the node's index, so that
/// entries sort by distance and a popped node the ray can no longer reach closer than its
/// best hit is skipped without testing it.
pub(super) const STACK_ENTRIES: usize = 128;

/// Walks a CWBVH front to back and calls `leaf(first, count, tmax)` for each leaf the ray
/// meets within `[0, tmax]`: `count` primitives from `first` in the BVH's primitive order.
/// `leaf` may shorten `tmax` (a closest hit) and returns `true` to end the walk (an any-hit
/// query), which `walk` then returns.
///
/// obvhs' own walk (`traverse!`) keeps groups of children on its stack, in the GPU form of
/// Ylitie et al.; this one, in the CPU form of Embree, pushes each inner child hit with its
/// distance, nearest on top, for closest-hit and any-hit queries alike (nearer boxes are
/// likelier to hold an occluder). It made closest-hit rays 1.4× as fast on `bench bvh`'s
/// 1M-triangle mesh and the Cornell box's render 6.4% fewer instructions.
///
/// obvhs' node test clamps the entry distance to 1e-4 world units, which drops boxes a ray
/// leaves within 0.1 mm of its origin — light leaks at the corners where walls meet. This
/// walk starts at t = 0 (ray origins are already pushed off their surfaces).
///
/// With `prefetch`, each node test also starts loading the children hit (inner nodes and
/// leaf triangles), whose cache misses otherwise stall traversal one after another (see
/// [`prefetch_bytes`]).
#[inline(always)]
pub(super) fn walk(
    nodes: &[CwBvhNode],
    o: Vec3A,
    inv_d: Vec3A,
    tmax: &mut f32,
    prefetch: Option<&[TriRecord]>,
    mut leaf: impl FnMut(u32, u32, &mut f32) -> bool,
) -> bool {
    if nodes.is_empty() {
        return false;
    }
    let mut stack = [std::mem::MaybeUninit::<u64>::uninit(); STACK_ENTRIES];
    let mut sp = 0usize;
    let mut idx = 0u32;
    loop {
        let node = &nodes[idx as usize];
        let (hits, tn) = node_hits(node, o, inv_d, *tmax);
        if let Some(tris) = prefetch {
            prefetch_children(node, hits, nodes, tris);
        }
        let imask = node.imask as u32;
        let mut leaves = hits & !imask;
        while leaves != 0 {
            let c = leaves.trailing_zeros();
            leaves &= leaves - 1;
            // a leaf's metadata: its first primitive's offset, and its count in unary
            let meta = node.child_meta[c as usize] as u32;
            let first = node.primitive_base_idx + (meta & 0x1f);
            if leaf(first, (meta >> 5).count_ones(), tmax) {
                return true;
            }
        }
        let inner = hits & imask;
        // an inner child's node follows those of the inner children before it
        let child = |c: u32| node.child_base_idx + (imask & ((1 << c) - 1)).count_ones();
        if inner.is_power_of_two() {
            // one child hit: straight down, past the stack
            let c = inner.trailing_zeros();
            if tn[c as usize] <= *tmax {
                idx = child(c);
                continue;
            }
        } else if inner != 0 {
            let base = sp;
            let mut m = inner;
            while m != 0 {
                let c = m.trailing_zeros();
                m &= m - 1;
                let key = (u64::from(tn[c as usize].to_bits()) << 32) | u64::from(child(c));
                stack[sp].write(key);
                // a BVH too deep for the stack (a pathological one: more than 18 levels
                // of eight-way nodes) loses nodes rather than memory safety
                sp = (sp + 1).min(STACK_ENTRIES - 1);
            }
            // nearest last (on top): an insertion sort of the two to eight pushed
            for i in base + 1..sp {
                // SAFETY: entries below `sp` are written
                let key = unsafe { stack[i].assume_init() };
                let mut j = i;
                while j > base && unsafe { stack[j - 1].assume_init() } < key {
                    stack[j] = stack[j - 1];
                    j -= 1;
                }
                stack[j].write(key);
            }
        }
        loop {
            if sp == 0 {
                return false;
            }
            sp -= 1;
            // SAFETY: entries below the pushed count are written
            let e = unsafe { stack[sp].assume_init() };
            if f32::from_bits((e >> 32) as u32) <= *tmax {
                idx = e as u32;
                break;
            }
        }
    }
}
