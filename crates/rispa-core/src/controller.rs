//! Controllers: the feedback law that turns a tracking error into valve pressures.
//!
//! Every controller acts on the tracking error $e = x - x_d$ around the
//! feed-forward $u_{ff}$, the pressure that produces the reference motion on
//! the model ([`crate::model::RingModel::inverse_dynamics_pa`]):
//! $$u = u_{ff} - K\,e,$$
//! clamped to the valve range and held by the valves until the next sample.
//! With $v = u - u_{ff}$ the error obeys $\dot e = A e + B v$ on the linear
//! model. The controllers differ in the gain $K$ ([`ControllerSpec`]):
//!
//! # `lqr`: the static gain
//! $K = R^{-1}B^\mathsf{T}X_\infty$ from the stabilizing CARE of the linear
//! model with Bryson's weights ([`crate::control::LqrDesign`]).
//!
//! # `finite-horizon`: the time-varying gain of the differential Riccati equation
//! Finite-horizon LQR over $[0, T]$ minimizes
//! $$J = e(T)^\mathsf{T} F\, e(T) + \int_0^T e^\mathsf{T}Qe + v^\mathsf{T}Rv\,dt,
//! \qquad F = w\,Q,$$
//! whose optimum is $v = -K(t)e$ with $K(t) = R^{-1}B^\mathsf{T}X(t)$ and
//! $-\dot X = A^\mathsf{T}X + XA - XBR^{-1}B^\mathsf{T}X + Q$, $X(T) = F$
//! ([`crate::riccati::differential_care`]). The terminal weight $w$
//! (`--terminal-weight`, default [`crate::defaults::TERMINAL_WEIGHT`]) is how
//! much more the error at $T$ costs than a second of error on the way: the
//! larger it is, the closer the ring is to the set-point at $T$.
//!
//! The valves hold each command for one period $h$, so the gain is computed
//! for exactly that input: over one period the cost is
//! $[e; v]^\mathsf{T} W [e; v]$ with (Van Loan)
//! $$W = \int_0^h e^{\Gamma^\mathsf{T}\tau}
//! \begin{bmatrix}Q&0\\0&R\end{bmatrix} e^{\Gamma\tau}d\tau
//! = \begin{bmatrix}Q_d&S_d\\S_d^\mathsf{T}&R_d\end{bmatrix},\qquad
//! \Gamma = \begin{bmatrix}A&B\\0&0\end{bmatrix},\quad
//! e^{\Gamma h} = \begin{bmatrix}A_d&B_d\\0&I\end{bmatrix},$$
//! and the differential equation becomes the Riccati recursion
//! $X_N = F$, $K_k = (R_d + B_d^\mathsf{T}X_{k+1}B_d)^{-1}(B_d^\mathsf{T}X_{k+1}A_d + S_d^\mathsf{T})$,
//! $X_k = Q_d + A_d^\mathsf{T}X_{k+1}A_d - (A_d^\mathsf{T}X_{k+1}B_d + S_d)K_k$
//! with $N = \mathrm{round}(T/h)$. This is the exact optimum of $J$ when the
//! command is held between samples, and as $h \to 0$ it tends to the
//! differential equation's $K(t)$ (a test compares them). After $T$ the LQR
//! gain holds the set-point. The recursion runs in the model's structure:
//! one 2-state recursion per distinct SPA or DFT frequency, or one dense one.
//!
//! # `sdre`: state-dependent Riccati equation on the calibrated map
//! With a calibrated static map ([`crate::static_map`]) SPA $i$'s spring is
//! $F_i(q) = g_i\,p_i(q/R_0)$, with $p_i$ the measured map: stiffer or softer
//! where the bellows unfold (below about −10 kPa). Its error dynamics are
//! exactly
//! $$m_i\ddot e_i + c_i\dot e_i + \kappa_i\,e_i = g_i v_i,\qquad
//! \kappa_i(q, q_d) = \frac{F_i(q) - F_i(q_d)}{q - q_d},$$
//! the secant stiffness between the state and the reference ($g_i\,p_i'(q_d/R_0)/R_0$
//! when they meet). This is a state-dependent-coefficient (SDC) factorization
//! $\dot e = A(x)\,e + B v$ with
//! $A(x) = \begin{bmatrix}0&1\\-\kappa_i/m_i&-c_i/m_i\end{bmatrix}$:
//! no linearization, and $\kappa_i > 0$ because a calibrated map strictly
//! increases. At every control tick the CARE of $(A(x), B, Q, R)$ is solved
//! for each SPA ([`crate::riccati::care`], residual and stability checked),
//! $K(x) = R^{-1}B^\mathsf{T}X(x)$, and the sampled loop
//! $e^{A(x)h} - B_d(x)K(x)$ must have a spectral radius below 1.
//!
//! **Fallback.** When an SPA's solve or its sampled check fails, that SPA
//! uses the linear model's LQR gain for the tick. This is never silent: each
//! onset is a `fallback` event naming the SPA, the time and the cause, each
//! recovery another, and [`SdreLaw::fallback_ticks`] counts the SPA-ticks.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::control::{
    bryson_weights, frequency_block_values, spa_block_values, BlockGain, CirculantGain,
    DesignMethod, Gain, LqrDesign,
};
use crate::defaults;
use crate::error::{Error, Result};
use crate::integrate::zoh;
use crate::model::{laplacian_eigenvalues, RingModel};
use crate::riccati;
use crate::static_map::StaticMap;

/// Which kind of controller, without its options: the closed choice that
/// flags and Python's `controller=` name.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The static infinite-horizon LQR.
    #[default]
    Lqr,
    /// Finite-horizon LQR (the differential Riccati equation), then the LQR.
    FiniteHorizon,
    /// A Riccati solve per tick on the calibrated map's state-dependent stiffness.
    Sdre,
}

impl crate::choice::Choice for ControllerKind {
    const WHAT: &'static str = "controller";
    const VARIANTS: &'static [(Self, &'static str, &'static str)] = &[
        (
            ControllerKind::Lqr,
            "lqr",
            "the static infinite-horizon LQR of the linear model",
        ),
        (
            ControllerKind::FiniteHorizon,
            "finite-horizon",
            "finite-horizon LQR (the differential Riccati equation) over the horizon, then the LQR",
        ),
        (
            ControllerKind::Sdre,
            "sdre",
            "a Riccati solve per tick on the calibrated map's state-dependent stiffness (needs a calibration); the LQR gain is the logged fallback",
        ),
    ];
}

crate::choice_traits!(ControllerKind);

impl ControllerKind {
    /// The kind a front end's text names (`finite_horizon` is taken for
    /// `finite-horizon`).
    ///
    /// # Errors
    /// [`Error::InvalidController`] naming the text and every allowed name.
    pub fn from_text(name: &str) -> Result<Self> {
        use crate::choice::Choice;
        Self::parse(&name.replace('_', "-")).map_err(|e| {
            Error::InvalidController(format!(
                "controller {name:?} is not known: give one of {}",
                e.allowed.join(", ")
            ))
        })
    }
}

/// Longest finite horizon (s).
pub const HORIZON_MAX_SECS: f64 = 3600.0;

/// The largest terminal weight of the finite-horizon controller: beyond it
/// the terminal cost (this times Q) swamps the Riccati recursion's other
/// terms by more than the double precision they are summed in can keep.
pub const TERMINAL_WEIGHT_MAX: f64 = 1e6;

/// Most periods a finite horizon may span (horizon × rate).
pub const HORIZON_MAX_STEPS: usize = 1_000_000;

/// Which controller drives the ring, as a request names it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ControllerSpec {
    /// The static infinite-horizon LQR gain.
    #[default]
    Lqr,
    /// Finite-horizon LQR over `horizon_secs` with terminal weight
    /// $F = w\,Q$; the LQR gain after the horizon.
    FiniteHorizon {
        /// $T$ (s), from the start of the trajectory.
        horizon_secs: f64,
        /// $w$ (dimensionless, ≥ 0).
        terminal_weight: f64,
    },
    /// A CARE on the state-dependent coefficients of the calibrated map at every tick.
    Sdre,
}

impl ControllerSpec {
    /// The name in flags and files: `lqr`, `finite-horizon`, `sdre`.
    pub fn name(&self) -> &'static str {
        crate::choice::Choice::name(self.kind())
    }

    /// The kind, without the options.
    pub fn kind(&self) -> ControllerKind {
        match self {
            ControllerSpec::Lqr => ControllerKind::Lqr,
            ControllerSpec::FiniteHorizon { .. } => ControllerKind::FiniteHorizon,
            ControllerSpec::Sdre => ControllerKind::Sdre,
        }
    }

    /// What a front end's optional arguments ask for: None when none of the
    /// three is given (the caller keeps its own default, LQR or the
    /// recording's law); otherwise [`ControllerSpec::from_name`], with LQR
    /// when only a horizon or a terminal weight is given, which then fails
    /// with the one-line reason.
    ///
    /// # Errors
    /// As [`ControllerSpec::from_name`].
    pub fn from_options(
        name: Option<&str>,
        horizon_secs: Option<f64>,
        terminal_weight: Option<f64>,
    ) -> Result<Option<Self>> {
        let kind = name.map(ControllerKind::from_text).transpose()?;
        Self::from_kind_options(kind, horizon_secs, terminal_weight)
    }

    /// [`ControllerSpec::from_options`] with the kind already parsed (a flag's value).
    ///
    /// # Errors
    /// As [`ControllerSpec::from_kind`].
    pub fn from_kind_options(
        kind: Option<ControllerKind>,
        horizon_secs: Option<f64>,
        terminal_weight: Option<f64>,
    ) -> Result<Option<Self>> {
        if kind.is_none() && horizon_secs.is_none() && terminal_weight.is_none() {
            return Ok(None);
        }
        Self::from_kind(kind.unwrap_or_default(), horizon_secs, terminal_weight).map(Some)
    }

    /// The controller a front end names, with its options (None takes the
    /// documented defaults).
    ///
    /// # Errors
    /// [`Error::InvalidController`] for an unknown name, or for a horizon or
    /// terminal weight given to a controller that has none; the checks of
    /// [`ControllerSpec::validate`].
    pub fn from_name(
        name: &str,
        horizon_secs: Option<f64>,
        terminal_weight: Option<f64>,
    ) -> Result<Self> {
        Self::from_kind(
            ControllerKind::from_text(name)?,
            horizon_secs,
            terminal_weight,
        )
    }

    /// The controller of `kind` with its options (None takes the documented defaults).
    ///
    /// # Errors
    /// As [`ControllerSpec::from_name`], but for the name.
    pub fn from_kind(
        kind: ControllerKind,
        horizon_secs: Option<f64>,
        terminal_weight: Option<f64>,
    ) -> Result<Self> {
        let spec = match kind {
            ControllerKind::Lqr => ControllerSpec::Lqr,
            ControllerKind::FiniteHorizon => ControllerSpec::FiniteHorizon {
                horizon_secs: horizon_secs.unwrap_or(defaults::HORIZON_SECS),
                terminal_weight: terminal_weight.unwrap_or(defaults::TERMINAL_WEIGHT),
            },
            ControllerKind::Sdre => ControllerSpec::Sdre,
        };
        if !matches!(spec, ControllerSpec::FiniteHorizon { .. }) {
            let given = [
                ("`horizon_secs`", horizon_secs),
                ("`terminal_weight`", terminal_weight),
            ];
            if let Some((option, _)) = given.iter().find(|(_, v)| v.is_some()) {
                return Err(Error::InvalidController(format!(
                    "{option} applies to the finite-horizon controller only, not to {}",
                    spec.name()
                )));
            }
        }
        spec.validate()?;
        Ok(spec)
    }

    /// Checks that `model` has what this controller needs.
    ///
    /// # Errors
    /// [`Error::InvalidController`] for the SDRE on a model without a calibrated map.
    pub fn check_model(&self, model: &RingModel) -> Result<()> {
        if *self == ControllerSpec::Sdre
            && !matches!(model.static_map(), StaticMap::Calibrated { .. })
        {
            return Err(Error::InvalidController(
                "the sdre controller needs a nonlinear map: give a calibration (`calibration` = cal.json from rispa calibrate)".into(),
            ));
        }
        Ok(())
    }

    /// Checks the options.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a horizon that is not in
    /// (0, [`HORIZON_MAX_SECS`]] or a terminal weight that is not in
    /// [0, [`TERMINAL_WEIGHT_MAX`]].
    pub fn validate(&self) -> Result<()> {
        if let ControllerSpec::FiniteHorizon {
            horizon_secs,
            terminal_weight,
        } = *self
        {
            if !(horizon_secs > 0.0 && horizon_secs <= HORIZON_MAX_SECS) {
                return Err(Error::invalid(
                    "`horizon_secs`",
                    horizon_secs,
                    format!("a horizon of more than 0 and at most {HORIZON_MAX_SECS} s"),
                ));
            }
            if !(0.0..=TERMINAL_WEIGHT_MAX).contains(&terminal_weight) {
                return Err(Error::invalid(
                    "`terminal_weight`",
                    terminal_weight,
                    format!("a weight from 0 to {TERMINAL_WEIGHT_MAX:e} (the terminal cost is this times Q)"),
                ));
            }
        }
        Ok(())
    }
}

/// A fallback of the SDRE: an SPA whose tick used the LQR gain, or came back.
#[derive(Debug, Clone, PartialEq)]
pub struct FallbackChange {
    /// The SPA.
    pub spa: usize,
    /// True at the onset, false when the SDRE gain is back.
    pub started: bool,
    /// Why (onset only).
    pub cause: String,
}

impl FallbackChange {
    /// One line for the log.
    pub fn message(&self) -> String {
        if self.started {
            format!(
                "SPA {}: SDRE solve failed ({}); using the linear LQR gain",
                self.spa, self.cause
            )
        } else {
            format!("SPA {}: SDRE gain back", self.spa)
        }
    }
}

/// The time-varying gains of finite-horizon LQR at the sample times.
#[derive(Debug, Clone)]
pub struct FiniteHorizonLaw {
    /// The horizon (s).
    pub horizon_secs: f64,
    /// $w$ of $F = wQ$.
    pub terminal_weight: f64,
    /// Periods in the horizon, $N$.
    pub steps: usize,
    /// $K_k$ for the samples before the horizon that the run reaches.
    gains: Vec<Gain>,
    /// The LQR gain, from $N$ on.
    after: Gain,
}

impl FiniteHorizonLaw {
    /// The gains of `design`'s ring for a horizon of `horizon_secs` at
    /// `rate_hz`, for the first `samples` samples.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a horizon shorter than one period or
    /// longer than [`HORIZON_MAX_STEPS`] periods, [`Error::NotFinite`] if the
    /// recursion overflows, and the discretisation's errors.
    pub fn new(
        model: &RingModel,
        design: &LqrDesign,
        horizon_secs: f64,
        terminal_weight: f64,
        rate_hz: f64,
        samples: usize,
    ) -> Result<Self> {
        ControllerSpec::FiniteHorizon {
            horizon_secs,
            terminal_weight,
        }
        .validate()?;
        let steps = horizon_steps(horizon_secs, rate_hz)?;
        let horizon = SampledHorizon {
            terminal_weight,
            period_secs: 1.0 / rate_hz,
            steps,
            kept: steps.min(samples),
        };
        let gains = match (&design.gain, design.method) {
            (Gain::PerSpa { index, .. }, DesignMethod::PerSpa) => {
                let values = block_values_per_spa(model, index);
                let per_block = horizon.block_gains(design, values)?;
                (0..horizon.kept)
                    .map(|k| Gain::PerSpa {
                        blocks: per_block.iter().map(|g| g[k]).collect(),
                        index: index.clone(),
                    })
                    .collect()
            }
            (Gain::Circulant(_), DesignMethod::PerFrequency) => {
                let values = block_values_per_frequency(model, &design.block_index);
                let per_block = horizon.block_gains(design, values)?;
                (0..horizon.kept)
                    .map(|k| {
                        Gain::Circulant(CirculantGain::new(
                            design
                                .block_index
                                .iter()
                                .map(|&b| per_block[b][k])
                                .collect(),
                        ))
                    })
                    .collect()
            }
            _ => horizon.dense_gains(model, design)?,
        };
        Ok(FiniteHorizonLaw {
            horizon_secs,
            terminal_weight,
            steps,
            gains,
            after: design.gain.clone(),
        })
    }

    /// The gain of sample `k`.
    pub fn gain(&self, k: usize) -> &Gain {
        self.gains.get(k).unwrap_or(&self.after)
    }
}

/// The periods in a horizon of `horizon_secs` at `rate_hz`.
///
/// # Errors
/// [`Error::InvalidParameter`] for fewer than one period or more than
/// [`HORIZON_MAX_STEPS`].
fn horizon_steps(horizon_secs: f64, rate_hz: f64) -> Result<usize> {
    let period_secs = 1.0 / rate_hz;
    let steps_real = (horizon_secs * rate_hz).round();
    if !(steps_real >= 1.0 && steps_real <= HORIZON_MAX_STEPS as f64) {
        return Err(Error::invalid(
            "`horizon_secs`",
            horizon_secs,
            format!(
                "at least one period ({period_secs} s) and at most {HORIZON_MAX_STEPS} periods at {rate_hz} Hz"
            ),
        ));
    }
    Ok(steps_real as usize)
}

/// What every sampled recursion of one finite-horizon law shares.
#[derive(Debug, Clone, Copy)]
struct SampledHorizon {
    /// $w$ of $F = wQ$.
    terminal_weight: f64,
    /// The sample period (s).
    period_secs: f64,
    /// Periods in the horizon, $N$.
    steps: usize,
    /// Gains kept: those of the samples the run reaches.
    kept: usize,
}

impl SampledHorizon {
    /// The kept gains of the plant $(A, B)$ with weights $(Q, R)$.
    ///
    /// # Errors
    /// Those of [`sampled_recursion`].
    fn gains(
        &self,
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
    ) -> Result<Vec<DMatrix<f64>>> {
        sampled_recursion(
            a,
            b,
            q,
            r,
            self.terminal_weight,
            self.period_secs,
            self.steps,
            self.kept,
        )
    }

    /// The kept gains of each 2-state block of `values` under the block weights
    /// of `design`, by block index.
    ///
    /// # Errors
    /// Those of [`sampled_recursion`], for the first block that fails.
    fn block_gains(
        &self,
        design: &LqrDesign,
        values: Vec<[f64; 3]>,
    ) -> Result<Vec<Vec<BlockGain>>> {
        let q_block = DMatrix::from_diagonal(&DVector::from_row_slice(&design.q_block));
        let r_block = DMatrix::from_element(1, 1, design.r_block);
        values
            .into_iter()
            .map(|v| {
                let (a, b) = oscillator(v);
                let gains = self.gains(&a, &b, &q_block, &r_block)?;
                Ok(gains.iter().map(|k| [k[(0, 0)], k[(0, 1)]]).collect())
            })
            .collect()
    }

    /// The kept gains of the whole ring's state space with Bryson's weights.
    ///
    /// # Errors
    /// Those of [`sampled_recursion`].
    fn dense_gains(&self, model: &RingModel, design: &LqrDesign) -> Result<Vec<Gain>> {
        let ss = model.state_space();
        let (q, r) = bryson_weights(model.n_spas(), &design.weights);
        Ok(self
            .gains(&ss.a, &ss.b, &q, &r)?
            .into_iter()
            .map(Gain::Dense)
            .collect())
    }
}

/// The 2-state oscillator $(A, B)$ of `[stiffness/m, damping/m, area/m]`.
fn oscillator(values: [f64; 3]) -> (DMatrix<f64>, DMatrix<f64>) {
    (
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -values[0], -values[1]]),
        DMatrix::from_row_slice(2, 1, &[0.0, values[2]]),
    )
}

/// The plant values of each distinct block of a per-SPA design, by block index.
fn block_values_per_spa(model: &RingModel, index: &[usize]) -> Vec<[f64; 3]> {
    let mut values: Vec<[f64; 3]> = Vec::new();
    for (i, &b) in index.iter().enumerate() {
        if b == values.len() {
            values.push(spa_block_values(model.spa(i)));
        }
    }
    values
}

/// The plant values of each distinct block of a per-frequency design, by
/// block index.
fn block_values_per_frequency(model: &RingModel, block_index: &[usize]) -> Vec<[f64; 3]> {
    let mut values: Vec<[f64; 3]> = Vec::new();
    for (j, mu) in laplacian_eigenvalues(model.n_spas())
        .into_iter()
        .enumerate()
    {
        if block_index[j] == values.len() {
            values.push(frequency_block_values(model, mu));
        }
    }
    values
}

/// The sampled weights $(A_d, B_d, Q_d, S_d, R_d)$ of a held input over one
/// period (Van Loan's block exponential, see the module docs).
#[allow(clippy::type_complexity)]
pub fn sampled_weights(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    period_secs: f64,
) -> Result<(
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
)> {
    let (n, m) = (a.nrows(), b.ncols());
    let p = n + m;
    let mut gamma = DMatrix::<f64>::zeros(p, p);
    gamma.view_mut((0, 0), (n, n)).copy_from(a);
    gamma.view_mut((0, n), (n, m)).copy_from(b);
    let mut weight = DMatrix::<f64>::zeros(p, p);
    weight.view_mut((0, 0), (n, n)).copy_from(q);
    weight.view_mut((n, n), (m, m)).copy_from(r);
    // exp([[-Γᵀ, W], [0, Γ]] τ) = [[., G12], [0, G22]]: e^{Γτ} = G22 and the
    // integral over [0, τ] is G22ᵀ G12. The −Γᵀ block grows as e^{‖Γ‖τ}
    // (a bellows' velocity pole is near −3·10⁴/s), so Van Loan's formula is
    // used only over a τ = h/2ᵏ with ‖Γ‖τ ≤ 1/2, and the rest by doubling:
    // W(2τ) = W(τ) + e^{Γτ}ᵀ W(τ) e^{Γτ}, e^{2Γτ} = (e^{Γτ})², each term ⪰ 0.
    let size = gamma.norm() + weight.norm();
    let doublings = if size * period_secs > 0.5 {
        ((size * period_secs / 0.5).log2().ceil() as i32).clamp(0, 60)
    } else {
        0
    };
    let tau = period_secs / 2f64.powi(doublings);
    let mut big = DMatrix::<f64>::zeros(2 * p, 2 * p);
    big.view_mut((0, 0), (p, p))
        .copy_from(&(-gamma.transpose()));
    big.view_mut((0, p), (p, p)).copy_from(&weight);
    big.view_mut((p, p), (p, p)).copy_from(&gamma);
    let e = (big * tau).exp();
    let mut g22 = e.view((p, p), (p, p)).into_owned();
    let mut w = g22.transpose() * e.view((0, p), (p, p));
    for _ in 0..doublings {
        w = &w + g22.transpose() * &w * &g22;
        g22 = &g22 * &g22;
    }
    crate::lyapunov::symmetrize(&mut w);
    if let Some(v) = w.iter().chain(g22.iter()).find(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            what: "the sampled weights".into(),
            value: *v,
        });
    }
    Ok((
        g22.view((0, 0), (n, n)).into_owned(),
        g22.view((0, n), (n, m)).into_owned(),
        w.view((0, 0), (n, n)).into_owned(),
        w.view((0, n), (n, m)).into_owned(),
        w.view((n, n), (m, m)).into_owned(),
    ))
}

/// The sampled finite-horizon recursion from $X_N = wQ$: the gains $K_0 … K_{kept-1}$.
#[allow(clippy::too_many_arguments)]
fn sampled_recursion(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    terminal_weight: f64,
    period_secs: f64,
    steps: usize,
    kept: usize,
) -> Result<Vec<DMatrix<f64>>> {
    // In the units of the weights (Bryson's scales: Q̃ = I, R̃ = I), where the
    // block exponential's entries are of one size: in SI its Q (1/m²) and R
    // (1/Pa²) differ by 14 orders and the rounding of Van Loan's integral
    // alone makes the sampled weight indefinite.
    let (t, u) = diagonal_scaling(q, r);
    let ti = DMatrix::from_diagonal(&t.map(|v| 1.0 / v));
    let (t, u) = (DMatrix::from_diagonal(&t), DMatrix::from_diagonal(&u));
    let a_s = &ti * a * &t;
    let b_s = &ti * b * &u;
    let q_s = &t * q * &t;
    let r_s = &u * r * &u;
    let (ad, bd, qd, sd, rd) = sampled_weights(&a_s, &b_s, &q_s, &r_s, period_secs)?;
    let gains = riccati_recursion(
        &ad,
        &bd,
        &qd,
        Some(&sd),
        &rd,
        &(&q_s * terminal_weight),
        steps,
        kept,
    )?;
    // ũ = −K̃x̃ with x = T x̃, u = U ũ: K = U K̃ T⁻¹.
    Ok(gains.into_iter().map(|k| &u * k * &ti).collect())
}

/// The diagonal scalings $T$, $U$ that make the diagonals of $TQT$ and $URU$
/// one (where they are positive).
fn diagonal_scaling(q: &DMatrix<f64>, r: &DMatrix<f64>) -> (DVector<f64>, DVector<f64>) {
    let scale = |m: &DMatrix<f64>| {
        DVector::from_iterator(
            m.nrows(),
            (0..m.nrows()).map(|i| {
                let d = m[(i, i)];
                if d > 0.0 && d.is_finite() {
                    1.0 / d.sqrt()
                } else {
                    1.0
                }
            }),
        )
    };
    (scale(q), scale(r))
}

/// The discrete finite-horizon LQR gains: from $X_N$ = `terminal`, for
/// $k = N-1 … 0$, $K_k = (R + B^\mathsf{T}X_{k+1}B)^{-1}(B^\mathsf{T}X_{k+1}A + S^\mathsf{T})$
/// and $X_k = Q + A^\mathsf{T}X_{k+1}A - (A^\mathsf{T}X_{k+1}B + S)K_k$
/// ($u_k = -K_k x_k$). Returns $K_0 … K_{kept-1}$ (`kept` ≤ `steps`).
///
/// # Errors
/// [`Error::NotPositiveDefinite`] when $R + B^\mathsf{T}X_{k+1}B$ is not
/// positive definite, [`Error::NotFinite`] if the recursion overflows.
#[allow(clippy::too_many_arguments)]
pub fn riccati_recursion(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    r: &DMatrix<f64>,
    terminal: &DMatrix<f64>,
    steps: usize,
    kept: usize,
) -> Result<Vec<DMatrix<f64>>> {
    // The same diagonal scaling as above, for well-sized terms.
    let (t, u) = diagonal_scaling(q, r);
    let (t, u, ti) = (
        DMatrix::from_diagonal(&t),
        DMatrix::from_diagonal(&u),
        DMatrix::from_diagonal(&t.map(|v| 1.0 / v)),
    );
    let a = &(&ti * a * &t);
    let b = &(&ti * b * &u);
    let q = &(&t * q * &t);
    let r = &(&u * r * &u);
    let s_scaled = s.map(|s| &t * s * &u);
    let s = s_scaled.as_ref();
    let mut x = &t * terminal * &t;
    let mut gains = vec![DMatrix::zeros(0, 0); kept.min(steps)];
    for k in (0..steps).rev() {
        let xb = &x * b;
        let lhs = r + b.transpose() * &xb;
        let mut rhs = xb.transpose() * a;
        let mut cross = a.transpose() * &xb;
        if let Some(s) = s {
            rhs += s.transpose();
            cross += s;
        }
        let gain = lhs
            .clone()
            .cholesky()
            .map(|c| c.solve(&rhs))
            .ok_or_else(|| Error::NotPositiveDefinite {
                what: format!("R + BᵀX B at finite-horizon step {k}"),
                min_eigenvalue: lhs.symmetric_eigenvalues().min(),
            })?;
        let mut next = q + a.transpose() * &x * a - cross * &gain;
        crate::lyapunov::symmetrize(&mut next);
        if let Some(v) = next.iter().chain(gain.iter()).find(|v| !v.is_finite()) {
            return Err(Error::NotFinite {
                what: format!("finite-horizon X at step {k}"),
                value: *v,
            });
        }
        x = next;
        if k < gains.len() {
            gains[k] = &u * gain * &ti;
        }
    }
    Ok(gains)
}

/// The SDRE on the calibrated map: one 2-state CARE per SPA and tick.
#[derive(Debug, Clone)]
pub struct SdreLaw {
    /// The linear LQR gain of each SPA (the fallback).
    fallback: Vec<BlockGain>,
    /// Per SPA: damping/m, area/m, 1/m, area (the SDC's constant parts).
    spas: Vec<[f64; 4]>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    period_secs: f64,
    /// This tick's gains.
    current: Gain,
    in_fallback: Vec<bool>,
    fallback_ticks: u64,
    ticks: u64,
}

impl SdreLaw {
    /// The SDRE of `model` (which must carry a calibrated map) at `rate_hz`.
    ///
    /// # Errors
    /// [`Error::InvalidController`] for a model without a calibrated map.
    pub fn new(model: &RingModel, design: &LqrDesign, rate_hz: f64) -> Result<Self> {
        ControllerSpec::Sdre.check_model(model)?;
        let n = model.n_spas();
        let fallback = (0..n).map(|i| design.gain.own(i)).collect();
        let spas = (0..n)
            .map(|i| {
                let spa = model.spa(i);
                [
                    spa.damping_n_s_per_m / spa.mass_kg,
                    spa.area_m2 / spa.mass_kg,
                    1.0 / spa.mass_kg,
                    spa.area_m2,
                ]
            })
            .collect();
        Ok(SdreLaw {
            fallback,
            spas,
            q: DMatrix::from_diagonal(&DVector::from_row_slice(&design.q_block)),
            r: DMatrix::from_element(1, 1, design.r_block),
            period_secs: 1.0 / rate_hz,
            current: Gain::PerSpa {
                blocks: vec![[0.0; 2]; n],
                index: (0..n).collect(),
            },
            in_fallback: vec![false; n],
            fallback_ticks: 0,
            ticks: 0,
        })
    }

    /// SPA-ticks that used the fallback gain so far.
    pub fn fallback_ticks(&self) -> u64 {
        self.fallback_ticks
    }

    /// SPA-ticks solved so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The secant stiffness $\kappa_i(q, q_d)$ (N/m) of SPA `i` on `model`'s calibrated map.
    pub fn secant_stiffness_n_per_m(model: &RingModel, i: usize, q_m: f64, q_d_m: f64) -> f64 {
        let r0 = model.params().geometry.lumen_radius_m;
        let area = model.spa(i).area_m2;
        if !(q_m.is_finite() && q_d_m.is_finite()) {
            return f64::NAN;
        }
        match model.static_map().calibrated(i) {
            Some(map) => {
                let dq = q_m - q_d_m;
                if dq.abs() > 1e-9 * r0 {
                    area * (map.pressure_pa(q_m / r0) - map.pressure_pa(q_d_m / r0)) / dq
                } else {
                    area * map.slope_pa(q_d_m / r0) / r0
                }
            }
            None => model.spa(i).stiffness_n_per_m,
        }
    }

    /// The gain of SPA `i` for secant stiffness `kappa_n_per_m`, with its checks.
    ///
    /// # Errors
    /// The CARE's errors, or [`Error::UnstableClosedLoop`] when the sampled
    /// loop at this rate is not stable.
    pub fn spa_gain(&self, i: usize, kappa_n_per_m: f64) -> Result<BlockGain> {
        let [damping_per_s, input_per_pa_s2, per_kg, _] = self.spas[i];
        let (a, b) = oscillator([kappa_n_per_m * per_kg, damping_per_s, input_per_pa_s2]);
        let solution = riccati::care(&a, &b, &self.q, &self.r, None)?;
        let gain = [solution.gain[(0, 0)], solution.gain[(0, 1)]];
        let (ad, bd) = zoh(&a, &b, self.period_secs)?;
        let closed = ad - bd * DMatrix::from_row_slice(1, 2, &gain);
        let radius = spectral_radius_2x2(&closed);
        if radius.is_nan() || radius >= 1.0 {
            return Err(Error::UnstableClosedLoop {
                spectral_abscissa: radius.ln() / self.period_secs,
            });
        }
        Ok(gain)
    }

    /// This tick's gain for state `x` and reference `x_desired`, and the
    /// SPAs whose fallback started or ended.
    pub fn gain(
        &mut self,
        model: &RingModel,
        x: &DVector<f64>,
        x_desired: &DVector<f64>,
    ) -> (&Gain, Vec<FallbackChange>) {
        let n = model.n_spas();
        let mut changes = Vec::new();
        let mut blocks = Vec::with_capacity(n);
        for i in 0..n {
            let kappa = Self::secant_stiffness_n_per_m(model, i, x[i], x_desired[i]);
            let solved = if kappa.is_finite() {
                self.spa_gain(i, kappa)
            } else {
                Err(Error::NotFinite {
                    what: "secant stiffness".into(),
                    value: kappa,
                })
            };
            self.ticks += 1;
            match solved {
                Ok(gain) => {
                    if self.in_fallback[i] {
                        self.in_fallback[i] = false;
                        changes.push(FallbackChange {
                            spa: i,
                            started: false,
                            cause: String::new(),
                        });
                    }
                    blocks.push(gain);
                }
                Err(cause) => {
                    self.fallback_ticks += 1;
                    if !self.in_fallback[i] {
                        self.in_fallback[i] = true;
                        changes.push(FallbackChange {
                            spa: i,
                            started: true,
                            cause: format!("κ = {kappa:.4e} N/m: {cause}"),
                        });
                    }
                    blocks.push(self.fallback[i]);
                }
            }
        }
        if let Gain::PerSpa {
            blocks: current, ..
        } = &mut self.current
        {
            *current = blocks;
        }
        (&self.current, changes)
    }
}

/// The spectral radius of a real 2×2 matrix.
pub fn spectral_radius_2x2(m: &DMatrix<f64>) -> f64 {
    let trace = m[(0, 0)] + m[(1, 1)];
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    let disc = trace * trace / 4.0 - det;
    if disc >= 0.0 {
        let root = disc.sqrt();
        (trace / 2.0 + root).abs().max((trace / 2.0 - root).abs())
    } else {
        det.max(0.0).sqrt()
    }
}

/// A controller ready to run: the gain at every tick.
#[derive(Debug, Clone)]
pub enum FeedbackLaw {
    /// The static LQR gain.
    Lqr(Gain),
    /// Finite-horizon LQR, then the LQR gain.
    FiniteHorizon(FiniteHorizonLaw),
    /// The SDRE.
    Sdre(SdreLaw),
}

impl FeedbackLaw {
    /// The law `spec` describes for `model` with its LQR `design`, sampled
    /// at `rate_hz` for `samples` samples.
    ///
    /// # Errors
    /// [`ControllerSpec::validate`]'s, [`FiniteHorizonLaw::new`]'s and
    /// [`SdreLaw::new`]'s.
    pub fn new(
        spec: &ControllerSpec,
        model: &RingModel,
        design: &LqrDesign,
        rate_hz: f64,
        samples: usize,
    ) -> Result<Self> {
        spec.validate()?;
        Ok(match *spec {
            ControllerSpec::Lqr => FeedbackLaw::Lqr(design.gain.clone()),
            ControllerSpec::FiniteHorizon {
                horizon_secs,
                terminal_weight,
            } => FeedbackLaw::FiniteHorizon(FiniteHorizonLaw::new(
                model,
                design,
                horizon_secs,
                terminal_weight,
                rate_hz,
                samples,
            )?),
            ControllerSpec::Sdre => FeedbackLaw::Sdre(SdreLaw::new(model, design, rate_hz)?),
        })
    }

    /// The spec it was made from.
    pub fn spec(&self) -> ControllerSpec {
        match self {
            FeedbackLaw::Lqr(_) => ControllerSpec::Lqr,
            FeedbackLaw::FiniteHorizon(law) => ControllerSpec::FiniteHorizon {
                horizon_secs: law.horizon_secs,
                terminal_weight: law.terminal_weight,
            },
            FeedbackLaw::Sdre(_) => ControllerSpec::Sdre,
        }
    }

    /// The gain of sample `k` at state `x` with reference `x_desired`, and
    /// the SDRE's fallback changes.
    pub fn gain(
        &mut self,
        k: usize,
        model: &RingModel,
        x: &DVector<f64>,
        x_desired: &DVector<f64>,
    ) -> (&Gain, Vec<FallbackChange>) {
        match self {
            FeedbackLaw::Lqr(gain) => (gain, Vec::new()),
            FeedbackLaw::FiniteHorizon(law) => (law.gain(k), Vec::new()),
            FeedbackLaw::Sdre(law) => law.gain(model, x, x_desired),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::RingParams;

    #[test]
    fn names_parse_and_bad_options_get_one_line() {
        assert_eq!(
            ControllerSpec::from_name("lqr", None, None).unwrap(),
            ControllerSpec::Lqr
        );
        assert_eq!(
            ControllerSpec::from_name("finite_horizon", Some(3.0), None).unwrap(),
            ControllerSpec::FiniteHorizon {
                horizon_secs: 3.0,
                terminal_weight: defaults::TERMINAL_WEIGHT
            }
        );
        for (name, horizon, weight, expect) in [
            ("pid", None, None, "lqr, finite-horizon, sdre"),
            ("finite-horizon", Some(-1.0), None, "`horizon_secs` = -1"),
            (
                "finite-horizon",
                Some(f64::NAN),
                None,
                "`horizon_secs` = NaN",
            ),
            ("finite-horizon", Some(1e9), None, "at most 3600 s"),
            ("finite-horizon", None, Some(-2.0), "`terminal_weight` = -2"),
            ("sdre", Some(2.0), None, "finite-horizon controller only"),
            ("lqr", None, Some(1.0), "`terminal_weight` applies"),
        ] {
            let err = ControllerSpec::from_name(name, horizon, weight)
                .unwrap_err()
                .to_string();
            assert!(err.contains(expect), "{name}: {err}");
            assert_eq!(err.lines().count(), 1, "{err}");
        }
    }

    #[test]
    fn options_name_a_controller_only_when_one_is_given() {
        assert_eq!(
            ControllerSpec::from_options(None, None, None).unwrap(),
            None
        );
        assert_eq!(
            ControllerSpec::from_options(Some("sdre"), None, None).unwrap(),
            Some(ControllerSpec::Sdre)
        );
        // A horizon alone still needs the controller that takes it.
        let err = ControllerSpec::from_options(None, Some(2.0), None).unwrap_err();
        assert!(
            err.to_string()
                .contains("finite-horizon controller only, not to lqr"),
            "{err}"
        );
        assert_eq!(
            ControllerSpec::from_options(Some("finite-horizon"), None, Some(5.0)).unwrap(),
            Some(ControllerSpec::FiniteHorizon {
                horizon_secs: defaults::HORIZON_SECS,
                terminal_weight: 5.0
            })
        );
    }

    #[test]
    fn the_sampled_recursion_tends_to_the_differential_riccati_equation() {
        let model = RingModel::new(RingParams::paper(1).unwrap()).unwrap();
        let design = LqrDesign::new(&model).unwrap();
        let spa = model.spa(0);
        let (a, b) = oscillator([
            spa.stiffness_n_per_m / spa.mass_kg,
            spa.damping_n_s_per_m / spa.mass_kg,
            spa.area_m2 / spa.mass_kg,
        ]);
        let q = DMatrix::from_diagonal(&DVector::from_row_slice(&design.q_block));
        let r = DMatrix::from_element(1, 1, design.r_block);
        let (horizon, weight) = (0.5, 20.0);
        let times = [0.0, 0.25, 0.45];
        let exact =
            riccati::differential_care(&a, &b, &q, &r, None, &(&q * weight), horizon, &times)
                .unwrap();
        let mut errors = Vec::new();
        for rate_hz in [200.0, 2000.0] {
            let steps = (horizon * rate_hz) as usize;
            let sampled =
                sampled_recursion(&a, &b, &q, &r, weight, 1.0 / rate_hz, steps, steps).unwrap();
            let worst = times
                .iter()
                .zip(&exact.gains)
                .map(|(t, k)| {
                    let got = &sampled[(t * rate_hz).round() as usize];
                    (got - k).norm() / k.norm()
                })
                .fold(0.0, f64::max);
            errors.push(worst);
        }
        // First order in the period: ten times faster, about ten times closer.
        assert!(errors[1] < 2e-2, "{errors:?}");
        assert!(errors[1] < errors[0] / 5.0, "{errors:?}");
    }

    #[test]
    fn the_terminal_weight_pulls_the_final_error_down() {
        // Closed loop of the sampled recursion on one SPA from a 1 mm error.
        let model = RingModel::new(RingParams::paper(1).unwrap()).unwrap();
        let design = LqrDesign::new(&model).unwrap();
        let rate_hz = 50.0;
        let spa = model.spa(0);
        let (a, b) = oscillator([
            spa.stiffness_n_per_m / spa.mass_kg,
            spa.damping_n_s_per_m / spa.mass_kg,
            spa.area_m2 / spa.mass_kg,
        ]);
        let (ad, bd) = zoh(&a, &b, 1.0 / rate_hz).unwrap();
        let final_error = |weight: f64| {
            let law = FiniteHorizonLaw::new(&model, &design, 0.4, weight, rate_hz, 100).unwrap();
            let mut e = DVector::from_row_slice(&[1e-3, 0.0]);
            for k in 0..law.steps {
                let v = -law.gain(k).apply(&e);
                e = &ad * &e + &bd * v;
            }
            e[0].abs()
        };
        let (loose, tight) = (final_error(0.0), final_error(1e4));
        assert!(tight < loose / 10.0, "{tight} vs {loose}");
        // After the horizon the law is the LQR's.
        let law = FiniteHorizonLaw::new(&model, &design, 0.4, 1.0, rate_hz, 100).unwrap();
        assert_eq!(law.gain(20), &design.gain);
        assert_ne!(law.gain(0), &design.gain);
    }

    fn calibrated_model(maps: Vec<crate::static_map::PiecewiseMap>) -> RingModel {
        RingModel::new(RingParams::paper(maps.len()).unwrap())
            .unwrap()
            .with_static_map(StaticMap::Calibrated { maps })
            .unwrap()
    }

    #[test]
    fn a_failed_sdre_solve_falls_back_to_the_lqr_gain_and_says_so() {
        use crate::static_map::PiecewiseMap;
        let ordinary = PiecewiseMap::new(vec![-80e3, -10e3, 140e3], vec![0.3, 0.42, 1.02]).unwrap();
        // SPA 1's map is a wall whose slope overflows: its stiffness is not a number to solve with.
        let wall =
            PiecewiseMap::new(vec![-0.9 * f64::MAX, 0.9 * f64::MAX], vec![0.49, 0.51]).unwrap();
        let model = calibrated_model(vec![ordinary.clone(), wall]);
        let linear = RingModel::new(RingParams::paper(2).unwrap()).unwrap();
        let design = LqrDesign::new(&linear).unwrap();
        let mut law = SdreLaw::new(&model, &design, 20.0).unwrap();
        let r0 = model.params().geometry.lumen_radius_m;
        let x = DVector::from_row_slice(&[0.3 * r0, 0.5 * r0, 0.0, 0.0]);
        let x_d = DVector::from_row_slice(&[0.6 * r0, 0.5 * r0, 0.0, 0.0]);
        let (gain, changes) = law.gain(&model, &x, &x_d);
        let gain = gain.clone();
        assert_eq!(changes.len(), 1, "{changes:?}");
        assert!(changes[0].started && changes[0].spa == 1);
        assert!(changes[0].message().contains("using the linear LQR gain"));
        assert_eq!(gain.own(1), design.gain.own(1));
        // SPA 0 got its own SDRE gain, not the LQR's: its map is softer than the model's spring.
        assert_ne!(gain.own(0), design.gain.own(0));
        assert_eq!((law.fallback_ticks(), law.ticks()), (1, 2));
        // A second failing tick logs nothing new; the count goes on.
        let (_, again) = law.gain(&model, &x, &x_d);
        assert!(again.is_empty());
        assert_eq!(law.fallback_ticks(), 2);
        // A NaN state falls back too, named by its cause.
        let mut nan = x.clone();
        nan[0] = f64::NAN;
        let (_, changes) = law.gain(&model, &nan, &x_d);
        assert!(
            changes
                .iter()
                .any(|c| c.spa == 0 && c.started && c.cause.contains("finite")),
            "{changes:?}"
        );
        let (_, changes) = law.gain(&model, &x, &x_d);
        assert!(
            changes.iter().any(|c| c.spa == 0 && !c.started),
            "{changes:?}"
        );
        // A solve whose sampled loop is unstable at the rate is refused, not used:
        // a strongly negative stiffness needs a gain far beyond what 20 Hz can hold.
        assert!(law.spa_gain(0, -1e9).is_err());
        assert!(law.spa_gain(0, 50.0).is_ok());
    }

    #[test]
    fn the_sdre_gain_follows_the_secant_stiffness() {
        use crate::static_map::PiecewiseMap;
        let map = PiecewiseMap::new(vec![-80e3, -10e3, 140e3], vec![0.3, 0.42, 1.02]).unwrap();
        let model = calibrated_model(vec![map.clone()]);
        let r0 = model.params().geometry.lumen_radius_m;
        let area = model.spa(0).area_m2;
        // Across the kink the secant is the chord of the map.
        let kappa = SdreLaw::secant_stiffness_n_per_m(&model, 0, 0.3 * r0, 0.72 * r0);
        let chord = area * (map.pressure_pa(0.72) - map.pressure_pa(0.3)) / (0.42 * r0);
        assert!((kappa - chord).abs() < 1e-9 * chord, "{kappa} vs {chord}");
        // At the reference it is the slope there.
        let slope = SdreLaw::secant_stiffness_n_per_m(&model, 0, 0.35 * r0, 0.35 * r0);
        assert!((slope - area * (70e3 / 0.12) / r0).abs() < 1e-6 * slope);
        // A stiffer spring needs less position gain for the same weights.
        let design =
            LqrDesign::new(&RingModel::new(RingParams::paper(1).unwrap()).unwrap()).unwrap();
        let law = SdreLaw::new(&model, &design, 20.0).unwrap();
        let soft = law.spa_gain(0, 0.5 * slope).unwrap();
        let stiff = law.spa_gain(0, 2.0 * slope).unwrap();
        assert!(stiff[0] < soft[0], "{stiff:?} vs {soft:?}");
    }

    #[test]
    fn sampled_weights_of_an_integrator_in_closed_form() {
        // ẋ = u, held for h: x(τ) = x + τu, so ∫ x² + u² = x²h + xuh² + u²(h³/3 + h).
        let one = DMatrix::from_element(1, 1, 1.0);
        let h = 0.7;
        let (ad, bd, qd, sd, rd) =
            sampled_weights(&DMatrix::zeros(1, 1), &one, &one, &one, h).unwrap();
        assert!((ad[(0, 0)] - 1.0).abs() < 1e-15);
        assert!((bd[(0, 0)] - h).abs() < 1e-15);
        assert!((qd[(0, 0)] - h).abs() < 1e-15);
        assert!((sd[(0, 0)] - h * h / 2.0).abs() < 1e-15);
        assert!((rd[(0, 0)] - (h.powi(3) / 3.0 + h)).abs() < 1e-15);
    }

    #[test]
    fn spectral_radius_of_two_by_two() {
        let rotation = DMatrix::from_row_slice(2, 2, &[0.0, -0.5, 0.5, 0.0]);
        assert!((spectral_radius_2x2(&rotation) - 0.5).abs() < 1e-15);
        let real = DMatrix::from_row_slice(2, 2, &[0.9, 1.0, 0.0, -0.3]);
        assert!((spectral_radius_2x2(&real) - 0.9).abs() < 1e-15);
    }
}
