//! A BVH over triangles: an uncompressed eight-wide tree for CPU traversal with leaves of up to
//! eight triangles tested four at a time, collapsed once from the binary tree that `obvhs` builds
//! with PLOC (Meister and Bittner 2018) plus reinsertion.
//!
//! # Build
//! `obvhs` builds a binary tree with one triangle per leaf. It is collapsed into the eight-wide
//! tree by the dynamic programme of Ylitie, Karras and Laine ("Efficient Incoherent Ray
//! Traversal on GPUs Through Compressed Wide BVHs", HPG 2017, section 4.2; `obvhs` uses it for its
//! compressed BVH8): for every binary node and every `i` in 1..8, the surface-area cost of turning
//! its subtree into at most `i` subtrees, each an inner node or a leaf, then the cheapest choice
//! from the root down. The costs are this traversal's (`NODE_COST` per eight-wide node test,
//! `BLOCK_COST` per four-triangle block test, both per unit of box area), so leaves hold up to
//! `MAX_LEAF` triangles where that is cheaper than more nodes; `obvhs`'s own compressed-BVH
//! converter caps leaves at three triangles, the limit of its node format. Each node's inner
//! children are stored next to each other. The build runs on one thread so that the tree (and
//! with it the choice between exactly tied hits) is the same on every machine and thread count.
//!
//! # Layout
//! Each node is a `WideNode`: the eight children's boxes as plain `f32` arrays, structure of
//! arrays (`lo_x[8]`, `hi_x[8]`, `lo_y[8]`, ...), and one `u32` per child naming an inner node or
//! a leaf (its first block and block count). This is the node format of Embree's BVH8 and of
//! Wald, Benthin and Boulos, "Getting Rid of Packets" (RT 2008): a ray is tested against all
//! eight boxes with one vector load per plane array, one subtract and one multiply per array,
//! three min/max per side and one compare, with nothing to decode. 224 bytes per node; with
//! the blocks (62% of their lanes used on the statue: leaves of 2.5 triangles on average) and the
//! lane index table about 100 bytes per triangle (the compressed-leaf layout this replaces took
//! about 90).
//!
//! The boxes are the exact boxes of their triangles, grown by a margin of about 2^-19 of the
//! mesh's largest coordinate (see `box_margin`), so that rounding in the box and triangle tests
//! can never make a box reject a ray the triangle test would accept. The box test computes
//! `(plane - origin) * (1 / direction)` (subtract, then multiply: the same bits on the AVX2 and
//! the portable path) and scales the far distance by `1 + 2 gamma_3`, after Ize, "Robust BVH Ray
//! Traversal" (JCGT 2013), so it is conservative for any ray origin, however far.
//!
//! A leaf is one or two `TriBlock`s of four triangles in structure-of-arrays form (first corner,
//! the two edges and the unnormalised normal of `obvhs`'s Moller-Trumbore test, 192 bytes), so one
//! SSE-width test covers four triangles: the same IEEE operations per lane as `obvhs`'s scalar
//! `Triangle::intersect` (no fused multiply-adds), so the same bits, and one division for four
//! triangles instead of one each. Unused lanes of a leaf's last block hold NaN corners, which
//! every comparison of the test rejects. Hits map back to the caller's triangle indices through
//! a per-lane index table.
//!
//! # Traversal
//! [`TriangleBvh::intersect`] (closest hit in `(0, t_max]`) visits the nearest child a ray
//! enters next and pushes the others with their entry distances; popped entries whose entry
//! distance lies beyond the closest hit so far are dropped (as in Embree's traversal; sorting
//! all pushed children by distance cost more instructions than it saved).
//! [`TriangleBvh::is_occluded`] stops at the first hit and does not order;
//! [`TriangleBvh::occluded_batch`] runs it over many rays in one call (the texture bake's rays
//! come in batches). None allocates (a tree over 36 levels deep, far deeper than any mesh here
//! gives, would get its traversal stack from the heap). There is no box test before the
//! traversal: the root's node test is as cheap. Each query has a copy compiled for AVX2 chosen
//! at run time (the workspace builds for baseline x86-64); the portable copy runs the same
//! arithmetic lane by lane and so returns the same hits.
//!
//! Counted with callgrind on the texture-space bake's occlusion rays on the statue (128x128
//! texels, 64 rays each), per ray: 6.3 node tests and 2.05 block tests (the three-triangle
//! leaves of `obvhs`'s compressed tree, which this collapse replaces, took 6.7 node tests and
//! 3.6 scalar triangle tests), 566 instructions per ray in [`TriangleBvh::occluded_batch`]
//! against 579 per ray before. The block test is the longer one in instructions, but without
//! a data-dependent branch per triangle the same rays run about 15% faster per CPU-second; in
//! the render profile the closest-hit queries take 6% more instructions and the render is no
//! slower. Neither the leaf size (four or eight lanes per block, leaves of up to 4, 8 or 16
//! triangles), nor `BLOCK_COST` between 0.7 and 3, nor a wider PLOC search changed the
//! instructions per bake ray by more than 1%.

use std::mem::MaybeUninit;

use glam::{Vec3, Vec3A};
use obvhs::{
    aabb::Aabb,
    bvh2::{node::Bvh2Node, reinsertion::ReinsertionOptimizer},
    ploc::{PlocBuilder, PlocSearchDistance, SortPrecision},
    triangle::Triangle,
};

use super::ray::Ray;

/// The closest triangle hit: which input triangle, at which ray parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleHit {
    /// Index of the triangle in the slice given to [`TriangleBvh::build`].
    pub triangle: u32,
    /// Ray parameter of the hit.
    pub t: f32,
}

/// Triangles in an uncompressed eight-wide BVH (see the module documentation).
#[derive(Clone, Debug)]
pub struct TriangleBvh {
    /// Node 0 is the root (when there are triangles).
    nodes: Vec<WideNode>,
    /// Triangles in leaf order, four to a block.
    blocks: Vec<TriBlock>,
    /// For each lane of each block (`4 * block + lane`), the triangle's index in the input
    /// (`u32::MAX` for unused lanes).
    input_index: Vec<u32>,
    /// Stack entries a traversal can need at most (7 per level below the root, plus one).
    stack_need: usize,
    /// Number of triangles.
    triangles: usize,
}

/// One node: eight child boxes as plane arrays and eight child references.
///
/// `planes[2 * axis]` holds the children's minimum coordinates along `axis`,
/// `planes[2 * axis + 1]` the maxima. An empty slot has the box `[+inf, -inf]`, which no ray
/// enters.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct WideNode {
    planes: [[f32; 8]; 6],
    /// [`LEAF`] clear: index of an inner node. Set: a leaf, with its first block in bits 2..31
    /// and its block count minus one in bits 0..2. Unused for empty slots.
    child: [u32; 8],
}

/// Marks a child reference as a leaf.
const LEAF: u32 = 1 << 31;

/// Triangles per block (one SSE vector per quantity).
const LANES: usize = 4;

/// Most triangles in one leaf (two blocks).
const MAX_LEAF: usize = 8;

/// Cost of testing one eight-wide node, per unit of its box's area (the unit of the collapse's
/// cost model).
const NODE_COST: f32 = 1.0;

/// Cost of testing one block of four triangles, per unit of its leaf's box area, relative to
/// [`NODE_COST`] (from callgrind counts of the two tests: about 55 and 40 instructions).
const BLOCK_COST: f32 = 1.35;

/// Four triangles as `obvhs`'s Moller-Trumbore test uses them, one array per quantity and lane:
/// `v[0..3]` the first corner `v0` (x, y, z), `v[3..6]` `e1 = v0 - v1`, `v[6..9]`
/// `e2 = v2 - v0`, `v[9..12]` `n = e1 x e2`. Unused lanes hold NaN.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct TriBlock {
    v: [[f32; LANES]; 12],
}

impl TriBlock {
    /// A block of unused lanes.
    const EMPTY: TriBlock = TriBlock {
        v: [[f32::NAN; LANES]; 12],
    };

    /// Puts `t` in `lane`, with the edges and normal `obvhs` derives from it (the same
    /// operations as its `Triangle::intersect`, so the same bits).
    fn set(&mut self, lane: usize, t: &Triangle) {
        let e1 = t.v0 - t.v1;
        let e2 = t.v2 - t.v0;
        let n = e1.cross(e2);
        for (k, q) in [t.v0, e1, e2, n].iter().enumerate() {
            for axis in 0..3 {
                self.v[3 * k + axis][lane] = q[axis];
            }
        }
    }
}

/// `1 + 2 gamma_3` rounded up, with `gamma_n = n eps / (1 - n eps)` and `eps = 2^-24` (Ize 2013;
/// Pharr, Jakob and Humphreys, PBRT 3rd ed., section 3.9): a slab distance `(p - o) / d`
/// computed as a subtraction and a multiplication by a rounded reciprocal is within a relative
/// `gamma_3` of the exact one, so scaling the far distance by this makes the box test
/// conservative.
const FAR_SCALE: f32 = 1.000_000_4;

/// Smallest direction component magnitude whose reciprocal is used as is: smaller ones (zero
/// included) are replaced by this, keeping every reciprocal finite so no slab distance is
/// `0 * inf = NaN`. A component this small puts the slab planes, at least the box margin away,
/// at distances beyond `1e30 * margin`, so the replacement changes no decision.
const MIN_DIRECTION: f32 = 1e-30;

/// A ray prepared for traversal.
#[derive(Clone, Copy, Debug)]
struct TraceRay {
    origin: Vec3A,
    direction: Vec3A,
    /// Per axis `-1 / direction` (from the clamped direction, see [`MIN_DIRECTION`]): the box
    /// test computes `(origin - plane) * neg_inv`, which is bit for bit
    /// `(plane - origin) * (1 / direction)` (IEEE subtraction and multiplication are exact under
    /// negation) and lets the plane load fold into the subtraction.
    neg_inv: [f32; 3],
    /// Per axis, the index into [`WideNode::planes`] of the near planes (the minima for a
    /// positive direction); the far planes are at `near ^ 1`. Always below 6: the node tests
    /// index with it unchecked.
    near: [usize; 3],
    /// Hits beyond this are not wanted; shrinks to the closest hit found so far.
    tmax: f32,
    /// `min(tmax, f32::MAX)`: an occlusion test's bound, which also rejects the infinite
    /// distance of a miss for unbounded rays.
    any_bound: f32,
}

impl TraceRay {
    #[inline(always)]
    fn new(ray: &Ray, tmax: f32) -> Self {
        // All three axes at once (one division): the same IEEE operations per lane as scalar
        // code. Negative zero counts as positive, like zero.
        let d = Vec3A::from(ray.direction);
        let min = Vec3A::splat(MIN_DIRECTION);
        let clamped = Vec3A::select(d.abs().cmplt(min), min, d);
        let negative = clamped.cmplt(Vec3A::ZERO).bitmask() as usize;
        TraceRay {
            origin: Vec3A::from(ray.origin),
            direction: d,
            neg_inv: (-(Vec3A::ONE / clamped)).to_array(),
            near: [negative & 1, 2 + ((negative >> 1) & 1), 4 + (negative >> 2)],
            tmax,
            any_bound: tmax.min(f32::MAX),
        }
    }
}

/// The margin by which every child box is grown: about 2^-19 of the largest coordinate magnitude
/// of the mesh (16 to 32 f32 ulps there), far above the rounding of the triangle test near
/// edges and corners and far below any box size that matters for speed.
fn box_margin(tris: &[Triangle]) -> f32 {
    let m = tris.iter().fold(0.0f32, |m, t| {
        m.max(t.v0.abs().max_element())
            .max(t.v1.abs().max_element())
            .max(t.v2.abs().max_element())
    });
    m * (1.0 / 524_288.0) + f32::MIN_POSITIVE
}

/// A stack entry: a child reference and its entry distance (closest-hit traversal only).
type Entry = (u32, f32);

/// Stack entries kept on the machine stack; deeper trees (none of the meshes this crate meets)
/// get a heap stack per query.
const STACK_SIZE: usize = 256;

impl TriangleBvh {
    /// Builds the BVH over `triangles` (corner positions). Degenerate triangles are allowed
    /// (they are never hit); the corners must be finite (meshes are validated on load).
    #[must_use]
    pub fn build(triangles: &[[Vec3; 3]]) -> Self {
        let input: Vec<Triangle> = triangles
            .iter()
            .map(|[a, b, c]| Triangle {
                v0: Vec3A::from(*a),
                v1: Vec3A::from(*b),
                v2: Vec3A::from(*c),
            })
            .collect();
        if input.is_empty() {
            return TriangleBvh {
                nodes: Vec::new(),
                blocks: Vec::new(),
                input_index: Vec::new(),
                stack_need: 1,
                triangles: 0,
            };
        }
        // The parameters of `obvhs`'s `medium_build` preset (without its debug-build
        // validation pass, which costs more than the build itself).
        let indices: Vec<u32> = (0..input.len() as u32).collect();
        let mut bvh2 = PlocBuilder::with_capacity(input.len()).build(
            PlocSearchDistance::Medium,
            &input,
            indices,
            SortPrecision::U64,
            3,
        );
        ReinsertionOptimizer::default().run(&mut bvh2, 0.05, None);
        let plan = Collapse::plan(&bvh2.nodes);
        let mut out = Output {
            bvh2: &bvh2.nodes,
            bvh2_prims: &bvh2.primitive_indices,
            plan: &plan,
            tris: &input,
            margin: box_margin(&input),
            nodes: Vec::new(),
            blocks: Vec::new(),
            input_index: Vec::new(),
            leaf: Vec::with_capacity(MAX_LEAF),
        };
        let depth = out.root();
        // The block count is not known ahead: give back what the growing vectors reserved.
        out.nodes.shrink_to_fit();
        out.blocks.shrink_to_fit();
        out.input_index.shrink_to_fit();
        TriangleBvh {
            nodes: out.nodes,
            blocks: out.blocks,
            input_index: out.input_index,
            stack_need: 7 * depth + 1,
            triangles: input.len(),
        }
    }

    /// Number of triangles.
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.triangles
    }

    /// Whether there are no triangles.
    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }

    /// Bytes of memory the tree holds (nodes, triangle blocks, index map), for the scale
    /// benchmark.
    #[must_use]
    pub fn memory_bytes(&self) -> usize {
        self.nodes.capacity() * std::mem::size_of::<WideNode>()
            + self.blocks.capacity() * std::mem::size_of::<TriBlock>()
            + self.input_index.capacity() * 4
    }

    /// The closest hit with `0 < t <= t_max`, if any.
    #[inline]
    #[must_use]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<TriangleHit> {
        if self.nodes.is_empty() {
            return None;
        }
        let ray = TraceRay::new(ray, t_max);
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                return unsafe { self.intersect_avx2(ray) };
            }
        }
        self.intersect_portable(ray)
    }

    /// Whether any triangle is hit with `0 < t <= t_max`.
    #[inline]
    #[must_use]
    pub fn is_occluded(&self, ray: &Ray, t_max: f32) -> bool {
        if self.nodes.is_empty() {
            return false;
        }
        let ray = TraceRay::new(ray, t_max);
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                return unsafe { self.is_occluded_avx2(ray) };
            }
        }
        self.is_occluded_portable(ray)
    }

    /// [`TriangleBvh::is_occluded`] for each of `rays` up to `t_max`, skipping the rays whose
    /// `occluded` entry is already `true` and setting it for those that are occluded
    /// (`occluded` has one entry per ray). The same answers as one call per ray, with the
    /// per-call work (feature check, stack set-up) done once.
    ///
    /// # Panics
    /// If `occluded` and `rays` differ in length.
    pub fn occluded_batch(&self, rays: &[Ray], t_max: f32, occluded: &mut [bool]) {
        assert_eq!(rays.len(), occluded.len(), "one flag per ray");
        if self.nodes.is_empty() {
            return;
        }
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                return unsafe { self.occluded_batch_avx2(rays, t_max, occluded) };
            }
        }
        self.occluded_batch_with(rays, t_max, occluded, &Portable);
    }

    /// Closest hit with the portable kernels.
    fn intersect_portable(&self, ray: TraceRay) -> Option<TriangleHit> {
        self.closest_with(ray, &Portable)
    }

    /// Any hit with the portable kernels.
    fn is_occluded_portable(&self, ray: TraceRay) -> bool {
        self.any_with(ray, &Portable)
    }

    /// Closest hit compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,sse4.1,sse4.2,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn intersect_avx2(&self, ray: TraceRay) -> Option<TriangleHit> {
        // This function only runs on CPUs with AVX2.
        self.closest_with(ray, &Avx2)
    }

    /// Any hit compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,sse4.1,sse4.2,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn is_occluded_avx2(&self, ray: TraceRay) -> bool {
        // This function only runs on CPUs with AVX2.
        self.any_with(ray, &Avx2)
    }

    /// A batch of any-hit queries compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,sse4.1,sse4.2,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn occluded_batch_avx2(&self, rays: &[Ray], t_max: f32, occluded: &mut [bool]) {
        // This function only runs on CPUs with AVX2.
        self.occluded_batch_with(rays, t_max, occluded, &Avx2);
    }

    /// Closest-hit traversal with the kernels `k`.
    #[inline(always)]
    fn closest_with(&self, mut ray: TraceRay, k: &impl Kernels) -> Option<TriangleHit> {
        let mut query = Closest {
            blocks: &self.blocks,
            best: u32::MAX,
            best_t: f32::INFINITY,
        };
        // (`Vec::new` does not allocate.)
        let (mut local, mut heap) = ([MaybeUninit::uninit(); STACK_SIZE], Vec::new());
        let stack = self.stack(&mut local, &mut heap);
        traverse::<true>(&self.nodes, &mut ray, stack, k, &mut query);
        (query.best != u32::MAX).then(|| TriangleHit {
            triangle: self.input_index[query.best as usize],
            t: query.best_t,
        })
    }

    /// Any-hit traversal with the kernels `k`.
    #[inline(always)]
    fn any_with(&self, mut ray: TraceRay, k: &impl Kernels) -> bool {
        let mut query = Any {
            blocks: &self.blocks,
            occluded: false,
        };
        // (`Vec::new` does not allocate.)
        let (mut local, mut heap) = ([MaybeUninit::uninit(); STACK_SIZE], Vec::new());
        let stack = self.stack(&mut local, &mut heap);
        traverse::<false>(&self.nodes, &mut ray, stack, k, &mut query);
        query.occluded
    }

    /// Any-hit traversals of a batch of rays with the kernels `k`, sharing one stack.
    #[inline(always)]
    fn occluded_batch_with(
        &self,
        rays: &[Ray],
        t_max: f32,
        occluded: &mut [bool],
        k: &impl Kernels,
    ) {
        let (mut local, mut heap) = ([MaybeUninit::uninit(); STACK_SIZE], Vec::new());
        let stack = self.stack(&mut local, &mut heap);
        for (ray, flag) in rays.iter().zip(occluded.iter_mut()) {
            if *flag {
                continue;
            }
            let mut query = Any {
                blocks: &self.blocks,
                occluded: false,
            };
            let mut ray = TraceRay::new(ray, t_max);
            traverse::<false>(&self.nodes, &mut ray, stack, k, &mut query);
            *flag = query.occluded;
        }
    }

    /// A traversal stack large enough for this tree: `local` (on the machine stack), or for a
    /// tree deeper than [`STACK_SIZE`] allows, `heap`. (Not a closure taking the stack: the
    /// traversal must inline into the functions compiled for AVX2.)
    #[inline(always)]
    fn stack<'s>(
        &self,
        local: &'s mut [MaybeUninit<Entry>; STACK_SIZE],
        heap: &'s mut Vec<MaybeUninit<Entry>>,
    ) -> &'s mut [MaybeUninit<Entry>] {
        if self.stack_need <= STACK_SIZE {
            local
        } else {
            *heap = vec![MaybeUninit::uninit(); self.stack_need];
            heap
        }
    }
}

/// The collapse's decisions for every binary node (see the module documentation).
struct Collapse {
    /// Per binary node: whether, as one child of a wide node, it is best a leaf (else an inner
    /// node).
    leaf: Vec<bool>,
    /// Per binary node and `i` in 0..8: how its subtree is best split into at most `i + 1`
    /// subtrees: 0 for as in `i - 1` (for `i = 0`: the node itself), else the number `k` of
    /// subtrees its left child gets (the right child gets `i + 1 - k`).
    split: Vec<[u8; 8]>,
}

impl Collapse {
    /// The decisions over `nodes` (a binary tree, root at 0, children at `first_index` and
    /// `first_index + 1`, leaves with at most [`MAX_LEAF`] primitives).
    fn plan(nodes: &[Bvh2Node]) -> Collapse {
        let mut c = Collapse {
            leaf: vec![false; nodes.len()],
            split: vec![[0; 8]; nodes.len()],
        };
        let mut cost = vec![[0.0f32; 8]; nodes.len()];
        let mut prims = vec![0u32; nodes.len()];
        // Children before parents, without recursion: the nodes in depth-first order, then
        // backwards.
        let mut order = Vec::with_capacity(nodes.len());
        let mut todo = vec![0usize];
        while let Some(n) = todo.pop() {
            order.push(n);
            if !nodes[n].is_leaf() {
                let first = nodes[n].first_index as usize;
                todo.extend([first, first + 1]);
            }
        }
        for &n in order.iter().rev() {
            let node = &nodes[n];
            let area = half_area(node.aabb());
            let leaf_cost = |p: u32| {
                if p as usize <= MAX_LEAF {
                    area * BLOCK_COST * p.div_ceil(LANES as u32) as f32
                } else {
                    f32::INFINITY
                }
            };
            if node.is_leaf() {
                assert!(
                    node.prim_count as usize <= MAX_LEAF,
                    "binary leaves hold at most {MAX_LEAF} triangles"
                );
                prims[n] = node.prim_count;
                cost[n] = [leaf_cost(node.prim_count); 8];
                c.leaf[n] = true;
                continue;
            }
            let (l, r) = (node.first_index as usize, node.first_index as usize + 1);
            prims[n] = prims[l] + prims[r];
            // Best split of the subtree into at most `j` subtrees (j >= 2), and its `k`.
            let split = |j: usize| {
                (1..j)
                    .map(|k| (cost[l][k - 1] + cost[r][j - k - 1], k as u8))
                    .fold((f32::INFINITY, 0u8), |a, b| if b.0 < a.0 { b } else { a })
            };
            let (inner, k8) = split(8);
            let inner = inner + area * NODE_COST;
            let as_leaf = leaf_cost(prims[n]);
            c.leaf[n] = as_leaf <= inner;
            let mut row = [0.0f32; 8];
            let mut decision = [0u8; 8];
            row[0] = as_leaf.min(inner);
            // An inner node's own children: the best split into eight.
            decision[0] = k8;
            for i in 1..8 {
                let (s, k) = split(i + 1);
                if s < row[i - 1] {
                    row[i] = s;
                    decision[i] = k;
                } else {
                    row[i] = row[i - 1];
                }
            }
            cost[n] = row;
            c.split[n] = decision;
        }
        c
    }
}

/// Half the surface area of a box (zero for an empty one).
fn half_area(b: &Aabb) -> f32 {
    let d = (b.max - b.min).max(Vec3A::ZERO);
    (d.x + d.y) * d.z + d.x * d.y
}

/// The wide tree being written from the binary tree and the collapse's decisions.
struct Output<'a> {
    bvh2: &'a [Bvh2Node],
    bvh2_prims: &'a [u32],
    plan: &'a Collapse,
    tris: &'a [Triangle],
    margin: f32,
    nodes: Vec<WideNode>,
    blocks: Vec<TriBlock>,
    input_index: Vec<u32>,
    /// Scratch: the triangles of the leaf being written.
    leaf: Vec<u32>,
}

impl Output<'_> {
    /// Writes the whole tree; returns its depth in nodes.
    fn root(&mut self) -> usize {
        self.nodes.push(WideNode::EMPTY);
        if self.plan.leaf[0] {
            // The whole mesh is one leaf: a root with one child.
            let (b, reference) = self.leaf(0);
            self.nodes[0].set(0, reference, b, self.margin);
            1
        } else {
            self.inner(0, 0).1
        }
    }

    /// Writes wide node `index` for the inner binary node `n`; returns the exact box of its
    /// triangles and the depth of its subtree in nodes.
    fn inner(&mut self, index: usize, n: usize) -> ([Vec3A; 2], usize) {
        let mut children = [0usize; 8];
        let mut count = 0;
        let first = self.bvh2[n].first_index as usize;
        let k = usize::from(self.plan.split[n][0]);
        self.forest(first, k, &mut children, &mut count);
        self.forest(first + 1, 8 - k, &mut children, &mut count);
        // The inner children get consecutive nodes.
        let mut at = [0usize; 8];
        for (slot, &c) in children[..count].iter().enumerate() {
            if !self.plan.leaf[c] {
                at[slot] = self.nodes.len();
                self.nodes.push(WideNode::EMPTY);
            }
        }
        let mut node = WideNode::EMPTY;
        let mut all = [Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY)];
        let mut depth = 1;
        for (slot, &c) in children[..count].iter().enumerate() {
            let (b, reference) = if self.plan.leaf[c] {
                self.leaf(c)
            } else {
                let (b, d) = self.inner(at[slot], c);
                depth = depth.max(d + 1);
                (b, at[slot] as u32)
            };
            all = [all[0].min(b[0]), all[1].max(b[1])];
            node.set(slot, reference, b, self.margin);
        }
        self.nodes[index] = node;
        (all, depth)
    }

    /// Appends the roots of the best split of binary node `n`'s subtree into at most `i`
    /// subtrees to `out`.
    fn forest(&self, n: usize, i: usize, out: &mut [usize; 8], count: &mut usize) {
        let mut i = i;
        loop {
            if i <= 1 || self.bvh2[n].is_leaf() {
                out[*count] = n;
                *count += 1;
                return;
            }
            let k = usize::from(self.plan.split[n][i - 1]);
            if k == 0 {
                i -= 1;
                continue;
            }
            let first = self.bvh2[n].first_index as usize;
            self.forest(first, k, out, count);
            self.forest(first + 1, i - k, out, count);
            return;
        }
    }

    /// Writes the leaf of all triangles under binary node `n`; returns their exact box and the
    /// leaf reference.
    fn leaf(&mut self, n: usize) -> ([Vec3A; 2], u32) {
        self.leaf.clear();
        let mut todo = vec![n];
        while let Some(m) = todo.pop() {
            let node = &self.bvh2[m];
            if node.is_leaf() {
                let first = node.first_index as usize;
                let prims = &self.bvh2_prims[first..first + node.prim_count as usize];
                self.leaf.extend_from_slice(prims);
            } else {
                // Right pushed first so the left subtree's triangles come first.
                todo.extend([node.first_index as usize + 1, node.first_index as usize]);
            }
        }
        debug_assert!((1..=MAX_LEAF).contains(&self.leaf.len()));
        let first = self.blocks.len();
        assert!(first < (1 << 29), "too many triangle blocks");
        let mut b = [Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY)];
        for chunk in self.leaf.chunks(LANES) {
            let mut block = TriBlock::EMPTY;
            for (lane, &i) in chunk.iter().enumerate() {
                let t = &self.tris[i as usize];
                block.set(lane, t);
                b = [
                    b[0].min(t.v0).min(t.v1).min(t.v2),
                    b[1].max(t.v0).max(t.v1).max(t.v2),
                ];
            }
            self.blocks.push(block);
            self.input_index.extend(chunk);
            self.input_index
                .extend(std::iter::repeat_n(u32::MAX, LANES - chunk.len()));
        }
        let count = self.blocks.len() - first;
        (b, LEAF | (first as u32) << 2 | (count as u32 - 1))
    }
}

impl WideNode {
    /// A node with eight empty slots.
    const EMPTY: WideNode = WideNode {
        planes: [
            [f32::INFINITY; 8],
            [f32::NEG_INFINITY; 8],
            [f32::INFINITY; 8],
            [f32::NEG_INFINITY; 8],
            [f32::INFINITY; 8],
            [f32::NEG_INFINITY; 8],
        ],
        child: [0; 8],
    };

    /// Puts the child `reference` with the exact box `[lo, hi]`, grown by `margin`, in `slot`.
    fn set(&mut self, slot: usize, reference: u32, [lo, hi]: [Vec3A; 2], margin: f32) {
        let (lo, hi) = (lo - Vec3A::splat(margin), hi + Vec3A::splat(margin));
        for axis in 0..3 {
            self.planes[2 * axis][slot] = lo[axis];
            self.planes[2 * axis + 1][slot] = hi[axis];
        }
        self.child[slot] = reference;
    }
}

/// What a query does with each block of each leaf its ray enters (a trait with inlined methods
/// rather than a closure, so the block test inlines at the traversal's call site).
trait Query {
    /// Tests the block at `index` with the kernels `k`; may shorten `ray.tmax`; `true` stops.
    fn block(&mut self, index: u32, ray: &mut TraceRay, k: &impl Kernels) -> bool;
}

/// The closest hit so far.
struct Closest<'a> {
    blocks: &'a [TriBlock],
    /// Lane (`4 * block + lane`) of the closest hit, `u32::MAX` for none yet.
    best: u32,
    best_t: f32,
}

impl Query for Closest<'_> {
    #[inline(always)]
    fn block(&mut self, index: u32, ray: &mut TraceRay, k: &impl Kernels) -> bool {
        debug_assert!((index as usize) < self.blocks.len());
        // SAFETY: leaf references are built from ranges of the blocks (`Output::leaf`).
        let block = unsafe { self.blocks.get_unchecked(index as usize) };
        let mut t = [0.0f32; LANES];
        let mut mask = k.block_closest(block, ray, &mut t);
        // The nearest hit lane; of exactly tied ones the first, as a triangle-by-triangle test
        // would keep.
        while mask != 0 {
            let lane = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            if t[lane] < ray.tmax {
                ray.tmax = t[lane];
                self.best = index * LANES as u32 + lane as u32;
                self.best_t = t[lane];
            }
        }
        false
    }
}

/// Whether any hit was found.
struct Any<'a> {
    blocks: &'a [TriBlock],
    occluded: bool,
}

impl Query for Any<'_> {
    #[inline(always)]
    fn block(&mut self, index: u32, ray: &mut TraceRay, k: &impl Kernels) -> bool {
        debug_assert!((index as usize) < self.blocks.len());
        // SAFETY: leaf references are built from ranges of the blocks (`Output::leaf`).
        let block = unsafe { self.blocks.get_unchecked(index as usize) };
        self.occluded = k.block_occludes(block, ray);
        self.occluded
    }
}

/// The traversal loop shared by both queries and both sets of kernels.
///
/// `k.node_hits(node, ray, t_near)` returns the mask of children whose box the ray enters
/// within `[0, ray.tmax]` and writes their entry distances to `t_near`. `query` is given each
/// block of each leaf entered. With `ORDERED`, the nearest child entered is visited first and
/// popped entries that start beyond `ray.tmax` are skipped (for the closest hit); without,
/// children go in slot order.
///
/// `stack` must hold at least the tree's `stack_need` entries.
#[inline(always)]
fn traverse<const ORDERED: bool>(
    nodes: &[WideNode],
    ray: &mut TraceRay,
    stack: &mut [MaybeUninit<Entry>],
    k: &impl Kernels,
    query: &mut impl Query,
) {
    let mut len = 0usize;
    let mut current = 0u32;
    let mut t_near = [0.0f32; 8];
    loop {
        if current & LEAF == 0 {
            debug_assert!((current as usize) < nodes.len());
            // SAFETY: inner references are node indices (`Output::inner`), and the root exists.
            let node = unsafe { nodes.get_unchecked(current as usize) };
            let mut mask = k.node_hits(node, ray, &mut t_near);
            if mask != 0 {
                let first = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if mask == 0 {
                    current = node.child[first];
                    continue;
                }
                if !ORDERED {
                    current = node.child[first];
                    while mask != 0 {
                        let lane = mask.trailing_zeros() as usize;
                        mask &= mask - 1;
                        debug_assert!(len < stack.len());
                        // SAFETY: at most 7 entries per level are pushed, and `stack` holds
                        // `7 * depth + 1` (`TriangleBvh::stack_need`).
                        unsafe { stack.get_unchecked_mut(len) }.write((node.child[lane], 0.0));
                        len += 1;
                    }
                    continue;
                }
                // Take the nearest entered child next and push the others unsorted (popped
                // entries beyond the closest hit are dropped anyway).
                let mut near = first;
                while mask != 0 {
                    let next = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let far = if t_near[next] < t_near[near] {
                        std::mem::replace(&mut near, next)
                    } else {
                        next
                    };
                    // SAFETY: `len` stays within the stack's capacity (see above).
                    unsafe { stack.get_unchecked_mut(len) }.write((node.child[far], t_near[far]));
                    len += 1;
                }
                current = node.child[near];
                continue;
            }
        } else {
            let first = (current & !LEAF) >> 2;
            for index in first..=first + (current & 3) {
                if query.block(index, ray, k) {
                    return;
                }
            }
        }
        // Pop the next entry (for the closest hit, the next that can still hold a nearer hit).
        loop {
            if len == 0 {
                return;
            }
            len -= 1;
            // SAFETY: every entry below the old `len` has been written by a push.
            let (reference, t) = unsafe { stack.get_unchecked(len).assume_init() };
            if !ORDERED || t <= ray.tmax * FAR_SCALE {
                current = reference;
                break;
            }
        }
    }
}

/// The node and block tests (a trait with inlined methods rather than closures, so that the
/// tests inline into the traversal loop, and for AVX2 into the functions compiled for it).
trait Kernels {
    /// The mask of children whose box `ray` enters within `[0, ray.tmax]`; their entry
    /// distances go to `t_near`.
    fn node_hits(&self, node: &WideNode, ray: &TraceRay, t_near: &mut [f32; 8]) -> u32;

    /// Whether a triangle of `block` is hit with `0 < t <= ray.any_bound`: `obvhs`'s
    /// `Triangle::intersect` (`tmin = 0`, `tmax = ray.tmax`) per lane, then `t > 0` and finite.
    fn block_occludes(&self, block: &TriBlock, ray: &TraceRay) -> bool;

    /// The mask of lanes of `block` hit with `0 < t < ray.tmax` (`obvhs`'s test per lane, then
    /// the closest-hit bound), their distances in `t`.
    fn block_closest(&self, block: &TriBlock, ray: &TraceRay, t: &mut [f32; LANES]) -> u32;
}

/// [`node_hits_portable`] and [`block_portable`].
struct Portable;

impl Kernels for Portable {
    #[inline(always)]
    fn node_hits(&self, node: &WideNode, ray: &TraceRay, t_near: &mut [f32; 8]) -> u32 {
        node_hits_portable(node, ray, t_near)
    }

    #[inline(always)]
    fn block_occludes(&self, block: &TriBlock, ray: &TraceRay) -> bool {
        let mut t = [0.0; LANES];
        let valid = block_portable(block, ray, &mut t);
        let mut hits = 0;
        for (lane, &t) in t.iter().enumerate() {
            hits |= u32::from(t > 0.0 && t <= ray.any_bound) << lane;
        }
        valid & hits != 0
    }

    #[inline(always)]
    fn block_closest(&self, block: &TriBlock, ray: &TraceRay, t: &mut [f32; LANES]) -> u32 {
        let valid = block_portable(block, ray, t);
        let mut hits = 0;
        for (lane, &t) in t.iter().enumerate() {
            hits |= u32::from(t > 0.0 && t < ray.tmax) << lane;
        }
        valid & hits
    }
}

/// [`node_hits_avx2`] and [`block_avx2`]; to be used only where the CPU supports AVX2.
#[cfg(target_arch = "x86_64")]
struct Avx2;

#[cfg(target_arch = "x86_64")]
impl Kernels for Avx2 {
    #[inline(always)]
    fn node_hits(&self, node: &WideNode, ray: &TraceRay, t_near: &mut [f32; 8]) -> u32 {
        // SAFETY: `Avx2` is only used in functions that run on CPUs with AVX2.
        unsafe { node_hits_avx2(node, ray, t_near) }
    }

    #[inline(always)]
    fn block_occludes(&self, block: &TriBlock, ray: &TraceRay) -> bool {
        use std::arch::x86_64::*;
        // SAFETY: `Avx2` is only used in functions that run on CPUs with AVX2.
        unsafe {
            let (t, valid) = block_avx2(block, ray);
            if valid == 0 {
                return false;
            }
            let hit = _mm_and_ps(
                _mm_cmpgt_ps(t, _mm_setzero_ps()),
                _mm_cmple_ps(t, _mm_set1_ps(ray.any_bound)),
            );
            valid & _mm_movemask_ps(hit) as u32 != 0
        }
    }

    #[inline(always)]
    fn block_closest(&self, block: &TriBlock, ray: &TraceRay, t_out: &mut [f32; LANES]) -> u32 {
        use std::arch::x86_64::*;
        // SAFETY: `Avx2` is only used in functions that run on CPUs with AVX2; `t_out` is four
        // floats (unaligned store).
        unsafe {
            let (t, valid) = block_avx2(block, ray);
            if valid == 0 {
                return 0;
            }
            let hit = _mm_and_ps(
                _mm_cmpgt_ps(t, _mm_setzero_ps()),
                _mm_cmplt_ps(t, _mm_set1_ps(ray.tmax)),
            );
            _mm_storeu_ps(t_out.as_mut_ptr(), t);
            valid & _mm_movemask_ps(hit) as u32
        }
    }
}

/// `obvhs`'s `Triangle::intersect` for the four lanes of `block`, up to its range check: the
/// mask of lanes whose barycentrics are all non-negative (negative zero counts as negative, as
/// in `obvhs`) with a non-zero reciprocal determinant, and every lane's `t` (compared with the
/// bounds by the caller; NaN for unused lanes, which no comparison accepts).
#[inline(always)]
fn block_portable(block: &TriBlock, ray: &TraceRay, t_out: &mut [f32; LANES]) -> u32 {
    let v = &block.v;
    let (o, d) = (ray.origin, ray.direction);
    let mut valid = 0;
    for lane in 0..LANES {
        let c = [v[0][lane] - o.x, v[1][lane] - o.y, v[2][lane] - o.z];
        // r = d x c, in glam's order of operations.
        let r = [
            d.y * c[2] - d.z * c[1],
            d.z * c[0] - d.x * c[2],
            d.x * c[1] - d.y * c[0],
        ];
        let dot = |a: [f32; 3], k: usize| {
            a[0] * v[k][lane] + a[1] * v[k + 1][lane] + a[2] * v[k + 2][lane]
        };
        let inv_det = 1.0 / dot([d.x, d.y, d.z], 9);
        let u = dot(r, 6) * inv_det;
        let w_v = dot(r, 3) * inv_det;
        let w = 1.0 - u - w_v;
        let signs = u.to_bits() | w_v.to_bits() | w.to_bits();
        valid |= u32::from(inv_det != 0.0 && signs & 0x8000_0000 == 0) << lane;
        t_out[lane] = dot(c, 9) * inv_det;
    }
    valid
}

/// [`block_portable`] in SSE registers (VEX-encoded): the same operations in the same order per
/// lane, so the same bits. Returns `t` and the valid mask (`t` is not computed, and left zero,
/// when no lane is valid: the callers then return at once).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,sse4.1,sse4.2,bmi1,bmi2,lzcnt,popcnt")]
#[inline]
unsafe fn block_avx2(block: &TriBlock, ray: &TraceRay) -> (std::arch::x86_64::__m128, u32) {
    use std::arch::x86_64::*;
    let v = &block.v;
    // SAFETY: `TriBlock` is 64-byte aligned and each of its arrays 16 bytes long, so every
    // array is 16-byte aligned.
    let ld = |k: usize| unsafe { _mm_load_ps(v[k].as_ptr()) };
    let (o, d) = (ray.origin, ray.direction);
    let (dx, dy, dz) = (_mm_set1_ps(d.x), _mm_set1_ps(d.y), _mm_set1_ps(d.z));
    let cx = _mm_sub_ps(ld(0), _mm_set1_ps(o.x));
    let cy = _mm_sub_ps(ld(1), _mm_set1_ps(o.y));
    let cz = _mm_sub_ps(ld(2), _mm_set1_ps(o.z));
    let rx = _mm_sub_ps(_mm_mul_ps(dy, cz), _mm_mul_ps(dz, cy));
    let ry = _mm_sub_ps(_mm_mul_ps(dz, cx), _mm_mul_ps(dx, cz));
    let rz = _mm_sub_ps(_mm_mul_ps(dx, cy), _mm_mul_ps(dy, cx));
    let dot = |x: __m128, y: __m128, z: __m128, k: usize| {
        _mm_add_ps(
            _mm_add_ps(_mm_mul_ps(x, ld(k)), _mm_mul_ps(y, ld(k + 1))),
            _mm_mul_ps(z, ld(k + 2)),
        )
    };
    let inv_det = _mm_div_ps(_mm_set1_ps(1.0), dot(dx, dy, dz, 9));
    let u = _mm_mul_ps(dot(rx, ry, rz, 6), inv_det);
    let w_v = _mm_mul_ps(dot(rx, ry, rz, 3), inv_det);
    let w = _mm_sub_ps(_mm_sub_ps(_mm_set1_ps(1.0), u), w_v);
    let negative = _mm_movemask_ps(_mm_or_ps(_mm_or_ps(u, w_v), w)) as u32;
    let nonzero = _mm_movemask_ps(_mm_cmpneq_ps(inv_det, _mm_setzero_ps())) as u32;
    let valid = nonzero & !negative;
    // Most blocks a ray reaches have no lane inside its triangle: skip the distances then.
    if valid == 0 {
        return (_mm_setzero_ps(), 0);
    }
    let t = _mm_mul_ps(dot(cx, cy, cz, 9), inv_det);
    (t, valid)
}

/// The portable node test: [`node_hits_avx2`]'s arithmetic one lane at a time.
#[inline(always)]
fn node_hits_portable(node: &WideNode, ray: &TraceRay, t_near: &mut [f32; 8]) -> u32 {
    let o = ray.origin.to_array();
    let mut mask = 0;
    for (lane, t) in t_near.iter_mut().enumerate() {
        let slab = |axis: usize, plane: usize| {
            debug_assert!(plane < 6);
            // SAFETY: plane indices are below 6 (`TraceRay::near`).
            (o[axis] - unsafe { node.planes.get_unchecked(plane) }[lane]) * ray.neg_inv[axis]
        };
        let near = slab(0, ray.near[0])
            .max(slab(1, ray.near[1]))
            .max(slab(2, ray.near[2]).max(0.0));
        let far = slab(0, ray.near[0] ^ 1)
            .min(slab(1, ray.near[1] ^ 1))
            .min(slab(2, ray.near[2] ^ 1).min(ray.tmax))
            * FAR_SCALE;
        *t = near;
        mask |= u32::from(near <= far) << lane;
    }
    mask
}

/// The node test for all eight children in AVX2 registers: per plane array one load folded into
/// a subtraction and one multiplication, then min/max across the axes and one compare.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,sse4.1,sse4.2,bmi1,bmi2,lzcnt,popcnt")]
#[inline]
unsafe fn node_hits_avx2(node: &WideNode, ray: &TraceRay, t_near: &mut [f32; 8]) -> u32 {
    use std::arch::x86_64::*;
    let o = ray.origin.to_array();
    let planes = &node.planes;
    // SAFETY: `WideNode` is 32-byte aligned, so each of its plane arrays is; plane indices are
    // below 6 (`TraceRay::near`).
    let slab = |axis: usize, plane: usize| unsafe {
        debug_assert!(plane < 6);
        _mm256_mul_ps(
            _mm256_sub_ps(
                _mm256_set1_ps(o[axis]),
                _mm256_load_ps(planes.get_unchecked(plane).as_ptr()),
            ),
            _mm256_set1_ps(ray.neg_inv[axis]),
        )
    };
    let near = _mm256_max_ps(
        _mm256_max_ps(slab(0, ray.near[0]), slab(1, ray.near[1])),
        _mm256_max_ps(slab(2, ray.near[2]), _mm256_setzero_ps()),
    );
    let far = _mm256_mul_ps(
        _mm256_min_ps(
            _mm256_min_ps(slab(0, ray.near[0] ^ 1), slab(1, ray.near[1] ^ 1)),
            _mm256_min_ps(slab(2, ray.near[2] ^ 1), _mm256_set1_ps(ray.tmax)),
        ),
        _mm256_set1_ps(FAR_SCALE),
    );
    // SAFETY: `t_near` is 8 floats; unaligned store.
    unsafe { _mm256_storeu_ps(t_near.as_mut_ptr(), near) };
    _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(near, far)) as u32
}

#[cfg(test)]
mod tests {
    use super::*;
    use obvhs::ray::Ray as BvhRay;

    /// A grid of `n x n` unit squares (two triangles each) in the plane y = 0.
    fn grid(n: usize) -> Vec<[Vec3; 3]> {
        let mut tris = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (x, z) = (i as f32, j as f32);
                let a = Vec3::new(x, 0.0, z);
                let b = Vec3::new(x + 1.0, 0.0, z);
                let c = Vec3::new(x + 1.0, 0.0, z + 1.0);
                let d = Vec3::new(x, 0.0, z + 1.0);
                tris.push([a, c, b]);
                tris.push([a, d, c]);
            }
        }
        tris
    }

    /// `obvhs`'s own triangle test on the corners, the reference the BVH must reproduce.
    fn obvhs_t([a, b, c]: [Vec3; 3], ray: &Ray, t_max: f32) -> f32 {
        let tri = Triangle {
            v0: a.into(),
            v1: b.into(),
            v2: c.into(),
        };
        let r = BvhRay::new(ray.origin.into(), Vec3A::from(ray.direction), 0.0, t_max);
        tri.intersect(&r)
    }

    /// Brute-force closest hit with the acceptance of the BVH (`0 < t < t_max`, the nearest;
    /// among exactly tied ones any), as (triangle, t).
    fn brute(tris: &[[Vec3; 3]], ray: &Ray, t_max: f32) -> Option<(u32, f32)> {
        let mut best: Option<(u32, f32)> = None;
        for (i, &corners) in tris.iter().enumerate() {
            let t = obvhs_t(corners, ray, t_max);
            if t > 0.0 && t < t_max && best.is_none_or(|(_, bt)| t < bt) {
                best = Some((i as u32, t));
            }
        }
        best
    }

    /// Brute-force occlusion (`0 < t <= t_max`).
    fn brute_occluded(tris: &[[Vec3; 3]], ray: &Ray, t_max: f32) -> bool {
        tris.iter().any(|&c| {
            let t = obvhs_t(c, ray, t_max);
            t > 0.0 && t <= t_max && t.is_finite()
        })
    }

    /// Checks every query of `bvh` on `ray` against brute force, exactly: the same closest
    /// distance (bit for bit; the triangle may be another one exactly tied with it), the
    /// same occlusion answer, and the portable path the same as the dispatched one.
    fn check(bvh: &TriangleBvh, tris: &[[Vec3; 3]], ray: &Ray, t_max: f32) -> bool {
        let expected = brute(tris, ray, t_max);
        let got = bvh.intersect(ray, t_max);
        match (expected, got) {
            (None, None) => {}
            (Some((_, t)), Some(h)) => {
                assert_eq!(t.to_bits(), h.t.to_bits(), "{ray:?} up to {t_max}");
                let again = obvhs_t(tris[h.triangle as usize], ray, t_max);
                assert_eq!(
                    again.to_bits(),
                    h.t.to_bits(),
                    "the reported triangle is at t"
                );
            }
            other => panic!("{ray:?} up to {t_max}: brute force vs BVH {other:?}"),
        }
        let occluded = brute_occluded(tris, ray, t_max);
        assert_eq!(
            bvh.is_occluded(ray, t_max),
            occluded,
            "{ray:?} up to {t_max}"
        );
        let portable = TraceRay::new(ray, t_max);
        assert_eq!(bvh.intersect_portable(portable), got, "{ray:?}");
        assert_eq!(bvh.is_occluded_portable(portable), occluded, "{ray:?}");
        expected.is_some()
    }

    #[test]
    fn empty_and_single_triangle_bvhs_work() {
        let empty = TriangleBvh::build(&[]);
        let down = Ray::new(Vec3::new(0.2, 1.0, 0.2), -Vec3::Y);
        assert!(empty.intersect(&down, f32::INFINITY).is_none());
        assert!(!empty.is_occluded(&down, f32::INFINITY));
        let one = TriangleBvh::build(&[[Vec3::ZERO, Vec3::Z, Vec3::X]]);
        let hit = one.intersect(&down, f32::INFINITY).unwrap();
        assert_eq!(hit.triangle, 0);
        assert!((hit.t - 1.0).abs() < 1e-6);
        assert!(one.is_occluded(&down, 2.0));
        assert!(!one.is_occluded(&down, 0.5), "t_max is respected");
        // Axis-aligned rays with negative-zero components.
        for d in [
            -Vec3::Y,
            Vec3::new(-0.0, -1.0, 0.0),
            Vec3::new(0.0, -1.0, -0.0),
        ] {
            assert!(
                one.intersect(&Ray::new(Vec3::new(0.2, 1.0, 0.2), d), 9.0)
                    .is_some(),
                "{d:?}"
            );
        }
    }

    #[test]
    fn unbounded_rays_that_miss_are_not_occluded() {
        // The triangle test reports a miss as t = inf; an unbounded shadow ray (sun, sky) must
        // not count that as a blocker.
        let one = TriangleBvh::build(&[[Vec3::ZERO, Vec3::X, Vec3::Y]]);
        let past = Ray::new(Vec3::new(0.9, 0.9, -1.0), Vec3::Z);
        assert!(one.intersect(&past, f32::INFINITY).is_none());
        assert!(!one.is_occluded(&past, 10.0));
        assert!(!one.is_occluded(&past, f32::INFINITY));
        assert!(!one.is_occluded_portable(TraceRay::new(&past, f32::INFINITY)));
        let through = Ray::new(Vec3::new(0.2, 0.2, -1.0), Vec3::Z);
        assert!(one.is_occluded(&through, f32::INFINITY));
    }

    /// The block tests are `obvhs`'s triangle test per lane, bit for bit, portable and AVX2
    /// alike: the same distances and the same accepted lanes for closest and any hits, with
    /// unused (NaN) lanes never accepted.
    #[test]
    fn block_tests_are_obvhs_per_lane_bit_for_bit() {
        let mut rng = crate::rng::SampleRng::new(3, 0, 0);
        let mut p = || {
            Vec3::new(
                rng.next_f32() * 2.0 - 1.0,
                rng.next_f32() * 2.0 - 1.0,
                rng.next_f32() * 2.0 - 1.0,
            )
        };
        let mut hits = 0;
        for round in 0..5_000 {
            // Up to four triangles around one aim point, so that about half the lanes are hit;
            // every fourth block is partly unused.
            let used = if round % 4 == 0 { 1 + round / 4 % 3 } else { 4 };
            let aim = p();
            let corners: Vec<[Vec3; 3]> = (0..used)
                .map(|_| [aim + p() * 0.6, aim + p() * 0.6, aim + p() * 0.6])
                .collect();
            let mut block = TriBlock::EMPTY;
            for (lane, c) in corners.iter().enumerate() {
                let tri = Triangle {
                    v0: c[0].into(),
                    v1: c[1].into(),
                    v2: c[2].into(),
                };
                block.set(lane, &tri);
            }
            let o = p() * 3.0;
            let ray = Ray::new(o, (aim + p() * 0.2 - o).normalize());
            for t_max in [f32::INFINITY, 2.0, 0.5] {
                let tr = TraceRay::new(&ray, t_max);
                let mut closest = 0;
                let mut occluded = false;
                for (lane, &c) in corners.iter().enumerate() {
                    let t = obvhs_t(c, &ray, t_max);
                    closest |= u32::from(t > 0.0 && t < t_max) << lane;
                    occluded |= t > 0.0 && t <= t_max && t.is_finite();
                }
                let mut t = [0.0; LANES];
                assert_eq!(Portable.block_closest(&block, &tr, &mut t), closest);
                for lane in 0..used {
                    if closest & (1 << lane) != 0 {
                        let expected = obvhs_t(corners[lane], &ray, t_max);
                        assert_eq!(t[lane].to_bits(), expected.to_bits());
                    }
                }
                assert_eq!(Portable.block_occludes(&block, &tr), occluded);
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx2") {
                    let mut t_avx2 = [0.0; LANES];
                    assert_eq!(Avx2.block_closest(&block, &tr, &mut t_avx2), closest);
                    for lane in 0..LANES {
                        if closest & (1 << lane) != 0 {
                            assert_eq!(t_avx2[lane].to_bits(), t[lane].to_bits(), "lane {lane}");
                        }
                    }
                    assert_eq!(Avx2.block_occludes(&block, &tr), occluded);
                }
                hits += closest.count_ones();
            }
        }
        assert!(hits > 3000, "{hits}");
    }

    #[test]
    fn bvh_matches_brute_force_and_maps_primitive_order() {
        // Stacked grids at several heights, so closest-hit ordering matters.
        let mut tris = grid(12);
        for layer in 1..4 {
            let h = layer as f32 * 0.7;
            tris.extend(
                grid(12)
                    .into_iter()
                    .map(|t| t.map(|p| p + Vec3::new(0.3, h, 0.1))),
            );
        }
        let bvh = TriangleBvh::build(&tris);
        assert_eq!(bvh.len(), tris.len());
        let mut deep = bvh.clone();
        deep.stack_need = STACK_SIZE + 1;
        let mut rng = crate::rng::SampleRng::new(5, 0, 0);
        let mut hits = 0;
        for _ in 0..2000 {
            let o = Vec3::new(rng.next_f32() * 12.0, 3.5, rng.next_f32() * 12.0);
            let d = Vec3::new(rng.next_f32() - 0.5, -1.0, rng.next_f32() - 0.5).normalize();
            let ray = Ray::new(o, d);
            hits += usize::from(check(&bvh, &tris, &ray, 10.0));
            // A tree too deep for the machine-stack traversal stack gets a heap one, with the
            // same results.
            assert_eq!(deep.intersect(&ray, 10.0), bvh.intersect(&ray, 10.0));
            assert_eq!(deep.is_occluded(&ray, 10.0), bvh.is_occluded(&ray, 10.0));
        }
        assert!(hits > 1000);
    }

    /// A mesh full of exact ties: a grid whose triangles share edges and corners at integer
    /// coordinates, a second copy of part of it in the same plane (coplanar duplicates), a
    /// coplanar overlapping grid shifted by half a cell, walls standing on grid lines, and
    /// rays aimed exactly at corners and along edges, from above, below, on the grid and in
    /// its plane, axis-aligned (negative zeros) and not. Every query must agree with brute
    /// force exactly, so no box (margin, reciprocal clamp, far scaling) ever rejects a ray
    /// that the triangle test accepts.
    #[test]
    fn every_query_matches_brute_force_on_a_mesh_of_exact_ties() {
        let mut tris = grid(8);
        tris.extend(grid(3));
        tris.extend(
            grid(4)
                .into_iter()
                .map(|t| t.map(|p| p + Vec3::new(0.5, 0.0, 0.5))),
        );
        for k in 0..4 {
            let x = 2.0 * k as f32;
            tris.push([
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x, 2.0, 0.0),
                Vec3::new(x, 0.0, 8.0),
            ]);
            tris.push([
                Vec3::new(x, 2.0, 0.0),
                Vec3::new(x, 2.0, 8.0),
                Vec3::new(x, 0.0, 8.0),
            ]);
        }
        let bvh = TriangleBvh::build(&tris);
        let mut rays = Vec::new();
        let mut rng = crate::rng::SampleRng::new(17, 0, 0);
        for i in 0..=16 {
            for j in 0..=16 {
                let (x, z) = (i as f32 * 0.5, j as f32 * 0.5);
                let target = Vec3::new(x, 0.0, z);
                for d in [-Vec3::Y, Vec3::new(-0.0, -1.0, -0.0), Vec3::Y] {
                    rays.push(Ray::new(target - d * 3.0, d));
                }
                // Oblique rays through corners and edge midpoints, from above and below.
                let d = Vec3::new(rng.next_f32() - 0.5, -1.0, rng.next_f32() - 0.5).normalize();
                rays.push(Ray::new(target - d * 2.5, d));
                rays.push(Ray::new(target + d * 2.5, -d));
                // From the point on the grid itself, up and sideways.
                rays.push(Ray::new(target, Vec3::new(1.0, 1.0, 0.0).normalize()));
                rays.push(Ray::new(target + Vec3::Y * 0.5, -Vec3::X));
                // In the grid's plane, along grid lines and diagonals.
                rays.push(Ray::new(Vec3::new(x, 0.0, -1.0), Vec3::Z));
                rays.push(Ray::new(Vec3::new(-1.0, 0.0, z), Vec3::X));
                rays.push(Ray::new(
                    Vec3::new(x - 1.0, 0.0, z - 1.0),
                    Vec3::new(1.0, 0.0, 1.0).normalize(),
                ));
            }
        }
        // Rays from far away (large origins relative to the mesh), aimed at corners.
        for k in 0..50 {
            let target = Vec3::new((k % 9) as f32, 0.0, (k / 9) as f32);
            let from = Vec3::new(3000.0, 2000.0 + k as f32, -1500.0);
            rays.push(Ray::new(from, (target - from).normalize()));
        }
        let mut hits = 0;
        for ray in &rays {
            for t_max in [f32::INFINITY, 2.75, 0.25] {
                hits += usize::from(check(&bvh, &tris, ray, t_max));
            }
        }
        assert!(hits > 2000, "{hits} of {}", rays.len() * 3);
    }

    /// The AVX2 node test gives the portable one's mask and entry distances bit for bit, for
    /// every node of a tree and rays of all octants, axis-aligned ones included, with short
    /// and unbounded `tmax`.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_node_test_matches_the_portable_one_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut tris = grid(10);
        tris.extend(
            grid(6)
                .into_iter()
                .map(|t| t.map(|p| Vec3::new(p.y + 2.0, p.x * 0.7, p.z * 1.3 - 1.0))),
        );
        let bvh = TriangleBvh::build(&tris);
        assert!(bvh.nodes.len() > 8, "{} nodes", bvh.nodes.len());
        let mut rng = crate::rng::SampleRng::new(11, 0, 0);
        let mut directions: Vec<Vec3> = (0..200)
            .map(|_| {
                Vec3::new(
                    rng.next_f32() - 0.5,
                    rng.next_f32() - 0.5,
                    rng.next_f32() - 0.5,
                )
                .normalize()
            })
            .collect();
        directions.extend([Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z]);
        directions.push(Vec3::new(1.0, 1.0, 0.0).normalize());
        let (mut hits, mut lanes) = (0, 0);
        for (i, d) in directions.iter().enumerate() {
            let o = match i % 3 {
                0 => Vec3::new(
                    rng.next_f32() * 12.0 - 1.0,
                    2.0,
                    rng.next_f32() * 12.0 - 1.0,
                ),
                1 => Vec3::new(5.0, 0.0, 5.0),
                _ => Vec3::new(rng.next_f32() * 4.0, rng.next_f32(), 0.0),
            };
            for t_max in [f32::INFINITY, 3.0, 0.01] {
                let ray = TraceRay::new(&Ray::new(o, *d), t_max);
                for node in &bvh.nodes {
                    let (mut t_portable, mut t_avx2) = ([0.0; 8], [0.0; 8]);
                    let expected = node_hits_portable(node, &ray, &mut t_portable);
                    // SAFETY: AVX2 was detected above.
                    let got = unsafe { node_hits_avx2(node, &ray, &mut t_avx2) };
                    assert_eq!(got, expected, "{node:?} {ray:?}");
                    for lane in 0..8 {
                        if expected & (1 << lane) != 0 {
                            assert_eq!(t_portable[lane].to_bits(), t_avx2[lane].to_bits());
                        }
                    }
                    hits += u32::from(expected != 0);
                    lanes += expected.count_ones();
                }
            }
        }
        // The rays really do hit nodes (the check is not all zero masks).
        assert!(hits > 200 && lanes > 300, "{hits} {lanes}");
    }

    /// The collapsed tree holds every triangle exactly once, in leaves of one to
    /// [`MAX_LEAF`] triangles (unused lanes NaN and unmapped), with every child box holding its
    /// subtree's triangles, inner children of a node stored next to each other, and the
    /// recorded depth that of the tree. On a mesh of small and long thin triangles, so that
    /// leaves of several sizes occur.
    #[test]
    fn collapse_covers_every_triangle_once_inside_its_boxes() {
        let mut tris = grid(9);
        tris.extend(
            grid(5)
                .into_iter()
                .map(|t| t.map(|p| Vec3::new(p.x, p.z, 2.0))),
        );
        tris.extend(soup(300, 13));
        let bvh = TriangleBvh::build(&tris);
        let mut seen = vec![0u32; tris.len()];
        let mut leaf_sizes = [0usize; MAX_LEAF + 1];
        fn walk(
            bvh: &TriangleBvh,
            node: usize,
            lo: Vec3A,
            hi: Vec3A,
            seen: &mut [u32],
            sizes: &mut [usize],
        ) -> usize {
            let n = &bvh.nodes[node];
            let mut depth = 1;
            let mut inner = Vec::new();
            for slot in 0..8 {
                let l = Vec3A::new(n.planes[0][slot], n.planes[2][slot], n.planes[4][slot]);
                let h = Vec3A::new(n.planes[1][slot], n.planes[3][slot], n.planes[5][slot]);
                if l.x > h.x {
                    continue;
                }
                assert!(
                    l.cmpge(lo).all() && h.cmple(hi).all(),
                    "child inside parent"
                );
                let c = n.child[slot];
                if c & LEAF == 0 {
                    inner.push(c);
                    depth = depth.max(1 + walk(bvh, c as usize, l, h, seen, sizes));
                } else {
                    let first = ((c & !LEAF) >> 2) as usize;
                    let mut count = 0;
                    for b in first..=first + (c & 3) as usize {
                        let block = &bvh.blocks[b];
                        for lane in 0..LANES {
                            let input = bvh.input_index[b * LANES + lane];
                            if input == u32::MAX {
                                assert!(block.v.iter().all(|q| q[lane].is_nan()));
                                continue;
                            }
                            count += 1;
                            let v0 =
                                Vec3A::new(block.v[0][lane], block.v[1][lane], block.v[2][lane]);
                            let e1 =
                                Vec3A::new(block.v[3][lane], block.v[4][lane], block.v[5][lane]);
                            let e2 =
                                Vec3A::new(block.v[6][lane], block.v[7][lane], block.v[8][lane]);
                            for v in [v0, v0 - e1, v0 + e2] {
                                assert!(v.cmpge(l).all() && v.cmple(h).all());
                            }
                            seen[input as usize] += 1;
                        }
                    }
                    assert!((1..=MAX_LEAF).contains(&count), "{count}");
                    // Only a leaf's last block may have unused lanes.
                    assert!(count > LANES * (c & 3) as usize);
                    sizes[count] += 1;
                }
            }
            for pair in inner.windows(2) {
                assert_eq!(pair[1], pair[0] + 1, "inner children are consecutive");
            }
            depth
        }
        let inf = Vec3A::splat(f32::INFINITY);
        let depth = walk(&bvh, 0, -inf, inf, &mut seen, &mut leaf_sizes);
        assert_eq!(bvh.stack_need, 7 * depth + 1);
        assert!(seen.iter().all(|&s| s == 1));
        assert_eq!(bvh.len(), tris.len());
        let sizes = leaf_sizes.iter().filter(|&&n| n > 0).count();
        assert!(sizes >= 3, "leaf sizes {leaf_sizes:?}");
    }

    /// A soup of `n` random triangles in the cube [0, 4]^3, a third of them long and thin.
    fn soup(n: usize, seed: u64) -> Vec<[Vec3; 3]> {
        let mut rng = crate::rng::SampleRng::new(seed, 0, 0);
        let mut p = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        (0..n)
            .map(|i| {
                let a = p() * 4.0;
                if i % 3 == 0 {
                    let along = (p() - 0.5).normalize() * 3.0;
                    [a, a + along, a + along * 0.5 + (p() - 0.5) * 0.02]
                } else {
                    [a, a + (p() - 0.5) * 0.4, a + (p() - 0.5) * 0.4]
                }
            })
            .collect()
    }

    /// The collapsed tree of a triangle soup (overlapping, long thin and small triangles, so
    /// leaves of every size and crowded boxes) answers every query as brute force does, and the
    /// batch query as one query per ray.
    #[test]
    fn soup_queries_match_brute_force() {
        for (n, seed) in [(1, 1), (5, 2), (9, 3), (40, 4), (700, 5)] {
            let tris = soup(n, seed);
            let bvh = TriangleBvh::build(&tris);
            let mut rng = crate::rng::SampleRng::new(seed, 1, 0);
            let mut p = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let mut rays = Vec::new();
            for i in 0..600 {
                let o = p() * 6.0 - 1.0;
                // Half the rays aimed near a triangle's centroid, half anywhere in the cube.
                let [a, b, c] = tris[i % n];
                let aim = if i % 2 == 0 {
                    (a + b + c) / 3.0 + (p() - 0.5) * 0.1
                } else {
                    p() * 4.0
                };
                rays.push(Ray::new(o, (aim - o).normalize()));
            }
            let mut hits = 0;
            for t_max in [f32::INFINITY, 3.0, 0.7] {
                for ray in &rays {
                    hits += usize::from(check(&bvh, &tris, ray, t_max));
                }
                let mut batch: Vec<bool> = (0..rays.len()).map(|i| i % 7 == 0).collect();
                bvh.occluded_batch(&rays, t_max, &mut batch);
                for (i, ray) in rays.iter().enumerate() {
                    assert_eq!(batch[i], i % 7 == 0 || bvh.is_occluded(ray, t_max));
                }
                let mut portable = vec![false; rays.len()];
                bvh.occluded_batch_with(&rays, t_max, &mut portable, &Portable);
                for (i, ray) in rays.iter().enumerate() {
                    assert_eq!(portable[i], bvh.is_occluded(ray, t_max));
                }
            }
            assert!(hits > 20, "{n} triangles: {hits} hits");
        }
    }
}
