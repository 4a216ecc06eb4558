//! The skeleton as a graph: end points, branch points and the pixel curves
//! between them, grouped into 8-connected components.
//!
//! Array contract: a skeleton is an `[[i, j]]` boolean array (see
//! [`crate::skeleton`]); pixel adjacency is 8-connectivity. Lengths are in mm
//! through the image's [`Geometry2`] (pixel steps may be anisotropic or
//! oblique).
//!
//! - A pixel with one skeleton neighbour is an **end point**, with none an
//!   **isolated** point; pixels with three or more neighbours are junction
//!   pixels, and 8-adjacent junction pixels form one **branch point**.
//! - A **curve** is the pixel path from one node to the next through pixels
//!   with exactly two neighbours; it includes the node pixels at both ends.
//!   A closed loop without nodes is one curve with no end nodes. An isolated
//!   point is a one-pixel curve, so that every component has a curve.
//! - A broken skeleton (several components, e.g. a congested passage) stays
//!   several components: pruning never removes a component.

use crate::volume::Geometry2;
use ndarray::{Array2, ArrayView2};
use std::collections::VecDeque;

/// What a node is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeKind {
    /// One skeleton neighbour.
    End,
    /// A cluster of pixels with three or more neighbours.
    Branch,
    /// No skeleton neighbour.
    Isolated,
}

/// An end point or branch point.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// Kind.
    pub kind: NodeKind,
    /// Its pixels (one, except for branch points made of several junction pixels).
    pub pixels: Vec<[usize; 2]>,
    /// The pixel that represents the node: for a branch point the junction pixel
    /// with the most skeleton neighbours (first in row-major order on ties).
    pub pixel: [usize; 2],
    /// Index into [`SkeletonGraph::curves`] of the curves that start or end here.
    pub curves: Vec<usize>,
    /// Component index.
    pub component: usize,
}

/// A pixel path between two nodes (or a closed loop).
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Pixels in order, node pixels at both ends included.
    pub pixels: Vec<[usize; 2]>,
    /// Node at `pixels[0]`; `None` for a loop without nodes.
    pub start: Option<usize>,
    /// Node at the last pixel; `None` for a loop without nodes.
    pub end: Option<usize>,
    /// Length along the path in mm.
    pub length_mm: f64,
    /// Component index.
    pub component: usize,
}

/// The graph of a skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonGraph {
    /// End points, branch points and isolated points.
    pub nodes: Vec<Node>,
    /// Curves between nodes.
    pub curves: Vec<Curve>,
    /// Number of 8-connected components.
    pub components: usize,
    /// Component of every skeleton pixel (`u32::MAX` off the skeleton).
    pub component_map: Array2<u32>,
}

const NB: [(isize, isize); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
];

fn neighbours(shape: (usize, usize), p: [usize; 2]) -> impl Iterator<Item = [usize; 2]> {
    NB.iter().filter_map(move |&(di, dj)| {
        let a = p[0] as isize + di;
        let b = p[1] as isize + dj;
        (a >= 0 && b >= 0 && (a as usize) < shape.0 && (b as usize) < shape.1)
            .then_some([a as usize, b as usize])
    })
}

/// Distance in mm between two pixels under a geometry.
pub fn pixel_distance_mm(g: &Geometry2, a: [usize; 2], b: [usize; 2]) -> f64 {
    let d = nalgebra::Vector2::new(a[0] as f64 - b[0] as f64, a[1] as f64 - b[1] as f64);
    (g.directions * d).norm()
}

fn path_length_mm(g: &Geometry2, pixels: &[[usize; 2]], closed: bool) -> f64 {
    let mut l: f64 = pixels
        .windows(2)
        .map(|w| pixel_distance_mm(g, w[0], w[1]))
        .sum();
    if closed && pixels.len() > 1 {
        l += pixel_distance_mm(g, pixels[pixels.len() - 1], pixels[0]);
    }
    l
}

impl SkeletonGraph {
    /// Builds the graph of a skeleton (any binary image; meaningful for thin ones).
    pub fn build(skeleton: ArrayView2<bool>, geometry: &Geometry2) -> Self {
        let shape = skeleton.dim();
        let on = |p: [usize; 2]| skeleton[p];
        let degree = Array2::from_shape_fn(shape, |(i, j)| {
            if skeleton[[i, j]] {
                neighbours(shape, [i, j]).filter(|&q| on(q)).count() as u8
            } else {
                0
            }
        });

        // Components (8-connected), in row-major order of first pixel.
        let mut component_map = Array2::from_elem(shape, u32::MAX);
        let mut components = 0usize;
        for j in 0..shape.1 {
            for i in 0..shape.0 {
                if skeleton[[i, j]] && component_map[[i, j]] == u32::MAX {
                    let c = components as u32;
                    components += 1;
                    let mut queue = VecDeque::from([[i, j]]);
                    component_map[[i, j]] = c;
                    while let Some(p) = queue.pop_front() {
                        for q in neighbours(shape, p) {
                            if on(q) && component_map[q] == u32::MAX {
                                component_map[q] = c;
                                queue.push_back(q);
                            }
                        }
                    }
                }
            }
        }

        // Nodes.
        let mut node_of = Array2::from_elem(shape, usize::MAX);
        let mut nodes: Vec<Node> = Vec::new();
        for j in 0..shape.1 {
            for i in 0..shape.0 {
                let p = [i, j];
                if !on(p) || degree[p] == 2 || node_of[p] != usize::MAX {
                    continue;
                }
                let id = nodes.len();
                let component = component_map[p] as usize;
                if degree[p] < 2 {
                    node_of[p] = id;
                    nodes.push(Node {
                        kind: if degree[p] == 0 {
                            NodeKind::Isolated
                        } else {
                            NodeKind::End
                        },
                        pixels: vec![p],
                        pixel: p,
                        curves: Vec::new(),
                        component,
                    });
                    continue;
                }
                // Junction cluster.
                let mut pixels = vec![p];
                node_of[p] = id;
                let mut k = 0;
                while k < pixels.len() {
                    let a = pixels[k];
                    for q in neighbours(shape, a) {
                        if on(q) && degree[q] >= 3 && node_of[q] == usize::MAX {
                            node_of[q] = id;
                            pixels.push(q);
                        }
                    }
                    k += 1;
                }
                pixels.sort_by_key(|p| (p[1], p[0]));
                let pixel = *pixels
                    .iter()
                    .max_by_key(|&&q| (degree[q], std::cmp::Reverse((q[1], q[0]))))
                    .expect("cluster is not empty");
                nodes.push(Node {
                    kind: NodeKind::Branch,
                    pixels,
                    pixel,
                    curves: Vec::new(),
                    component,
                });
            }
        }

        // Curves from nodes.
        let mut curves: Vec<Curve> = Vec::new();
        let mut visited = Array2::from_elem(shape, false);
        let lin = |p: [usize; 2]| p[1] * shape.0 + p[0];
        for (n, node) in nodes.iter().enumerate() {
            let node_pixels = &node.pixels;
            if node.kind == NodeKind::Isolated {
                curves.push(Curve {
                    pixels: node_pixels.clone(),
                    start: Some(n),
                    end: Some(n),
                    length_mm: 0.0,
                    component: node.component,
                });
                continue;
            }
            for &p in node_pixels {
                for q in neighbours(shape, p) {
                    if !on(q) || node_of[q] == n {
                        continue;
                    }
                    if node_of[q] != usize::MAX {
                        // Two nodes side by side: a two-pixel curve, added once.
                        if lin(p) < lin(q) {
                            curves.push(Curve {
                                pixels: vec![p, q],
                                start: Some(n),
                                end: Some(node_of[q]),
                                length_mm: 0.0,
                                component: node.component,
                            });
                        }
                        continue;
                    }
                    if visited[q] {
                        continue;
                    }
                    let mut path = vec![p, q];
                    visited[q] = true;
                    let (mut prev, mut cur) = (p, q);
                    let mut end = None;
                    loop {
                        let next = neighbours(shape, cur).find(|&r| on(r) && r != prev);
                        let Some(next) = next else { break };
                        path.push(next);
                        if node_of[next] != usize::MAX {
                            end = Some(node_of[next]);
                            break;
                        }
                        if visited[next] {
                            break;
                        }
                        visited[next] = true;
                        prev = cur;
                        cur = next;
                    }
                    curves.push(Curve {
                        pixels: path,
                        start: Some(n),
                        end,
                        length_mm: 0.0,
                        component: node.component,
                    });
                }
            }
        }

        // Loops without nodes.
        for j in 0..shape.1 {
            for i in 0..shape.0 {
                let s = [i, j];
                if !on(s) || visited[s] || node_of[s] != usize::MAX {
                    continue;
                }
                visited[s] = true;
                let mut path = vec![s];
                let mut prev = s;
                let mut cur = neighbours(shape, s)
                    .find(|&r| on(r))
                    .expect("a degree-2 pixel has neighbours");
                while cur != s && !visited[cur] {
                    visited[cur] = true;
                    path.push(cur);
                    let next = neighbours(shape, cur).find(|&r| on(r) && r != prev);
                    prev = cur;
                    match next {
                        Some(x) => cur = x,
                        None => break,
                    }
                }
                curves.push(Curve {
                    pixels: path,
                    start: None,
                    end: None,
                    length_mm: 0.0,
                    component: component_map[s] as usize,
                });
            }
        }

        for (c, curve) in curves.iter_mut().enumerate() {
            let closed = curve.start.is_none();
            curve.length_mm = path_length_mm(geometry, &curve.pixels, closed);
            for n in [curve.start, curve.end].into_iter().flatten() {
                if !nodes[n].curves.contains(&c) {
                    nodes[n].curves.push(c);
                }
            }
        }
        Self {
            nodes,
            curves,
            components,
            component_map,
        }
    }

    /// Nodes of one kind.
    pub fn nodes_of(&self, kind: NodeKind) -> impl Iterator<Item = (usize, &Node)> {
        self.nodes
            .iter()
            .enumerate()
            .filter(move |(_, n)| n.kind == kind)
    }

    /// Whether curve `c` is a spur: from an end point to a branch point.
    pub fn is_spur(&self, c: usize) -> bool {
        let curve = &self.curves[c];
        let kinds = [curve.start, curve.end].map(|n| n.map(|n| self.nodes[n].kind));
        matches!(
            kinds,
            [Some(NodeKind::End), Some(NodeKind::Branch)]
                | [Some(NodeKind::Branch), Some(NodeKind::End)]
        )
    }
}

/// Removes spurs shorter than `min_length_mm` (repeatedly, as removing a spur
/// can leave a new one), keeping branch-point pixels so that no component is
/// ever removed. Returns the pruned skeleton and its graph.
pub fn prune_spurs(
    skeleton: ArrayView2<bool>,
    geometry: &Geometry2,
    min_length_mm: f64,
) -> (Array2<bool>, SkeletonGraph) {
    let mut sk = skeleton.to_owned();
    loop {
        let graph = SkeletonGraph::build(sk.view(), geometry);
        if min_length_mm <= 0.0 {
            return (sk, graph);
        }
        let mut changed = false;
        for c in 0..graph.curves.len() {
            let curve = &graph.curves[c];
            if curve.length_mm >= min_length_mm || !graph.is_spur(c) {
                continue;
            }
            let branch = [curve.start, curve.end]
                .into_iter()
                .flatten()
                .find(|&n| graph.nodes[n].kind == NodeKind::Branch)
                .expect("a spur has a branch end");
            for p in &curve.pixels {
                if !graph.nodes[branch].pixels.contains(p) {
                    sk[*p] = false;
                    changed = true;
                }
            }
        }
        if !changed {
            return (sk, graph);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn art(rows: &[&str]) -> Array2<bool> {
        let h = rows.len();
        let w = rows[0].len();
        Array2::from_shape_fn((w, h), |(i, j)| rows[j].as_bytes()[i] == b'#')
    }

    #[test]
    fn a_t_junction_has_three_curves() {
        let s = art(&["#######", "...#...", "...#...", "...#..."]);
        let g = SkeletonGraph::build(s.view(), &Geometry2::unit());
        assert_eq!(g.components, 1);
        assert_eq!(g.nodes_of(NodeKind::End).count(), 3);
        let branches: Vec<_> = g.nodes_of(NodeKind::Branch).collect();
        assert_eq!(branches.len(), 1);
        assert_eq!(branches[0].1.curves.len(), 3);
        // The junction is the cluster (2,0), (3,0), (4,0), (3,1); each curve
        // runs from a cluster pixel to an end: 2 mm.
        assert_eq!(branches[0].1.pixels.len(), 4);
        assert_eq!(branches[0].1.pixel, [3, 1]);
        let mut lengths: Vec<f64> = g.curves.iter().map(|c| c.length_mm).collect();
        lengths.sort_by(f64::total_cmp);
        assert_eq!(lengths, [2.0, 2.0, 2.0]);
        // Every skeleton pixel is on a curve or in the junction.
        for ((i, j), &v) in s.indexed_iter() {
            if v {
                assert!(
                    g.curves.iter().any(|c| c.pixels.contains(&[i, j]))
                        || branches[0].1.pixels.contains(&[i, j])
                );
            }
        }
    }

    #[test]
    fn loops_isolated_points_and_components() {
        let s = art(&[".###.....", "#...#..#.", "#...#....", ".###...##"]);
        let g = SkeletonGraph::build(s.view(), &Geometry2::unit());
        assert_eq!(g.components, 3);
        let closed: Vec<_> = g.curves.iter().filter(|c| c.start.is_none()).collect();
        assert_eq!(closed.len(), 1);
        assert_eq!(closed[0].pixels.len(), 10);
        assert_eq!(g.nodes_of(NodeKind::Isolated).count(), 1);
        // The two-pixel segment: two end points joined by a curve.
        assert_eq!(g.nodes_of(NodeKind::End).count(), 2);
        let seg: Vec<_> = g.curves.iter().filter(|c| c.pixels.len() == 2).collect();
        assert_eq!(seg.len(), 1);
        assert!((seg[0].length_mm - 1.0).abs() < 1e-12);
    }

    #[test]
    fn lengths_use_the_geometry() {
        let s = art(&["#....", ".#...", "..#.."]);
        let g2 = Geometry2 {
            directions: nalgebra::Matrix2::new(0.5, 0.0, 0.0, 2.0),
            origin: nalgebra::Vector2::zeros(),
        };
        let g = SkeletonGraph::build(s.view(), &g2);
        assert_eq!(g.curves.len(), 1);
        let step = (0.25f64 + 4.0).sqrt();
        assert!((g.curves[0].length_mm - 2.0 * step).abs() < 1e-12);
    }

    #[test]
    fn pruning_removes_short_spurs_only() {
        let s = art(&[
            "...........",
            "###########",
            ".....#.....",
            ".....#.....",
            ".....#.....",
        ]);
        // The spur from the junction to (5, 4) is 2 mm long.
        let (p, g) = prune_spurs(s.view(), &Geometry2::unit(), 1.5);
        assert_eq!(p, s);
        assert_eq!(g.nodes_of(NodeKind::Branch).count(), 1);
        let (p, g) = prune_spurs(s.view(), &Geometry2::unit(), 2.5);
        // It went, except the junction pixel next to the bar; the long arms stayed.
        assert!(!p[[5, 4]] && !p[[5, 3]]);
        assert_eq!(p.iter().filter(|&&b| b).count(), 12);
        assert!(
            g.nodes_of(NodeKind::Branch)
                .all(|(_, n)| n.curves.len() < 3)
        );
        assert_eq!(g.nodes_of(NodeKind::End).count(), 2);
        // A component that is only short curves is kept (never dropped).
        let star = art(&["#.#", ".#.", "#.#"]);
        let (p, g) = prune_spurs(star.view(), &Geometry2::unit(), 5.0);
        assert_eq!(g.components, 1);
        assert!(p[[1, 1]]);
    }
}
