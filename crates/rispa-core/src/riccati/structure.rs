//! Structure in a Riccati problem: detection, and the block-diagonal fast path.
//!
//! A problem is *block diagonal* when its states and inputs split into groups
//! that no entry of $A$, $B$, $Q$, $R$ or $S$ connects (decoupled SPAs; for the
//! ring's $[q; \dot q]$ layout SPA i's group is $\{q_i, \dot q_i\}$ with input
//! $p_i$). Its stabilizing $X$ is then block diagonal in the same grouping, and
//! each block solves its own small CARE; identical blocks are solved once.
//!
//! A problem is *block circulant* when its states split into $N$ equal groups
//! (each with the same number of inputs) such that the coupling from group
//! $i$ to group $j$ depends only on $(j - i) \bmod N$ (identical SPAs with
//! neighbour coupling through the soft layer). See [`super::circulant`].

use super::circulant::{self, BlockCirculantProblem, BlockCirculantSolution};
use super::dense::gather;
use super::general;
use super::problem::{Equation, Problem, RiccatiOptions, RiccatiSolution};
use super::residual::{accept_parts, parts_with_floor};
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use num_complex::Complex64;
use std::collections::HashMap;

/// One group of a block-diagonal problem: the states and inputs it owns
/// (indices into the full problem, ascending).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Block {
    /// State indices of the group.
    pub states: Vec<usize>,
    /// Input indices of the group.
    pub inputs: Vec<usize>,
}

/// The structure a Riccati problem is solved through.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Structure {
    /// No structure used: the dense solver on the whole problem.
    #[default]
    Dense,
    /// Decoupled groups of states and inputs (every state and input in exactly one).
    BlockDiagonal {
        /// The groups.
        blocks: Vec<Block>,
    },
    /// `states.len()` identical groups on a ring: `states[k][l]` is the l-th
    /// state of group k and `inputs[k][l]` its l-th input, and the coupling
    /// from group i to group j depends only on $(j - i) \bmod N$.
    BlockCirculant {
        /// State indices of each group (all of one length).
        states: Vec<Vec<usize>>,
        /// Input indices of each group (all of one length, at least 1).
        inputs: Vec<Vec<usize>>,
    },
}

/// Finds the structure of a Riccati problem (the same data as [`super::care`]).
///
/// Block-diagonal structure is found from the sparsity pattern by connected
/// components (a state or input group that nothing couples to the rest); a
/// group with no input makes the problem count as dense. Failing that, block
/// circulant structure is looked for in the two layouts a ring of $N$ groups
/// of $p$ states is usually stored in: interleaved by field (state $l$ of group
/// $k$ at $lN + k$, the ring model's $[q; \dot q]$ order) and contiguous (at
/// $kp + l$), for every $N \ge 2$ dividing both the number of states and of
/// inputs, largest first. Entries are compared exactly. Costs $O(n^2)$ per
/// candidate, negligible next to a dense solve.
///
/// Inputs of the wrong shape give [`Structure::Dense`] (the solver reports them).
///
/// # Examples
/// ```
/// use rispa_core::{control::bryson_weights, model::RingModel, params::RingParams};
/// use rispa_core::riccati::{detect_structure, Structure};
/// let model = RingModel::new(RingParams::paper(5)?)?;
/// let (q, r) = bryson_weights(5, &model.params().weights);
/// let ss = model.state_space();
/// match detect_structure(&ss.a, &ss.b, &q, &r, None) {
///     Structure::BlockDiagonal { blocks } => {
///         assert_eq!(blocks.len(), 5);
///         assert_eq!(blocks[1].states, vec![1, 6]); // {q₁, q̇₁}
///     }
///     other => panic!("{other:?}"),
/// }
/// # Ok::<(), rispa_core::Error>(())
/// ```
pub fn detect_structure(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
) -> Structure {
    let n = a.nrows();
    let m = b.ncols();
    if !a.is_square()
        || b.nrows() != n
        || q.shape() != (n, n)
        || r.shape() != (m, m)
        || s.is_some_and(|s| s.shape() != (n, m))
        || n < 2
        || m == 0
    {
        return Structure::Dense;
    }
    if let Some(blocks) = components(a, b, q, r, s) {
        return Structure::BlockDiagonal { blocks };
    }
    let g = gcd(n, m);
    for count in (2..=g).rev().filter(|c| g.is_multiple_of(*c)) {
        let (p, mb) = (n / count, m / count);
        let layouts = [
            (
                (0..count)
                    .map(|k| (0..p).map(|l| l * count + k).collect::<Vec<_>>())
                    .collect::<Vec<_>>(),
                (0..count)
                    .map(|k| (0..mb).map(|l| l * count + k).collect::<Vec<_>>())
                    .collect::<Vec<_>>(),
            ),
            (
                (0..count)
                    .map(|k| (0..p).map(|l| k * p + l).collect())
                    .collect(),
                (0..count)
                    .map(|k| (0..mb).map(|l| k * mb + l).collect())
                    .collect(),
            ),
        ];
        for (states, inputs) in layouts {
            if is_circulant(a, b, q, r, s, &states, &inputs) {
                return Structure::BlockCirculant { states, inputs };
            }
        }
    }
    Structure::Dense
}

fn gcd(mut a: usize, mut b: usize) -> usize {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

fn union(parent: &mut [usize], i: usize, j: usize) {
    let (ri, rj) = (find(parent, i), find(parent, j));
    if ri != rj {
        parent[ri.max(rj)] = ri.min(rj);
    }
}

/// The connected components of the coupling graph on states (0..n) and inputs
/// (n..n+m), if there are at least two and each has an input.
fn components(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
) -> Option<Vec<Block>> {
    let n = a.nrows();
    let m = b.ncols();
    let mut parent: Vec<usize> = (0..n + m).collect();
    for j in 0..n {
        for i in 0..n {
            if i != j && (a[(i, j)] != 0.0 || q[(i, j)] != 0.0) {
                union(&mut parent, i, j);
            }
        }
    }
    for u in 0..m {
        for i in 0..n {
            if b[(i, u)] != 0.0 || s.is_some_and(|s| s[(i, u)] != 0.0) {
                union(&mut parent, i, n + u);
            }
        }
        for v in 0..m {
            if u != v && r[(u, v)] != 0.0 {
                union(&mut parent, n + u, n + v);
            }
        }
    }
    let mut index: HashMap<usize, usize> = HashMap::new();
    let mut blocks: Vec<Block> = Vec::new();
    for node in 0..n + m {
        let root = find(&mut parent, node);
        let k = *index.entry(root).or_insert_with(|| {
            blocks.push(Block {
                states: Vec::new(),
                inputs: Vec::new(),
            });
            blocks.len() - 1
        });
        if node < n {
            blocks[k].states.push(node);
        } else {
            blocks[k].inputs.push(node - n);
        }
    }
    if blocks.len() < 2
        || blocks
            .iter()
            .any(|b| b.inputs.is_empty() || b.states.is_empty())
    {
        return None;
    }
    Some(blocks)
}

/// Exact block-circulant test in the given grouping: block row by block row
/// (the cache-friendly order for these column-major matrices; reading the
/// generators, `circulant.rs` searches generator by generator to name the
/// first broken one).
fn is_circulant(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    states: &[Vec<usize>],
    inputs: &[Vec<usize>],
) -> bool {
    let count = states.len();
    let fits = |m: &DMatrix<f64>, rows: &[Vec<usize>], cols: &[Vec<usize>]| -> bool {
        for i in 0..count {
            for j in 0..count {
                let d = (j + count - i) % count;
                for (li, &ri) in rows[i].iter().enumerate() {
                    for (lj, &cj) in cols[j].iter().enumerate() {
                        if m[(ri, cj)] != m[(rows[0][li], cols[d][lj])] {
                            return false;
                        }
                    }
                }
            }
        }
        true
    };
    fits(a, states, states)
        && fits(q, states, states)
        && fits(b, states, inputs)
        && fits(r, inputs, inputs)
        && s.is_none_or(|s| fits(s, states, inputs))
}

/// Checks that `blocks` partitions the states and inputs and that nothing
/// couples two blocks.
fn validate_blocks(problem: &Problem<'_>, blocks: &[Block]) -> Result<()> {
    let Problem { a, b, q, r, s, .. } = *problem;
    let (n, m) = (a.nrows(), b.ncols());
    let (state_block, input_block) = block_of_each(blocks, n, m)?;
    let coupled = |what: &str, i: usize, j: usize, v: f64| {
        Error::dimension(
            "structure",
            "no coupling between blocks",
            format!("{what}[({i}, {j})] = {v:e}"),
        )
    };
    for j in 0..n {
        for i in 0..n {
            if state_block[i] != state_block[j] {
                if a[(i, j)] != 0.0 {
                    return Err(coupled("a", i, j, a[(i, j)]));
                }
                if q[(i, j)] != 0.0 {
                    return Err(coupled("q", i, j, q[(i, j)]));
                }
            }
        }
    }
    for u in 0..m {
        for i in 0..n {
            if state_block[i] != input_block[u] {
                if b[(i, u)] != 0.0 {
                    return Err(coupled("b", i, u, b[(i, u)]));
                }
                if let Some(s) = s.filter(|s| s[(i, u)] != 0.0) {
                    return Err(coupled("s", i, u, s[(i, u)]));
                }
            }
        }
        for v in 0..m {
            if input_block[u] != input_block[v] && r[(u, v)] != 0.0 {
                return Err(coupled("r", u, v, r[(u, v)]));
            }
        }
    }
    Ok(())
}

/// The block of each state and of each input, checking that `blocks`
/// partitions the `n` states and the `m` inputs.
fn block_of_each(blocks: &[Block], n: usize, m: usize) -> Result<(Vec<usize>, Vec<usize>)> {
    let mut state_block = vec![usize::MAX; n];
    let mut input_block = vec![usize::MAX; m];
    for (k, blk) in blocks.iter().enumerate() {
        if blk.states.is_empty() || blk.inputs.is_empty() {
            return Err(Error::dimension(
                "structure",
                "blocks with at least one state and one input",
                format!(
                    "block {k} with {} states, {} inputs",
                    blk.states.len(),
                    blk.inputs.len()
                ),
            ));
        }
        for &i in &blk.states {
            if i >= n || state_block[i] != usize::MAX {
                return Err(Error::dimension(
                    "structure",
                    format!("each state 0..{n} in exactly one block"),
                    format!("state {i} in block {k} again or out of range"),
                ));
            }
            state_block[i] = k;
        }
        for &u in &blk.inputs {
            if u >= m || input_block[u] != usize::MAX {
                return Err(Error::dimension(
                    "structure",
                    format!("each input 0..{m} in exactly one block"),
                    format!("input {u} in block {k} again or out of range"),
                ));
            }
            input_block[u] = k;
        }
    }
    if let Some(i) = state_block.iter().position(|&k| k == usize::MAX) {
        return Err(Error::dimension(
            "structure",
            "every state in a block",
            format!("state {i} in none"),
        ));
    }
    if let Some(u) = input_block.iter().position(|&k| k == usize::MAX) {
        return Err(Error::dimension(
            "structure",
            "every input in a block",
            format!("input {u} in none"),
        ));
    }
    Ok((state_block, input_block))
}

/// The sub-problems of a block-diagonal problem, identical ones merged:
/// `(unique problems, which unique problem each block uses)`.
type SubProblem = (
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    Option<DMatrix<f64>>,
);

fn split(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    blocks: &[Block],
) -> (Vec<SubProblem>, Vec<usize>) {
    let mut unique: Vec<SubProblem> = Vec::new();
    let mut seen: HashMap<Vec<u64>, usize> = HashMap::new();
    let mut which = Vec::with_capacity(blocks.len());
    for blk in blocks {
        let sub = (
            gather(a, &blk.states, &blk.states),
            gather(b, &blk.states, &blk.inputs),
            gather(q, &blk.states, &blk.states),
            gather(r, &blk.inputs, &blk.inputs),
            s.map(|s| gather(s, &blk.states, &blk.inputs)),
        );
        let mut key = vec![blk.states.len() as u64, blk.inputs.len() as u64];
        for mat in [&sub.0, &sub.1, &sub.2, &sub.3]
            .into_iter()
            .chain(sub.4.as_ref())
        {
            key.extend(mat.iter().map(|v| v.to_bits()));
        }
        let k = *seen.entry(key).or_insert_with(|| {
            unique.push(sub);
            unique.len() - 1
        });
        which.push(k);
    }
    (unique, which)
}

/// Solves `problem` through `structure` ([`super::care_structured`],
/// [`super::dare_structured`]).
///
/// # Errors
/// As [`super::care_structured`].
pub(crate) fn solve_structured(
    problem: &Problem<'_>,
    structure: &Structure,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    options.validate()?;
    // Shapes, finiteness and symmetry of the whole; definiteness is checked per
    // block (or frequency), which is equivalent for these structures.
    problem.validate("s")?;
    solve_structured_validated(problem, structure, options)
}

/// The standard solve of a validated problem without E, through its
/// structure when [`RiccatiOptions::exploit_structure`] is on and
/// [`detect_structure`] finds one, densely otherwise; the cross term is
/// called `s_name` in messages.
///
/// # Errors
/// As [`super::care`] and [`super::dare`].
pub(crate) fn solve_detected(
    problem: &Problem<'_>,
    s_name: &str,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    if options.exploit_structure {
        let Problem { a, b, q, r, s, .. } = *problem;
        let found = detect_structure(a, b, q, r, s);
        if found != Structure::Dense {
            return solve_structured_validated(problem, &found, options);
        }
    }
    general::solve_dense(problem, s_name, options)
}

/// [`solve_structured`] for data that passed `checks::validate`.
fn solve_structured_validated(
    problem: &Problem<'_>,
    structure: &Structure,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    if !options.stabilizing {
        return match problem.equation {
            // The anti-stabilizing solution, from the negated problem (same structure).
            Equation::Care => general::solve_generalized(problem, options, &|p, options| {
                solve_structured_validated(p, structure, options)
            }),
            // The anti-stabilizing solution comes from a dual problem of another
            // structure: solved densely.
            Equation::Dare => general::solve_unstructured(problem, "s", options),
        };
    }
    match structure {
        Structure::Dense => general::solve_dense(problem, "s", options),
        Structure::BlockDiagonal { blocks } => {
            validate_blocks(problem, blocks)?;
            solve_block_diagonal(problem, blocks, options)
        }
        Structure::BlockCirculant { states, inputs } => {
            let circulant = BlockCirculantProblem::from_dense(problem, states, inputs)?;
            let sol = circulant::solve(&circulant, problem.equation, options)?;
            let (n, m) = (problem.nstates(), problem.ninputs());
            let (x, gain) = expand_circulant(&sol, states, inputs, n, m);
            Ok(RiccatiSolution {
                x,
                gain,
                closed_loop_eigenvalues: sol.closed_loop_eigenvalues,
                relative_residual: sol.relative_residual,
                residual_floor: sol.residual_floor,
            })
        }
    }
}

/// The full $X$ and gain of a block-circulant solution, from its generators,
/// in the original state and input order.
fn expand_circulant(
    sol: &BlockCirculantSolution,
    states: &[Vec<usize>],
    inputs: &[Vec<usize>],
    n: usize,
    m: usize,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut x = DMatrix::zeros(n, n);
    let mut gain = DMatrix::zeros(m, n);
    let count = states.len();
    for i in 0..count {
        for j in 0..count {
            let d = (j + count - i) % count;
            for (li, &ri) in states[i].iter().enumerate() {
                for (lj, &cj) in states[j].iter().enumerate() {
                    x[(ri, cj)] = sol.x[d][(li, lj)];
                }
            }
            for (li, &ui) in inputs[i].iter().enumerate() {
                for (lj, &cj) in states[j].iter().enumerate() {
                    gain[(ui, cj)] = sol.gain[d][(li, lj)];
                }
            }
        }
    }
    super::dense::symmetrize(&mut x);
    (x, gain)
}

/// One distinct block's solution: X, gain and closed-loop eigenvalues.
type BlockPiece<'a> = (&'a DMatrix<f64>, &'a DMatrix<f64>, &'a [Complex64]);

/// The full X, gain and spectrum of a block-diagonal problem from the
/// solutions of its distinct blocks (`which[i]` is block i's), in the original
/// state and input order, and the residual pieces summed over all blocks.
fn assemble_blocks(
    blocks: &[Block],
    which: &[usize],
    pieces: &[BlockPiece<'_>],
    parts_of: &[Vec<f64>],
    n: usize,
    m: usize,
) -> (DMatrix<f64>, DMatrix<f64>, Vec<Complex64>, Vec<f64>) {
    let mut x = DMatrix::zeros(n, n);
    let mut gain = DMatrix::zeros(m, n);
    let mut eigenvalues = Vec::with_capacity(n);
    let mut parts = vec![0.0; parts_of.first().map_or(0, Vec::len)];
    for (blk, &k) in blocks.iter().zip(which) {
        let (bx, bgain, beig) = pieces[k];
        for (li, &ri) in blk.states.iter().enumerate() {
            for (lj, &cj) in blk.states.iter().enumerate() {
                x[(ri, cj)] = bx[(li, lj)];
            }
        }
        for (li, &ui) in blk.inputs.iter().enumerate() {
            for (lj, &cj) in blk.states.iter().enumerate() {
                gain[(ui, cj)] = bgain[(li, lj)];
            }
        }
        eigenvalues.extend_from_slice(beig);
        for (acc, v) in parts.iter_mut().zip(&parts_of[k]) {
            *acc += v;
        }
    }
    (x, gain, eigenvalues, parts)
}

/// Each distinct block of a block-diagonal problem by the dense solver,
/// identical blocks once, assembled and checked as a whole.
fn solve_block_diagonal(
    problem: &Problem<'_>,
    blocks: &[Block],
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    let Problem { a, b, q, r, s, .. } = *problem;
    let equation = problem.equation;
    let (unique, which) = split(a, b, q, r, s, blocks);
    let dense = RiccatiOptions {
        exploit_structure: false,
        ..*options
    };
    let mut solutions = Vec::with_capacity(unique.len());
    let mut parts_of = Vec::with_capacity(unique.len());
    for (ua, ub, uq, ur, us) in &unique {
        let block = Problem::new(equation, ua, ub, uq, ur).with_s(us.as_ref());
        let sol = general::solve_unstructured(&block, "s", &dense)?;
        let parts = block.residual_parts(&sol.x);
        parts_of.push(parts_with_floor(&parts, sol.residual_floor, equation));
        solutions.push(sol);
    }
    let pieces: Vec<_> = solutions
        .iter()
        .map(|sol| (&sol.x, &sol.gain, &sol.closed_loop_eigenvalues[..]))
        .collect();
    let (x, gain, eigenvalues, parts) =
        assemble_blocks(blocks, &which, &pieces, &parts_of, a.nrows(), b.ncols());
    let (relative_residual, residual_floor) = accept_parts(
        &format!("{equation} solution (assembled from its blocks)"),
        &parts,
        equation,
        options,
    )?;
    Ok(RiccatiSolution {
        x,
        gain,
        closed_loop_eigenvalues: eigenvalues,
        relative_residual,
        residual_floor,
    })
}
