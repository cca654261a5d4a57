//! Simulator speed: simulated seconds per wall second for the chapter 8 case (section-6.2, cam,
//! stick-slip Coulomb, in LCO at 13 m/s, rtol 1e-8, 1 kHz output) and Peters N = 6, and the
//! chapter 8 case under a harmonic gust (3 Hz, 0.5 deg) with the quasi-steady and the Kussner
//! gust lift: a gust may cost at most 20 % of the real-time factor.
//! Each iteration simulates one second (1000 samples); real-time factor = 1 s / time per iter.
//!
//! Two groups: `sim_1s` times wall clock; `sim_1s_cpu` times the thread's CPU time (Linux),
//! which is what matters on a shared, loaded machine.

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{Criterion, criterion_group, criterion_main};
use flutterlab::model::{AeroKind, AeroModel, Gust, GustModel, ModelConfig, Profile};
use flutterlab::sim::{RigSim, Tolerances};
use std::hint::black_box;

/// Thread CPU time in ns: `clock_gettime(CLOCK_THREAD_CPUTIME_ID)` on Linux (precise, unlike
/// /proc's tick-granular counters), a monotonic wall clock elsewhere.
struct ThreadCpu;

#[cfg(target_os = "linux")]
fn thread_cpu_ns() -> u64 {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    unsafe extern "C" {
        fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

#[cfg(not(target_os = "linux"))]
fn thread_cpu_ns() -> u64 {
    use std::sync::OnceLock;
    static T0: OnceLock<std::time::Instant> = OnceLock::new();
    T0.get_or_init(std::time::Instant::now).elapsed().as_nanos() as u64
}

static WALL: WallTime = WallTime;

impl Measurement for ThreadCpu {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, i: u64) -> u64 {
        thread_cpu_ns().saturating_sub(i)
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        WALL.formatter()
    }
}

fn settled(model: ModelConfig, u: f64, h0: f64, gust: Option<Gust>) -> RigSim {
    let mut rig = RigSim::new(&Profile::nata2(), model).with_tolerances(Tolerances::default());
    rig.set_speed(u).expect("speed in range");
    rig.kick_plunge(h0).expect("start within the stops");
    if let Some(g) = gust {
        rig.set_gust_input(&g).expect("a valid gust");
    }
    rig.run(20.0, |_| {});
    let s0 = rig.stats();
    let t = rig.truth();
    rig.run(10.0, |_| {});
    let s1 = rig.stats();
    eprintln!(
        "{} at {u} m/s: h = {:.2} mm at 20 s; per simulated second: {:.0} steps, {:.1} rejected, {:.0} rhs, {:.1} events",
        model.aero.label(),
        t.h_m * 1e3,
        (s1.steps - s0.steps) as f64 / 10.0,
        (s1.rejected - s0.rejected) as f64 / 10.0,
        (s1.rhs_evals - s0.rhs_evals) as f64 / 10.0,
        (s1.events - s0.events) as f64 / 10.0,
    );
    rig
}

fn cases() -> [(&'static str, RigSim); 5] {
    let chapter8 = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let gust = || Some(Gust::harmonic_deg(3.0, 0.5));
    [
        (
            "section62_cam_coulomb_lco_13ms",
            settled(chapter8, 13.0, 0.01, None),
        ),
        (
            "section62_cam_coulomb_lco_13ms_harmonic_gust",
            settled(chapter8, 13.0, 0.01, gust()),
        ),
        (
            "section62_cam_coulomb_lco_13ms_kussner",
            settled(chapter8.with_gust(GustModel::Kussner), 13.0, 0.01, None),
        ),
        (
            "section62_cam_coulomb_lco_13ms_harmonic_gust_kussner",
            settled(chapter8.with_gust(GustModel::Kussner), 13.0, 0.01, gust()),
        ),
        (
            "peters6_cam_coulomb_13ms",
            settled(
                ModelConfig::nonlinear(AeroModel::new(AeroKind::Peters)),
                13.0,
                0.01,
                None,
            ),
        ),
    ]
}

fn one_second(rig: &mut RigSim) -> f64 {
    let mut acc = 0.0;
    rig.run(1.0, |t| acc += t.h_m);
    black_box(acc)
}

fn wall(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim_1s");
    for (name, mut rig) in cases() {
        g.bench_function(name, |b| b.iter(|| one_second(&mut rig)));
    }
    g.finish();
}

fn cpu(c: &mut Criterion<ThreadCpu>) {
    let mut g = c.benchmark_group("sim_1s_cpu");
    for (name, mut rig) in cases() {
        g.bench_function(name, |b| b.iter(|| one_second(&mut rig)));
    }
    g.finish();
}

criterion_group!(wall_benches, wall);
criterion_group! {
    name = cpu_benches;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = cpu
}
criterion_main!(wall_benches, cpu_benches);
