//! Graph validation shared by every loader: indices in range, at most one
//! parent per node, scene roots that are really roots, no cycle through
//! child, instance or grid edges, and an expanded size within
//! [`MAX_SLOTS`]. Everything is iterative: no recursion over user trees.

use super::{NodeId, NodeLabel, Scene, SceneError};

/// The most flattened slots (expanded nodes) a scene may have: the one hard
/// limit left. A slot is a `u32` everywhere, and the GPU binds its world
/// through a window whose dynamic offset is a `u32` byte count, so a world
/// must start below 4 GiB: 89,478,485 worlds of 48 bytes. What a machine
/// can really hold is checked with its own numbers before anything is
/// allocated: host memory after loading (`cli::common::check_host_memory`),
/// device memory after flattening (`gpu::memory`).
pub const MAX_SLOTS: u64 = 89_478_400;

/// Validates the scene's graph and returns how many slots it expands to.
pub fn validate(scene: &Scene) -> Result<u64, SceneError> {
    let n = scene.nodes.len();
    let file = || scene.file.clone();
    let node_err = |id: usize, problem: String| SceneError::Node {
        file: file(),
        node: scene.label(id as NodeId),
        problem,
    };

    // Indices in range, and the single-parent rule for child edges.
    let mut parent: Vec<Option<NodeId>> = vec![None; n];
    for (id, node) in scene.nodes.iter().enumerate() {
        for &c in &node.children {
            let c = c as usize;
            if c >= n {
                return Err(node_err(
                    id,
                    format!("child index {c} is out of range (the scene has {n} nodes)"),
                ));
            }
            if c == id {
                return Err(node_err(id, "is its own child (a cycle)".into()));
            }
            if let Some(p) = parent[c] {
                return Err(node_err(
                    c,
                    format!(
                        "has two parents: {} and {}",
                        scene.label(p),
                        scene.label(id as NodeId)
                    ),
                ));
            }
            parent[c] = Some(id as NodeId);
        }
        if let Some(m) = node.mesh
            && m as usize >= scene.meshes.len()
        {
            return Err(node_err(
                id,
                format!(
                    "mesh index {m} is out of range (the scene has {} meshes)",
                    scene.meshes.len()
                ),
            ));
        }
        for (what, target) in [
            ("instance", node.instance),
            ("grid prototype", node.grid.as_ref().map(|g| g.prototype)),
        ] {
            if let Some(t) = target
                && t as usize >= n
            {
                return Err(node_err(
                    id,
                    format!("{what} index {t} is out of range (the scene has {n} nodes)"),
                ));
            }
        }
    }

    let mut is_root = vec![false; n];
    for &r in &scene.roots {
        let r = r as usize;
        if r >= n {
            return Err(SceneError::Scene {
                file: file(),
                problem: format!("scene root index {r} is out of range (the scene has {n} nodes)"),
            });
        }
        if is_root[r] {
            return Err(node_err(r, "is listed twice as a scene root".into()));
        }
        if let Some(p) = parent[r] {
            return Err(node_err(
                r,
                format!("is a scene root but also a child of {}", scene.label(p)),
            ));
        }
        is_root[r] = true;
    }

    // Edges of the expansion graph, in CSR form: child, instance and grid edges.
    let targets = |id: usize| scene.nodes[id].targets();
    let mut indegree = vec![0u32; n];
    for id in 0..n {
        for t in targets(id) {
            indegree[t as usize] += 1;
        }
    }
    // Kahn's algorithm: the expansion is finite iff this graph is acyclic.
    let mut order: Vec<usize> = (0..n).filter(|&i| indegree[i] == 0).collect();
    let mut head = 0;
    while head < order.len() {
        let id = order[head];
        head += 1;
        for t in targets(id) {
            let t = t as usize;
            indegree[t] -= 1;
            if indegree[t] == 0 {
                order.push(t);
            }
        }
    }
    if order.len() < n {
        return Err(cycle_error(scene, &indegree));
    }

    // Expanded sizes, leaves first (reverse topological order), saturating.
    let mut size = vec![0u64; n];
    for &id in order.iter().rev() {
        let node = &scene.nodes[id];
        let mut s: u64 = 1;
        for &c in &node.children {
            s = s.saturating_add(size[c as usize]);
        }
        if let Some(p) = node.instance {
            s = s.saturating_add(size[p as usize]);
        }
        if let Some(g) = &node.grid {
            let per_cell = 1u64.saturating_add(size[g.prototype as usize]);
            s = s.saturating_add(g.cells().saturating_mul(per_cell));
        }
        size[id] = s;
    }
    let total = scene
        .roots
        .iter()
        .fold(0u64, |a, &r| a.saturating_add(size[r as usize]));
    if total > MAX_SLOTS {
        let biggest = scene
            .roots
            .iter()
            .max_by_key(|&&r| size[r as usize])
            .copied()
            .unwrap_or(0);
        return Err(SceneError::Scene {
            file: file(),
            problem: format!(
                "the scene expands to {} nodes (placements × nodes per placement; {} alone \
                 gives {}), more than orrery's limit of {MAX_SLOTS}",
                fmt_count(total),
                scene.label(biggest),
                fmt_count(size[biggest as usize])
            ),
        });
    }
    Ok(total)
}

fn fmt_count(v: u64) -> String {
    if v == u64::MAX {
        "more than 18e18".into()
    } else {
        v.to_string()
    }
}

/// Names one cycle among the nodes Kahn's algorithm could not order. Every
/// such node has a predecessor that is also unordered, so walking
/// predecessors must revisit a node: that loop is a cycle.
fn cycle_error(scene: &Scene, indegree: &[u32]) -> SceneError {
    let n = scene.nodes.len();
    let mut pred: Vec<Option<usize>> = vec![None; n];
    for (id, node) in scene.nodes.iter().enumerate() {
        if indegree[id] == 0 {
            continue;
        }
        for t in node.targets() {
            let t = t as usize;
            if indegree[t] > 0 && pred[t].is_none() {
                pred[t] = Some(id);
            }
        }
    }
    let start = (0..n)
        .find(|&i| indegree[i] > 0)
        .expect("some node is unordered");
    let mut seen = vec![false; n];
    let mut v = start;
    while !seen[v] {
        seen[v] = true;
        v = pred[v].expect("an unordered node has an unordered predecessor");
    }
    // v is on the cycle; collect it in edge order.
    let mut cycle = vec![v];
    let mut u = pred[v].unwrap();
    while u != v {
        cycle.push(u);
        u = pred[u].unwrap();
    }
    cycle.reverse();
    let shown: Vec<String> = cycle
        .iter()
        .take(8)
        .map(|&i| {
            let l: NodeLabel = scene.label(i as NodeId);
            l.to_string()
        })
        .collect();
    let more = if cycle.len() > 8 { " → …" } else { "" };
    SceneError::Node {
        file: scene.file.clone(),
        node: scene.label(v as NodeId),
        problem: format!(
            "is its own ancestor: cycle {} → {}{more} (through child, instance or grid edges)",
            shown.join(" → "),
            shown[0]
        ),
    }
}
