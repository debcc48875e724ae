//! Level-order flattening: a validated [`Scene`] expanded (DAG placements
//! copied out, grid cells generated) into arrays indexed by *slot*.
//!
//! Slots are numbered breadth-first, so every level is a contiguous range
//! `level_offsets[l] .. level_offsets[l + 1]` and every parent precedes its
//! children. Per slot: the parent slot ([`ROOT`] for roots), the f64 local
//! transform, and where it came from (source node, grid cell, placement).
//! Shared data (meshes, later clips) stays in the scene, referenced by node.

use glam::DAffine3;

use crate::{
    anim::TimeMap,
    scene::{NodeId, Scene},
};

/// Parent of a root slot.
pub const ROOT: u32 = u32::MAX;
/// `cell` of a slot that is not a generated grid cell.
pub const NOT_A_CELL: u32 = u32::MAX;
/// Paths of at most this many names are printed whole by
/// [`Flat::short_path`]; longer ones as `…/` and the last [`PATH_TAIL`].
pub const SHORT_PATH: usize = 8;
pub const PATH_TAIL: usize = 4;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SlotSource {
    /// The source node (for a grid cell: the node that owns the grid).
    pub node: NodeId,
    /// Grid cell index within that node's grid, or [`NOT_A_CELL`].
    pub cell: u32,
    /// The innermost placement (instance or grid cell) this slot belongs to,
    /// numbered from 1 in breadth-first order; 0 outside any placement.
    pub placement: u32,
}

#[derive(Debug, Clone)]
pub struct Flat {
    pub parent: Vec<u32>,
    pub local: Vec<DAffine3>,
    pub source: Vec<SlotSource>,
    /// `levels() + 1` offsets; level `l` is `level_offsets[l]..level_offsets[l+1]`.
    pub level_offsets: Vec<u32>,
    /// How many placements (instances and grid cells) were expanded.
    pub placements: u32,
    /// Clip-time map of each placement (index 0: outside any placement),
    /// composed with the maps of the placements around it.
    pub placement_time: Vec<TimeMap>,
    /// Mesh tint (RGBA8, `u32::MAX` for none) of each placement.
    pub placement_tint: Vec<u32>,
    /// The clip each placement plays, where it or a placement around it
    /// chooses one (`Node::clip`, `Grid::clips`); `None`: the default clip.
    pub placement_clip: Vec<Option<u32>>,
}

impl Flat {
    pub fn len(&self) -> usize {
        self.parent.len()
    }

    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }

    pub fn levels(&self) -> usize {
        self.level_offsets.len().saturating_sub(1)
    }

    pub fn level_range(&self, level: usize) -> std::ops::Range<usize> {
        self.level_offsets[level] as usize..self.level_offsets[level + 1] as usize
    }

    /// Level of every slot.
    pub fn slot_levels(&self) -> Vec<u32> {
        let mut out = vec![0u32; self.len()];
        for l in 0..self.levels() {
            out[self.level_range(l)].fill(l as u32);
        }
        out
    }

    /// Name of one slot: the node's name, `#index` for an unnamed node, or
    /// `cell[i,j]` for a generated grid cell.
    pub fn slot_name(&self, scene: &Scene, slot: usize) -> String {
        let src = self.source[slot];
        let node = &scene.nodes[src.node as usize];
        if src.cell != NOT_A_CELL {
            let g = node.grid.as_ref().expect("a cell slot's node has a grid");
            let nx = g.count[0];
            format!("cell[{},{}]", src.cell % nx, src.cell / nx)
        } else {
            match &node.name {
                Some(n) => n.clone(),
                None => format!("#{}", src.node),
            }
        }
    }

    /// [`path`](Self::path), or, past [`SHORT_PATH`] names, `…/` and the
    /// last [`PATH_TAIL`]: constant time per slot, so printing a path for
    /// every node of a deep chain stays linear in the scene.
    pub fn short_path(&self, scene: &Scene, slot: usize) -> String {
        let mut parts = Vec::new();
        let mut s = slot as u32;
        while s != ROOT && parts.len() <= SHORT_PATH {
            parts.push(self.slot_name(scene, s as usize));
            s = self.parent[s as usize];
        }
        if s != ROOT || parts.len() > SHORT_PATH {
            parts.truncate(PATH_TAIL);
            parts.push("…".into());
        }
        parts.reverse();
        parts.join("/")
    }

    /// The slots from the root down to `slot`, `slot` last.
    pub fn ancestry(&self, slot: usize) -> Vec<usize> {
        let mut up = vec![slot];
        let mut s = slot;
        while self.parent[s] != ROOT {
            s = self.parent[s] as usize;
            up.push(s);
        }
        up.reverse();
        up
    }

    /// `/`-separated names from the root down to `slot` (its length is the
    /// slot's depth: see [`short_path`](Self::short_path)).
    pub fn path(&self, scene: &Scene, slot: usize) -> String {
        let mut parts = Vec::new();
        let mut s = slot as u32;
        while s != ROOT {
            parts.push(self.slot_name(scene, s as usize));
            s = self.parent[s as usize];
        }
        parts.reverse();
        parts.join("/")
    }
}

/// Expands a validated scene. Iterative breadth-first; the scene's graph
/// validation guarantees the expansion is finite and within limits.
pub fn flatten(scene: &Scene) -> Flat {
    let node_local: Vec<DAffine3> = scene.nodes.iter().map(|n| n.local.to_affine()).collect();
    let mut flat = Flat {
        parent: Vec::new(),
        local: Vec::new(),
        source: Vec::new(),
        level_offsets: vec![0],
        placements: 0,
        placement_time: vec![TimeMap::IDENTITY],
        placement_tint: vec![u32::MAX],
        placement_clip: vec![None],
    };
    let push = |flat: &mut Flat, parent: u32, local: DAffine3, source: SlotSource| {
        flat.parent.push(parent);
        flat.local.push(local);
        flat.source.push(source);
    };
    for &r in &scene.roots {
        let src = SlotSource {
            node: r,
            cell: NOT_A_CELL,
            placement: 0,
        };
        push(&mut flat, ROOT, node_local[r as usize], src);
    }
    // Breadth-first: slots of level l+1 are appended while level l is read.
    let mut level_start = 0usize;
    while level_start < flat.len() {
        let level_end = flat.len();
        for s in level_start..level_end {
            let src = flat.source[s];
            let node = &scene.nodes[src.node as usize];
            let slot = s as u32;
            if src.cell != NOT_A_CELL {
                let g = node.grid.as_ref().expect("a cell slot's node has a grid");
                let child = SlotSource {
                    node: g.prototype,
                    cell: NOT_A_CELL,
                    placement: src.placement,
                };
                push(&mut flat, slot, node_local[g.prototype as usize], child);
                continue;
            }
            for &c in &node.children {
                let child = SlotSource {
                    node: c,
                    cell: NOT_A_CELL,
                    placement: src.placement,
                };
                push(&mut flat, slot, node_local[c as usize], child);
            }
            if let Some(p) = node.instance {
                flat.placements += 1;
                let outer = flat.placement_time[src.placement as usize];
                flat.placement_time.push(node.time.after(&outer));
                let tint = flat.placement_tint[src.placement as usize];
                flat.placement_tint.push(tint);
                let clip = node.clip.or(flat.placement_clip[src.placement as usize]);
                flat.placement_clip.push(clip);
                let child = SlotSource {
                    node: p,
                    cell: NOT_A_CELL,
                    placement: flat.placements,
                };
                push(&mut flat, slot, node_local[p as usize], child);
            }
            if let Some(g) = &node.grid {
                let outer = flat.placement_time[src.placement as usize];
                let outer_tint = flat.placement_tint[src.placement as usize];
                let outer_clip = flat.placement_clip[src.placement as usize];
                for k in 0..g.cells() {
                    flat.placement_clip.push(g.cell_clip(k).or(outer_clip));
                    flat.placements += 1;
                    flat.placement_time.push(g.cell_time(k).after(&outer));
                    let tint = g.cell_tint(k);
                    flat.placement_tint
                        .push(if tint == u32::MAX { outer_tint } else { tint });
                    let cell = SlotSource {
                        node: src.node,
                        cell: k as u32,
                        placement: flat.placements,
                    };
                    push(&mut flat, slot, g.cell_local(k), cell);
                }
            }
        }
        flat.level_offsets.push(level_end as u32);
        level_start = level_end;
    }
    flat
}

/// The sign of every slot's world determinant where the scene fixes it: +1
/// or −1, and 0 where it may be 0 or change during an animation (a scale
/// channel of any clip with a non-positive component or a cubic spline that
/// can overshoot through zero). Rotation and translation channels never
/// change the sign. The renderer culls back faces (front faces for −1) only
/// where the sign is known.
pub fn world_det_signs(scene: &Scene, flat: &Flat) -> Vec<i8> {
    use crate::anim::{Interpolation, Path};
    // Nodes whose animated scale keeps a positive determinant (Some(true))
    // or may not (Some(false)).
    let mut scaled: Vec<Option<bool>> = vec![None; scene.nodes.len()];
    for clip in &scene.clips {
        for ch in clip.channels.iter().filter(|c| c.path == Path::Scale) {
            let positive = ch.interpolation != Interpolation::CubicSpline
                && ch
                    .values
                    .iter()
                    .all(|v| v.x > 0.0 && v.y > 0.0 && v.z > 0.0);
            let s = &mut scaled[ch.node as usize];
            *s = Some(s.unwrap_or(true) && positive);
        }
    }
    let mut out = vec![0i8; flat.len()];
    for i in 0..flat.len() {
        let src = flat.source[i];
        let local = if src.cell == NOT_A_CELL {
            scaled[src.node as usize]
        } else {
            None
        };
        let own = match local {
            Some(true) => 1,
            Some(false) => 0,
            None => {
                let d = flat.local[i].matrix3.determinant();
                if d > 0.0 {
                    1
                } else if d < 0.0 {
                    -1
                } else {
                    0
                }
            }
        };
        let p = flat.parent[i];
        out[i] = if p == ROOT {
            own
        } else {
            own * out[p as usize]
        };
    }
    out
}
