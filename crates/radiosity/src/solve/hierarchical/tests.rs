//! Hierarchical radiosity against the full-matrix solve of the same mesh (its brute-force twin),
//! closed-form energy identities, link growth and determinism.

use super::tree::{NodeId, Tree};
use super::*;
use crate::enums::{FormFactorMethod, Solver};
use crate::solve::{EnergyBalance, Silent, StopFlag, solve as solve_any};
use crate::testing;

/// The hierarchy alone: elements keep what the push gives them.
fn settings(epsilon: f32) -> SolveSettings {
    let mut s = testing::solve_settings(Solver::Hierarchical, FormFactorMethod::RayCast, 1e-6);
    s.hierarchical = HierarchicalSettings {
        epsilon,
        min_area: 0.0,
        tolerance: 1e-5,
        final_gather: None,
    };
    s
}

/// The hierarchy and its final gather (the default).
fn gathered(epsilon: f32) -> SolveSettings {
    let mut s = settings(epsilon);
    s.hierarchical.final_gather = Some(FinalGather::default());
    s
}

/// Area-weighted relative L1 distance Σ|B − B_ref|·A / Σ B_ref·A (channel sums).
fn relative_error(mesh: &Mesh, b: &[Rgb], reference: &[Rgb]) -> f64 {
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for ((e, x), y) in mesh.elements.iter().zip(b).zip(reference) {
        num += (power((*x - *y).abs()) * e.area) as f64;
        den += (power(*y) * e.area) as f64;
    }
    num / den
}

#[test]
fn tree_is_valid_and_samples_by_area_like_a_linear_scan() {
    let scene = testing::prepare(&testing::closed_room(0.5));
    let mesh = testing::mesh(&scene, 0.1, 0.2);
    let tree = Tree::build(&mesh);
    tree.validate(&mesh).unwrap();
    assert_eq!(
        tree.nodes.len(),
        2 * mesh.elements.len() - 1,
        "a binary tree over n leaves"
    );
    // Brute force: walk the node's elements accumulating area.
    for id in [0u32, 1, 5, 17] {
        let node = tree.node(NodeId(id));
        for u in [0.0f32, 0.13, 0.5, 0.77, 0.999] {
            let target = u as f64 * node.area as f64;
            let mut acc = 0.0f64;
            let mut expected = tree.leaf_elements[node.end as usize - 1];
            for k in node.first..node.end {
                let e = tree.leaf_elements[k as usize];
                acc += mesh.elements[e.0 as usize].area as f64;
                if acc > target {
                    expected = e;
                    break;
                }
            }
            assert_eq!(tree.element_at(NodeId(id), u), expected, "node {id} at {u}");
        }
    }
}

/// The Gauss–Seidel solution on the full element matrix (ray-cast engine, same seed and rays).
fn full_matrix(scene: &PreparedScene, mesh: &Mesh) -> Vec<Rgb> {
    let s = testing::solve_settings(Solver::GaussSeidel, FormFactorMethod::RayCast, 1e-7);
    solve_any(scene, mesh, &s, &Silent).unwrap().radiosity
}

#[test]
fn agrees_with_the_full_matrix_and_the_error_falls_with_epsilon() {
    let scene = testing::prepare(&testing::closed_room(0.7));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let reference = full_matrix(&scene, &mesh);
    let mut previous = f64::INFINITY;
    for epsilon in [0.3f32, 0.1, 0.03, 0.01, 0.003] {
        let sol = solve_any(&scene, &mesh, &settings(epsilon), &Silent).unwrap();
        let err = relative_error(&mesh, &sol.radiosity, &reference);
        let h = sol.stats.hierarchy.unwrap();
        eprintln!(
            "ε {epsilon}: error {err:.5}, {} links, {} iterations",
            h.links, sol.stats.iterations
        );
        // A link is accepted once its bound on carried radiosity is below ε·B̄₀; at a fixed
        // distance that bound grows with the source's area, so accepted nodes have size
        // ∝ √ε, and the error of pushing a constant over them falls like their size. 0.5·√ε
        // is that law with 3–10× margin at these five points (measured 0.080 at ε = 0.3 and
        // 0.0019 at ε = 0.003).
        assert!(err < 0.5 * (epsilon as f64).sqrt(), "ε {epsilon}: error {err}");
        assert!(err < previous, "ε {epsilon}: error {err} did not fall below {previous}");
        previous = err;
    }
    // Refined to the elements everywhere, links are the matrix's element pairs with the same
    // kernel and seed: only the stopping tolerances (1e-5 and 1e-7) separate the solutions.
    let sol = solve_any(&scene, &mesh, &settings(1e-9), &Silent).unwrap();
    let err = relative_error(&mesh, &sol.radiosity, &reference);
    assert!(err < 1e-3, "fully refined: error {err}");
}

#[test]
fn furnace_gives_e_over_one_minus_rho() {
    let (rho, e) = (0.6f32, 2.0f32);
    let scene = testing::prepare(&testing::furnace_box(1.0, rho, e));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let expected = e / (1.0 - rho);
    let epsilon = 0.01;
    let sol = solve_any(&scene, &mesh, &settings(epsilon), &Silent).unwrap();
    let (mean, worst) = testing::furnace_mean_and_worst(&mesh, &sol.radiosity, expected);
    // In the furnace every B is equal, so B depends only on how well each element's inherited
    // links tile its hemisphere. Receiver-averaged transfers conserve power on average (mean
    // within ε), while an element at a node's edge inherits its node's average coverage: each
    // link errs by at most ε·B̄₀ of carried radiosity, and (1 − ρ)⁻¹ = 2.5 amplifies what a few
    // such links add up to; 10ε bounds it (measured 3.0 % at ε = 0.01, mean 0.08 %; 5.0 % and
    // 0.02 % with area-weighted push and pull).
    eprintln!("furnace: mean {mean} vs {expected}, worst element off by {worst}");
    assert!(
        (mean - expected).abs() / expected < epsilon,
        "mean B {mean} vs {expected}"
    );
    assert!(worst < 10.0 * epsilon, "worst element off by {worst}");
}

#[test]
fn closed_room_radiates_emitted_power_over_one_minus_rho() {
    let rho = 0.5;
    let scene = testing::prepare(&testing::closed_room(rho));
    let mesh = testing::mesh(&scene, 0.05, 0.2);
    for (epsilon, gather) in [(0.03f32, false), (0.01, false), (0.03, true), (0.01, true)] {
        let s = if gather { gathered(epsilon) } else { settings(epsilon) };
        let sol = solve_any(&scene, &mesh, &s, &Silent).unwrap();
        let balance = EnergyBalance::of(&scene, &mesh, &sol);
        let expected = balance.emitted / (1.0 - rho);
        let err = ((balance.radiated - expected) / expected).abs().max_element();
        // Power goes astray where coarse light meets occlusion inside a receiver (the floor under
        // the block, the ceiling behind the lamp): pushed into the hidden part it re-emits into
        // back faces. Sharing it by reach, and pulling with the same weights, keeps what a node
        // sends consistent with what it receives; the rest is the transfers' sampling error,
        // which the oracle bounds by ε·B̄₀ a link. Measured 0.07 % at ε = 0.03 and 0.20 % at 0.01
        // (1.06 % and 0.49 % with area-weighted push and pull); ε/3 bounds it. The final gather
        // re-evaluates the last bounce from the same sources, with its own rays: 0.13 % and
        // 0.19 %.
        eprintln!("closed room ε {epsilon} (gather {gather}): power error {err}");
        assert!(
            err < epsilon / 3.0,
            "ε {epsilon}: radiated {} vs Φ/(1 − ρ) = {expected} (err {err})",
            balance.radiated
        );
        // What is not radiated was absorbed: nothing escapes a closed room (no ray leaves it;
        // 1e-4 allows a few rays through seams), and the links' error shows as deficit.
        assert!((balance.escaped / balance.emitted).max_element() < 1e-4, "{balance:?}");
        assert!(
            (balance.deficit / balance.emitted).abs().max_element() < 2.0 * epsilon,
            "{balance:?}"
        );
    }
}

#[test]
fn same_seed_gives_the_same_solution_on_one_and_two_threads() {
    let scene = testing::prepare(&testing::closed_room(0.6));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| solve_any(&scene, &mesh, &gathered(0.05), &Silent).unwrap())
    };
    let (one, two) = (run(1), run(2));
    assert!(one.stats.hierarchy.unwrap().gathered_pairs > 0);
    assert_eq!(one.radiosity, two.radiosity);
    assert_eq!(one.irradiance, two.irradiance);
    assert_eq!(one.stats.hierarchy, two.stats.hierarchy);
    assert_eq!(one.stats.rays, two.stats.rays);
}

#[test]
fn stops_cleanly_when_cancelled() {
    /// Asks to stop once the first iteration has reported.
    struct AfterFirst(std::sync::atomic::AtomicBool);
    impl Progress for AfterFirst {
        fn update(&self, _: usize, _: f32) {
            self.0.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        fn cancelled(&self) -> bool {
            self.0.load(std::sync::atomic::Ordering::Relaxed)
        }
    }
    let scene = testing::prepare(&testing::closed_room(0.6));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let sol = solve_any(&scene, &mesh, &gathered(0.05), &AfterFirst(false.into())).unwrap();
    assert!(sol.stats.cancelled);
    assert_eq!(sol.stats.iterations, 1);
    // A cancelled solve is not gathered: it returns what it had.
    assert_eq!(sol.stats.hierarchy.unwrap().gathered_pairs, 0);
    // One gather has lit the room from the lamp: every surface facing it has direct light.
    assert!(sol.radiosity.iter().all(|b| b.is_finite()));
    let lit = sol.direct_irradiance.iter().filter(|h| h.x > 0.0).count();
    assert!(
        lit > mesh.elements.len() / 2,
        "{lit} of {} elements lit",
        mesh.elements.len()
    );
    // Cancelled before anything: the emission alone, no links.
    let flag = std::sync::atomic::AtomicBool::new(true);
    let sol = solve_any(&scene, &mesh, &settings(0.05), &StopFlag(&flag)).unwrap();
    assert!(sol.stats.cancelled && sol.stats.iterations == 0);
    assert_eq!(sol.stats.hierarchy.unwrap().links, 0);
    for (b, e) in sol.radiosity.iter().zip(&mesh.elements) {
        assert_eq!(*b, e.emission);
    }
}

/// Least-squares slope of log y against log x.
fn log_log_slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x.ln(), b + y.ln()));
    let (mx, my) = (sx / n, sy / n);
    let num: f64 = points.iter().map(|(x, y)| (x.ln() - mx) * (y.ln() - my)).sum();
    let den: f64 = points.iter().map(|(x, _)| (x.ln() - mx).powi(2)).sum();
    num / den
}

#[test]
fn links_grow_linearly_while_matrix_pairs_grow_quadratically() {
    let mut links = Vec::new();
    let mut gathered_pairs = Vec::new();
    let mut pairs = Vec::new();
    for size in [1_000usize, 2_000, 4_000] {
        let desc = crate::scene::office::office(size).unwrap();
        let scene = testing::prepare(&desc);
        let mesh = crate::mesh::uniform::mesh(&scene, crate::pipeline::mesh_settings(&desc.settings).uniform);
        let n = mesh.elements.len() as f64;
        let sol = solve_any(&scene, &mesh, &gathered(0.05), &Silent).unwrap();
        let h = sol.stats.hierarchy.unwrap();
        links.push((n, h.links as f64));
        gathered_pairs.push((n, h.gathered_pairs as f64));
        // The full matrix's non-zero entries: element pairs that face each other (brute force).
        let facing = mesh
            .elements
            .iter()
            .map(|a| {
                mesh.elements
                    .iter()
                    .filter(|b| (b.center - a.center).dot(a.normal) > 0.0 && (a.center - b.center).dot(b.normal) > 0.0)
                    .count()
            })
            .sum::<usize>();
        pairs.push((n, facing as f64));
    }
    let (link_slope, pair_slope) = (log_log_slope(&links), log_log_slope(&pairs));
    // Hanrahan et al.: at a fixed ε the links per node are bounded, so the count is O(n)
    // (sub-linear here, as more of the finer elements are never reached); the facing pairs of
    // a fixed scene are a fixed fraction of n².
    assert!(link_slope < 1.2, "links grow as n^{link_slope:.2}: {links:?}");
    // The final gather's pairs (elements × links above each) grow as n log n, but are capped at
    // a fixed multiple of the links, so they grow as the links do.
    let cap = FinalGather::default().pairs_per_link as f64;
    for ((n, l), (_, p)) in links.iter().zip(&gathered_pairs) {
        assert!(
            *p > 0.0 && *p <= cap * l,
            "{n} elements: {p} gathered pairs for {l} links"
        );
    }
    assert!(pair_slope > 1.8, "matrix pairs grow as n^{pair_slope:.2}: {pairs:?}");
}

#[test]
fn clusters_keep_links_linear_in_the_number_of_small_surfaces() {
    let rho = 0.5;
    let (mut links, mut pairs) = (Vec::new(), Vec::new());
    for cubes in [64usize, 128, 256, 512] {
        let scene = testing::prepare(&testing::cube_soup(cubes, rho));
        // 0.25 m elements: each cube face is one element, the room about 1300. (At 0.5 m the
        // full matrix itself loses 4 % of the power at 512 cubes: a wall element's centre
        // undersamples the 1/r² peak of a cube just in front of it.)
        let mesh = testing::mesh(&scene, 0.25, 0.25);
        let surfaces = scene.surfaces.len() as f64;
        let sol = solve_any(&scene, &mesh, &gathered(0.05), &Silent).unwrap();
        links.push((surfaces, sol.stats.hierarchy.unwrap().links as f64));
        // Without clusters every pair of surfaces that face each other starts linked (brute force).
        let facing = scene
            .surfaces
            .iter()
            .map(|a| {
                let ca = crate::geometry::centroid(&a.vertices);
                scene
                    .surfaces
                    .iter()
                    .filter(|b| {
                        let cb = crate::geometry::centroid(&b.vertices);
                        (cb - ca).dot(a.normal) > 0.0 && (ca - cb).dot(b.normal) > 0.0
                    })
                    .count()
            })
            .sum::<usize>();
        pairs.push((surfaces, facing as f64));
        if cubes == 512 {
            // Thousands of one-element surfaces still conserve energy: the closed room's
            // identity within the same ε/3 as `closed_room_radiates_emitted_power_over_one_minus_rho`.
            let balance = EnergyBalance::of(&scene, &mesh, &sol);
            let expected = balance.emitted / (1.0 - rho);
            let err = ((balance.radiated - expected) / expected).abs().max_element();
            assert!(
                err < 0.05 / 3.0,
                "radiated {} vs Φ/(1 − ρ) = {expected}",
                balance.radiated
            );
        }
    }
    let (link_slope, pair_slope) = (log_log_slope(&links), log_log_slope(&pairs));
    eprintln!("links {links:?} (n^{link_slope:.2}), facing surface pairs n^{pair_slope:.2}");
    // Smits, Arvo & Greenberg; Sillion: clusters link distant groups of surfaces through one
    // link, so the count grows with the surfaces, not with their pairs.
    assert!(link_slope < 1.2, "links grow as s^{link_slope:.2}: {links:?}");
    assert!(
        pair_slope > 1.8,
        "facing surface pairs grow as s^{pair_slope:.2}: {pairs:?}"
    );
}

/// What cosine-weighted probe rays say about a solve's links (see [`probe_links`]).
struct Probe {
    /// Probe samples (element, ray) that reached the front of another element.
    hits: u64,
    /// Of those, pairs covered by no link, and by more than one.
    uncovered: u64,
    multiple: u64,
    /// Per element: the true factor sum Σ_j F_ij (fraction of probe rays reaching a front face).
    true_sum: Vec<f64>,
    /// Per element: Σ T over the links its leaf's ancestors receive by (what the push gives it).
    link_sum: Vec<f64>,
    /// Per link: probe estimate of the flux it should carry per unit source radiosity,
    /// Σ_{i ∈ r} A_i·F(i → s), m² (compare with T·A_r).
    true_flux: Vec<f64>,
}

/// The brute-force twin of the links' coverage and transfers: from `rays` stratified points of
/// every element, cosine-weighted rays find the element each one reaches (the probability is
/// F_ij exactly, occlusion included, with no kernel), and the link covering (i, j) is looked up
/// among all links between ancestors of the two leaves.
fn probe_links(scene: &PreparedScene, mesh: &Mesh, tree: &Tree, links: &[Link], rays: u32) -> Probe {
    use crate::form_factor::ray_cast::pair_rng;
    use rand::Rng;
    let nodes = tree.nodes.len();
    let mut parent = vec![u32::MAX; nodes];
    for (i, node) in tree.nodes.iter().enumerate() {
        if let Some([a, b]) = node.children() {
            parent[a.0 as usize] = i as u32;
            parent[b.0 as usize] = i as u32;
        }
    }
    // Each surface's top planar node.
    let mut surface_root = vec![u32::MAX; scene.surfaces.len()];
    for (i, node) in tree.nodes.iter().enumerate() {
        if let Some(s) = node.surface() {
            let p = parent[i];
            if p == u32::MAX || tree.nodes[p as usize].is_cluster() {
                surface_root[s.0 as usize] = i as u32;
            }
        }
    }
    let offsets = receiver_offsets(links, nodes);
    let inside = |e: &crate::mesh::Element, p: Vec3| {
        let poly = mesh.element_polygon(e);
        let c = poly.as_slice();
        let tol = 1e-5 * (e.area.sqrt() + 1.0);
        (0..c.len()).all(|k| (c[(k + 1) % c.len()] - c[k]).cross(p - c[k]).dot(e.normal) >= -tol)
    };
    fn find(
        tree: &Tree,
        mesh: &Mesh,
        n: NodeId,
        p: Vec3,
        inside: &dyn Fn(&crate::mesh::Element, Vec3) -> bool,
    ) -> Option<NodeId> {
        let node = tree.node(n);
        let tol = Vec3::splat(1e-4);
        if p.cmplt(node.lo - tol).any() || p.cmpgt(node.hi + tol).any() {
            return None;
        }
        match node.children() {
            None => inside(&mesh.elements[tree.leaf_element(n)?.0 as usize], p).then_some(n),
            Some([a, b]) => find(tree, mesh, a, p, inside).or_else(|| find(tree, mesh, b, p, inside)),
        }
    }
    let mut probe = Probe {
        hits: 0,
        uncovered: 0,
        multiple: 0,
        true_sum: vec![0.0; mesh.elements.len()],
        link_sum: vec![0.0; mesh.elements.len()],
        true_flux: vec![0.0; links.len()],
    };
    let eps = scene.ray_offset();
    let strata = (rays as f32).sqrt().ceil() as u32;
    for (i, e) in mesh.elements.iter().enumerate() {
        let leaf_i = tree.element_leaf[i];
        // Σ T over the receiving ancestors.
        let mut a = leaf_i.0;
        while a != u32::MAX {
            for l in &links[offsets[a as usize] as usize..offsets[a as usize + 1] as usize] {
                probe.link_sum[i] += l.transfer as f64;
            }
            a = parent[a as usize];
        }
        let mut rng = pair_rng(7, 11, i as u64, 0);
        let (u, v) = e.normal.any_orthonormal_pair();
        let poly = mesh.element_polygon(e);
        for k in 0..strata * strata {
            let x = crate::geometry::sample_cell(
                poly.as_slice(),
                ((k % strata) as f32 + rng.random::<f32>()) / strata as f32,
                ((k / strata) as f32 + rng.random::<f32>()) / strata as f32,
            );
            let (r1, r2): (f32, f32) = (rng.random(), rng.random());
            let phi = std::f32::consts::TAU * r1;
            let dir =
                (u * phi.cos() * r2.sqrt() + v * phi.sin() * r2.sqrt() + e.normal * (1.0 - r2).sqrt()).normalize();
            let Some(hit) = scene.caster.closest_hit(x + e.normal * eps, dir, f32::INFINITY) else {
                continue;
            };
            let surface = scene.triangle_surface[hit.triangle as usize];
            if dir.dot(scene.surfaces[surface.0 as usize].normal) >= 0.0 {
                continue; // a back face: no element receives it
            }
            let y = x + e.normal * eps + dir * hit.t;
            let Some(leaf_j) = find(tree, mesh, NodeId(surface_root[surface.0 as usize]), y, &inside) else {
                continue;
            };
            probe.hits += 1;
            probe.true_sum[i] += 1.0;
            let pos_j = tree.node(leaf_j).first;
            let mut covering = Vec::new();
            let mut a = leaf_i.0;
            while a != u32::MAX {
                let run = offsets[a as usize] as usize..offsets[a as usize + 1] as usize;
                for (li, l) in links[run.clone()].iter().enumerate() {
                    let s = tree.node(l.source);
                    if s.first <= pos_j && pos_j < s.end {
                        covering.push(run.start + li);
                    }
                }
                a = parent[a as usize];
            }
            match covering.len() {
                0 => probe.uncovered += 1,
                1 => probe.true_flux[covering[0]] += e.area as f64,
                _ => probe.multiple += 1,
            }
        }
        probe.true_sum[i] /= (strata * strata) as f64;
    }
    for f in &mut probe.true_flux {
        *f /= (strata * strata) as f64;
    }
    probe
}

/// Kind of a link end, for the diagnostic's table.
fn kind(tree: &Tree, id: NodeId) -> &'static str {
    let n = tree.node(id);
    if n.is_leaf() {
        "leaf"
    } else if n.is_cluster() {
        "cluster"
    } else if tree.outline(id).is_some() {
        "outlined"
    } else {
        "planar"
    }
}

#[test]
fn office_links_cover_visible_pairs_once_and_carry_the_probed_flux() {
    // A 15 m office (5 × 5 desk cells) meshed coarsely: far, cluttered links like the large
    // offices', at a test's cost.
    let mut desc = crate::scene::office::office(100_000).unwrap();
    desc.settings.element_size *= 4.0;
    desc.settings.patch_size *= 4.0;
    let scene = testing::prepare(&desc);
    let mesh = crate::mesh::uniform::mesh(&scene, crate::pipeline::mesh_settings(&desc.settings).uniform);
    let mut s = settings(0.1);
    s.hierarchical.tolerance = 1e-3;
    let sources = Sources::none(mesh.elements.len());
    let (_, links) = solve_with_links(&scene, &mesh, &sources, &s, &Silent);
    let tree = Tree::build(&mesh);
    let probe = probe_links(&scene, &mesh, &tree, &links, 64);
    eprintln!(
        "office: {} elements, {} links; {} probe hits, {} uncovered, {} covered twice",
        mesh.elements.len(),
        links.len(),
        probe.hits,
        probe.uncovered,
        probe.multiple
    );
    // Every pair that sees each other is covered by exactly one link between ancestors.
    // (Facing tests reject with a 1e-6·scale tolerance, so a grazing pair may be missed:
    // 1e-4 of the hits allows that and nothing systematic.)
    assert_eq!(probe.multiple, 0, "pairs covered twice");
    assert!(
        probe.uncovered as f64 <= 1e-4 * probe.hits as f64,
        "{} pairs uncovered",
        probe.uncovered
    );
    // Flux per unit source radiosity, T·A_r, against the probe's, per kind of link.
    let mut by: std::collections::BTreeMap<String, (usize, f64, f64)> = Default::default();
    let (mut sampled, mut sampled_true) = (0.0f64, 0.0f64);
    for (l, truth) in links.iter().zip(&probe.true_flux) {
        let key = format!("{}<-{}", kind(&tree, l.receiver), kind(&tree, l.source));
        let carried = l.transfer as f64 * tree.node(l.receiver).area as f64;
        let c = by.entry(key).or_default();
        c.0 += 1;
        c.1 += carried;
        c.2 += truth;
        if tree.node(l.receiver).is_cluster() || tree.node(l.source).is_cluster() {
            sampled += carried;
            sampled_true += truth;
        }
    }
    for (k, (n, carried, truth)) in &by {
        eprintln!(
            "{k:18} {n:8} links: carried {carried:10.3} m², probed {truth:10.3} m², ratio {:.4}",
            carried / truth
        );
    }
    let ratio = sampled / sampled_true;
    eprintln!("links with a cluster: carried / probed = {ratio:.4}");
    // Links with a cluster at either end are Monte Carlo averages of one to a few samples each;
    // summed over tens of thousands of links (and ~10⁶ probe rays) their statistical error is
    // well under 1 %, and the kernels' own biases (the sampled element's area regularising
    // 1/r², area-uniform aim on an outline) measured within 2 %: 4 % leaves room for both.
    // When the rays that decided to keep a link were also its transfer, these links carried
    // 0.94 of the probed flux here (cluster ← cluster 0.84).
    assert!(
        (ratio - 1.0).abs() < 0.04,
        "links with a cluster carry {ratio:.4} of the probed flux"
    );
    let (carried, truth) = by.values().fold((0.0, 0.0), |(a, b), v| (a + v.1, b + v.2));
    // All links together (most are element or outline pairs with exact kernels): 3 %.
    assert!(
        (carried / truth - 1.0).abs() < 0.03,
        "links carry {:.4} of the probed flux",
        carried / truth
    );
}

#[test]
fn the_cheap_bound_never_exceeds_the_exact_one() {
    // Candidates skip the exact factors when the cheap bound already splits them; that is safe
    // because the exact bound is never below the cheap one. Brute force over node pairs.
    let scene = testing::prepare(&testing::closed_room(0.5));
    let mesh = testing::mesh(&scene, 0.1, 0.2);
    let tree = Tree::build(&mesh);
    let tol = 1e-6 * scene.scale();
    let mut scratch = Vec::new();
    let (mut pairs, mut raised) = (0, 0);
    let n = tree.nodes.len() as u32;
    for r in (0..n).step_by(7) {
        for s in (0..n).step_by(5) {
            let (r, s) = (NodeId(r), NodeId(s));
            let exact = link::estimate(&tree, &mesh, r, s, &mut scratch, tol, f32::INFINITY);
            let cheap = link::estimate(&tree, &mesh, r, s, &mut scratch, tol, 0.0);
            assert_eq!(exact.is_some(), cheap.is_some(), "{r:?} ← {s:?}");
            if let (Some(e), Some(c)) = (exact, cheap) {
                assert!(
                    c.bound <= e.bound,
                    "{r:?} ← {s:?}: cheap {} > exact {}",
                    c.bound,
                    e.bound
                );
                pairs += 1;
                raised += usize::from(c.bound < e.bound);
            }
        }
    }
    // The exact factors matter somewhere (else the test shows nothing).
    assert!(pairs > 1000 && raised > 0, "{pairs} pairs, {raised} raised");
}

/// A grey floor of half-size `half_floor` m under one grey single-sided quad `over`, with a
/// point light (a scene needs an emitter; it plays no part in the reach).
fn floor_under(half_floor: f32, over: crate::scene::Shape) -> PreparedScene {
    let grey = |name: &str| crate::scene::MaterialDesc::diffuse(name, [0.5; 3], [0.0; 3]);
    testing::prepare(&testing::floor_scene(
        grey("floor"),
        half_floor,
        vec![grey("grey")],
        vec![testing::object("over", "grey", over)],
        vec![testing::point_light([0.0, 0.1, 0.0], [1.0; 3])],
    ))
}

#[test]
fn a_receiver_near_its_source_is_bounded_where_the_factor_peaks_and_weighed_not_split() {
    use crate::scene::Shape;
    // A 0.2 m square 0.1 m above a 2 m floor, facing it, above a point far from the floor's
    // centre and corners. The factor from the floor peaks under the square (about 0.5), where
    // the centre and corners see almost nothing (under 0.003).
    let (x0, z0, h, a) = (0.5f32, -0.4f32, 0.1f32, 0.1f32);
    let scene = floor_under(
        1.0,
        Shape::Quad {
            corner: [x0 - a, h, z0 - a],
            edge_u: [2.0 * a, 0.0, 0.0],
            edge_v: [0.0, 0.0, 2.0 * a],
        },
    );
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let tree = Tree::build(&mesh);
    let top = |object: &str| {
        (0..tree.nodes.len() as u32)
            .map(NodeId)
            .filter(|&n| {
                let node = tree.node(n);
                node.surface()
                    .is_some_and(|surface| scene.surfaces[surface.0 as usize].object == object)
            })
            .max_by(|&p, &q| tree.node(p).area.total_cmp(&tree.node(q).area))
            .unwrap()
    };
    let (floor, square) = (top("floor"), top("over"));
    let polygon = tree.exact_outline(&mesh, square).unwrap().to_vec();
    let mut scratch = Vec::new();
    let estimate = link::estimate(
        &tree,
        &mesh,
        floor,
        square,
        &mut scratch,
        1e-6 * scene.scale(),
        f32::INFINITY,
    )
    .unwrap();
    // The square is within the floor's size, and both have outlines: weighed, not split.
    assert!(estimate.near && estimate.bound.is_finite(), "{estimate:?}");
    // Brute force: the largest factor over a 1 cm grid of the floor.
    let mut peak = 0.0f32;
    for i in 0..=200 {
        for k in 0..=200 {
            let x = Vec3::new(-1.0 + 0.01 * i as f32, 0.0, -1.0 + 0.01 * k as f32);
            peak = peak.max(crate::form_factor::analytic::point_to_polygon(
                x,
                Vec3::Y,
                &polygon,
                &mut scratch,
            ));
        }
    }
    // The bound is the largest factor it evaluates times A_floor/A_square (F_sr from F_rs); the
    // foot of the square's centre is the grid's peak point, so within f32 rounding.
    let area_ratio = tree.node(floor).area / tree.node(square).area;
    assert!(peak > 0.4, "peak {peak}");
    assert!(
        estimate.bound >= 0.999 * peak * area_ratio,
        "bound {} vs peak {peak} × {area_ratio}",
        estimate.bound
    );
}

#[test]
fn reach_counts_back_faces_as_blocked_at_every_distance() {
    use crate::scene::Shape;
    use crate::testing::catalogue::point_to_parallel_rectangle;
    // A 1 m floor under a 0.6 m single-sided square 0.25 m up, facing up: the floor sees its back.
    let (a, c) = (0.3f32, 0.25f32);
    let scene = floor_under(
        0.5,
        Shape::Quad {
            corner: [-a, c, a],
            edge_u: [2.0 * a, 0.0, 0.0],
            edge_v: [0.0, 0.0, -2.0 * a],
        },
    );
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let eps = scene.ray_offset();
    let (mut measured, mut expected, mut floor) = ([0.0f64; REACH_BINS], 0.0f64, 0usize);
    for (i, e) in mesh.elements.iter().enumerate() {
        let reach = link::reach_profile(&scene, &mesh, i, REACH_RAYS, 1, eps, 0.01);
        if scene.surfaces[e.surface.0 as usize].object == "floor" {
            let (x, z) = (e.center.x as f64, e.center.z as f64);
            let (a, c) = (a as f64, c as f64);
            expected += 1.0 - point_to_parallel_rectangle(-a - x, a - x, -a - z, a - z, c);
            for (m, r) in measured.iter_mut().zip(reach) {
                *m += r as f64;
            }
            floor += 1;
        } else {
            // The cover faces the open sky: every ray escapes, and escaping reaches everywhere.
            assert_eq!(reach, [1.0; REACH_BINS], "cover element {i}");
        }
    }
    let expected = expected / floor as f64;
    // Every ray either escapes or meets the cover's back, so every distance gives 1 − F.
    // 16 binary rays per element over `floor` (100) elements: σ of the mean ≤ 0.5/√1600 = 0.0125;
    // 4σ bounds it (the centre value against the element's mean adds < 0.005 at 0.1 m / 0.25 m).
    for (k, m) in measured.iter().enumerate() {
        let m = m / floor as f64;
        assert!(
            (m - expected).abs() < 0.05,
            "bin {k}: mean reach {m} vs 1 − F = {expected}"
        );
    }
}

#[test]
fn reach_under_a_plate_falls_as_the_square_of_height_over_distance() {
    use crate::scene::Shape;
    use crate::testing::catalogue::point_to_parallel_rectangle;
    // A 0.1 m floor element under a 40 m plate 0.8 m up, facing down (the floor sees its front).
    // A ray at angle θ meets the plate at t = h/cosθ, so t ≤ d within the disk of radius
    // √(d² − h²) under the point; the disk's factor is ρ²/(h² + ρ²), so the reach is 1 for d < h
    // and h²/d² beyond (while the disk fits in the plate), then 1 − F of the whole plate.
    let (half, h) = (20.0f32, 0.8f64);
    let scene = floor_under(
        0.05,
        Shape::Quad {
            corner: [-half, h as f32, half],
            edge_u: [0.0, 0.0, -2.0 * half],
            edge_v: [2.0 * half, 0.0, 0.0],
        },
    );
    // Coarse: the floor stays one element, the plate a few (rays meet the scene's polygons).
    let mesh = testing::mesh(&scene, 10.0, 10.0);
    let floor = (0..mesh.elements.len())
        .find(|&i| scene.surfaces[mesh.elements[i].surface.0 as usize].object == "floor")
        .unwrap();
    let d0 = 0.25;
    let reach = link::reach_profile(&scene, &mesh, floor, 4096, 1, scene.ray_offset(), d0);
    let whole = point_to_parallel_rectangle(-half as f64, half as f64, -half as f64, half as f64, h);
    for (k, r) in reach.iter().enumerate() {
        let d = d0 as f64 * 2f64.powi(k as i32);
        let radius = (d * d - h * h).max(0.0).sqrt();
        let expected = if d < h {
            1.0
        } else if radius < half as f64 {
            h * h / (d * d)
        } else if radius > half as f64 * std::f64::consts::SQRT_2 {
            1.0 - whole
        } else {
            continue; // the disk overlaps the plate's edge
        };
        // 4096 stratified binary rays: σ ≤ 0.5/64 ≈ 0.008; 0.03 is ~4σ (the element's 0.05 m
        // half-size moves the disk factor by < 0.5 % of its value at h = 0.8 m).
        assert!(
            (*r as f64 - expected).abs() < 0.03,
            "bin {k} (d = {d} m): reach {r} vs {expected}"
        );
    }
}

#[test]
fn push_shares_and_reach_weighted_pull_are_adjoint() {
    use rand::{Rng, SeedableRng};
    // For any node N, leaf field y and reach: pushing unit radiosity from N gives leaf weights
    // P (products of child shares); Σ A_leaf·P·y = A_N·pull(y)_N (the power a node sends is what
    // it would receive back), and with y = 1 the push keeps N's power.
    let scene = testing::prepare(&testing::closed_room(0.5));
    let mesh = testing::mesh(&scene, 0.1, 0.2);
    let tree = Tree::build(&mesh);
    let mut rng = rand_pcg::Pcg32::seed_from_u64(7);
    let reach: Vec<f32> = (0..tree.nodes.len())
        .map(|_| if rng.random::<f32>() < 0.1 { 0.0 } else { rng.random() })
        .collect();
    let y: Vec<Rgb> = (0..mesh.elements.len())
        .map(|_| Rgb::new(rng.random(), rng.random(), rng.random()))
        .collect();
    let shares = child_shares(&tree, &reach);
    let pulled = pull_reached(&tree, &y, &shares);
    let mut weight = vec![0.0f64; tree.nodes.len()];
    for start in [0usize, 1, 2, 9, 40] {
        weight.iter_mut().for_each(|w| *w = 0.0);
        weight[start] = 1.0;
        let (mut sent, mut kept) = (Rgb::ZERO, 0.0f64);
        for i in start..tree.nodes.len() {
            let node = &tree.nodes[i];
            match node.children() {
                Some(children) => {
                    for (c, s) in children.into_iter().zip(shares[i]) {
                        weight[c.0 as usize] += weight[i] * s as f64;
                    }
                }
                None => {
                    let e = tree.leaf_elements[node.first as usize].0 as usize;
                    let a = (node.area as f64) * weight[i];
                    sent += y[e] * a as f32;
                    kept += a;
                }
            }
        }
        let a_n = tree.nodes[start].area as f64;
        // f32 sums over ≤ 200 leaves: 1e-4 relative.
        assert!(
            (kept / a_n - 1.0).abs() < 1e-4,
            "node {start}: push keeps {kept} of {a_n}"
        );
        let expected = pulled[start] * a_n as f32;
        assert!(
            (sent - expected).abs().max_element() < 1e-4 * expected.max_element(),
            "node {start}: pushed-then-weighted {sent:?} vs A·pull {expected:?}"
        );
    }
}

#[test]
fn converged_estimate_sums_a_geometric_series_of_bounces() {
    // B_k = E + G·(1 + r + … + r^k) → E + G/(1 − r): from any two successive terms the estimate
    // is the limit (closed form), and a node that dimmed is judged by its B as it is.
    let (e, g) = (Rgb::new(2.0, 0.0, 1.0), Rgb::new(1.0, 3.0, 0.5));
    for r in [0.2f32, 0.5, 0.8] {
        let term = |k: i32| e + g * ((1.0 - r.powi(k + 1)) / (1.0 - r));
        let limit = e + g / (1.0 - r);
        for k in 1..6 {
            let got = converged_estimate(&[term(k)], &[term(k - 1)], r)[0];
            // f32 rounding of r^k and the division: 1e-5 relative.
            assert!(
                (got - limit).abs().max_element() < 1e-5 * limit.max_element(),
                "r {r} k {k}: {got:?} vs {limit:?}"
            );
        }
    }
    let dimmed = converged_estimate(&[Rgb::splat(1.0)], &[Rgb::splat(2.0)], 0.5)[0];
    assert_eq!(dimmed, Rgb::splat(1.0));
}

/// The same solve without and with the final gather.
fn alone_and_gathered(scene: &PreparedScene, mesh: &Mesh, epsilon: f32) -> (Solution, Solution) {
    let solve = |s: SolveSettings| solve_any(scene, mesh, &s, &Silent).unwrap();
    (solve(settings(epsilon)), solve(gathered(epsilon)))
}

#[test]
fn final_gather_halves_the_distance_to_the_full_matrix() {
    let scene = testing::prepare(&testing::closed_room(0.7));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let reference = full_matrix(&scene, &mesh);
    for epsilon in [0.3f32, 0.1, 0.03] {
        // The gather resolves every coarse link at the elements with the full matrix's kernel;
        // what remains is the sources' error after one reflection (ρ = 0.7) and one ray per
        // pair. Measured 2.1–3.5× lower (0.0278 → 0.0135, 0.0185 → 0.0060, 0.0091 → 0.0026):
        // half is the claim with margin, and 0.05·√ε the law of the test above, ten times
        // tighter, with 2–4× margin.
        gather_halves_the_distance(&scene, &mesh, &reference, epsilon, "lamp");
    }
}

/// Solves alone and gathered at `epsilon`, asserts that the gathered solution is less than half
/// as far from `reference` as the hierarchy alone and under 0.05·√ε, and returns both.
fn gather_halves_the_distance(
    scene: &PreparedScene,
    mesh: &Mesh,
    reference: &[Rgb],
    epsilon: f32,
    what: &str,
) -> (Solution, Solution) {
    let (alone, gathered) = alone_and_gathered(scene, mesh, epsilon);
    let (a, g) = (
        relative_error(mesh, &alone.radiosity, reference),
        relative_error(mesh, &gathered.radiosity, reference),
    );
    eprintln!("{what}, ε {epsilon}: alone {a:.5}, gathered {g:.5}");
    assert!(g < 0.5 * a, "{what}, ε {epsilon}: gathered {g} vs alone {a}");
    assert!(g < 0.05 * (epsilon as f64).sqrt(), "{what}, ε {epsilon}: gathered {g}");
    (alone, gathered)
}

#[test]
fn final_gather_keeps_the_furnace_within_one_reflection_of_the_sources() {
    let (rho, e) = (0.6f32, 2.0f32);
    let scene = testing::prepare(&testing::furnace_box(1.0, rho, e));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let expected = e / (1.0 - rho);
    for epsilon in [0.1f32, 0.01] {
        let (alone, gathered) = alone_and_gathered(&scene, &mesh, epsilon);
        let (_, worst_alone) = testing::furnace_mean_and_worst(&mesh, &alone.radiosity, expected);
        let (mean, worst) = testing::furnace_mean_and_worst(&mesh, &gathered.radiosity, expected);
        eprintln!("furnace ε {epsilon}: worst element {worst_alone} alone, {worst} gathered (mean {mean})");
        // In an empty box every pair is visible and the outline pairs are exact, so an element
        // errs only by its sources' radiosity, one reflection away: at most ρ times the worst
        // source (the hierarchy's worst element), less as the errors of many sources average
        // (measured 0.106 → 0.011 at ε = 0.1, 0.032 → 0.0046 at 0.01).
        assert!(
            worst < rho * worst_alone,
            "ε {epsilon}: worst {worst} vs alone {worst_alone}"
        );
        assert!(
            (mean - expected).abs() / expected < epsilon,
            "mean B {mean} vs {expected}"
        );
    }
}

#[test]
fn gathered_pairs_are_exact_factors_where_nothing_occludes() {
    use super::final_gather::{FinalGather, pair_transfer};
    use crate::form_factor::analytic;
    use crate::mesh::ElementId;
    // Inside an empty box every pair of facing points sees each other: V = 1.
    let scene = testing::prepare(&testing::furnace_box(1.0, 0.5, 1.0));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let tree = Tree::build(&mesh);
    let settings = FinalGather::default();
    let visibility = |seed| Visibility {
        caster: scene.caster.as_ref(),
        epsilon: 1e-5,
        seed,
    };
    let mut scratch = Vec::new();
    let exact_to_elements = |x: Vec3, n: Vec3, s: NodeId, scratch: &mut Vec<Vec3>| -> f64 {
        let node = tree.node(s);
        (node.first..node.end)
            .map(|k| {
                let y = &mesh.elements[tree.leaf_elements[k as usize].0 as usize];
                if (x - y.center).dot(y.normal) <= 0.0 {
                    return 0.0;
                }
                analytic::point_to_polygon(x, n, mesh.element_polygon(y).as_slice(), scratch) as f64
            })
            .sum()
    };
    let (mut near, mut far, mut clusters) = (0, 0, 0);
    for s in (0..tree.nodes.len() as u32).map(NodeId) {
        let node = tree.node(s);
        let has_outline = tree.outline(s).is_some();
        if node.is_leaf() || !(has_outline || node.is_cluster()) {
            continue;
        }
        // One receiving element per node: the first outside it that faces its centre.
        let Some(e) = (0..mesh.elements.len() as u32).map(ElementId).find(|e| {
            let el = &mesh.elements[e.0 as usize];
            let inside = (node.first..node.end).any(|k| tree.leaf_elements[k as usize] == *e);
            !inside
                && (node.center - el.center).dot(el.normal) > 0.2
                && (node.is_cluster() || (el.center - node.center).dot(node.normal) > 0.2)
        }) else {
            continue;
        };
        let el = &mesh.elements[e.0 as usize];
        let exact = exact_to_elements(el.center, el.normal, s, &mut scratch);
        if has_outline {
            let (f, rays) = pair_transfer(&settings, &visibility(1), &tree, &mesh, e, s, &mut scratch);
            let r2 = (node.center - el.center).length_squared();
            if r2 > super::link::FAR * (node.hi - node.lo).length_squared() {
                assert_eq!(rays, 1, "far pairs cast one ray");
                // The point formula beyond four source diagonals: a disk of radius a at distance
                // d differs from it by about (a/d)² < 1/64, and the cosines vary across it by
                // as much again; 5 % covers both.
                far += 1;
                assert!(
                    (f as f64 - exact).abs() < 0.05 * exact,
                    "far node {}: {f} vs {exact}",
                    s.0
                );
            } else {
                // Lambert's integral of the outline: the elements' factors summed, to rounding.
                // The default is a square: every ray of its grid is cast.
                assert_eq!(rays, settings.pair_rays as u64, "near pairs cast pair_rays");
                near += 1;
                assert!(
                    (f as f64 - exact).abs() < 1e-4 * exact.max(1e-3),
                    "near node {}: {f} vs {exact}",
                    s.0
                );
            }
        } else if clusters < 6 {
            // A cluster is sampled: the mean over independent seeds converges to the exact sum
            // (low by the A_y/(π r²) regularisation, under 1 % at these distances).
            clusters += 1;
            let samples: Vec<f64> = (0..4000u64)
                .map(|seed| pair_transfer(&settings, &visibility(seed), &tree, &mesh, e, s, &mut scratch).0 as f64)
                .collect();
            let mean = samples.iter().sum::<f64>() / samples.len() as f64;
            let var = samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (samples.len() - 1) as f64;
            let sigma = (var / samples.len() as f64).sqrt();
            // Five standard errors (one false failure in ~10⁶ per node) plus 1 % for the bias.
            assert!(
                (mean - exact).abs() < 5.0 * sigma + 0.01 * exact,
                "cluster {}: {mean} ± {sigma} vs {exact}",
                s.0
            );
        }
    }
    eprintln!("{near} near, {far} far outline nodes, {clusters} clusters");
    assert!(
        near > 0 && far > 0 && clusters > 0,
        "{near} near, {far} far, {clusters} clusters"
    );
}

#[test]
fn the_gather_budget_goes_to_the_links_that_may_carry_the_most() {
    let scene = testing::prepare(&testing::closed_room(0.6));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let (_, links) = solve_with_links(
        &scene,
        &mesh,
        &Sources::none(mesh.elements.len()),
        &settings(0.1),
        &Silent,
    );
    let tree = Tree::build(&mesh);
    let emission: Vec<Rgb> = mesh.elements.iter().map(|e| e.emission).collect();
    let node_b = pull(&tree, &emission);
    let key = |l: &Link| {
        let (nr, ns) = (tree.node(l.receiver), tree.node(l.source));
        node_b[l.source.0 as usize].max_element() * l.bound * (ns.area / nr.area).min(1.0)
    };
    let coarse: Vec<usize> = (0..links.len())
        .filter(|&i| !tree.node(links[i].receiver).is_leaf())
        .collect();
    let all: f64 = coarse
        .iter()
        .map(|&i| {
            let r = tree.node(links[i].receiver);
            (r.end - r.first) as f64
        })
        .sum();
    for budget in [0.0, 0.3 * all, all] {
        let chosen = super::final_gather::select(&tree, &links, &node_b, budget);
        let spent: f64 = coarse
            .iter()
            .filter(|&&i| chosen[i])
            .map(|&i| {
                let r = tree.node(links[i].receiver);
                (r.end - r.first) as f64
            })
            .sum();
        assert!(spent <= budget, "spent {spent} of {budget}");
        assert!(
            links
                .iter()
                .enumerate()
                .all(|(i, l)| !chosen[i] || !tree.node(l.receiver).is_leaf()),
            "leaf links are never gathered"
        );
        // A prefix by the key: nothing left out may carry more than anything chosen.
        let least_chosen = coarse
            .iter()
            .filter(|&&i| chosen[i])
            .map(|&i| key(&links[i]))
            .fold(f32::INFINITY, f32::min);
        let most_left = coarse
            .iter()
            .filter(|&&i| !chosen[i])
            .map(|&i| key(&links[i]))
            .fold(f32::NEG_INFINITY, f32::max);
        assert!(
            most_left <= least_chosen,
            "budget {budget}: left {most_left} over chosen {least_chosen}"
        );
        if budget >= all {
            assert!(
                coarse.iter().all(|&i| chosen[i]),
                "an ample budget gathers every coarse link"
            );
        }
    }
}

#[test]
fn final_gather_keeps_point_lights_first_shot() {
    // The lamp off, a point light beside the block: all light starts as the lights' first shot,
    // which the gather adds to each element as the sweep does.
    let mut desc = testing::closed_room(0.7);
    desc.materials[1].emission = [0.0; 3];
    desc.lights
        .push(testing::point_light([0.7, 0.6, 0.45], [3.0, 3.0, 3.0]));
    let scene = testing::prepare(&desc);
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let reference = full_matrix(&scene, &mesh);
    // As with the lamp (the test above): less than half the hierarchy's distance, and under
    // 0.05·√ε. Losing the first shot would be most of the light.
    let (alone, gathered) = gather_halves_the_distance(&scene, &mesh, &reference, 0.1, "point light");
    // Direct light is the first shot alone, in both.
    for (x, y) in gathered.direct_irradiance.iter().zip(&alone.direct_irradiance) {
        assert!(
            (*x - *y).abs().max_element() <= 1e-5 * y.max_element().max(1.0),
            "{x:?} vs {y:?}"
        );
    }
}

#[test]
fn a_lamp_just_under_the_ceiling_of_a_small_box_lights_it() {
    // The mug in a box: a 1.2 m box lit by a quad 0.5 mm under its ceiling. Its top clusters
    // are near pairs (infinite bound) whose sources' reach-weighted radiosity starts at 0, and
    // 0·∞ kept them unsplit: nothing left the lamp, the solve stopped after two sweeps, black.
    let desc = crate::scene::builtin::builtin("mug-in-a-box").unwrap();
    let scene = testing::prepare(&desc);
    let mesh = crate::mesh::uniform::mesh(&scene, crate::pipeline::mesh_settings(&desc.settings).uniform);
    for s in [settings(0.1), gathered(0.1)] {
        let sol = solve_any(&scene, &mesh, &s, &Silent).unwrap();
        let balance = EnergyBalance::of(&scene, &mesh, &sol);
        let absorbed = (balance.absorbed / balance.emitted).max_element();
        // A closed box absorbs what its lamp emits; the closed-room test above bounds the
        // hierarchy's power error by ε/3 there.
        assert!(
            (absorbed - 1.0).abs() < 0.1 / 3.0,
            "absorbed/emitted {absorbed}: {balance:?}"
        );
    }
}

#[test]
fn a_forced_pair_splits_a_cluster_of_few_outlined_parts_first() {
    let desc = crate::scene::office::office(1_000).unwrap();
    let scene = testing::prepare(&desc);
    let mesh = crate::mesh::uniform::mesh(&scene, crate::pipeline::mesh_settings(&desc.settings).uniform);
    let tree = Tree::build(&mesh);
    tree.validate(&mesh).unwrap();
    let ids = (0..tree.nodes.len() as u32).map(NodeId);
    // The largest outlined node (a floor or wall), and a cluster of a few faces smaller than it.
    let big = ids
        .clone()
        .filter(|&n| tree.has_exact_outline(n) && !tree.node(n).is_leaf())
        .max_by(|&a, &b| tree.node(a).area.total_cmp(&tree.node(b).area))
        .unwrap();
    let few = ids
        .clone()
        .find(|&n| {
            let parts = tree.outlined_parts[n.0 as usize];
            tree.node(n).is_cluster() && (2..=OUTLINED_FIRST_PARTS).contains(&parts)
        })
        .expect("a box's cluster");
    assert!(tree.node(few).area < tree.node(big).area);
    // Its parts, counted down the tree to the first outlined nodes (brute force).
    let mut stack = vec![few];
    let mut parts = 0;
    while let Some(n) = stack.pop() {
        match tree.node(n).children() {
            Some(c) if !tree.has_exact_outline(n) => stack.extend(c),
            _ => parts += 1,
        }
    }
    assert_eq!(parts, tree.outlined_parts[few.0 as usize]);
    // Not forced: the larger by area, either way round. Forced: the cluster, either way round.
    assert!(split_receiver(&tree, big, few, false, true, true));
    assert!(!split_receiver(&tree, few, big, false, true, true));
    assert!(!split_receiver(&tree, big, few, true, true, true));
    assert!(split_receiver(&tree, few, big, true, true, true));
    // Unless it may not be split (minimum area).
    assert!(split_receiver(&tree, big, few, true, true, false));
    // A cluster of many parts (the root) is split by area as before.
    assert!(tree.outlined_parts[0] > OUTLINED_FIRST_PARTS);
    assert_eq!(
        split_receiver(&tree, big, NodeId(0), true, true, true),
        tree.node(big).area >= tree.node(NodeId(0)).area
    );
}

#[test]
fn gathered_pairs_across_a_shadow_approach_the_visible_factor_as_rays_are_stratified() {
    use super::final_gather::{FinalGather, pair_transfer};
    use crate::form_factor::ray_cast::{Source, pair_rng};
    use crate::mesh::ElementId;
    // The closed room's block shadows floor elements beside it from parts of the walls and
    // ceiling: pairs whose visibility is strictly between 0 and 1.
    let scene = testing::prepare(&testing::closed_room(0.5));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let tree = Tree::build(&mesh);
    let visibility = |seed| Visibility {
        caster: scene.caster.as_ref(),
        epsilon: 1e-5,
        seed,
    };
    let with_rays = |pair_rays| FinalGather {
        pair_rays,
        ..FinalGather::default()
    };
    let mut scratch = Vec::new();
    // Per pair: |bias| with 1 ray and with 4 (fractions of the unoccluded factor), and the
    // variance with 4 over that with 1.
    let mut pairs: Vec<(f64, f64, f64)> = Vec::new();
    for e in (0..mesh.elements.len() as u32).map(ElementId) {
        let el = &mesh.elements[e.0 as usize];
        if el.normal.y < 0.9 || el.center.y > 1e-3 {
            continue;
        }
        let mut of_element = 0;
        for s in (0..tree.nodes.len() as u32).map(NodeId) {
            let node = tree.node(s);
            let Some(outline) = tree.exact_outline(&mesh, s) else {
                continue;
            };
            // Near pairs (Lambert's integral; far ones take one ray whatever `pair_rays`).
            let near =
                (node.center - el.center).length_squared() <= super::link::FAR * (node.hi - node.lo).length_squared();
            if node.is_leaf() || !near || (el.center - node.center).dot(node.normal) <= 0.2 {
                continue;
            }
            // The visible factor by brute force: the same kernel with 64 × 64 stratified rays.
            let reference = Source {
                caster: scene.caster.as_ref(),
                strata: 64,
                epsilon: 1e-5,
                adaptive: false,
            };
            let mut rng = pair_rng(99, 7, e.0 as u64, s.0 as u64);
            let (visible, _, open) =
                reference.point_to_polygon_open(el.center, el.normal, &outline, node.normal, &mut rng, &mut scratch);
            if open <= 0.0 || !(0.25..0.75).contains(&(visible / open)) {
                continue;
            }
            let (visible, open) = (visible as f64, open as f64);
            let stats = |pair_rays: u32, scratch: &mut Vec<Vec3>| {
                let samples: Vec<f64> = (0..2000u64)
                    .map(|seed| {
                        pair_transfer(&with_rays(pair_rays), &visibility(seed), &tree, &mesh, e, s, scratch).0 as f64
                    })
                    .collect();
                let mean = samples.iter().sum::<f64>() / samples.len() as f64;
                let var = samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (samples.len() - 1) as f64;
                (mean, var, (var / samples.len() as f64).sqrt())
            };
            let (mean1, var1, _) = stats(1, &mut scratch);
            let (mean4, var4, sigma4) = stats(4, &mut scratch);
            // Each shadow ray weighs its point by the kernel over the kernel's sum (a ratio
            // estimator): one ray gives the visible fraction of the source's *area*, biased
            // toward it (here by up to a fifth of the factor), and the bias falls as 1/n. With four
            // stratified rays it stays within 6 % of the factor (beyond five standard errors).
            assert!(
                (mean4 - visible).abs() < 5.0 * sigma4 + 0.06 * open,
                "element {} node {}: {mean4} ± {sigma4} vs {visible} (open {open})",
                e.0,
                s.0
            );
            // Four independent, equally weighted rays would give a quarter of one ray's variance.
            // Unequal kernel weights leave fewer effective samples (down to ~2 where the source
            // spans a wide angle), so a pair only has to bring it under 0.6, and the pairs under
            // 0.3 on average (both leave room for the estimates' spread over 2 000 samples).
            assert!(
                var4 < 0.6 * var1,
                "element {} node {}: variance {var4} vs {var1}",
                e.0,
                s.0
            );
            pairs.push((
                (mean1 - visible).abs() / open,
                (mean4 - visible).abs() / open,
                var4 / var1,
            ));
            of_element += 1;
            if of_element == 4 {
                break;
            }
        }
        if pairs.len() >= 24 {
            break;
        }
    }
    assert!(pairs.len() >= 8, "only {} partly shadowed pairs found", pairs.len());
    let mean = |f: fn(&(f64, f64, f64)) -> f64| pairs.iter().map(f).sum::<f64>() / pairs.len() as f64;
    let (bias1, bias4, ratio) = (mean(|p| p.0), mean(|p| p.1), mean(|p| p.2));
    eprintln!(
        "{} pairs: mean |bias| {bias1:.4} with 1 ray, {bias4:.4} with 4; variance ratio {ratio:.3}",
        pairs.len()
    );
    assert!(ratio < 0.3, "mean variance ratio {ratio}");
    // The 1/n law predicts a quarter; 0.4 leaves room for the pairs' sampling noise.
    assert!(bias4 < 0.4 * bias1, "mean |bias| {bias4} with 4 rays vs {bias1} with 1");
}
