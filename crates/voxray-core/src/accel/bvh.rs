//! A bounding volume hierarchy over boxes (a scene's triangles): nodes split at the median
//! centroid of their longest axis, leaves of at most four, traversed near child first. The
//! primitives' own tests are the caller's, so one traversal serves the closest hit and the
//! any-hit of a shadow ray. 32 bytes a node, about half a node per primitive.

/// Axis-aligned box `[lo, hi]`.
pub type Aabb = ([f32; 3], [f32; 3]);

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: [f32; 3],
    hi: [f32; 3],
    /// a leaf's first entry of `order`; an inner node's second child (the first is next)
    start: u32,
    /// primitives in a leaf; 0 for an inner node
    count: u32,
}

#[derive(Debug, Clone, Default)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

const LEAF: usize = 4;

impl Bvh {
    pub fn new(boxes: &[Aabb]) -> Self {
        let mut bvh = Bvh { nodes: Vec::new(), order: (0..boxes.len() as u32).collect() };
        if !boxes.is_empty() {
            let centre = |i: u32| {
                let (lo, hi) = boxes[i as usize];
                [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])]
            };
            let mut order = std::mem::take(&mut bvh.order);
            bvh.split(boxes, &centre, &mut order, 0);
            bvh.order = order;
        }
        bvh
    }

    /// Makes the node over `order` (the primitives from `offset` on) and its children.
    fn split(&mut self, boxes: &[Aabb], centre: &impl Fn(u32) -> [f32; 3], order: &mut [u32], offset: usize) {
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        let (mut clo, mut chi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for &i in order.iter() {
            let (a, b) = boxes[i as usize];
            let c = centre(i);
            for k in 0..3 {
                lo[k] = lo[k].min(a[k]);
                hi[k] = hi[k].max(b[k]);
                clo[k] = clo[k].min(c[k]);
                chi[k] = chi[k].max(c[k]);
            }
        }
        let me = self.nodes.len();
        self.nodes.push(Node { lo, hi, start: offset as u32, count: order.len() as u32 });
        let ext = [chi[0] - clo[0], chi[1] - clo[1], chi[2] - clo[2]];
        let axis = if ext[0] >= ext[1] && ext[0] >= ext[2] {
            0
        } else if ext[1] >= ext[2] {
            1
        } else {
            2
        };
        // (a leaf when few, or when every centroid coincides: no split separates them)
        if order.len() <= LEAF || !(ext[axis] > 0.0) {
            return;
        }
        let mid = order.len() / 2;
        order.select_nth_unstable_by(mid, |&a, &b| centre(a)[axis].total_cmp(&centre(b)[axis]));
        let (left, right) = order.split_at_mut(mid);
        self.split(boxes, centre, left, offset);
        let second = self.nodes.len() as u32;
        self.split(boxes, centre, right, offset + mid);
        self.nodes[me].start = second;
        self.nodes[me].count = 0;
    }

    /// Visits the primitives whose boxes the ray `q0 + t·dq` meets within `(0, *tmax)`, near
    /// nodes first; `hit(i, tmax)` tests primitive `i`, may shorten `tmax`, and returns true to
    /// stop (an any-hit query).
    pub fn traverse(
        &self,
        q0: [f32; 3],
        dq: [f32; 3],
        tmax: &mut f32,
        mut hit: impl FnMut(u32, &mut f32) -> bool,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let inv = dq.map(|d| 1.0 / d);
        let enter = |n: &Node, tmax: f32| -> Option<f32> {
            let (mut t0, mut t1) = (0.0f32, tmax);
            for k in 0..3 {
                let a = (n.lo[k] - q0[k]) * inv[k];
                let b = (n.hi[k] - q0[k]) * inv[k];
                // (NaN where the ray lies in a face's plane: f32::min/max keep the other side)
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
            (t0 <= t1).then_some(t0)
        };
        let mut stack = [0u32; 64];
        let mut top = 0usize;
        if enter(&self.nodes[0], *tmax).is_none() {
            return;
        }
        let mut node = 0usize;
        loop {
            let n = self.nodes[node];
            if n.count > 0 {
                for &i in &self.order[n.start as usize..(n.start + n.count) as usize] {
                    if hit(i, tmax) {
                        return;
                    }
                }
            } else {
                let (a, b) = (node + 1, n.start as usize);
                match (enter(&self.nodes[a], *tmax), enter(&self.nodes[b], *tmax)) {
                    (Some(ta), Some(tb)) => {
                        let (near, far) = if ta <= tb { (a, b) } else { (b, a) };
                        if top < stack.len() {
                            stack[top] = far as u32;
                            top += 1;
                        }
                        node = near;
                        continue;
                    }
                    (Some(_), None) => {
                        node = a;
                        continue;
                    }
                    (None, Some(_)) => {
                        node = b;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            // the next pending node the ray still reaches
            loop {
                if top == 0 {
                    return;
                }
                top -= 1;
                let c = stack[top] as usize;
                if enter(&self.nodes[c], *tmax).is_some() {
                    node = c;
                    break;
                }
            }
        }
    }

    pub fn nbytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<Node>() + self.order.len() * 4
    }
}
