//! Every `World` query checked against an independent brute-force oracle.
//!
//! The oracle loops over all primitives with its own intersection code in f64: Möller and
//! Trumbore's ray/triangle test ("Fast, minimum storage ray/triangle intersection", JGT 1997)
//! with the inside test done on signed distances to the edges, the ray/sphere quadratic through
//! the closest approach of the line to the centre, and the ray/plane formula. None of it shares
//! code with `obvhs` or `patina_ref_tracer::geometry`.
//!
//! Rays come in kinds that stress different paths: from outside towards the object, from
//! outside in random directions (most miss: an unbounded miss must not count as occluded, the
//! bug this file was written for), from inside, from exactly on a surface, grazing surfaces,
//! axis-aligned (negative-zero components), and nearly parallel to a surface with a normal
//! component down to f32 denormals (a plane is then met beyond `f32::MAX`, which is a miss). Each ray is asked for the closest hit and for
//! occlusion with `t_max` infinite, random, and just short of and just past the true hit.
//!
//! f32 arithmetic cannot decide every case the same way as f64, so a candidate primitive is
//! *ambiguous* when the ray passes within a tolerance of one of its edges (error of the
//! barycentric test grows as 1/cos of the incidence angle), grazes it (|cos| < 1e-4 for
//! triangles and planes, the line within 1e-5 relative of a sphere's radius), meets it at
//! |t| within tolerance of 0 (the origin lies on it) or of `t_max`. An ambiguous candidate may
//! be reported or not; every definite one must be, and a reported hit must be the closest
//! definite one or an ambiguous one no farther (same object and primitive, `t`, point, normal,
//! side and barycentrics). Queries with ambiguous candidates are counted per reason; those left
//! undecided by edges, grazing or `t_max` are bounded per ray kind (2-3% of queries for ordinary
//! rays, 80% for grazing and nearly parallel ones). A self-hit at the origin of a ray that
//! starts on a surface is accepted and counted but not bounded: every such ray has one.

use crate::shapes;

use std::fmt::Write as _;
use std::path::Path;

use crate::shapes::TestRng;
use glam::{DVec3, Vec3};
use patina_ref_tracer::geometry::{Hit, Mesh, Plane, Ray, Sphere, World, WorldBuilder};

/// One primitive as the oracle sees it: which object and primitive the world would report.
#[derive(Clone, Copy, Debug)]
enum Prim {
    Triangle {
        object: u32,
        index: u32,
        v: [DVec3; 3],
    },
    Sphere {
        object: u32,
        center: DVec3,
        radius: f64,
    },
    Plane {
        object: u32,
        point: DVec3,
        normal: DVec3,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Doubt {
    Edge,
    Grazing,
    Origin,
    TMax,
}

/// A place where the ray meets (or nearly meets) a primitive.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    prim: usize,
    t: f64,
    /// Tolerance on `t` for this candidate.
    tol: f64,
    doubt: Option<Doubt>,
    /// Unit geometric normal at the point (triangle winding, sphere outward, plane normal).
    normal: DVec3,
    /// Barycentrics (b1, b2) for triangles, and their tolerance.
    bary: (f64, f64),
    bary_tol: f64,
}

/// Relative precision of ray parameters the f32 code is held to (about 170 f32 ulps).
const REL: f64 = 1e-5;
/// Relative width of the band around triangle edges where the inside test may go either way
/// (about 30 f32 ulps of the coordinates, divided by the cosine of incidence).
const REL_EDGE: f64 = 2e-6;

struct Oracle {
    prims: Vec<Prim>,
    /// Size of the scene: tolerances scale with it.
    scale: f64,
}

fn d3(v: Vec3) -> DVec3 {
    v.as_dvec3()
}

impl Oracle {
    /// Candidates of every primitive for the ray (o, d), unit d, for `t` anywhere on the line.
    fn candidates(&self, o: DVec3, d: DVec3) -> Vec<Candidate> {
        let mut out = Vec::new();
        for (i, p) in self.prims.iter().enumerate() {
            match *p {
                Prim::Triangle { v: [a, b, c], .. } => {
                    let e1 = b - a;
                    let e2 = c - a;
                    let n = e1.cross(e2);
                    let area2 = n.length();
                    if area2 == 0.0 {
                        continue;
                    }
                    let nu = n / area2;
                    let cos = nu.dot(d).abs();
                    let size = 1.0 + o.abs().max_element() + a.abs().max_element();
                    // Möller-Trumbore: solve o + t d = a + b1 e1 + b2 e2.
                    let pvec = d.cross(e2);
                    let det = e1.dot(pvec);
                    if det == 0.0 {
                        // Exactly parallel: doubtful only if the ray runs in the plane.
                        if nu.dot(o - a).abs() < REL * size {
                            out.push(Candidate {
                                prim: i,
                                t: ((a + b + c) / 3.0 - o).dot(d),
                                tol: f64::INFINITY,
                                doubt: Some(Doubt::Grazing),
                                normal: nu,
                                bary: (0.0, 0.0),
                                bary_tol: 0.0,
                            });
                        }
                        continue;
                    }
                    let inv = 1.0 / det;
                    let s = o - a;
                    let b1 = s.dot(pvec) * inv;
                    let qvec = s.cross(e1);
                    let b2 = d.dot(qvec) * inv;
                    let t = e2.dot(qvec) * inv;
                    let q = o + d * t;
                    let m = edge_distance([a, b, c], nu, q);
                    // The f32 barycentrics err by about eps |s| / cos in world units: a ray passing
                    // within eps |s| (3D distance ~ |m| cos) of the boundary can go either way.
                    let edge_tol = REL_EDGE * (size + s.length()) / cos;
                    let max_edge = e1.length().max(e2.length()).max((c - b).length());
                    let tol = 10.0 * REL * (size + t.abs()) / cos;
                    if m < -edge_tol {
                        continue;
                    }
                    // A self-hit at the origin is doubtful whatever the edges say (grazing rays aside).
                    let doubt = if cos < 1e-4 && m < edge_tol {
                        Some(Doubt::Grazing)
                    } else if t.abs() <= tol {
                        Some(Doubt::Origin)
                    } else if m < edge_tol {
                        Some(Doubt::Edge)
                    } else {
                        None
                    };
                    out.push(Candidate {
                        prim: i,
                        t,
                        tol,
                        doubt,
                        normal: nu,
                        bary: (b1, b2),
                        bary_tol: 1e-4 + 10.0 * edge_tol * max_edge / area2,
                    });
                }
                Prim::Sphere { center, radius, .. } => {
                    let oc = o - center;
                    let b = oc.dot(d);
                    let perp = oc - d * b;
                    let dl = perp.length();
                    let size = radius + o.abs().max_element() + center.abs().max_element();
                    let tol = 10.0 * REL * (size + b.abs());
                    if (dl - radius).abs() < REL * size {
                        let t = -b;
                        out.push(Candidate {
                            prim: i,
                            t,
                            tol: tol + (REL * size * radius).sqrt() * 4.0,
                            doubt: Some(Doubt::Grazing),
                            normal: (o + d * t - center).normalize(),
                            bary: (0.0, 0.0),
                            bary_tol: 0.0,
                        });
                        continue;
                    }
                    if dl > radius {
                        continue;
                    }
                    let h = ((radius - dl) * (radius + dl)).sqrt();
                    for t in [-b - h, -b + h] {
                        // Tolerance grows as the ray approaches tangency (dt/dr ~ r/h).
                        let tol = tol + 10.0 * REL * size * radius / h;
                        out.push(Candidate {
                            prim: i,
                            t,
                            tol,
                            doubt: (t.abs() <= tol).then_some(Doubt::Origin),
                            normal: (o + d * t - center) / radius,
                            bary: (0.0, 0.0),
                            bary_tol: 0.0,
                        });
                    }
                }
                Prim::Plane { point, normal, .. } => {
                    let denom = normal.dot(d);
                    let size = 1.0 + o.abs().max_element() + point.abs().max_element();
                    if denom.abs() < 1e-4 {
                        let t = normal.dot(point - o) / denom;
                        // The world works in f32: a plane farther than f32::MAX is missed (the
                        // reported bug returned t = inf as a hit), within a factor 4 of it either
                        // answer is allowed, and nearer it is a grazing hit of uncertain t.
                        let far = f64::from(f32::MAX);
                        if t.is_nan() || t.abs() >= 4.0 * far {
                            continue;
                        }
                        out.push(Candidate {
                            prim: i,
                            t,
                            tol: f64::INFINITY,
                            doubt: Some(Doubt::Grazing),
                            normal,
                            bary: (0.0, 0.0),
                            bary_tol: 0.0,
                        });
                        continue;
                    }
                    let t = normal.dot(point - o) / denom;
                    let tol = 10.0 * REL * (size + t.abs()) / denom.abs();
                    out.push(Candidate {
                        prim: i,
                        t,
                        tol,
                        doubt: (t.abs() <= tol).then_some(Doubt::Origin),
                        normal,
                        bary: (0.0, 0.0),
                        bary_tol: 0.0,
                    });
                }
            }
        }
        out
    }

    /// Identity of the primitive as the world reports it: (object, primitive index).
    fn id(&self, prim: usize) -> (u32, u32) {
        match self.prims[prim] {
            Prim::Triangle { object, index, .. } => (object, index),
            Prim::Sphere { object, .. } | Prim::Plane { object, .. } => (object, 0),
        }
    }
}

/// Smallest signed distance from `q` (in the triangle's plane) to the triangle's edge lines,
/// positive inside.
fn edge_distance([a, b, c]: [DVec3; 3], nu: DVec3, q: DVec3) -> f64 {
    [(a, b), (b, c), (c, a)]
        .iter()
        .map(|&(p0, p1)| {
            let e = p1 - p0;
            e.cross(q - p0).dot(nu) / e.length()
        })
        .fold(f64::INFINITY, f64::min)
}

/// What the oracle allows for one query.
struct Verdict {
    /// Closest definite hit (`None`: no definite hit in range).
    definite: Option<Candidate>,
    /// Candidates the world may report instead of (or as well as) the definite one.
    acceptable: Vec<Candidate>,
    /// The reasons the answer is not decided (indexed by `Doubt as usize`).
    doubts: [bool; 4],
}

fn verdict(cands: &[Candidate], t_max: f64) -> Verdict {
    let mut cands: Vec<Candidate> = cands.to_vec();
    // Near t_max, a definite candidate becomes doubtful.
    for c in &mut cands {
        if c.doubt.is_none() && t_max.is_finite() && (c.t - t_max).abs() <= c.tol {
            c.doubt = Some(Doubt::TMax);
        }
    }
    let definite = cands
        .iter()
        .filter(|c| c.doubt.is_none() && c.t > 0.0 && c.t <= t_max)
        .min_by(|a, b| a.t.total_cmp(&b.t))
        .copied();
    let t_def = definite.map_or(f64::INFINITY, |c| c.t);
    let mut acceptable: Vec<Candidate> = Vec::new();
    let mut doubts = [false; 4];
    for c in &cands {
        let in_range = c.t > -c.tol && c.t <= t_max + c.tol && c.t <= t_def + c.tol;
        if !in_range {
            continue;
        }
        match c.doubt {
            Some(d) => {
                acceptable.push(*c);
                doubts[d as usize] = true;
            }
            None => {
                if (c.t - t_def).abs() <= c.tol.max(definite.map_or(0.0, |d| d.tol)) {
                    acceptable.push(*c);
                }
            }
        }
    }
    Verdict {
        definite,
        acceptable,
        doubts,
    }
}

#[derive(Default)]
struct Tally {
    rays: usize,
    queries: usize,
    definite_hits: usize,
    definite_misses: usize,
    doubtful: [usize; 4],
    bounded: usize,
    failed: usize,
    failures: Vec<String>,
}

impl Tally {
    /// Queries left undecided by edges, grazing or `t_max` (not by a self-hit at the origin,
    /// which every ray starting on a surface has and which is handled by accepting it).
    fn bounded_doubtful(&self) -> usize {
        self.bounded
    }

    fn fail(&mut self, msg: String) {
        self.failed += 1;
        if self.failures.len() < 12 {
            self.failures.push(msg);
        } else if self.failures.len() == 12 {
            self.failures.push("...".into());
        }
    }
}

/// Checks `world.intersect` and `world.is_occluded` for one ray and `t_max`.
fn check_query(
    oracle: &Oracle,
    world: &World,
    ray: &Ray,
    cands: &[Candidate],
    t_max: f32,
    tally: &mut Tally,
    label: &str,
) {
    tally.queries += 1;
    let v = verdict(cands, f64::from(t_max));
    let (o, d) = (d3(ray.origin), d3(ray.direction));
    let describe = || {
        format!(
            "{label}: ray {:?} -> {:?}, t_max {t_max}",
            ray.origin, ray.direction
        )
    };

    // Occlusion.
    let occluded = world.is_occluded(ray, t_max);
    match (&v.definite, v.acceptable.is_empty()) {
        (Some(c), _) => {
            if !occluded {
                tally.fail(format!(
                    "{}: not occluded, but {:?} is hit at t = {}",
                    describe(),
                    oracle.id(c.prim),
                    c.t
                ));
            }
        }
        (None, true) => {
            if occluded {
                tally.fail(format!("{}: occluded, but nothing is hit", describe()));
            }
        }
        (None, false) => {} // only doubtful candidates: either answer is allowed
    }

    // Closest hit.
    let hit = world.intersect(ray, t_max);
    for (count, &d) in tally.doubtful.iter_mut().zip(&v.doubts) {
        *count += usize::from(d);
    }
    let undecided = v.doubts[Doubt::Edge as usize]
        || v.doubts[Doubt::Grazing as usize]
        || v.doubts[Doubt::TMax as usize];
    if undecided {
        tally.bounded += 1;
    } else if v.doubts[Doubt::Origin as usize] {
        // Counted above; the definite answer (if any) is still checked.
    } else if v.definite.is_some() {
        tally.definite_hits += 1;
    } else {
        tally.definite_misses += 1;
    }
    match hit {
        None => {
            if let Some(c) = v.definite {
                tally.fail(format!(
                    "{}: no hit, but {:?} is hit at t = {}",
                    describe(),
                    oracle.id(c.prim),
                    c.t
                ));
            }
        }
        Some(h) => {
            let id = (h.object, h.primitive);
            let t = f64::from(h.t);
            let matched = v
                .acceptable
                .iter()
                .find(|c| oracle.id(c.prim) == id && (c.t - t).abs() <= c.tol);
            match matched {
                None => tally.fail(format!(
                    "{}: hit {id:?} at t = {t}, oracle: definite {:?}, acceptable {:?}",
                    describe(),
                    v.definite.map(|c| (oracle.id(c.prim), c.t)),
                    v.acceptable
                        .iter()
                        .map(|c| (oracle.id(c.prim), c.t, c.doubt))
                        .collect::<Vec<_>>()
                )),
                Some(c) => check_hit_record(oracle, &h, c, o, d, tally, &describe()),
            }
        }
    }
}

/// The hit record agrees with the oracle's point, normal, side and barycentrics.
fn check_hit_record(
    oracle: &Oracle,
    h: &Hit,
    c: &Candidate,
    o: DVec3,
    d: DVec3,
    tally: &mut Tally,
    what: &str,
) {
    if c.doubt.is_some() {
        return;
    }
    let p = o + d * c.t;
    let size = 1.0 + p.abs().max_element() + o.abs().max_element();
    if (d3(h.position) - p).length() > c.tol + 10.0 * REL * size {
        tally.fail(format!("{what}: position {} vs {p}", h.position));
    }
    let n = d3(h.geometric_normal);
    if (n - c.normal).length() > 1e-3 {
        tally.fail(format!("{what}: normal {n} vs {}", c.normal));
    }
    if h.front_face != (c.normal.dot(d) < 0.0) {
        tally.fail(format!("{what}: front_face {} wrong", h.front_face));
    }
    if let Prim::Triangle { .. } = oracle.prims[c.prim] {
        let (b1, b2) = (f64::from(h.barycentric.x), f64::from(h.barycentric.y));
        if (b1 - c.bary.0).abs() > c.bary_tol || (b2 - c.bary.1).abs() > c.bary_tol {
            tally.fail(format!("{what}: barycentric ({b1}, {b2}) vs {:?}", c.bary));
        }
    }
}

/// How rays of one kind are made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Towards,
    OutsideRandom,
    Inside,
    OnSurface,
    Grazing,
    AxisAligned,
    NearlyParallel,
}

const KINDS: [Kind; 7] = [
    Kind::Towards,
    Kind::OutsideRandom,
    Kind::Inside,
    Kind::OnSurface,
    Kind::Grazing,
    Kind::AxisAligned,
    Kind::NearlyParallel,
];

struct Scene {
    name: &'static str,
    world: World,
    oracle: Oracle,
    lo: DVec3,
    hi: DVec3,
}

/// Builds a world and the oracle's view of it from meshes, spheres and planes.
fn scene(name: &'static str, meshes: Vec<Mesh>, spheres: &[Sphere], planes: &[Plane]) -> Scene {
    let mut b = WorldBuilder::new();
    let mut prims = Vec::new();
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for m in meshes {
        let (mlo, mhi) = m.bounds();
        lo = lo.min(d3(mlo));
        hi = hi.max(d3(mhi));
        let tris: Vec<[Vec3; 3]> = (0..m.triangles.len())
            .map(|t| m.triangle_positions(t))
            .collect();
        let object = b.add_mesh(m);
        for (index, t) in tris.iter().enumerate() {
            prims.push(Prim::Triangle {
                object,
                index: index as u32,
                v: t.map(d3),
            });
        }
    }
    for s in spheres {
        lo = lo.min(d3(s.center - s.radius));
        hi = hi.max(d3(s.center + s.radius));
        let object = b.add_sphere(*s);
        prims.push(Prim::Sphere {
            object,
            center: d3(s.center),
            radius: f64::from(s.radius),
        });
    }
    for p in planes {
        let object = b.add_plane(*p);
        prims.push(Prim::Plane {
            object,
            point: d3(p.point),
            normal: d3(p.normal),
        });
    }
    let scale = (hi - lo).length();
    Scene {
        name,
        world: b.build(),
        oracle: Oracle { prims, scale },
        lo,
        hi,
    }
}

/// A random point on a random primitive of a random object (objects equally likely, so that a
/// lone sphere or plane gets as many rays as a mesh), with the unit normal there.
fn surface_point(s: &Scene, rng: &mut TestRng) -> (DVec3, DVec3) {
    let objects = s.world.object_count() as u32;
    let object = rng.index(objects as usize) as u32;
    let owned: Vec<usize> = (0..s.oracle.prims.len())
        .filter(|&i| s.oracle.id(i).0 == object)
        .collect();
    match s.oracle.prims[owned[rng.index(owned.len())]] {
        Prim::Triangle { v: [a, b, c], .. } => {
            let (mut u, mut w) = (rng.f64(), rng.f64());
            if u + w > 1.0 {
                (u, w) = (1.0 - u, 1.0 - w);
            }
            (
                a + (b - a) * u + (c - a) * w,
                (b - a).cross(c - a).normalize(),
            )
        }
        Prim::Sphere { center, radius, .. } => {
            let n = rng.unit();
            (center + n * radius, n)
        }
        Prim::Plane { point, normal, .. } => {
            let (t, b) = normal.any_orthonormal_pair();
            let r = 0.5 * s.oracle.scale;
            (point + t * rng.range(-r, r) + b * rng.range(-r, r), normal)
        }
    }
}

fn make_ray(s: &Scene, kind: Kind, rng: &mut TestRng) -> Ray {
    let centre = (s.lo + s.hi) * 0.5;
    let scale = s.oracle.scale;
    let in_box = |rng: &mut TestRng| {
        DVec3::new(
            rng.range(s.lo.x, s.hi.x),
            rng.range(s.lo.y, s.hi.y),
            rng.range(s.lo.z, s.hi.z),
        )
    };
    let (o, d) = match kind {
        Kind::Towards => {
            let o = centre + rng.unit() * (0.75 * scale);
            (o, (in_box(rng) - o).normalize())
        }
        Kind::OutsideRandom => (centre + rng.unit() * (0.75 * scale), rng.unit()),
        Kind::Inside => {
            let o = centre + (in_box(rng) - centre) * 0.9;
            (o, rng.unit())
        }
        Kind::OnSurface => {
            let (p, _) = surface_point(s, rng);
            (p, rng.unit())
        }
        Kind::Grazing => {
            let (p, n) = surface_point(s, rng);
            let (t, b) = n.any_orthonormal_pair();
            let a = rng.range(0.0, std::f64::consts::TAU);
            let tilt = 10f64.powf(-rng.range(1.0, 6.0)) * if rng.f64() < 0.5 { -1.0 } else { 1.0 };
            let d = (t * a.cos() + b * a.sin() + n * tilt).normalize();
            (p - d * (rng.range(0.05, 0.5) * scale), d)
        }
        Kind::NearlyParallel => {
            // Off a surface, running along its tangent plane with a normal component down to
            // f32's denormals: a plane is then met beyond f32::MAX, or not at all.
            let (p, n) = surface_point(s, rng);
            let (t, b) = n.any_orthonormal_pair();
            let a = rng.range(0.0, std::f64::consts::TAU);
            let sign = if rng.f64() < 0.5 { -1.0 } else { 1.0 };
            let tiny = 10f64.powf(-rng.range(20.0, 44.0)) * sign;
            let along = t * a.cos() + b * a.sin();
            let o = p + n * (rng.range(0.01, 0.1) * scale) - along * (0.3 * scale);
            let d = along.as_vec3().normalize() + n.as_vec3() * tiny as f32;
            return Ray::new(o.as_vec3(), d);
        }
        Kind::AxisAligned => {
            let axes = [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::X, -Vec3::Y, -Vec3::Z];
            let d = axes[rng.index(6)];
            return Ray::new(
                in_box(rng).as_vec3() - d * (0.5 * scale) as f32 * rng.f64() as f32,
                d,
            );
        }
    };
    Ray::new(o.as_vec3(), d.as_vec3().normalize())
}

/// Runs `rays` rays of every kind against the scene; returns a report and panics on failure.
/// `max_doubtful` bounds the fraction of doubtful queries per kind (grazing rays get
/// `max_doubtful_grazing`).
fn run(s: &Scene, rays: usize, seed: u64, max_doubtful: f64, max_doubtful_grazing: f64) {
    let mut report = String::new();
    let mut failures = Vec::new();
    let (mut total_queries, mut total_hits, mut total_misses) = (0, 0, 0);
    for kind in KINDS {
        let mut rng = TestRng::new(seed ^ (kind as u64) << 32);
        let mut tally = Tally::default();
        for _ in 0..rays {
            let ray = make_ray(s, kind, &mut rng);
            tally.rays += 1;
            let cands = s.oracle.candidates(d3(ray.origin), d3(ray.direction));
            let label = format!("{} {kind:?}", s.name);
            check_query(
                &s.oracle,
                &s.world,
                &ray,
                &cands,
                f32::INFINITY,
                &mut tally,
                &label,
            );
            let random_t = (rng.range(0.0, 1.5) * s.oracle.scale) as f32;
            check_query(
                &s.oracle, &s.world, &ray, &cands, random_t, &mut tally, &label,
            );
            // Just short of and just past the closest definite hit: t_max must be respected.
            let v = verdict(&cands, f64::INFINITY);
            if let Some(c) = v.definite {
                let step = (0.01 * c.t).max(4.0 * c.tol);
                for t in [c.t - step, c.t + step] {
                    if t > 0.0 {
                        check_query(
                            &s.oracle, &s.world, &ray, &cands, t as f32, &mut tally, &label,
                        );
                    }
                }
            }
        }
        let doubtful = tally.bounded_doubtful() as f64 / tally.queries as f64;
        total_queries += tally.queries;
        total_hits += tally.definite_hits;
        total_misses += tally.definite_misses;
        let bound = if matches!(kind, Kind::Grazing | Kind::NearlyParallel) {
            max_doubtful_grazing
        } else {
            max_doubtful
        };
        let _ = writeln!(
            report,
            "{} {kind:?}: {} rays, {} queries: {} definite hits, {} definite misses, doubtful \
             edge/grazing/origin/t_max {:?}; undecided {:.2}% (bound {:.0}%)",
            s.name,
            tally.rays,
            tally.queries,
            tally.definite_hits,
            tally.definite_misses,
            tally.doubtful,
            100.0 * doubtful,
            100.0 * bound
        );
        if tally.failed > 0 {
            failures.push(format!(
                "{} {kind:?}: {} of {} queries disagree with the oracle",
                s.name, tally.failed, tally.queries
            ));
        }
        if doubtful > bound {
            failures.push(format!(
                "{} {kind:?}: {:.2}% of queries doubtful, more than {:.0}%",
                s.name,
                100.0 * doubtful,
                100.0 * bound
            ));
        }
        failures.extend(tally.failures);
    }
    // The checks must decide most queries both ways: hits and misses (the bug was misses).
    if total_hits * 10 < total_queries || total_misses * 10 < total_queries {
        failures.push(format!(
            "too few decided queries: {total_hits} hits, {total_misses} misses of {total_queries}"
        ));
    }
    assert!(
        failures.is_empty(),
        "{report}\n{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    println!("{report}");
}

#[test]
fn icosphere_queries_match_brute_force() {
    let s = scene(
        "icosphere",
        vec![shapes::icosphere(Vec3::new(0.3, -0.2, 0.1), 1.0, 3)],
        &[],
        &[],
    );
    run(&s, 1500, 1, 0.02, 0.8);
}

#[test]
fn cube_queries_match_brute_force() {
    let s = scene(
        "cube",
        vec![shapes::cuboid(
            Vec3::new(-1.0, -0.5, -2.0),
            Vec3::new(1.0, 1.5, 0.5),
        )],
        &[],
        &[],
    );
    run(&s, 1500, 2, 0.02, 0.8);
}

#[test]
fn thin_strip_queries_match_brute_force() {
    let s = scene("strip", vec![shapes::strip(10.0, 0.02, 0.3, 200)], &[], &[]);
    run(&s, 1500, 3, 0.03, 0.8);
}

#[test]
fn mixed_meshes_spheres_and_planes_match_brute_force() {
    // Overlapping objects of every kind, so closest-hit ordering between the BVH and the
    // analytic shapes matters, plus a tilted infinite plane that most random rays reach.
    let s = scene(
        "mixed",
        vec![
            shapes::icosphere(Vec3::new(0.0, 0.0, 0.0), 1.0, 2),
            shapes::cuboid(Vec3::new(0.5, -0.5, -0.5), Vec3::new(2.0, 0.5, 0.5)),
        ],
        &[
            Sphere {
                center: Vec3::new(-1.2, 0.3, 0.2),
                radius: 0.7,
            },
            Sphere {
                center: Vec3::new(1.5, 0.8, 0.0),
                radius: 0.4,
            },
        ],
        &[
            Plane {
                point: Vec3::new(0.0, -1.2, 0.0),
                normal: Vec3::new(0.1, 1.0, 0.05).normalize(),
            },
            // An axis-aligned ceiling, which nearly parallel rays meet beyond f32::MAX.
            Plane {
                point: Vec3::new(0.0, 3.0, 0.0),
                normal: -Vec3::Y,
            },
        ],
    );
    run(&s, 1500, 4, 0.02, 0.8);
}

#[test]
#[ignore = "slow tier (4 s; the icosphere and mixed scenes cover the same queries): .ci/run runs it, `cargo test --workspace -- --ignored`"]
fn statue_queries_match_brute_force() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/maria.obj");
    let mesh = Mesh::load_obj(&path).unwrap();
    assert!(mesh.triangles.len() > 10_000);
    let s = scene("maria", vec![mesh], &[], &[]);
    run(&s, 400, 5, 0.02, 0.8);
}
