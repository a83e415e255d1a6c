//! Scheduling the exchange: which connections can be transferred together, and in which order,
//! so that a slave with direct feedthrough has its inputs at t_k before its outputs at t_k are
//! read (Gauss–Seidel). A cycle through direct feedthrough (an algebraic loop) cannot be
//! ordered; it is reported with the variables on it.

use std::collections::HashMap;

use super::VarRef;
use super::build::SystemBuilder;

/// Group the connections into stages: a connection's source output depends (by direct
/// feedthrough) only on inputs set by connections of earlier stages. Returns the variables of a
/// cycle if there is one.
pub(super) fn topological_stages(sys: &SystemBuilder) -> Result<Vec<Vec<usize>>, Vec<String>> {
    let conns = &sys.connections;
    // The connection feeding each input.
    let feeding: HashMap<VarRef, usize> =
        conns.iter().enumerate().map(|(i, c)| (c.to, i)).collect();
    // deps[i]: connections whose targets the source of connection i depends on.
    let deps: Vec<Vec<usize>> = conns
        .iter()
        .map(|c| {
            sys.description(c.from.component)
                .feedthrough_inputs(c.from.variable)
                .into_iter()
                .filter_map(|input| {
                    feeding
                        .get(&VarRef {
                            component: c.from.component,
                            variable: input,
                        })
                        .copied()
                })
                .collect()
        })
        .collect();
    // Depth-first search for the level of each connection, with cycle detection.
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Open,
        Done(usize),
    }
    let mut mark = vec![Mark::New; conns.len()];
    fn visit(
        i: usize,
        deps: &[Vec<usize>],
        mark: &mut [Mark],
        path: &mut Vec<usize>,
    ) -> Result<usize, Vec<usize>> {
        match mark[i] {
            Mark::Done(l) => return Ok(l),
            Mark::Open => {
                let at = path.iter().position(|&p| p == i).unwrap_or(0);
                return Err(path[at..].to_vec());
            }
            Mark::New => {}
        }
        mark[i] = Mark::Open;
        path.push(i);
        let mut level = 0;
        for &d in &deps[i] {
            level = level.max(visit(d, deps, mark, path)? + 1);
        }
        path.pop();
        mark[i] = Mark::Done(level);
        Ok(level)
    }
    let mut stages: Vec<Vec<usize>> = Vec::new();
    for i in 0..conns.len() {
        let mut path = Vec::new();
        match visit(i, &deps, &mut mark, &mut path) {
            Ok(l) => {
                if stages.len() <= l {
                    stages.resize(l + 1, Vec::new());
                }
            }
            Err(cycle) => {
                // cycle = [c_a, c_b, …] where c_a depends on c_b, …: walk it in the direction
                // of the data flow: … → c_b.from → c_b.to ⇒ c_a.from → c_a.to ⇒ …
                let mut names: Vec<String> = Vec::new();
                for &c in cycle.iter().rev() {
                    names.push(sys.label(conns[c].from));
                    names.push(sys.label(conns[c].to));
                }
                if let Some(first) = names.first().cloned() {
                    names.push(first);
                }
                return Err(names);
            }
        }
    }
    for (i, m) in mark.iter().enumerate() {
        if let Mark::Done(l) = m {
            stages[*l].push(i);
        }
    }
    Ok(stages)
}
