//! The fit: Levenberg-Marquardt on the free parameters, the covariance, the parameters the
//! data cannot determine, the report and the updated profile.

use super::*;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// A fitted parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fitted {
    /// The profile's dotted key.
    pub key: String,
    #[serde(skip)]
    pub param: Param,
    pub value: f64,
    /// Standard uncertainty (1 sd), from the covariance at the solution.
    pub uncertainty: f64,
    /// The prior profile's value.
    pub prior: f64,
}

/// Parameters the data cannot determine, and why; they stay at their prior values.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Refusal {
    pub keys: Vec<String>,
    pub reason: String,
}

/// Something about the result to look at (it is kept).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Warning {
    /// `far_from_prior`, `beyond_uncertainty`, `outcomes_wrong`, `boundaries_outside`,
    /// `not_converged`.
    pub kind: &'static str,
    pub key: Option<String>,
    pub message: String,
}

/// The result of an update.
#[derive(Debug, Clone, PartialEq)]
pub struct Update {
    /// The parameters asked for, in order.
    pub free: Vec<Param>,
    /// The parameters fitted (those not refused), in the order asked.
    pub parameters: Vec<Fitted>,
    pub refused: Vec<Refusal>,
    /// Correlation of the fitted parameters' estimates, in their order.
    pub correlation: Vec<Vec<f64>>,
    pub before: Misfit,
    pub after: Misfit,
    pub before_forward: Forward,
    pub after_forward: Forward,
    pub iterations: usize,
    /// Runs simulated in all.
    pub forward_runs: usize,
    pub warnings: Vec<Warning>,
    /// The prior profile with the fitted values (name, uncertainty and provenance as the
    /// prior's until [`updated_profile`]).
    pub profile: Profile,
    pub data: Data,
}

/// One evaluation of the model at relative values `x`.
#[derive(Debug, Clone)]
struct Eval {
    x: Vec<f64>,
    fwd: Forward,
    r: Vec<f64>,
    cost: f64,
}

struct Problem<'a> {
    base: &'a Profile,
    plan: PredictPlan,
    data: &'a Data,
    alarm_m: f64,
    rows: Vec<Row>,
}

impl Problem<'_> {
    /// The model at `x` (relative to the prior) on the free parameters `free`; `None` when the
    /// values make no valid profile.
    fn eval(&self, free: &[Param], x: &[f64]) -> Result<Option<Eval>, UpdateError> {
        let Ok(profile) = profile_at(self.base, free, x) else {
            return Ok(None);
        };
        let fwd = forward(&profile, &self.plan, self.data).map_err(UpdateError::Forward)?;
        let r = residuals(self.data, &fwd, self.alarm_m);
        let cost = r.iter().map(|v| v * v).sum();
        Ok(Some(Eval {
            x: x.to_vec(),
            fwd,
            r,
            cost,
        }))
    }

    /// The forward-difference Jacobian at `at`; a row whose point (or bracket) changes outcome
    /// under the step has no slope in that column. With the runs it took.
    fn jacobian(&self, free: &[Param], at: &Eval) -> Result<(DMatrix<f64>, usize), UpdateError> {
        let n = free.len();
        let cols: Vec<Result<Option<(f64, Eval)>, UpdateError>> =
            par_map(&(0..n).collect::<Vec<usize>>(), |&j| {
                for h in [FD_STEP, -FD_STEP] {
                    let mut x = at.x.clone();
                    x[j] += h;
                    if let Some(e) = self.eval(free, &x)? {
                        return Ok(Some((h, e)));
                    }
                }
                Ok(None)
            });
        let m = self.rows.len();
        let mut jac = DMatrix::<f64>::zeros(m, n);
        let mut runs = 0;
        for (j, c) in cols.into_iter().enumerate() {
            let Some((h, e)) = c? else { continue };
            runs += e.fwd.run_count;
            for (k, row) in self.rows.iter().enumerate() {
                let same = match *row {
                    Row::Amplitude(i) | Row::Frequency(i) => {
                        e.fwd.runs[i].outcome == at.fwd.runs[i].outcome
                    }
                    Row::Boundary(i) => e.fwd.boundaries[i].found == at.fwd.boundaries[i].found,
                };
                if same {
                    jac[(k, j)] = finite((e.r[k] - at.r[k]) / h);
                }
            }
        }
        Ok((jac, runs))
    }

    /// Levenberg-Marquardt from `x0`: the solution, its Jacobian, the iterations, the runs,
    /// whether it stopped by converging.
    fn solve(
        &self,
        free: &[Param],
        start: Eval,
    ) -> Result<(Eval, DMatrix<f64>, usize, usize, bool), UpdateError> {
        let n = free.len();
        let mut cur = start;
        let mut lambda = 1e-2;
        let mut runs = 0;
        let mut iterations = 0;
        let mut converged = false;
        let (mut jac, r0) = self.jacobian(free, &cur)?;
        runs += r0;
        while iterations < MAX_ITERATIONS {
            iterations += 1;
            if cur.cost == 0.0 {
                converged = true;
                break;
            }
            let a = jac.transpose() * &jac;
            let g = jac.transpose() * DVector::from_vec(cur.r.clone());
            let floor = 1e-12 * (0..n).map(|k| a[(k, k)]).fold(0.0, f64::max).max(1e-30);
            let mut accepted = None;
            for _ in 0..14 {
                let mut mat = a.clone();
                for k in 0..n {
                    mat[(k, k)] += lambda * a[(k, k)].max(floor);
                }
                let Some(ch) = mat.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let mut dx = ch.solve(&(-&g));
                // A trust region: no parameter moves more than MAX_STEP of its prior value a
                // step (a wrong outcome costs a whole amplitude, so a long step can land on a
                // plateau where every point decays).
                let longest = dx.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                if longest > MAX_STEP {
                    dx *= MAX_STEP / longest;
                }
                let x: Vec<f64> = (0..n)
                    .map(|k| (cur.x[k] + dx[k]).clamp(0.1 * cur.x[k], 10.0 * cur.x[k]))
                    .collect();
                match self.eval(free, &x)? {
                    Some(e) if e.cost < cur.cost => {
                        runs += e.fwd.run_count;
                        accepted = Some(e);
                        break;
                    }
                    Some(e) => {
                        runs += e.fwd.run_count;
                        lambda *= 10.0;
                    }
                    None => lambda *= 10.0,
                }
            }
            let Some(next) = accepted else {
                // No step lowers the misfit: a minimum (to the steps' resolution).
                converged = true;
                break;
            };
            lambda = (lambda / 10.0).max(1e-9);
            let gain = cur.cost - next.cost;
            let step = next
                .x
                .iter()
                .zip(&cur.x)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            // Converged: the misfit falls by less than a millionth, or the values move by
            // less than a ten-millionth of their priors.
            let small = gain <= 1e-6 * cur.cost || step < 1e-7;
            cur = next;
            let (j, r) = self.jacobian(free, &cur)?;
            jac = j;
            runs += r;
            if small {
                converged = true;
                break;
            }
        }
        Ok((cur, jac, iterations, runs, converged))
    }
}

/// Why two parameters that trade off cannot be told apart, and what would.
fn trade_off_hint(a: Param, b: Param) -> &'static str {
    let damping = |p: Param| matches!(p, Param::ZetaA | Param::ZetaH | Param::CoulombFdN);
    if damping(a) || damping(b) {
        "add smaller kicks (near the stick of the friction, dry and viscous damping part)"
    } else {
        "add speeds (the amplitude and frequency of the LCO across speeds separate them)"
    }
}

/// The covariance of the relative values and the refusals: parameters with no slope, pairs
/// that trade off, too few informative data.
fn examine(free: &[Param], jac: &DMatrix<f64>, r: &[f64]) -> (Option<DMatrix<f64>>, Vec<Refusal>) {
    let n = free.len();
    let mut refused = Vec::new();
    let norms: Vec<f64> = (0..n).map(|j| jac.column(j).norm()).collect();
    let top = norms.iter().copied().fold(0.0, f64::max);
    for (j, &c) in norms.iter().enumerate() {
        if c.is_nan() || c <= 1e-9 * top || c == 0.0 {
            refused.push(Refusal {
                keys: vec![free[j].key().into()],
                reason: format!(
                    "no point depends on {} (no amplitude, frequency or boundary of these points \
                     moves with it); add points where it acts",
                    symbol(free[j])
                ),
            });
        }
    }
    if !refused.is_empty() {
        return (None, refused);
    }
    let informative = (0..jac.nrows())
        .filter(|&k| r[k] != 0.0 || jac.row(k).iter().any(|v| *v != 0.0))
        .count();
    if informative <= n {
        return (
            None,
            vec![Refusal {
                keys: free.iter().map(|p| p.key().to_string()).collect(),
                reason: format!(
                    "{informative} informative data for {n} parameters: no uncertainty can be \
                     given; add speeds or kicks"
                ),
            }],
        );
    }
    let a = jac.transpose() * jac;
    let s2 = r.iter().map(|v| v * v).sum::<f64>() / (informative - n) as f64;
    // Scaled to unit diagonal, so that the test of singularity does not depend on units.
    let d: Vec<f64> = (0..n).map(|k| a[(k, k)].sqrt()).collect();
    let scaled = DMatrix::from_fn(n, n, |i, j| a[(i, j)] / (d[i] * d[j]));
    let eig = scaled.clone().symmetric_eigen();
    let (kmin, lmin) =
        eig.eigenvalues
            .iter()
            .copied()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |m, (k, v)| if v < m.1 { (k, v) } else { m },
            );
    let inverse = scaled.clone().cholesky().map(|c| c.inverse());
    let corr =
        |inv: &DMatrix<f64>, i: usize, j: usize| inv[(i, j)] / (inv[(i, i)] * inv[(j, j)]).sqrt();
    let mut pairs = Vec::new();
    match (&inverse, lmin > 1e-12) {
        (Some(inv), true) => {
            for i in 0..n {
                for j in i + 1..n {
                    let c = corr(inv, i, j);
                    if c.abs() > CORRELATION_LIMIT {
                        pairs.push((i, j, c));
                    }
                }
            }
        }
        _ => {
            // Singular: the two parameters the null direction is made of.
            let v = eig.eigenvectors.column(kmin);
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by(|&p, &q| v[q].abs().total_cmp(&v[p].abs()));
            if n >= 2 {
                pairs.push((order[0].min(order[1]), order[0].max(order[1]), 1.0));
            }
        }
    }
    for (i, j, c) in pairs {
        let (a, b) = (free[i], free[j]);
        let keys: Vec<String> = vec![a.key().into(), b.key().into()];
        if refused
            .iter()
            .any(|r: &Refusal| keys.iter().all(|k| r.keys.contains(k)))
        {
            continue;
        }
        refused.push(Refusal {
            keys,
            reason: format!(
                "{} and {} trade off on these points (correlation {c:.4} of their estimates); {}",
                symbol(a),
                symbol(b),
                trade_off_hint(a, b)
            ),
        });
    }
    if !refused.is_empty() {
        return (None, refused);
    }
    let Some(inv) = inverse else {
        return (None, refused);
    };
    let cov = DMatrix::from_fn(n, n, |i, j| s2 * inv[(i, j)] / (d[i] * d[j]));
    // A value whose standard uncertainty is a large part of it is not determined either (the
    // values are relative to the priors, so the diagonal is the relative variance).
    for i in 0..n {
        let rel = cov[(i, i)].max(0.0).sqrt();
        if rel <= UNDETERMINED_REL {
            continue;
        }
        let partner = (0..n)
            .filter(|&j| j != i)
            .map(|j| (j, corr(&inv, i, j)))
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
        let (keys, reason) = match partner {
            Some((j, c)) if c.abs() > 0.9 => (
                vec![free[i].key().to_string(), free[j].key().to_string()],
                format!(
                    "{} and {} trade off on these points (correlation {c:.4} of their \
                     estimates, {} +- {:.0} % (1 sd)); {}",
                    symbol(free[i]),
                    symbol(free[j]),
                    symbol(free[i]),
                    100.0 * rel,
                    trade_off_hint(free[i], free[j])
                ),
            ),
            _ => (
                vec![free[i].key().to_string()],
                format!(
                    "these points do not determine {}: +- {:.0} % (1 sd) of its value; add \
                     points where it acts",
                    symbol(free[i]),
                    100.0 * rel
                ),
            ),
        };
        if !refused
            .iter()
            .any(|r: &Refusal| keys.iter().all(|k| r.keys.contains(k)))
        {
            refused.push(Refusal { keys, reason });
        }
    }
    if !refused.is_empty() {
        return (None, refused);
    }
    (Some(cov), refused)
}

/// The update (see the module documentation): `base` the prior profile, `model` the model the
/// simulator runs, `plan` the sweep's plan (its time limit bounds each run), `free` the
/// parameters to fit ([`parse_free`]).
pub fn fit(
    base: &Profile,
    model: ModelConfig,
    plan: &SweepPlan,
    data: Data,
    free: &[Param],
) -> Result<Update, UpdateError> {
    if free.is_empty() {
        return Err(UpdateError::NoFree);
    }
    if data.points.is_empty() {
        let reason = if data.unused.is_empty() {
            "the sweep logged no points".to_string()
        } else {
            let mut why: Vec<String> = data
                .unused
                .iter()
                .map(|u| format!("point {}: {}", u.point, u.reason))
                .collect();
            why.truncate(5);
            why.join("; ")
        };
        return Err(UpdateError::NoData { reason });
    }
    if data.rows() <= free.len() {
        return Err(UpdateError::TooFewData {
            rows: data.rows(),
            free: free.len(),
        });
    }
    base.validate().map_err(|e| UpdateError::Prior {
        field: e.field,
        reason: e.problem,
    })?;
    let problem = Problem {
        base,
        plan: forward_plan(model, plan),
        data: &data,
        alarm_m: base.limits.plunge_alarm_m,
        rows: row_kinds(&data),
    };
    let prior = Params::from_profile(base);
    let before_eval = problem.eval(&[], &[])?.ok_or_else(|| UpdateError::Prior {
        field: "profile".into(),
        reason: "does not validate".into(),
    })?;
    let before = misfit(&data, &before_eval.fwd, problem.alarm_m);
    let mut forward_runs = before_eval.fwd.run_count;
    let mut active: Vec<Param> = free.to_vec();
    let mut refused: Vec<Refusal> = Vec::new();
    let mut iterations = 0;
    let mut converged = true;
    let mut solution: Option<(Eval, DMatrix<f64>)> = None;
    while !active.is_empty() {
        let start = problem
            .eval(&active, &vec![1.0; active.len()])?
            .ok_or_else(|| UpdateError::Prior {
                field: "profile".into(),
                reason: "does not validate".into(),
            })?;
        forward_runs += start.fwd.run_count;
        let (sol, jac, it, runs, conv) = problem.solve(&active, start)?;
        iterations += it;
        forward_runs += runs;
        converged = conv;
        let (cov, new) = examine(&active, &jac, &sol.r);
        if new.is_empty() {
            solution = cov.map(|c| (sol, c));
            break;
        }
        active.retain(|p| !new.iter().any(|r| r.keys.iter().any(|k| k == p.key())));
        refused.extend(new);
    }
    let (x, cov, after_fwd) = match solution {
        Some((sol, cov)) => (sol.x, Some(cov), sol.fwd),
        None => (vec![], None, before_eval.fwd.clone()),
    };
    let profile = profile_at(base, &active, &x)
        .map_err(|(field, reason)| UpdateError::Prior { field, reason })?;
    let parameters: Vec<Fitted> = active
        .iter()
        .enumerate()
        .map(|(k, &p)| Fitted {
            key: p.key().into(),
            param: p,
            value: finite(prior[p] * x[k]),
            uncertainty: cov
                .as_ref()
                .map_or(0.0, |c| finite(c[(k, k)].max(0.0).sqrt() * prior[p].abs())),
            prior: prior[p],
        })
        .collect();
    let correlation: Vec<Vec<f64>> = match &cov {
        Some(c) => (0..active.len())
            .map(|i| {
                (0..active.len())
                    .map(|j| {
                        let d = (c[(i, i)] * c[(j, j)]).sqrt();
                        if i == j {
                            1.0
                        } else if d > 0.0 {
                            finite(c[(i, j)] / d)
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect(),
        None => vec![],
    };
    let after = misfit(&data, &after_fwd, problem.alarm_m);
    let mut warnings = Vec::new();
    for f in &parameters {
        let moved = (f.value - f.prior) / f.prior;
        if moved.abs() > FAR_FROM_PRIOR {
            warnings.push(Warning {
                kind: "far_from_prior",
                key: Some(f.key.clone()),
                message: format!(
                    "{}: the fit moved it {:+.0} % from its prior ({} to {}): check the prior's \
                     units and sign",
                    f.key,
                    100.0 * moved,
                    f.prior,
                    f.value
                ),
            });
        }
        let spread = base.spread(&f.key);
        if spread > 0.0 && (f.value - f.prior).abs() > 3.0 * spread {
            warnings.push(Warning {
                kind: "beyond_uncertainty",
                key: Some(f.key.clone()),
                message: format!(
                    "{}: {} is {:.1} times the prior's [uncertainty] ({spread}) from its prior {}",
                    f.key,
                    f.value,
                    (f.value - f.prior).abs() / spread,
                    f.prior
                ),
            });
        }
    }
    if !parameters.is_empty() && after.outcomes_wrong > 0 {
        warnings.push(Warning {
            kind: "outcomes_wrong",
            key: None,
            message: format!(
                "the updated model still gets {} of {} outcomes wrong",
                after.outcomes_wrong, after.points
            ),
        });
    }
    if !parameters.is_empty() && after.boundaries_outside > 0 {
        warnings.push(Warning {
            kind: "boundaries_outside",
            key: None,
            message: format!(
                "the updated model's unstable boundary lies outside what the points say at {} of {} speeds",
                after.boundaries_outside,
                data.boundaries.len()
            ),
        });
    }
    if !converged {
        warnings.push(Warning {
            kind: "not_converged",
            key: None,
            message: format!("the fit stopped after {MAX_ITERATIONS} iterations, still improving"),
        });
    }
    Ok(Update {
        free: free.to_vec(),
        parameters,
        refused,
        correlation,
        before,
        after,
        before_forward: before_eval.fwd,
        after_forward: after_fwd,
        iterations,
        forward_runs,
        warnings,
        profile,
        data,
    })
}

/// The provenance of the updated values: the sweep, its points, the misfit, the date.
pub fn provenance(u: &Update, sweep: &str, date: &str) -> String {
    format!(
        "flutterlab update from the sweep {sweep} ({} of its {} points), {date}: RMS amplitude \
         misfit {:.4} mm before, {:.4} mm after; outcomes wrong {} before, {} after",
        u.data.points.len(),
        u.data.total,
        u.before.rms_amplitude_mm,
        u.after.rms_amplitude_mm,
        u.before.outcomes_wrong,
        u.after.outcomes_wrong
    )
}

/// The updated profile: the fitted values with their expanded uncertainties
/// ([`COVERAGE_K`] sd) and provenance, renamed.
pub fn updated_profile(u: &Update, base: &Profile, provenance: &str) -> Profile {
    let mut p = u.profile.clone();
    p.name = format!("{} (updated)", base.name);
    let keys: Vec<&str> = u.parameters.iter().map(|f| f.key.as_str()).collect();
    p.description = format!(
        "Updated by flutterlab from a measured sweep ({}); the rest is {}'s.",
        keys.join(", "),
        base.name
    );
    for f in &u.parameters {
        p.uncertainty
            .insert(f.key.clone(), COVERAGE_K * f.uncertainty);
        p.provenance.insert(f.key.clone(), provenance.to_string());
    }
    p
}

/// The updated profile's file: a comment block (the sweep, its points, the misfit, the date)
/// and the profile.
pub fn profile_file_text(p: &Profile, u: &Update, sweep: &str, date: &str) -> String {
    let mut head = format!(
        "# Updated by `flutterlab update` on {date} from the sweep {sweep}\n\
         # ({} of its {} points compared; {} left out).\n",
        u.data.points.len(),
        u.data.total,
        u.data.unused.len()
    );
    for f in &u.parameters {
        head.push_str(&format!(
            "# {} = {} +- {} (1 sd), prior {}\n",
            f.key, f.value, f.uncertainty, f.prior
        ));
    }
    head.push_str(&format!(
        "# misfit: RMS amplitude {:.4} mm -> {:.4} mm; outcomes wrong {} -> {}\n\n",
        u.before.rms_amplitude_mm,
        u.after.rms_amplitude_mm,
        u.before.outcomes_wrong,
        u.after.outcomes_wrong
    ));
    head + &p.to_toml_string()
}

fn misfit_json(m: &Misfit) -> Value {
    serde_json::to_value(m).unwrap_or(Value::Null)
}

/// The update as one JSON document (the command line adds the files).
pub fn report_json(u: &Update) -> Value {
    let mut params = serde_json::Map::new();
    for f in &u.parameters {
        params.insert(
            f.key.clone(),
            json!({ "value": json_f(f.value), "uncertainty": json_f(f.uncertainty), "prior": json_f(f.prior) }),
        );
    }
    let points: Vec<Value> = u
        .data
        .points
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let (b, a) = (&u.before_forward.runs[i], &u.after_forward.runs[i]);
            json!({
                "point": d.point,
                "speed_m_s": json_f(d.speed_m_s),
                "kick_m": json_f(d.kick_m),
                "outcome": d.outcome,
                "amplitude_m": d.amplitude_m.map(finite),
                "frequency_hz": d.frequency_hz.map(finite),
                "before": { "outcome": b.outcome, "amplitude_m": json_f(b.plunge_amplitude_m), "frequency_hz": b.frequency_hz.map(finite) },
                "after": { "outcome": a.outcome, "amplitude_m": json_f(a.plunge_amplitude_m), "frequency_hz": a.frequency_hz.map(finite) },
            })
        })
        .collect();
    let boundaries: Vec<Value> = u
        .data
        .boundaries
        .iter()
        .enumerate()
        .map(|(i, b)| {
            json!({
                "speed_m_s": json_f(b.speed_m_s),
                "above_m": json_f(b.lower_m),
                "below_m": b.upper_m.map(finite),
                "before_m": json_f(u.before_forward.boundaries[i].boundary_m),
                "after_m": json_f(u.after_forward.boundaries[i].boundary_m),
            })
        })
        .collect();
    json!({
        "free": u.free.iter().map(|p| p.key()).collect::<Vec<_>>(),
        "parameters": params,
        "refused": u.refused,
        "correlation": {
            "keys": u.parameters.iter().map(|f| f.key.clone()).collect::<Vec<_>>(),
            "matrix": u.correlation,
        },
        "misfit": { "before": misfit_json(&u.before), "after": misfit_json(&u.after) },
        "points": { "total": u.data.total, "used": u.data.points.len(), "unused": u.data.unused },
        "compared": points,
        "boundaries": boundaries,
        "iterations": u.iterations,
        "forward_runs": u.forward_runs,
        "warnings": u.warnings,
    })
}
