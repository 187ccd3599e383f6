//! The structured Riccati paths (block-diagonal, block-circulant) against the
//! dense path: same X, gain and spectrum to a relative 1e-10.

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rispa_core::control::bryson_weights;
use rispa_core::model::RingModel;
use rispa_core::params::RingParams;
use rispa_core::riccati::{
    care, care_block_circulant, care_structured, care_with, dare_block_circulant, dare_structured,
    dare_with, detect_structure, Block, BlockCirculantProblem, RiccatiOptions, Structure,
};
use rispa_core::Error;

fn dense() -> RiccatiOptions {
    RiccatiOptions {
        exploit_structure: false,
        ..RiccatiOptions::default()
    }
}

fn ring(spas: usize, coupling_n_per_m: f64) -> [DMatrix<f64>; 4] {
    let mut params = RingParams::paper(spas).unwrap();
    params.coupling_stiffness_n_per_m = coupling_n_per_m;
    let model = RingModel::new(params).unwrap();
    let (q, r) = bryson_weights(spas, &model.params().weights);
    let ss = model.state_space();
    [ss.a.clone(), ss.b.clone(), q, r]
}

fn assert_close(what: &str, got: &DMatrix<f64>, want: &DMatrix<f64>, tol: f64) {
    let err = (got - want).norm() / want.norm().max(f64::MIN_POSITIVE);
    assert!(err <= tol, "{what}: relative difference {err:e}");
}

/// The structured answer agrees with the dense one.
fn agree(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
) {
    let fast = care(a, b, q, r, s).unwrap();
    let slow = care_with(a, b, q, r, s, &dense()).unwrap();
    assert_close("X", &fast.x, &slow.x, 1e-10);
    assert_close("gain", &fast.gain, &slow.gain, 1e-10);
    assert!(
        fast.relative_residual < 1e-12,
        "{:e}",
        fast.relative_residual
    );
    let (ef, es) = (fast.closed_loop_eigenvalues, slow.closed_loop_eigenvalues);
    // Each fast eigenvalue matches a distinct dense one.
    let scale = es.iter().map(|e| e.norm()).fold(0.0, f64::max);
    crate::support::assert_same_spectrum(&ef, &es, 1e-8 * scale, "structured against dense");
}

#[test]
fn decoupled_ring_is_block_diagonal_and_agrees_with_dense() {
    let [a, b, q, r] = ring(6, 0.0);
    let Structure::BlockDiagonal { blocks } = detect_structure(&a, &b, &q, &r, None) else {
        panic!("not block diagonal");
    };
    assert_eq!(blocks.len(), 6);
    assert_eq!(
        blocks[2],
        Block {
            states: vec![2, 8],
            inputs: vec![2]
        }
    );
    agree(&a, &b, &q, &r, None);
}

#[test]
fn coupled_ring_is_block_circulant_and_agrees_with_dense() {
    for spas in [3, 7, 8] {
        let [a, b, q, r] = ring(spas, 120.0);
        let structure = detect_structure(&a, &b, &q, &r, None);
        let Structure::BlockCirculant { states, inputs } = &structure else {
            panic!("{spas} SPAs: {structure:?}");
        };
        assert_eq!(states.len(), spas);
        assert_eq!(states[1], vec![1, spas + 1]);
        assert_eq!(inputs[1], vec![1]);
        agree(&a, &b, &q, &r, None);
    }
}

/// A random stabilizable block: A, B, Q ⪰ 0, R ≻ 0, S small.
fn random_block(p: usize, m: usize, rng: &mut ChaCha8Rng) -> [DMatrix<f64>; 5] {
    let mut draw = |r: usize, c: usize| DMatrix::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0));
    let a = draw(p, p);
    let b = draw(p, m);
    let c = draw(p, p);
    let d = draw(m, m);
    let s = draw(p, m) * 0.2;
    let r = d.transpose() * d + DMatrix::identity(m, m);
    let q = c.transpose() * c
        + DMatrix::identity(p, p) * 0.1
        + &s * r.clone().try_inverse().unwrap() * s.transpose();
    let q = (&q + q.transpose()) * 0.5;
    [a, b, q, r, s]
}

#[test]
fn scrambled_random_blocks_with_cross_term_agree_with_dense() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let sizes = [(3, 1), (2, 2), (3, 1), (1, 1), (4, 2)];
    let n: usize = sizes.iter().map(|s| s.0).sum();
    let m: usize = sizes.iter().map(|s| s.1).sum();
    let mut blocks_data = Vec::new();
    for &(p, mb) in &sizes {
        blocks_data.push(random_block(p, mb, &mut rng));
    }
    // Blocks 0 and 2 identical (solved once).
    blocks_data[2] = blocks_data[0].clone();
    // A random permutation of states and of inputs.
    let mut perm_x: Vec<usize> = (0..n).collect();
    let mut perm_u: Vec<usize> = (0..m).collect();
    for i in (1..n).rev() {
        perm_x.swap(i, rng.random_range(0..=i));
    }
    for i in (1..m).rev() {
        perm_u.swap(i, rng.random_range(0..=i));
    }
    let (mut a, mut b, mut q, mut r, mut s) = (
        DMatrix::zeros(n, n),
        DMatrix::zeros(n, m),
        DMatrix::zeros(n, n),
        DMatrix::zeros(m, m),
        DMatrix::zeros(n, m),
    );
    let (mut x0, mut u0) = (0, 0);
    for (&(p, mb), [ba, bb, bq, br, bs]) in sizes.iter().zip(&blocks_data) {
        for i in 0..p {
            for j in 0..p {
                a[(perm_x[x0 + i], perm_x[x0 + j])] = ba[(i, j)];
                q[(perm_x[x0 + i], perm_x[x0 + j])] = bq[(i, j)];
            }
            for j in 0..mb {
                b[(perm_x[x0 + i], perm_u[u0 + j])] = bb[(i, j)];
                s[(perm_x[x0 + i], perm_u[u0 + j])] = bs[(i, j)];
            }
        }
        for i in 0..mb {
            for j in 0..mb {
                r[(perm_u[u0 + i], perm_u[u0 + j])] = br[(i, j)];
            }
        }
        x0 += p;
        u0 += mb;
    }
    let Structure::BlockDiagonal { blocks } = detect_structure(&a, &b, &q, &r, Some(&s)) else {
        panic!("not block diagonal");
    };
    assert_eq!(blocks.len(), sizes.len());
    agree(&a, &b, &q, &r, Some(&s));
    // DARE through the same blocks (A scaled to keep it well posed).
    let ad = &a * 0.5;
    let structure = detect_structure(&ad, &b, &q, &r, Some(&s));
    let fast = dare_structured(
        &ad,
        &b,
        &q,
        &r,
        Some(&s),
        &structure,
        &RiccatiOptions::default(),
    )
    .unwrap();
    let slow = dare_with(&ad, &b, &q, &r, Some(&s), &dense()).unwrap();
    assert_close("DARE X", &fast.x, &slow.x, 1e-10);
    assert_close("DARE gain", &fast.gain, &slow.gain, 1e-10);
}

/// A random block-circulant problem: N groups of p states and mb inputs,
/// neighbour coupling in A and Q, contiguous layout.
fn random_circulant(count: usize, p: usize, mb: usize, seed: u64) -> [DMatrix<f64>; 5] {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let [a0, b0, q0, r0, s0] = random_block(p, mb, &mut rng);
    let a1 = DMatrix::from_fn(p, p, |_, _| rng.random_range(-0.3..0.3));
    let q1 = DMatrix::from_fn(p, p, |_, _| rng.random_range(-0.05..0.05));
    let (n, m) = (count * p, count * mb);
    let mut a = DMatrix::zeros(n, n);
    let mut b = DMatrix::zeros(n, m);
    let mut q = DMatrix::zeros(n, n);
    let mut r = DMatrix::zeros(m, m);
    let mut s = DMatrix::zeros(n, m);
    for g in 0..count {
        let h = (g + 1) % count;
        a.view_mut((g * p, g * p), (p, p)).copy_from(&a0);
        a.view_mut((g * p, h * p), (p, p)).copy_from(&a1);
        q.view_mut((g * p, g * p), (p, p)).copy_from(&q0);
        q.view_mut((g * p, h * p), (p, p)).copy_from(&q1);
        q.view_mut((h * p, g * p), (p, p))
            .copy_from(&q1.transpose());
        b.view_mut((g * p, g * mb), (p, mb)).copy_from(&b0);
        s.view_mut((g * p, g * mb), (p, mb)).copy_from(&s0);
        r.view_mut((g * mb, g * mb), (mb, mb)).copy_from(&r0);
    }
    // Keep Q ⪰ 0 after the coupling (diagonal dominance margin).
    q += DMatrix::identity(n, n) * 0.5;
    [a, b, q, r, s]
}

#[test]
fn random_block_circulant_problems_agree_with_dense() {
    for (count, p, mb, seed) in [(5, 2, 1, 1), (6, 1, 1, 2), (4, 2, 2, 3), (5, 3, 2, 4)] {
        let [a, b, q, r, s] = random_circulant(count, p, mb, seed);
        let structure = detect_structure(&a, &b, &q, &r, Some(&s));
        assert!(
            matches!(&structure, Structure::BlockCirculant { states, .. } if states.len() == count),
            "{count}×({p}, {mb}): {structure:?}"
        );
        agree(&a, &b, &q, &r, Some(&s));
    }
}

#[test]
fn a_wrong_structure_is_rejected() {
    let [a, b, q, r] = ring(3, 100.0);
    let blocks = (0..3)
        .map(|i| Block {
            states: vec![i, 3 + i],
            inputs: vec![i],
        })
        .collect();
    let e = care_structured(
        &a,
        &b,
        &q,
        &r,
        None,
        &Structure::BlockDiagonal { blocks },
        &RiccatiOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, Error::DimensionMismatch { .. }), "{e}");
    let bad = Structure::BlockCirculant {
        states: vec![vec![0, 1], vec![2, 3], vec![4, 5]],
        inputs: vec![vec![0], vec![1], vec![2]],
    };
    let e = care_structured(&a, &b, &q, &r, None, &bad, &RiccatiOptions::default()).unwrap_err();
    assert!(matches!(e, Error::DimensionMismatch { .. }), "{e}");
}

/// The generators of the paper's SPA ring with neighbour coupling.
fn ring_generators(count: usize, coupling_n_per_m: f64) -> BlockCirculantProblem {
    let [a, b, q, r] = ring(3, coupling_n_per_m);
    let g = |m: &DMatrix<f64>, rows: &[usize], cols: &[usize]| {
        DMatrix::from_fn(rows.len(), cols.len(), |i, j| m[(rows[i], cols[j])])
    };
    let a1 = g(&a, &[0, 3], &[1, 4]);
    BlockCirculantProblem::new(
        count,
        vec![
            (0, g(&a, &[0, 3], &[0, 3])),
            (1, a1.clone()),
            (count - 1, a1),
        ],
        vec![(0, g(&b, &[0, 3], &[0]))],
        vec![(0, g(&q, &[0, 3], &[0, 3]))],
        vec![(0, g(&r, &[0], &[0]))],
        vec![],
    )
    .unwrap()
}

#[test]
fn large_ring_by_generators_is_accurate() {
    let count = 20_000;
    let sol =
        care_block_circulant(&ring_generators(count, 120.0), &RiccatiOptions::default()).unwrap();
    assert!(sol.relative_residual < 1e-12, "{:e}", sol.relative_residual);
    assert_eq!(sol.closed_loop_eigenvalues.len(), 2 * count);
    assert!(sol.closed_loop_eigenvalues.iter().all(|e| e.re < 0.0));
    // The coupling decays along the ring: the far blocks of X are tiny.
    let far = sol.x[count / 2].norm() / sol.x[0].norm();
    assert!(far < 1e-6, "{far:e}");
    // Symmetric X: X_{N−d} = X_dᵀ.
    assert_close("X_{N-1}", &sol.x[count - 1], &sol.x[1].transpose(), 1e-10);
    // Same as the dense-input path on a small ring.
    let small =
        care_block_circulant(&ring_generators(7, 120.0), &RiccatiOptions::default()).unwrap();
    let [a, b, q, r] = ring(7, 120.0);
    let full = care_with(&a, &b, &q, &r, None, &dense()).unwrap();
    // Contiguous groups of the generator form ↔ the model's [q; q̇] layout.
    let x = small.x_dense();
    let perm: Vec<usize> = (0..7).flat_map(|i| [i, 7 + i]).collect();
    let x_model = DMatrix::from_fn(14, 14, |i, j| full.x[(perm[i], perm[j])]);
    assert_close("X", &x, &x_model, 1e-10);
}

#[test]
fn an_unstabilizable_ring_is_reported() {
    let mut problem_a = ring_generators(6, 50.0);
    // No input reaches the SPAs and one is unstable: replace B by zero and flip A's damping.
    let a0 = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 10.0, 1.0]);
    problem_a = BlockCirculantProblem::new(
        problem_a.count(),
        vec![(0, a0)],
        vec![(0, DMatrix::zeros(2, 1))],
        vec![(0, DMatrix::identity(2, 2))],
        vec![(0, DMatrix::identity(1, 1))],
        vec![],
    )
    .unwrap();
    let e = care_block_circulant(&problem_a, &RiccatiOptions::default()).unwrap_err();
    assert!(matches!(e, Error::NotStabilizable { .. }), "{e}");
    // The same ring as a discrete-time plant (A₀ has eigenvalues outside the
    // unit circle and no input reaches it): the DARE says so too.
    let e = dare_block_circulant(&problem_a, &RiccatiOptions::default()).unwrap_err();
    assert!(matches!(e, Error::NotStabilizable { .. }), "{e}");
    assert!(!e.to_string().contains('\n'), "one line: {e}");
}

/// The structured DARE (found by `dare_with`) against the dense DARE.
fn dare_agrees(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
) {
    let fast = dare_with(a, b, q, r, s, &RiccatiOptions::default()).unwrap();
    let slow = dare_with(a, b, q, r, s, &dense()).unwrap();
    assert_close("DARE X", &fast.x, &slow.x, 1e-10);
    assert_close("DARE gain", &fast.gain, &slow.gain, 1e-10);
    assert!(
        fast.relative_residual < 1e-12,
        "{:e}",
        fast.relative_residual
    );
    let radius = fast
        .closed_loop_eigenvalues
        .iter()
        .map(|e| e.norm())
        .fold(0.0, f64::max);
    assert!(radius < 1.0, "closed-loop spectral radius {radius}");
    assert_eq!(fast.closed_loop_eigenvalues.len(), a.nrows());
}

#[test]
fn block_circulant_dares_agree_with_dense() {
    for (count, p, mb, seed) in [(5, 2, 1, 11), (6, 1, 1, 12), (4, 2, 2, 13)] {
        let [a, b, q, r, s] = random_circulant(count, p, mb, seed);
        // A discrete-time plant: the ring's A scaled into the unit disc.
        let a = DMatrix::identity(a.nrows(), a.nrows()) + a * 0.05;
        assert!(matches!(
            detect_structure(&a, &b, &q, &r, Some(&s)),
            Structure::BlockCirculant { .. }
        ));
        dare_agrees(&a, &b, &q, &r, Some(&s));
    }
}

#[test]
fn coupled_ring_at_its_sample_rate_is_block_circulant() {
    // The paper's ring with soft-layer coupling, discretized at 10 kHz by the
    // forward difference, which keeps the blocks exactly identical (detection
    // compares entries exactly; a zero-order hold's rounding does not).
    let [a, b, q, r] = ring(7, 120.0);
    let dt_secs = 1e-4;
    let ad = DMatrix::identity(a.nrows(), a.nrows()) + &a * dt_secs;
    let bd = &b * dt_secs;
    let structure = detect_structure(&ad, &bd, &q, &r, None);
    assert!(
        matches!(&structure, Structure::BlockCirculant { states, .. } if states.len() == 7),
        "{structure:?}"
    );
    dare_agrees(&ad, &bd, &q, &r, None);
}

#[test]
fn a_ring_whose_structure_is_not_exact_goes_the_dense_way() {
    // One entry of one SPA changed by an ulp: neither decoupled-identical nor
    // circulant any more (detection compares entries exactly), so care and
    // dare solve densely, and agree with the structured solution of the exact
    // ring to the perturbation.
    for coupling in [0.0, 120.0] {
        let [a, b, q, r] = ring(6, coupling);
        let mut a2 = a.clone();
        a2[(6, 0)] = f64::from_bits(a2[(6, 0)].to_bits() + 1);
        assert_ne!(detect_structure(&a, &b, &q, &r, None), Structure::Dense);
        let found = detect_structure(&a2, &b, &q, &r, None);
        // Decoupled SPAs stay block diagonal (the blocks now differ); the
        // coupled ring loses its circulant structure.
        if coupling > 0.0 {
            assert_eq!(found, Structure::Dense);
        }
        let exact = care(&a, &b, &q, &r, None).unwrap();
        let perturbed = care(&a2, &b, &q, &r, None).unwrap();
        let rel =
            rispa_core::riccati::care_residual(&a2, &b, &q, &r, None, None, &perturbed.x).unwrap();
        assert!(rel <= perturbed.residual_floor, "{rel:e}");
        assert_close("X", &perturbed.x, &exact.x, 1e-10);
        let dt = 1e-3;
        let (ad, ad2) = ((&a * dt).exp(), (&a2 * dt).exp());
        let bd = &b * dt;
        let exact = rispa_core::riccati::dare(&ad, &bd, &q, &r, None).unwrap();
        let perturbed = rispa_core::riccati::dare(&ad2, &bd, &q, &r, None).unwrap();
        assert_close("DARE X", &perturbed.x, &exact.x, 1e-8);
    }
}

/// Renumbers a problem made of `count` contiguous groups (group k holds
/// states k·p … k·p + p − 1 and inputs k·mb …) so that the l-th state of
/// group k becomes state l·count + k, as a ring model numbers them (every
/// SPA's position, then every SPA's velocity).
fn interleave(
    [a, b, q, r, s]: [DMatrix<f64>; 5],
    count: usize,
    p: usize,
    mb: usize,
) -> [DMatrix<f64>; 5] {
    let state = |i: usize| (i % p) * count + i / p;
    let input = |j: usize| (j % mb) * count + j / mb;
    let (n, m) = (count * p, count * mb);
    let mut out = [
        DMatrix::zeros(n, n),
        DMatrix::zeros(n, m),
        DMatrix::zeros(n, n),
        DMatrix::zeros(m, m),
        DMatrix::zeros(n, m),
    ];
    for i in 0..n {
        for j in 0..n {
            out[0][(state(i), state(j))] = a[(i, j)];
            out[2][(state(i), state(j))] = q[(i, j)];
        }
        for j in 0..m {
            out[1][(state(i), input(j))] = b[(i, j)];
            out[4][(state(i), input(j))] = s[(i, j)];
        }
    }
    for i in 0..m {
        for j in 0..m {
            out[3][(input(i), input(j))] = r[(i, j)];
        }
    }
    out
}

/// Both numberings of a ring are found, with the groups exactly as laid
/// out (several states and several inputs per group, so that a group's
/// l-th member is told apart from its first), and solve like the dense path.
#[test]
fn both_layouts_of_a_ring_are_found_with_their_groups() {
    for (count, p, mb, seed) in [(4, 2, 2, 21), (3, 3, 2, 22)] {
        let contiguous = random_circulant(count, p, mb, seed);
        let [a, b, q, r, s] = &contiguous;
        let found = detect_structure(a, b, q, r, Some(s));
        // Group k's l-th member (of `size`, in `count` groups) at `index(k, l, size, count)`.
        let layout = |index: fn(usize, usize, usize, usize) -> usize| Structure::BlockCirculant {
            states: (0..count)
                .map(|k| (0..p).map(|l| index(k, l, p, count)).collect())
                .collect(),
            inputs: (0..count)
                .map(|k| (0..mb).map(|l| index(k, l, mb, count)).collect())
                .collect(),
        };
        let want = layout(|k, l, size, _| k * size + l);
        assert_eq!(found, want, "contiguous {count}×({p}, {mb})");

        let [a, b, q, r, s] = interleave(contiguous, count, p, mb);
        let found = detect_structure(&a, &b, &q, &r, Some(&s));
        let want = layout(|k, l, _, count| l * count + k);
        assert_eq!(found, want, "interleaved {count}×({p}, {mb})");
        agree(&a, &b, &q, &r, Some(&s));
    }
}

/// Data whose shapes do not fit together have no structure to use (the
/// solvers report the mismatch); a wrong R or a wrong S alone is enough.
#[test]
fn misshapen_data_have_no_structure() {
    let [a, b, q, r] = ring(4, 0.0);
    let (n, m) = (a.nrows(), b.ncols());
    assert_ne!(detect_structure(&a, &b, &q, &r, None), Structure::Dense);
    let wide_r = DMatrix::identity(m + 1, m + 1);
    assert_eq!(
        detect_structure(&a, &b, &q, &wide_r, None),
        Structure::Dense
    );
    let s_ok = DMatrix::zeros(n, m);
    assert_ne!(
        detect_structure(&a, &b, &q, &r, Some(&s_ok)),
        Structure::Dense
    );
    for (rows, cols) in [(n, m + 1), (n - 1, m), (m, n)] {
        let s_bad = DMatrix::zeros(rows, cols);
        assert_eq!(
            detect_structure(&a, &b, &q, &r, Some(&s_bad)),
            Structure::Dense,
            "S {rows}×{cols} for n = {n}, m = {m}"
        );
    }
    let tall_q = DMatrix::identity(n + 1, n + 1);
    assert_eq!(
        detect_structure(&a, &b, &tall_q, &r, None),
        Structure::Dense
    );
}

/// The structured paths return an exactly symmetric X, as the dense one
/// does (callers store its triangle, factor it, compare it with ==).
#[test]
fn structured_solutions_are_exactly_symmetric() {
    for coupling in [0.0, 120.0] {
        for spas in [3, 8] {
            let [a, b, q, r] = ring(spas, coupling);
            assert_ne!(detect_structure(&a, &b, &q, &r, None), Structure::Dense);
            let x = care(&a, &b, &q, &r, None).unwrap().x;
            let asymmetry = (&x - x.transpose()).amax();
            assert_eq!(asymmetry, 0.0, "{spas} SPAs, coupling {coupling}");
        }
    }
    for (count, p, mb, seed) in [(5, 2, 1, 31), (4, 2, 2, 32)] {
        let [a, b, q, r, s] = random_circulant(count, p, mb, seed);
        let x = care(&a, &b, &q, &r, Some(&s)).unwrap().x;
        assert_eq!((&x - x.transpose()).amax(), 0.0, "{count}×({p}, {mb})");
    }
}
