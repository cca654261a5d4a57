//! The pitch-plunge section: structure (eqs 37-40) coupled with an aerodynamic model, as a
//! first-order system `x' = f(x, inputs, mode)` with
//! `x = [h, hdot, alpha, alphadot, lambda..., z...]`: the Peters inflow states `lambda` (with that
//! model) and the gust lift model's states `z` (Kussner, eq 87; see [`super::gust`]).
//!
//! Sign conventions (PHYSICS.md): `h` down positive, `alpha` nose up positive, lift up positive,
//! moment about the pitch axis nose up positive. External loads (the operator's hand, through the
//! balance) are a force down positive and a moment nose up positive.
//!
//! Everything here is allocation-free and pure; the simulator calls it in its inner loop and the
//! p-method builds its state matrix from the same code.

use super::aero::{AeroKind, AeroModel, Loads, MomentForm, PetersMatrices};
use super::gust::{GUST_STATES, GustFilter, GustModel};
pub use super::names::UnknownName;
use super::params::{CAM_TERMS, Param, Params};
use super::profile::Profile;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Index of each structural state in `x`.
pub const H: usize = 0;
pub const HD: usize = 1;
pub const ALPHA: usize = 2;
pub const AD: usize = 3;
/// First Peters inflow state.
pub const LAG: usize = 4;
/// Largest state dimension (four structural states, the most inflow states, the gust states,
/// the simulator's flap states).
pub const MAX_DIM: usize = 4 + super::aero::MAX_LAG_STATES + GUST_STATES + FLAP_STATES;
/// States the simulator adds for a wing with a flap (its angle and rate, after the section's).
pub const FLAP_STATES: usize = 2;

/// Pitch stiffness law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PitchStiffness {
    /// `F_ka = k_a_lin*alpha`.
    Linear,
    /// `F_ka = k1*a + k2*a^2 + k3*a^3 + k4*a^4` (the cam).
    Cam,
}

/// Plunge damping law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlungeDamping {
    /// `F_ch = c_h*hdot` with `c_h = 2*zeta_h*sqrt(m_h*k_h)`.
    Viscous,
    /// `F_ch = F_d*sign(hdot)`, with sticking (the simulator's stick/slip modes).
    Coulomb,
}

macro_rules! named_enum {
    ($t:ty, $what:literal, $($v:path => $s:literal),+) => {
        impl $t {
            pub fn name(self) -> &'static str { match self { $($v => $s),+ } }
        }
        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result { f.write_str(self.name()) }
        }
        impl FromStr for $t {
            type Err = UnknownName;
            fn from_str(s: &str) -> Result<Self, UnknownName> {
                match s {
                    $($s => Ok($v),)+
                    _ => Err(UnknownName { what: $what, got: s.to_string(), expected: &[$($s),+] }),
                }
            }
        }
    };
}
named_enum!(PitchStiffness, "pitch stiffness", PitchStiffness::Linear => "linear", PitchStiffness::Cam => "cam");
named_enum!(PlungeDamping, "plunge damping", PlungeDamping::Viscous => "viscous", PlungeDamping::Coulomb => "coulomb");

/// What is simulated: aerodynamics, stiffness and damping laws, gust lift model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModelConfig {
    pub aero: AeroModel,
    pub stiffness: PitchStiffness,
    pub damping: PlungeDamping,
    /// How the gust angle makes lift (quasi-steady unless chosen; recordings made before gusts
    /// were an input read as quasi-steady).
    #[serde(default)]
    pub gust: GustModel,
}

impl ModelConfig {
    /// The dissertation's chapter 8 configuration: section-6.2, cam, Coulomb.
    pub fn nonlinear(aero: AeroModel) -> Self {
        ModelConfig {
            aero,
            stiffness: PitchStiffness::Cam,
            damping: PlungeDamping::Coulomb,
            gust: GustModel::QuasiSteady,
        }
    }

    /// The linearised configuration used by the p-method: linear stiffness, viscous damping.
    pub fn linear(aero: AeroModel) -> Self {
        ModelConfig {
            aero,
            stiffness: PitchStiffness::Linear,
            damping: PlungeDamping::Viscous,
            gust: GustModel::QuasiSteady,
        }
    }

    /// The same with another gust lift model.
    pub fn with_gust(self, gust: GustModel) -> Self {
        ModelConfig { gust, ..self }
    }
}

/// Time-varying inputs to the section.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Inputs {
    /// Freestream speed U, m/s.
    pub speed: f64,
    /// External force on the wing (operator's hand), N, down positive.
    pub force_n: f64,
    /// External moment on the wing about the pitch axis, N m, nose up positive.
    pub moment_nm: f64,
    /// Gust (flow) angle, rad: adds to the angle of attack (quasi-steady gust lift) or drives
    /// the gust lift model's states.
    pub gust_rad: f64,
}

/// Which axes move and, in plunge, the friction force.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Constraints {
    /// Plunge held still (a lock, or the bearings sticking).
    pub plunge_held: bool,
    /// Pitch held still (the pitch lock).
    pub pitch_held: bool,
    /// Friction force on the left of the plunge equation while slipping, N
    /// (`F_d*sign(hdot)`; zero for viscous damping).
    pub plunge_friction_n: f64,
}

/// Accelerations and constraint forces at one state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Accel {
    pub hdd: f64,
    pub add: f64,
    /// Force the plunge constraint supplies (on the left of the plunge equation), N; for a
    /// sticking carriage this is the force the friction must supply.
    pub plunge_reaction_n: f64,
    /// Moment the pitch constraint supplies, N m.
    pub pitch_reaction_nm: f64,
}

#[derive(Debug, Clone)]
struct Peters {
    n: usize,
    /// A^-1, row-major n x n.
    ainv: [f64; MAX_DIM * MAX_DIM],
    /// A^-1 c.
    ainv_c: [f64; MAX_DIM],
    /// b_n / 2 (lambda0 = sum).
    half_b: [f64; MAX_DIM],
}

/// The coupled section, ready to evaluate.
#[derive(Debug, Clone)]
pub struct System {
    pub config: ModelConfig,
    // structure
    m_h: f64,
    i_a: f64,
    s: f64,
    m_w: f64,
    x_w: f64,
    i_w: f64,
    k_h: f64,
    k_lin: f64,
    cam: [f64; CAM_TERMS],
    c_h: f64,
    c_a: f64,
    f_d: f64,
    // aerodynamics
    b: f64,
    a: f64,
    /// Precomputed products: CLa*rho*b*s, pi*rho*b^2*s, that times b, b*arm, b*(1/2 - a).
    q_coef: f64,
    nc: f64,
    nc_b: f64,
    b_arm: f64,
    w_ad: f64,
    /// Aero apparent-mass coefficients: L = la[0]*hdd + la[1]*add + ..., M = ma[0]*hdd + ...
    la: [f64; 2],
    ma: [f64; 2],
    /// Mass matrix and its inverse, `[wind off, wind on]`: wind off (U = 0) the aerodynamic
    /// loads vanish altogether (PHYSICS.md, identification), apparent mass included.
    mass: [[[f64; 2]; 2]; 2],
    mass_inv: [[[f64; 2]; 2]; 2],
    peters: Option<Peters>,
    gust: Option<GustLag>,
}

/// A gust lift model's states in a [`System`] (or a [`Kernel`]): `dz/dt = (U/b)(A z + B
/// alpha_g)`, effective gust angle `C z`.
#[derive(Debug, Clone, Copy)]
struct GustLag {
    /// Index of the first gust state in `x`.
    idx: usize,
    filter: GustFilter,
}

/// The right-hand side of [`System::derivatives`] for fixed inputs and mode, precomputed
/// ([`System::kernel`]): the accelerations and constraint forces are rows of coefficients on the
/// state plus a constant plus the cam's nonlinear remainder, so an evaluation is a few short dot
/// products with no branching on the aerodynamic model, the stiffness law or the mode. Equal to
/// [`System::derivatives`] to rounding (the sums are associated differently).
#[derive(Debug, Clone)]
pub struct Kernel {
    /// State dimension.
    n: usize,
    /// Coefficients on `x` of hdd, add, plunge reaction, pitch reaction.
    rows: [[f64; MAX_DIM]; 4],
    consts: [f64; 4],
    /// Coefficient of the spring's remainder `alpha^2*(c0 + c1*alpha + c2*alpha^2)` in each.
    rest: [f64; 4],
    cam: [f64; 3],
    plunge_held: bool,
    pitch_held: bool,
    lag: Option<KernelLag>,
    /// Coefficients of a time-driven gust angle in hdd, add, plunge and pitch reaction
    /// (nonzero for the quasi-steady gust lift only: with states, the gust drives them).
    gust_col: [f64; 4],
    gust: Option<KernelGust>,
}

/// The gust states' rates in a [`Kernel`]: `dz = a z + b (alpha_const + alpha_g(t))`, `a` and
/// `b` scaled by U/b.
#[derive(Debug, Clone, Copy)]
struct KernelGust {
    idx: usize,
    a: [[f64; 2]; 2],
    b: [f64; 2],
    /// The kernel's constant gust angle (its inputs'), rad.
    alpha: f64,
}

/// The Peters inflow rates' data in a [`Kernel`].
#[derive(Debug, Clone)]
struct KernelLag {
    n: usize,
    ainv: [f64; MAX_DIM * MAX_DIM],
    ainv_c: [f64; MAX_DIM],
    u: f64,
    w_ad: f64,
    /// U / b.
    ub: f64,
}

impl Kernel {
    /// [`System::derivatives`] (under the kernel's inputs and mode) on a state of `N >= dim`
    /// entries (those beyond the dimension must be finite: they are multiplied by zero).
    #[inline(always)]
    pub fn derivatives<const N: usize>(&self, x: &[f64; N], dx: &mut [f64; N]) -> Accel {
        self.eval::<N, false>(x, dx, 0.0)
    }

    /// [`Kernel::derivatives`] with a time-driven gust angle `gust_rad` added to the kernel's
    /// inputs' (equal to [`System::derivatives`] with that total gust angle, to rounding).
    #[inline(always)]
    pub fn derivatives_with_gust<const N: usize>(
        &self,
        x: &[f64; N],
        dx: &mut [f64; N],
        gust_rad: f64,
    ) -> Accel {
        self.eval::<N, true>(x, dx, gust_rad)
    }

    #[inline(always)]
    fn eval<const N: usize, const GUST: bool>(
        &self,
        x: &[f64; N],
        dx: &mut [f64; N],
        gust_rad: f64,
    ) -> Accel {
        debug_assert!(N >= self.n, "state of {N} for a kernel of {}", self.n);
        let alpha = x[ALPHA];
        let a2 = alpha * alpha;
        let [c0, c1, c2] = self.cam;
        let rest = a2 * ((c0 + c1 * alpha) + a2 * c2);
        let out = |k: usize| {
            let row = &self.rows[k];
            // Four interleaved partial sums keep the dependency chains short.
            let mut acc = [0.0; 4];
            for (j, (r, v)) in row.iter().zip(x).enumerate() {
                acc[j % 4] += r * v;
            }
            let sum =
                ((acc[0] + acc[1]) + (acc[2] + acc[3])) + (self.consts[k] + self.rest[k] * rest);
            if GUST {
                sum + self.gust_col[k] * gust_rad
            } else {
                sum
            }
        };
        let held = self.plunge_held || self.pitch_held;
        let acc = Accel {
            hdd: if self.plunge_held { 0.0 } else { out(0) },
            add: if self.pitch_held { 0.0 } else { out(1) },
            plunge_reaction_n: if held { out(2) } else { 0.0 },
            pitch_reaction_nm: if held { out(3) } else { 0.0 },
        };
        dx[H] = if self.plunge_held { 0.0 } else { x[HD] };
        dx[HD] = acc.hdd;
        dx[ALPHA] = if self.pitch_held { 0.0 } else { x[AD] };
        dx[AD] = acc.add;
        if let Some(p) = &self.lag {
            let wdot = acc.hdd + p.u * x[AD] + p.w_ad * acc.add;
            let n = p.n;
            let lam = &x[LAG..LAG + n];
            let out = &mut dx[LAG..LAG + n];
            for (i, o) in out.iter_mut().enumerate() {
                let row = &p.ainv[i * n..(i + 1) * n];
                let dot: f64 = row.iter().zip(lam).map(|(a, l)| a * l).sum();
                *o = p.ainv_c[i] * wdot - p.ub * dot;
            }
        }
        if let Some(g) = &self.gust {
            let alpha = if GUST { g.alpha + gust_rad } else { g.alpha };
            let (z0, z1) = (x[g.idx], x[g.idx + 1]);
            dx[g.idx] = g.a[0][0] * z0 + g.a[0][1] * z1 + g.b[0] * alpha;
            dx[g.idx + 1] = g.a[1][0] * z0 + g.a[1][1] * z1 + g.b[1] * alpha;
        }
        acc
    }
}

impl System {
    /// The section with a profile's parameters.
    pub fn new(profile: &Profile, config: ModelConfig) -> System {
        System::from_params(&Params::from_profile(profile), config)
    }

    /// The section with the parameters of a vector (e.g. identified, or varied for a band).
    pub fn from_params(p: &Params, config: ModelConfig) -> System {
        let (b, span, a) = (p[Param::SemichordM], p[Param::SpanM], p[Param::PitchAxisA]);
        let rho = p[Param::RhoKgM3];
        let pi = std::f64::consts::PI;
        let (m_h, i_a) = (p[Param::MhKg], p[Param::IaKgM2]);
        let s = p[Param::MwKg] * p[Param::XwM];
        let (k_h, k_lin) = (p[Param::KhNM], p[Param::KaLinNmRad]);
        let c_a = 2.0 * p[Param::ZetaA] * (i_a * k_lin).sqrt();
        let (c_h, f_d) = match config.damping {
            PlungeDamping::Viscous => (2.0 * p[Param::ZetaH] * (m_h * k_h).sqrt(), 0.0),
            PlungeDamping::Coulomb => (0.0, p[Param::CoulombFdN]),
        };
        let cla = p[Param::ClAlphaPerRad];
        let arm = match config.aero.moment {
            MomentForm::Geometric => 0.5 + a,
            MomentForm::CmAlpha => p[Param::CmAlphaPerRad] / cla,
        };
        // Apparent-mass parts of L and M.
        let nc = pi * rho * b * b * span;
        let (la, ma) = match config.aero.kind {
            AeroKind::QuasiStatic | AeroKind::QuasiSteady => ([0.0, 0.0], [0.0, 0.0]),
            AeroKind::Unsteady | AeroKind::Peters => {
                let la = [nc, -nc * b * a];
                let ma = [
                    b * arm * la[0] - nc * b * 0.5,
                    b * arm * la[1] - nc * b * b * (0.125 - 0.5 * a),
                ];
                (la, ma)
            }
            AeroKind::Section62 => ([0.0, 0.0], [-nc * b * 0.5, -nc * b * b * (0.125 - 0.5 * a)]),
        };
        let inv = |m: [[f64; 2]; 2]| {
            let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
            [
                [m[1][1] / det, -m[0][1] / det],
                [-m[1][0] / det, m[0][0] / det],
            ]
        };
        let off = [[m_h, s], [s, i_a]];
        let on = [[m_h + la[0], s + la[1]], [s - ma[0], i_a - ma[1]]];
        let mass = [off, on];
        let mass_inv = [inv(off), inv(on)];
        let peters = (config.aero.kind == AeroKind::Peters).then(|| {
            let n = config.aero.lag_states;
            let pm = PetersMatrices::new(n);
            let am = DMatrix::from_row_slice(n, n, &pm.a);
            let inv = am.try_inverse().expect("Peters A matrix is invertible");
            let mut ainv = [0.0; MAX_DIM * MAX_DIM];
            let mut ainv_c = [0.0; MAX_DIM];
            let mut half_b = [0.0; MAX_DIM];
            for i in 0..n {
                for j in 0..n {
                    ainv[i * n + j] = inv[(i, j)];
                    ainv_c[i] += inv[(i, j)] * pm.c[j];
                }
                half_b[i] = 0.5 * pm.b[i];
            }
            Peters {
                n,
                ainv,
                ainv_c,
                half_b,
            }
        });
        let gust = config
            .gust
            .filter(cla * rho * b * span)
            .map(|filter| GustLag {
                idx: LAG + config.aero.states(),
                filter,
            });
        System {
            config,
            m_h,
            i_a,
            s,
            m_w: p[Param::MwKg],
            x_w: p[Param::XwM],
            i_w: p[Param::IwKgM2],
            k_h,
            k_lin,
            cam: p.cam(),
            c_h,
            c_a,
            f_d,
            b,
            a,
            q_coef: cla * rho * b * span,
            nc,
            nc_b: nc * b,
            b_arm: b * arm,
            w_ad: b * (0.5 - a),
            la,
            ma,
            mass,
            mass_inv,
            peters,
            gust,
        }
    }

    /// State dimension: 4 plus the aerodynamic lag states plus the gust states.
    pub fn dim(&self) -> usize {
        4 + self.config.aero.states() + self.config.gust.states()
    }

    /// Index of the first gust lift state in `x` (`None` for the quasi-steady gust lift, which
    /// has none).
    pub fn gust_state_index(&self) -> Option<usize> {
        self.gust.map(|g| g.idx)
    }

    /// The effective gust angle in the circulatory lift, rad: the gust angle itself for the
    /// quasi-steady gust lift, `C z` of the gust states for the others.
    #[inline(always)]
    pub fn effective_gust(&self, x: &[f64], inp: &Inputs) -> f64 {
        match &self.gust {
            None => inp.gust_rad,
            Some(g) => g.filter.c[0] * x[g.idx] + g.filter.c[1] * x[g.idx + 1],
        }
    }

    /// The Coulomb friction force F_d, N (zero for viscous damping).
    pub fn friction_n(&self) -> f64 {
        self.f_d
    }

    /// Full mass matrix with the wind on (structure plus apparent mass).
    pub fn mass_matrix(&self) -> [[f64; 2]; 2] {
        self.mass[1]
    }

    /// Pitch restoring moment F_ka(alpha), N m.
    #[inline]
    pub fn pitch_spring(&self, alpha: f64) -> f64 {
        match self.config.stiffness {
            PitchStiffness::Linear => self.k_lin * alpha,
            PitchStiffness::Cam => {
                let [k1, k2, k3, k4] = self.cam;
                alpha * (k1 + alpha * (k2 + alpha * (k3 + alpha * k4)))
            }
        }
    }

    /// The pitch angles, below and above zero, out to which the pitch spring restores the wing
    /// (`F_ka(alpha)` has the sign of `alpha`), rad; infinite for the linear spring. Beyond them
    /// the cam polynomial, a fit over the rig's travel, would push the wing on instead of back.
    pub fn pitch_spring_range(&self) -> (f64, f64) {
        const STEP: f64 = 1e-3;
        const MAX: f64 = 3.2;
        let PitchStiffness::Cam = self.config.stiffness else {
            return (f64::NEG_INFINITY, f64::INFINITY);
        };
        let edge = |dir: f64| {
            let mut a = 0.0;
            while a < MAX {
                if dir * self.pitch_spring(dir * (a + STEP)) <= 0.0 {
                    return dir * a;
                }
                a += STEP;
            }
            dir * f64::INFINITY
        };
        (edge(-1.0), edge(1.0))
    }

    /// lambda0 = 1/2 sum b_n lambda_n (zero without inflow states).
    #[inline(always)]
    fn lambda0(&self, x: &[f64]) -> f64 {
        match &self.peters {
            Some(p) => (0..p.n).map(|i| p.half_b[i] * x[LAG + i]).sum(),
            None => 0.0,
        }
    }

    /// The parts of L and M that do not multiply accelerations.
    #[inline(always)]
    fn loads_rest(&self, x: &[f64], inp: &Inputs) -> Loads {
        let u = inp.speed;
        let alpha_eff = x[ALPHA] + self.effective_gust(x, inp);
        let w = x[HD] + u * alpha_eff + self.w_ad * x[AD];
        let q = self.q_coef * u;
        match self.config.aero.kind {
            AeroKind::QuasiStatic => {
                let lift = q * u * alpha_eff;
                Loads {
                    lift,
                    moment: self.b_arm * lift,
                }
            }
            AeroKind::QuasiSteady => {
                let lift = q * w;
                Loads {
                    lift,
                    moment: self.b_arm * lift,
                }
            }
            AeroKind::Section62 => {
                let lift = q * w;
                Loads {
                    lift,
                    moment: self.b_arm * lift - self.nc_b * u * x[AD],
                }
            }
            AeroKind::Unsteady | AeroKind::Peters => {
                let lift = self.nc * u * x[AD] + q * (w - self.lambda0(x));
                Loads {
                    lift,
                    moment: self.b_arm * lift - self.nc_b * u * x[AD],
                }
            }
        }
    }

    /// Full aerodynamic loads at a state with given accelerations.
    pub fn loads(&self, x: &[f64], inp: &Inputs, hdd: f64, add: f64) -> Loads {
        if inp.speed == 0.0 {
            return Loads::default();
        }
        let r = self.loads_rest(x, inp);
        Loads {
            lift: r.lift + self.la[0] * hdd + self.la[1] * add,
            moment: r.moment + self.ma[0] * hdd + self.ma[1] * add,
        }
    }

    /// Generalized forces on the right of `mass * [hdd, add] = f`, excluding friction.
    #[inline(always)]
    pub fn forces(&self, x: &[f64], inp: &Inputs) -> [f64; 2] {
        self.forces_with_spring(x, inp, self.pitch_spring(x[ALPHA]))
    }

    /// [`System::forces`] with the pitch spring's moment given (the rest is affine in `x`).
    #[inline(always)]
    fn forces_with_spring(&self, x: &[f64], inp: &Inputs, spring: f64) -> [f64; 2] {
        let r = self.loads_rest(x, inp);
        [
            -r.lift - self.c_h * x[HD] - self.k_h * x[H] + inp.force_n,
            r.moment - self.c_a * x[AD] - spring + inp.moment_nm,
        ]
    }

    /// The pitch spring as a linear part and a remainder: `F_ka(alpha) = k*alpha +
    /// alpha^2*(c[0] + c[1]*alpha + c[2]*alpha^2)`, returned as `(k, c)`.
    fn spring_split(&self) -> (f64, [f64; 3]) {
        match self.config.stiffness {
            PitchStiffness::Linear => (self.k_lin, [0.0; 3]),
            PitchStiffness::Cam => {
                let [k1, k2, k3, k4] = self.cam;
                (k1, [k2, k3, k4])
            }
        }
    }

    /// The right-hand side under fixed inputs and mode, reduced to coefficients
    /// ([`Kernel`]). Build it again whenever the inputs or the mode change.
    pub fn kernel(&self, inp: &Inputs, mode: &Constraints) -> Kernel {
        let n = self.dim();
        // Forces: f = F x + f_c - [0, rest(alpha)], F's columns from the model's own code.
        let (k_spring, cam) = self.spring_split();
        let speed_only = Inputs {
            speed: inp.speed,
            ..Inputs::default()
        };
        let mut f_cols = [[0.0; 2]; MAX_DIM];
        let mut e = [0.0; MAX_DIM];
        for (j, col) in f_cols.iter_mut().enumerate().take(n) {
            e[..n].fill(0.0);
            e[j] = 1.0;
            *col = self.forces_with_spring(&e[..n], &speed_only, 0.0);
        }
        f_cols[ALPHA][1] -= k_spring;
        let mut f_c = self.forces_with_spring(&[0.0; MAX_DIM][..n], inp, 0.0);
        // Outputs (hdd, add, plunge reaction, pitch reaction) = P [f_h - friction, f_a].
        let wind = usize::from(inp.speed != 0.0);
        let m = &self.mass[wind];
        let mi = &self.mass_inv[wind];
        let p: [[f64; 2]; 4] = match (mode.plunge_held, mode.pitch_held) {
            (false, false) => [mi[0], mi[1], [0.0; 2], [0.0; 2]],
            (true, false) => [
                [0.0; 2],
                [0.0, 1.0 / m[1][1]],
                [1.0, -m[0][1] / m[1][1]],
                [0.0; 2],
            ],
            (false, true) => [
                [1.0 / m[0][0], 0.0],
                [0.0; 2],
                [0.0; 2],
                [-m[1][0] / m[0][0], 1.0],
            ],
            (true, true) => [[0.0; 2], [0.0; 2], [1.0, 0.0], [0.0, 1.0]],
        };
        if !mode.plunge_held {
            f_c[0] -= mode.plunge_friction_n;
        }
        let mut rows = [[0.0; MAX_DIM]; 4];
        let mut consts = [0.0; 4];
        let mut rest = [0.0; 4];
        for k in 0..4 {
            for j in 0..n {
                rows[k][j] = p[k][0] * f_cols[j][0] + p[k][1] * f_cols[j][1];
            }
            consts[k] = p[k][0] * f_c[0] + p[k][1] * f_c[1];
            rest[k] = -p[k][1];
        }
        // A time-driven gust angle: the forces' change per radian of gust at the kernel's speed
        // (linear in the gust), through the same outputs.
        let mut gust_col = [0.0; 4];
        if self.gust.is_none() && inp.speed != 0.0 {
            let zero = [0.0; MAX_DIM];
            let with = Inputs {
                speed: inp.speed,
                gust_rad: 1.0,
                ..Inputs::default()
            };
            let f1 = self.forces_with_spring(&zero[..n], &with, 0.0);
            let f0 = self.forces_with_spring(&zero[..n], &speed_only, 0.0);
            let df = [f1[0] - f0[0], f1[1] - f0[1]];
            for k in 0..4 {
                gust_col[k] = p[k][0] * df[0] + p[k][1] * df[1];
            }
        }
        let ub = inp.speed / self.b;
        let gust = self.gust.map(|g| KernelGust {
            idx: g.idx,
            a: g.filter.a.map(|row| row.map(|v| ub * v)),
            b: g.filter.b.map(|v| ub * v),
            alpha: inp.gust_rad,
        });
        let lag = self.peters.as_ref().map(|p| {
            let u = inp.speed;
            KernelLag {
                n: p.n,
                ainv: p.ainv,
                ainv_c: p.ainv_c,
                u,
                w_ad: self.b * (0.5 - self.a),
                ub: u / self.b,
            }
        });
        Kernel {
            n,
            rows,
            consts,
            rest,
            cam,
            plunge_held: mode.plunge_held,
            pitch_held: mode.pitch_held,
            lag,
            gust_col,
            gust,
        }
    }

    /// Accelerations under a mode, with the constraint forces.
    #[inline(always)]
    pub fn accelerations(&self, x: &[f64], inp: &Inputs, mode: &Constraints) -> Accel {
        let f = self.forces(x, inp);
        let wind = usize::from(inp.speed != 0.0);
        let m = &self.mass[wind];
        match (mode.plunge_held, mode.pitch_held) {
            (false, false) => {
                let fh = f[0] - mode.plunge_friction_n;
                let mi = &self.mass_inv[wind];
                Accel {
                    hdd: mi[0][0] * fh + mi[0][1] * f[1],
                    add: mi[1][0] * fh + mi[1][1] * f[1],
                    plunge_reaction_n: 0.0,
                    pitch_reaction_nm: 0.0,
                }
            }
            (true, false) => {
                let add = f[1] / m[1][1];
                Accel {
                    hdd: 0.0,
                    add,
                    plunge_reaction_n: f[0] - m[0][1] * add,
                    pitch_reaction_nm: 0.0,
                }
            }
            (false, true) => {
                let hdd = (f[0] - mode.plunge_friction_n) / m[0][0];
                Accel {
                    hdd,
                    add: 0.0,
                    plunge_reaction_n: 0.0,
                    pitch_reaction_nm: f[1] - m[1][0] * hdd,
                }
            }
            (true, true) => Accel {
                hdd: 0.0,
                add: 0.0,
                plunge_reaction_n: f[0],
                pitch_reaction_nm: f[1],
            },
        }
    }

    /// Rates of the inflow states given the accelerations.
    #[inline(always)]
    fn lag_rates(&self, x: &[f64], inp: &Inputs, hdd: f64, add: f64, dx: &mut [f64]) {
        if let Some(p) = &self.peters {
            let u = inp.speed;
            let wdot = hdd + u * x[AD] + self.b * (0.5 - self.a) * add;
            let ub = u / self.b;
            let n = p.n;
            let lam = &x[LAG..LAG + n];
            let out = &mut dx[LAG..LAG + n];
            for (i, o) in out.iter_mut().enumerate() {
                let row = &p.ainv[i * n..(i + 1) * n];
                let dot: f64 = row.iter().zip(lam).map(|(a, l)| a * l).sum();
                *o = p.ainv_c[i] * wdot - ub * dot;
            }
        }
    }

    /// `dx = f(x)` under a mode; returns the accelerations and constraint forces too.
    #[inline(always)]
    pub fn derivatives(
        &self,
        x: &[f64],
        inp: &Inputs,
        mode: &Constraints,
        dx: &mut [f64],
    ) -> Accel {
        // One check up front lets the compiler drop the per-index bounds checks below.
        assert!(
            x.len() >= self.dim() && dx.len() >= self.dim(),
            "state of {} for a system of {}",
            x.len(),
            self.dim()
        );
        let acc = self.accelerations(x, inp, mode);
        dx[H] = if mode.plunge_held { 0.0 } else { x[HD] };
        dx[HD] = acc.hdd;
        dx[ALPHA] = if mode.pitch_held { 0.0 } else { x[AD] };
        dx[AD] = acc.add;
        self.lag_rates(x, inp, acc.hdd, acc.add, dx);
        self.gust_rates(x, inp, dx);
        acc
    }

    /// Rates of the gust lift states: `(U/b)(A z + B alpha_g)`.
    #[inline(always)]
    fn gust_rates(&self, x: &[f64], inp: &Inputs, dx: &mut [f64]) {
        if let Some(g) = &self.gust {
            let ub = inp.speed / self.b;
            let (a, b) = (&g.filter.a, &g.filter.b);
            let (z0, z1) = (x[g.idx], x[g.idx + 1]);
            dx[g.idx] = ub * (a[0][0] * z0 + a[0][1] * z1 + b[0] * inp.gust_rad);
            dx[g.idx + 1] = ub * (a[1][0] * z0 + a[1][1] * z1 + b[1] * inp.gust_rad);
        }
    }

    /// Loads the wing applies to the balance (the mount), in the rig's axes: `F_y` down positive
    /// (the `h` direction), `T_z` nose up positive. These are the channel conventions of the
    /// balance throughout flutterlab. Wind off and hands off they are
    /// `F_y = -m_w*(hdd + x_w*add)` and `T_z = -(I_w*add + m_w*x_w*hdd)`; holding the wing still
    /// against the springs they equal the hand loads (`F_y = k_h*h`, `T_z = F_ka(alpha)`).
    pub fn balance(&self, x: &[f64], inp: &Inputs, hdd: f64, add: f64) -> (f64, f64) {
        let l = self.loads(x, inp, hdd, add);
        let fy = inp.force_n - l.lift - self.m_w * (hdd + self.x_w * add);
        let tz = inp.moment_nm + l.moment - (self.i_w * add + self.m_w * self.x_w * hdd);
        (fy, tz)
    }

    /// The balance loads of [`System::balance`] from the mount's side of the balance: the
    /// equations of motion give `F_y = (m_h - m_w)*hdd + F_ch + R_h + k_h*h` and
    /// `T_z = (I_a - I_w)*add + c_a*adot + F_ka(alpha) + R_a` (with `m_w*x_w` the coupling), so
    /// no aerodynamics need evaluating. `acc` must come from [`System::accelerations`] at `x`
    /// with the same `mode` (its reactions are the locks'; the hand's loads cancel out).
    #[inline]
    pub fn balance_from_mount(&self, x: &[f64], acc: &Accel, mode: &Constraints) -> (f64, f64) {
        let fy = (self.m_h - self.m_w) * acc.hdd
            + self.c_h * x[HD]
            + mode.plunge_friction_n
            + acc.plunge_reaction_n
            + self.k_h * x[H];
        let tz = (self.i_a - self.i_w) * acc.add
            + self.c_a * x[AD]
            + self.pitch_spring(x[ALPHA])
            + acc.pitch_reaction_nm;
        (fy, tz)
    }

    /// Kinetic plus potential energy of the structure (linear springs), J.
    pub fn energy(&self, x: &[f64]) -> f64 {
        let (hd, ad) = (x[HD], x[AD]);
        let kinetic = 0.5 * (self.m_h * hd * hd + 2.0 * self.s * hd * ad + self.i_a * ad * ad);
        let alpha = x[ALPHA];
        let spring = match self.config.stiffness {
            PitchStiffness::Linear => 0.5 * self.k_lin * alpha * alpha,
            PitchStiffness::Cam => {
                let [k1, k2, k3, k4] = self.cam;
                alpha
                    * alpha
                    * (k1 / 2.0 + alpha * (k2 / 3.0 + alpha * (k3 / 4.0 + alpha * k4 / 5.0)))
            }
        };
        kinetic + 0.5 * self.k_h * x[H] * x[H] + spring
    }

    /// The state matrix `A(U)` of the linear system (free axes, no friction, no inputs but the
    /// speed). Valid for linear stiffness and viscous damping; built column by column from
    /// [`System::derivatives`], so it is the same model the simulator integrates.
    pub fn state_matrix(&self, speed: f64) -> DMatrix<f64> {
        let n = self.dim();
        let inp = Inputs {
            speed,
            ..Inputs::default()
        };
        let mode = Constraints::default();
        let mut a = DMatrix::zeros(n, n);
        let mut x = [0.0; MAX_DIM];
        let mut dx = [0.0; MAX_DIM];
        for j in 0..n {
            x[..n].fill(0.0);
            x[j] = 1.0;
            self.derivatives(&x[..n], &inp, &mode, &mut dx[..n]);
            for i in 0..n {
                a[(i, j)] = dx[i];
            }
        }
        a
    }

    /// The gust input of the linear system `x' = A(U) x + B_g(U) alpha_g`: the rates per radian
    /// of gust angle at the rest state (free axes, no friction), from [`System::derivatives`]
    /// like [`System::state_matrix`].
    pub fn gust_input(&self, speed: f64) -> DVector<f64> {
        let n = self.dim();
        let inp = Inputs {
            speed,
            gust_rad: 1.0,
            ..Inputs::default()
        };
        let x = [0.0; MAX_DIM];
        let mut dx = [0.0; MAX_DIM];
        self.derivatives(&x[..n], &inp, &Constraints::default(), &mut dx[..n]);
        DVector::from_column_slice(&dx[..n])
    }

    /// The lift and the balance's `F_y` of the linear system (free axes, hands off) as linear
    /// outputs `c . x + d alpha_g`: `(c, d)` for the lift (N, up positive), then for `F_y` (N,
    /// down positive), from [`System::loads`] and [`System::balance`] with the accelerations
    /// of [`System::accelerations`].
    pub fn linear_outputs(&self, speed: f64) -> [(DVector<f64>, f64); 2] {
        let n = self.dim();
        let mode = Constraints::default();
        let eval = |x: &[f64], inp: &Inputs| {
            let acc = self.accelerations(x, inp, &mode);
            let lift = self.loads(x, inp, acc.hdd, acc.add).lift;
            let fy = self.balance(x, inp, acc.hdd, acc.add).0;
            (lift, fy)
        };
        let still = Inputs {
            speed,
            ..Inputs::default()
        };
        let mut c_lift = DVector::zeros(n);
        let mut c_fy = DVector::zeros(n);
        let mut x = [0.0; MAX_DIM];
        for j in 0..n {
            x[..n].fill(0.0);
            x[j] = 1.0;
            (c_lift[j], c_fy[j]) = eval(&x[..n], &still);
        }
        x[..n].fill(0.0);
        let (d_lift, d_fy) = eval(
            &x[..n],
            &Inputs {
                gust_rad: 1.0,
                ..still
            },
        );
        [(c_lift, d_lift), (c_fy, d_fy)]
    }

    /// Pitch natural frequency sqrt(k_a_lin/I_a), rad/s.
    pub fn omega_alpha(&self) -> f64 {
        (self.k_lin / self.i_a).sqrt()
    }

    /// Semichord b, m.
    pub fn semichord(&self) -> f64 {
        self.b
    }

    /// Plunge stiffness k_h, N/m.
    pub fn k_h(&self) -> f64 {
        self.k_h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::aero::AeroKind;

    #[test]
    fn gust_states_follow_the_model_and_the_inflow() {
        let p = Profile::nata2();
        for (aero, lag) in [(AeroKind::Section62, 0), (AeroKind::Peters, 6)] {
            for g in GustModel::ALL {
                let sys = System::new(&p, ModelConfig::linear(AeroModel::new(aero)).with_gust(g));
                assert_eq!(sys.dim(), 4 + lag + g.states());
                assert_eq!(
                    sys.gust_state_index(),
                    (g.states() > 0).then_some(LAG + lag)
                );
                // The gust enters the rates either directly (quasi-steady) or through the
                // gust states only.
                let b = sys.gust_input(10.0);
                match sys.gust_state_index() {
                    None => assert!(b[HD] != 0.0),
                    Some(i) => {
                        assert_eq!(b[HD], 0.0);
                        assert!(b[i + 1] != 0.0);
                    }
                }
            }
        }
    }

    fn nata(kind: AeroKind) -> System {
        System::new(
            &Profile::nata2(),
            ModelConfig::nonlinear(AeroModel::new(kind)),
        )
    }

    #[test]
    fn section62_mass_matrix_carries_apparent_mass() {
        // eq 84: pi*rho*b^3*s/2 on the coupling, pi*rho*b^4*s*(1/8 - a/2) on the pitch inertia.
        let sys = nata(AeroKind::Section62);
        let p = Profile::nata2();
        let (rho, b, s): (f64, f64, f64) = (1.225, 0.149, 1.206);
        let pi = std::f64::consts::PI;
        let m = sys.mass_matrix();
        assert!((m[0][0] - p.inertia.m_h_kg).abs() < 1e-12);
        assert!((m[1][0] - (4.03 * 0.0364 + pi * rho * b.powi(3) * s / 2.0)).abs() < 1e-12);
        assert!((m[1][1] - (0.0587 + pi * rho * b.powi(4) * s * 0.375)).abs() < 1e-12);
    }

    #[test]
    fn wind_off_balance_reads_inertial_loads() {
        let sys = nata(AeroKind::Section62);
        let x = [0.001, 0.02, 0.01, 0.1];
        let inp = Inputs::default();
        let (fy, tz) = sys.balance(&x, &inp, 3.0, -2.0);
        assert!((fy + 4.03 * (3.0 + 0.0364 * -2.0)).abs() < 1e-12);
        assert!((tz + (0.026 * -2.0 + 4.03 * 0.0364 * 3.0)).abs() < 1e-12);
    }

    #[test]
    fn balance_from_the_mount_equals_balance_from_the_wing() {
        for (kind, gust) in AeroKind::ALL
            .into_iter()
            .zip(GustModel::ALL.into_iter().cycle())
        {
            for damping in [PlungeDamping::Viscous, PlungeDamping::Coulomb] {
                let cfg = ModelConfig {
                    aero: AeroModel::new(kind),
                    stiffness: PitchStiffness::Cam,
                    damping,
                    gust,
                };
                let sys = System::new(&Profile::nata2(), cfg);
                let mut x = [0.0; MAX_DIM];
                for (i, v) in x.iter_mut().enumerate().take(sys.dim()) {
                    *v = 0.003 * ((i as f64) * 1.7 + 0.4).sin();
                }
                let x = &x[..sys.dim()];
                let inp = Inputs {
                    speed: 12.0,
                    force_n: 1.5,
                    moment_nm: -0.2,
                    gust_rad: 0.01,
                };
                for (plunge_held, pitch_held) in
                    [(false, false), (true, false), (false, true), (true, true)]
                {
                    let mode = Constraints {
                        plunge_held,
                        pitch_held,
                        plunge_friction_n: if plunge_held { 0.0 } else { 2.0 },
                    };
                    let acc = sys.accelerations(x, &inp, &mode);
                    let (fy, tz) = sys.balance(x, &inp, acc.hdd, acc.add);
                    let (fy2, tz2) = sys.balance_from_mount(x, &acc, &mode);
                    assert!((fy - fy2).abs() < 1e-9, "{kind:?} {mode:?}: {fy} vs {fy2}");
                    assert!((tz - tz2).abs() < 1e-9, "{kind:?} {mode:?}: {tz} vs {tz2}");
                }
            }
        }
    }

    #[test]
    fn kernel_equals_derivatives() {
        for (kind, gust) in AeroKind::ALL
            .into_iter()
            .flat_map(|k| GustModel::ALL.map(|g| (k, g)))
        {
            for stiffness in [PitchStiffness::Linear, PitchStiffness::Cam] {
                for damping in [PlungeDamping::Viscous, PlungeDamping::Coulomb] {
                    let cfg = ModelConfig {
                        aero: AeroModel::new(kind),
                        stiffness,
                        damping,
                        gust,
                    };
                    let sys = System::new(&Profile::nata2(), cfg);
                    let n = sys.dim();
                    let mut x = [0.0; MAX_DIM];
                    for (i, v) in x.iter_mut().enumerate().take(n) {
                        *v = 0.03 * ((i as f64) * 1.3 + 0.2).sin();
                    }
                    for speed in [0.0, 13.0] {
                        let inp = Inputs {
                            speed,
                            force_n: 1.5,
                            moment_nm: -0.2,
                            gust_rad: 0.01,
                        };
                        for (plunge_held, pitch_held) in
                            [(false, false), (true, false), (false, true), (true, true)]
                        {
                            let mode = Constraints {
                                plunge_held,
                                pitch_held,
                                plunge_friction_n: if plunge_held { 0.0 } else { -2.0 },
                            };
                            let mut dx = [0.0; MAX_DIM];
                            let acc = sys.derivatives(&x[..n], &inp, &mode, &mut dx[..n]);
                            let mut dk = [0.0; MAX_DIM];
                            let acck = sys.kernel(&inp, &mode).derivatives(&x, &mut dk);
                            let what = format!("{cfg:?} U {speed} {mode:?}");
                            for i in 0..n {
                                let tol = 1e-12 * (1.0 + dx[i].abs());
                                assert!((dx[i] - dk[i]).abs() < tol, "{what} dx[{i}]");
                            }
                            // The same gust angle, part constant and part time-driven.
                            let part = Inputs {
                                gust_rad: 0.004,
                                ..inp
                            };
                            let mut dg = [0.0; MAX_DIM];
                            let accg = sys
                                .kernel(&part, &mode)
                                .derivatives_with_gust(&x, &mut dg, 0.006);
                            for i in 0..n {
                                let tol = 1e-12 * (1.0 + dx[i].abs());
                                assert!((dx[i] - dg[i]).abs() < tol, "{what} gust dx[{i}]");
                            }
                            assert!(
                                (acc.plunge_reaction_n - accg.plunge_reaction_n).abs()
                                    < 1e-12 * (1.0 + acc.plunge_reaction_n.abs()),
                                "{what}"
                            );
                            // Held axes stay exactly still.
                            if plunge_held {
                                assert_eq!((dk[H], dk[HD]), (0.0, 0.0), "{what}");
                            }
                            if pitch_held {
                                assert_eq!((dk[ALPHA], dk[AD]), (0.0, 0.0), "{what}");
                            }
                            for (a, b) in [
                                (acc.plunge_reaction_n, acck.plunge_reaction_n),
                                (acc.pitch_reaction_nm, acck.pitch_reaction_nm),
                            ] {
                                assert!((a - b).abs() < 1e-12 * (1.0 + a.abs()), "{what}");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn cam_spring_is_the_table_3_polynomial() {
        let sys = nata(AeroKind::Section62);
        let a: f64 = 0.1;
        let expect = 18.7 * a + 10.6 * a * a + 933.5 * a.powi(3) + 2302.1 * a.powi(4);
        assert!((sys.pitch_spring(a) - expect).abs() < 1e-12);
    }

    #[test]
    fn sticking_carriage_reports_the_force_friction_must_supply() {
        let sys = nata(AeroKind::Section62);
        let x = [0.002, 0.0, 0.0, 0.0];
        let mode = Constraints {
            plunge_held: true,
            ..Constraints::default()
        };
        let acc = sys.accelerations(&x, &Inputs::default(), &mode);
        assert_eq!(acc.hdd, 0.0);
        assert!((acc.plunge_reaction_n + 2641.8 * 0.002).abs() < 1e-9);
    }
}
